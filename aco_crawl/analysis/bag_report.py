"""A crossing's rosbag2 bag as plain arrays, its plots and a short summary (``aco-crawl analyze``) — no rclpy here.

:func:`load_run` reads a bag written by the ``recorder`` node (through
:func:`aco_crawl.bag.read_bag`, rosbags' dataclasses) into a :class:`RunData`:
the /map snapshots with their times, every /planned_path, the /odom trajectory,
/cpg_state per cell, the four /load/* forces, the /steering_state changes, the
/collisions, the last ground truth on /diagnostics and the planner's
convergence of every request (/planner_convergence). Times are seconds from
the bag's first message: under ``use_sim_time`` (as ``aco-crawl demo`` records)
that is simulated time, the latched /map arriving at t = 0. Topics are found by
their relative name, so a namespaced run (/icub/odom) reads the same.

:func:`write_plots` draws, with matplotlib (Agg):

- ``board.png``: the first map's obstacles, the cells that appeared (hatched) or
  disappeared (dashed outline) later coloured by the time of the change, every
  planned and replanned path coloured by time, the trunk's trajectory over the
  cells, start, goal and collisions;
- ``gait.png``: the footfall diagram (a limb is down while its load exceeds
  :data:`CONTACT_N`, cpg_gait's contact threshold), the CPG outputs x and z
  per cell and the four loads over time, the steering states shaded;
- ``convergence.png``: the colony's best length so far per generation of every
  plan request (the generation-best as dots), coloured by time;
- ``pheromone.png``: the colony's pheromone (/pheromone, 0-100) at the end of the
  first and of the last plan request, with the path planned then.

A plot whose topics the bag lacks is skipped with a one-line note.
:func:`summarize` gives the figures ``aco-crawl analyze`` prints.

    run = load_run('out/board8/bag')
    plots, notes = write_plots(run, 'out/board8')
    print(format_summary(summarize(run)))
"""
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from aco_crawl.analysis.crawl_metrics import way_length
from aco_crawl.bag import BagError, bag_info, read_bag
from aco_crawl.locomotion.cpg import LoadFeedback
from aco_crawl.locomotion.icub import LIMB_LOAD, LIMBS
from aco_crawl.planning.grid import LETHAL_THRESHOLD

#: Load (N) above which a limb counts as down in the footfall diagram: cpg_gait's ``contact_n``.
CONTACT_N = LoadFeedback().contact_n
#: /cpg_state's fields per cell when its layout does not name them (cpg_gait.STATE_FIELDS).
CPG_FIELDS = ('x', 'z', 'omega', 'm', 'u', 'mode', 'y', 'load')
#: The relative topic names read (the node names' topics.py values; no rclpy import here).
TOPICS = {'map': 'map', 'path': 'planned_path', 'odom': 'odom', 'cpg': 'cpg_state', 'state': 'steering_state',
          'collisions': 'collisions', 'collision_count': 'collision_count', 'diagnostics': 'diagnostics',
          'convergence': 'planner_convergence', 'pheromone': 'pheromone',
          **{limb: f'load/{limb}' for limb in LIMB_LOAD}}
#: The simulator's ground-truth status on /diagnostics (msgs.diagnostics.GROUND_TRUTH_NAME).
GROUND_TRUTH_NAME = 'simulator: crawl ground truth'
#: Plot files written by :func:`write_plots`.
PLOT_FILES = {'board': 'board.png', 'gait': 'gait.png', 'convergence': 'convergence.png',
              'pheromone': 'pheromone.png'}
#: Shading of each steering state (locomotion.steering.State).
STATE_COLOURS = {'IDLE': '#dddddd', 'PLANNING': '#f5e6a8', 'FOLLOWING': '#c8eac0', 'TURNING': '#bcdcf2',
                 'REPLANNING': '#f8c38a', 'TRAPPED': '#f29a9a', 'REACHED': '#d9c2ec'}
LIMB_LABELS = ('left hand', 'right hand', 'left knee', 'right knee')    # LIMBS order


@dataclass
class MapSnapshot:
    """One /map: which cells are obstacles (``occupied[y, x]``, y the row from the bottom)."""

    t: float
    occupied: np.ndarray
    resolution: float
    origin: Tuple[float, float]

    @property
    def extent(self) -> Tuple[float, float, float, float]:
        """(left, right, bottom, top) in metres, for imshow."""
        return _extent(self.occupied.shape, self.resolution, self.origin)


def _extent(shape, resolution: float, origin) -> Tuple[float, float, float, float]:
    """(left, right, bottom, top) in metres of a [height, width] grid of cells at ``origin``."""
    height, width = shape
    x0, y0 = origin
    return x0, x0 + width * resolution, y0, y0 + height * resolution


@dataclass
class MapChange:
    """Cells that became obstacles (``added``) or free (``removed``) at ``t``, as (x, y)."""

    t: float
    added: List[Tuple[int, int]]
    removed: List[Tuple[int, int]]


@dataclass
class PlannedPath:
    """One /planned_path: its time and the poses' positions (n, 2) in metres."""

    t: float
    xy: np.ndarray


@dataclass
class Convergence:
    """One plan request's /planner_convergence: generation-best objective per generation (NaN: none arrived)."""

    t: float
    best: np.ndarray

    @property
    def best_so_far(self) -> np.ndarray:
        if not len(self.best):
            return self.best
        return np.fmin.accumulate(np.where(np.isnan(self.best), np.inf, self.best))


@dataclass
class PheromoneGrid:
    """One /pheromone: the colony's τ at the end of a plan request, 0-100 per cell (``values[y, x]``, -1 obstacles)."""

    t: float
    values: np.ndarray
    extent: Tuple[float, float, float, float]          # (left, right, bottom, top) in metres, for imshow


@dataclass
class RunData:
    """A run's bag as plain arrays; every time is in seconds from the bag's first message."""

    bag: str
    duration_s: float = 0.0
    message_count: int = 0
    topics: Dict[str, str] = field(default_factory=dict)           # key of TOPICS -> topic found in the bag
    maps: List[MapSnapshot] = field(default_factory=list)
    paths: List[PlannedPath] = field(default_factory=list)
    odom_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    odom_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    odom_yaw: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cpg_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cpg: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, len(CPG_FIELDS))))   # [sample, cell, field]
    cpg_fields: Tuple[str, ...] = CPG_FIELDS
    loads: Dict[str, Tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)    # limb -> (t, force z N)
    states: List[Tuple[float, str]] = field(default_factory=list)                   # steering_state changes
    collisions_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    collisions_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    collision_count: Optional[int] = None                                          # the latched count, if any
    diagnostics_t: Optional[float] = None
    diagnostics: Dict[str, object] = field(default_factory=dict)    # the last ground truth, dotted keys
    diagnostics_level: Optional[int] = None
    convergence: List[Convergence] = field(default_factory=list)
    pheromone: List[PheromoneGrid] = field(default_factory=list)

    @property
    def trajectory_length_m(self) -> float:
        """Length of the trunk's way over the floor, as the crossing's summary counts it (sway left out)."""
        return way_length(self.odom_xy)

    @property
    def collisions(self) -> int:
        """Collisions: the latched /collision_count, or the /collisions events."""
        return max(self.collision_count or 0, len(self.collisions_t))

    def map_changes(self) -> List[MapChange]:
        """Return the changes between consecutive /map snapshots of the same size (a republished map is no change)."""
        changes = []
        for before, after in zip(self.maps, self.maps[1:]):
            if before.occupied.shape != after.occupied.shape:
                continue
            ys, xs = np.nonzero(after.occupied & ~before.occupied)
            ry, rx = np.nonzero(before.occupied & ~after.occupied)
            if len(xs) or len(rx):
                changes.append(MapChange(after.t, [(int(x), int(y)) for x, y in zip(xs, ys)],
                                         [(int(x), int(y)) for x, y in zip(rx, ry)]))
        return changes

    def state_spans(self) -> List[Tuple[float, float, str]]:
        """Return (start s, end s, state) of every steering state, the last one until the bag's end."""
        end = max(self.duration_s, self.states[-1][0]) if self.states else self.duration_s
        return [(t, self.states[i + 1][0] if i + 1 < len(self.states) else end, state)
                for i, (t, state) in enumerate(self.states)]

    def footfall(self, threshold_n: float = CONTACT_N) -> Tuple[np.ndarray, np.ndarray]:
        """Return (times, down[sample, limb]): each limb's load above ``threshold_n``, held between its samples.

        The times are those of the load topic with the most samples; limbs in LIMBS order.
        """
        present = [limb for limb in LIMB_LOAD if limb in self.loads and len(self.loads[limb][0])]
        if not present:
            return np.zeros(0), np.zeros((0, len(LIMB_LOAD)), bool)
        base = max((self.loads[limb][0] for limb in present), key=len)
        down = np.zeros((len(base), len(LIMB_LOAD)), bool)
        for k, limb in enumerate(LIMB_LOAD):
            if limb in present:
                t, force = self.loads[limb]
                index = np.clip(np.searchsorted(t, base, side='right') - 1, 0, len(t) - 1)
                down[:, k] = force[index] > threshold_n
        return base, down


# --- reading ---------------------------------------------------------------------------
def _resolve_topics(names: Sequence[str]) -> Dict[str, str]:
    """Topic in the bag of each relative name in TOPICS: /name, else the one topic ending in /name."""
    found = {}
    for key, relative in TOPICS.items():
        exact = '/' + relative
        if exact in names:
            found[key] = exact
            continue
        candidates = [name for name in names if name.endswith('/' + relative)]
        if len(candidates) == 1:
            found[key] = candidates[0]
    return found


def _occupied(data, width: int, height: int) -> np.ndarray:
    values = np.asarray(data, dtype=np.int16).reshape(height, width)
    return (values >= LETHAL_THRESHOLD) | (values < 0)          # unknown is an obstacle, as the planner's default


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _cpg_layout(msg) -> Tuple[Tuple[str, ...], int]:
    """(field names, cells) of a /cpg_state from its layout labels ('cell:LA,...', 'field:x,z,...')."""
    fields_, cells = CPG_FIELDS, len(LIMBS)
    for dim in msg.layout.dim:
        if dim.label.startswith('field:'):
            fields_ = tuple(dim.label[len('field:'):].split(','))
        elif dim.label.startswith('cell:'):
            cells = len(dim.label[len('cell:'):].split(','))
    return fields_, cells


def _number(text: str):
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    return {'True': True, 'False': False}.get(text, text)


def load_run(bag: Union[str, Path]) -> RunData:
    """Read a run's bag into a :class:`RunData`; BagError (one line) if it is missing or unreadable."""
    path = Path(bag)
    if path.is_file() and path.suffix == '.mcap':        # the bag's .mcap given instead of its directory
        path = path.parent
    if not path.exists():
        raise BagError(f'no bag at {str(path)!r}')
    info = bag_info(path)
    run = RunData(str(path), info['duration_s'], info['message_count'])
    run.topics = _resolve_topics(sorted(info['topics']))
    if not info['message_count']:
        return run
    t0 = info['start_ns']
    by_topic = {topic: key for key, topic in run.topics.items()}
    odom, cpg, loads = [], [], {limb: [] for limb in LIMB_LOAD}
    collisions = []
    try:
        for topic, _, stamp, msg in read_bag(path, sorted(by_topic)):
            t = (stamp - t0) * 1e-9
            key = by_topic[topic]
            if key == 'odom':
                p, q = msg.pose.pose.position, msg.pose.pose.orientation
                odom.append((t, p.x, p.y, _yaw(q)))
            elif key in loads:
                loads[key].append((t, msg.wrench.force.z))
            elif key == 'cpg':
                fields_, cells = _cpg_layout(msg)
                data = np.asarray(msg.data, float)
                if data.size == cells * len(fields_) and cells == len(LIMBS):
                    run.cpg_fields = fields_
                    cpg.append((t, data.reshape(cells, len(fields_))))
            elif key == 'map':
                info_ = msg.info
                run.maps.append(MapSnapshot(t, _occupied(msg.data, info_.width, info_.height),
                                            float(info_.resolution),
                                            (float(info_.origin.position.x), float(info_.origin.position.y))))
            elif key == 'path':
                xy = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses], float).reshape(-1, 2)
                run.paths.append(PlannedPath(t, xy))
            elif key == 'state':
                if not run.states or run.states[-1][1] != msg.data:
                    run.states.append((t, msg.data))
            elif key == 'collisions':
                collisions.append((t, msg.point.x, msg.point.y))
            elif key == 'collision_count':
                run.collision_count = max(run.collision_count or 0, int(msg.data))
            elif key == 'diagnostics':
                for status in msg.status:
                    if status.name == GROUND_TRUTH_NAME:
                        run.diagnostics_t, run.diagnostics_level = t, int(status.level)
                        run.diagnostics = {kv.key: _number(kv.value) for kv in status.values}
            elif key == 'convergence':
                run.convergence.append(Convergence(t, np.asarray(msg.data, float)))
            elif key == 'pheromone':
                info_ = msg.info
                values = np.asarray(msg.data, np.int16).reshape(info_.height, info_.width)
                run.pheromone.append(PheromoneGrid(t, values, _extent(
                    values.shape, float(info_.resolution),
                    (float(info_.origin.position.x), float(info_.origin.position.y)))))
    except (KeyError, ValueError, AttributeError, IndexError) as error:    # a message not as the nodes publish it
        raise BagError(f'cannot read bag {str(path)!r}: {error.__class__.__name__}: {error}') from None
    if odom:
        array = np.array(odom, float)
        run.odom_t, run.odom_xy, run.odom_yaw = array[:, 0], array[:, 1:3], array[:, 3]
    if cpg:
        run.cpg_t = np.array([t for t, _ in cpg], float)
        run.cpg = np.stack([state for _, state in cpg])
    run.loads = {limb: (np.array([t for t, _ in samples], float), np.array([f for _, f in samples], float))
                 for limb, samples in loads.items() if samples}
    if collisions:
        array = np.array(collisions, float)
        run.collisions_t, run.collisions_xy = array[:, 0], array[:, 1:3]
    return run


# --- summary ---------------------------------------------------------------------------
def outcome(run: RunData) -> Optional[str]:
    """How the run ended, from the last steering state (as orchestrate.Outcome where it can tell).

    REACHED (no collision), COLLIDED (reached after a collision), TRAPPED, UNFINISHED
    (any other last state), None without /steering_state.
    """
    if not run.states:
        return None
    last = run.states[-1][1]
    if last == 'REACHED':
        return 'COLLIDED' if run.collisions else 'REACHED'
    return last if last == 'TRAPPED' else 'UNFINISHED'


def summarize(run: RunData) -> Dict[str, object]:
    """Return the run's figures: duration, distance, plans and replans, collisions, outcome, planned cells, ..."""
    xy = run.odom_xy
    summary = {
        'bag': run.bag,
        'duration_s': round(run.duration_s, 3),
        'messages': run.message_count,
        'outcome': outcome(run),
        'final_state': run.states[-1][1] if run.states else None,
        'collisions': run.collisions,
        'replans': sum(1 for _, state in run.states if state == 'REPLANNING'),
        'plans': len(run.paths),
        'planned_cells': len(run.paths[0].xy) if run.paths else 0,
        'final_planned_cells': len(run.paths[-1].xy) if run.paths else 0,
        'trajectory_length_m': round(run.trajectory_length_m, 3),
        'displacement_m': round(float(np.hypot(*(xy[-1] - xy[0]))), 3) if len(xy) else 0.0,
        'odom_s': round(float(run.odom_t[-1] - run.odom_t[0]), 3) if len(run.odom_t) else 0.0,
        'map_changes': len(run.map_changes()),
        'pheromone_grids': len(run.pheromone),
        'states': [state for _, state in run.states],
    }
    if run.diagnostics:
        truth = run.diagnostics
        summary['ground_truth'] = {key: truth[key] for key in ('two_plus_down_share', 'diagonal_pair_share',
                                                               'stance_slip_median_max_mps', 'clipped_share',
                                                               'fallen', 'seconds') if key in truth}
    if run.convergence:
        summary['convergence'] = [_final(c.best_so_far) for c in run.convergence]
    return summary


def _final(best_so_far: np.ndarray) -> Optional[float]:
    return float(best_so_far[-1]) if len(best_so_far) and math.isfinite(best_so_far[-1]) else None


def format_summary(summary: Dict[str, object]) -> str:
    """Return the summary as a few lines of text (what ``aco-crawl analyze`` prints)."""
    lines = [f"{summary['bag']}: {summary['duration_s']:.1f} s, {summary['messages']} messages",
             f"outcome {summary['outcome'] or 'unknown (no /steering_state)'}"
             + (f" (last steering state {summary['final_state']})" if summary['final_state'] else '')
             + f", {summary['collisions']} collision{'s' * (summary['collisions'] != 1)}",
             f"trunk {summary['trajectory_length_m']:.2f} m travelled ({summary['displacement_m']:.2f} m from start) "
             f"in {summary['odom_s']:.1f} s",
             f"{summary['plans']} plan{'s' * (summary['plans'] != 1)}, {summary['replans']} replan"
             f"{'s' * (summary['replans'] != 1)} (REPLANNING), first plan {summary['planned_cells']} cells, "
             f"last {summary['final_planned_cells']}; {summary['map_changes']} map change"
             f"{'s' * (summary['map_changes'] != 1)}"]
    truth = summary.get('ground_truth')
    if truth:
        parts = [f'{key} {value:.3g}' if isinstance(value, float) else f'{key} {value}' for key, value in truth.items()]
        lines.append('ground truth: ' + ', '.join(parts))
    return '\n'.join(lines)


# --- plots -----------------------------------------------------------------------------
def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _time_norm(run: RunData):
    from matplotlib.colors import Normalize
    return Normalize(0.0, max(run.duration_s, 1e-9))


def plot_board(run: RunData, out: Union[str, Path]) -> None:
    """Write the board: obstacles and their changes, every planned path and the trunk, coloured by time."""
    plt = _pyplot()
    from matplotlib.cm import ScalarMappable
    from matplotlib.patches import Patch, Rectangle
    cmap, norm = plt.get_cmap('viridis'), _time_norm(run)
    fig, ax = plt.subplots(figsize=(8, 7))
    handles = []
    board = run.maps[0] if run.maps else None
    if board is not None:
        ax.imshow(board.occupied, cmap='Greys', origin='lower', vmin=0, vmax=1.4, extent=board.extent,
                  interpolation='nearest')
        handles.append(Patch(facecolor='#4d4d4d', label='obstacle at the start'))
        res, (x0, y0) = board.resolution, board.origin
        height, width = board.occupied.shape
        if max(width, height) <= 64:                        # the cell boundaries
            ax.vlines(x0 + res * np.arange(width + 1), y0, y0 + height * res, color='0.82', lw=0.5, zorder=1)
            ax.hlines(y0 + res * np.arange(height + 1), x0, x0 + width * res, color='0.82', lw=0.5, zorder=1)
        changes = run.map_changes()
        for change in changes:
            colour = cmap(norm(change.t))
            for x, y in change.added:
                ax.add_patch(Rectangle((x0 + x * res, y0 + y * res), res, res, facecolor=colour, alpha=0.75,
                                       hatch='//', edgecolor='k', lw=0.5))
            for x, y in change.removed:
                ax.add_patch(Rectangle((x0 + x * res, y0 + y * res), res, res, fill=False, edgecolor=colour,
                                       ls='--', lw=1.5, hatch='..'))
        if any(c.added for c in changes):
            handles.append(Patch(facecolor='0.7', hatch='//', edgecolor='k', label='obstacle appeared (colour: time)'))
        if any(c.removed for c in changes):
            handles.append(Patch(fill=False, ls='--', hatch='..', label='obstacle removed (colour: time)'))
        ax.set_xlim(*board.extent[:2])
        ax.set_ylim(*board.extent[2:])
    for index, path in enumerate(run.paths):
        if len(path.xy):
            ax.plot(path.xy[:, 0], path.xy[:, 1], '-o', color=cmap(norm(path.t)), lw=4 if index == 0 else 2.5,
                    ms=4, alpha=0.7, zorder=3)
    if run.paths:
        handles.append(plt.Line2D([], [], color=cmap(0.5), marker='o', ms=3,
                                  label=f'planned paths: {len(run.paths)} (colour: time)'))
    if len(run.odom_xy):
        ax.plot(run.odom_xy[:, 0], run.odom_xy[:, 1], color='tab:red', lw=1.0, zorder=4)
        handles.append(plt.Line2D([], [], color='tab:red', label=f'trunk, {run.trajectory_length_m:.2f} m'))
    start = None
    if len(run.odom_xy):
        start = run.odom_xy[0]
    elif run.paths and len(run.paths[0].xy):
        start = run.paths[0].xy[0]
    goal = run.paths[-1].xy[-1] if run.paths and len(run.paths[-1].xy) else None
    if start is not None:
        handles += ax.plot(*start, 's', color='tab:green', ms=10, zorder=5, label='start', ls='')
    if goal is not None:
        handles += ax.plot(*goal, '*', color='tab:blue', ms=16, zorder=5, label='goal', ls='')
    if len(run.collisions_xy):
        handles += ax.plot(run.collisions_xy[:, 0], run.collisions_xy[:, 1], 'x', color='crimson', ms=10, mew=2,
                           zorder=6, ls='', label=f'collisions: {len(run.collisions_xy)}')
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label='time (s)', shrink=0.8)
    ax.set_aspect('equal')
    ax.set_xlabel('x (m, map frame)')
    ax.set_ylabel('y (m)')
    ax.legend(handles=handles, loc='upper center', bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize=8, frameon=False)
    outcome_ = outcome(run)
    ax.set_title(f'{_name(run)}: {outcome_ or "no steering state"}, {run.duration_s:.1f} s')
    _save(fig, out)


def _name(run: RunData) -> str:
    """Return the bag's folder and name ('board8/bag'), for titles."""
    return '/'.join(Path(run.bag).resolve().parts[-2:])


def _shade_states(ax, run: RunData) -> None:
    for start, end, state in run.state_spans():
        ax.axvspan(start, end, color=STATE_COLOURS.get(state, '#eeeeee'), alpha=0.5, lw=0, zorder=0)


def plot_gait(run: RunData, out: Union[str, Path]) -> None:
    """Write the footfall diagram, the CPG's x and z per cell and the four loads over time, states shaded."""
    plt = _pyplot()
    from matplotlib.patches import Patch
    rows = (['footfall'] if run.loads else []) + (['x', 'z'] if len(run.cpg_t) else []) + \
        (['load'] if run.loads else [])
    heights = {'footfall': 1.6, 'x': 2.0, 'z': 2.0, 'load': 2.2}
    fig, axes = plt.subplots(len(rows), 1, sharex=True, figsize=(11, 1.0 + sum(heights[r] for r in rows)),
                             gridspec_kw={'height_ratios': [heights[r] for r in rows]}, squeeze=False)
    colours = ('tab:blue', 'tab:orange', 'tab:green', 'tab:red')
    for ax, row in zip(axes[:, 0], rows):
        _shade_states(ax, run)
        if row == 'footfall':
            times, down = run.footfall()
            step = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
            ends = np.append(times[1:], times[-1] + step) if len(times) else times
            for k in range(down.shape[1]):
                edges = np.diff(np.concatenate(([0], down[:, k].astype(int), [0])))
                starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
                ax.broken_barh([(times[a], ends[b] - times[a]) for a, b in zip(starts, stops)],
                               (len(LIMB_LABELS) - 1 - k - 0.4, 0.8), facecolors='black')
            ax.set_yticks(range(len(LIMB_LABELS)))
            ax.set_yticklabels(LIMB_LABELS[::-1], fontsize=8)
            ax.set_ylim(-0.6, len(LIMB_LABELS) - 0.4)
            ax.set_title(f'footfall (load > {CONTACT_N:g} N)', fontsize=9, loc='left')
        elif row in ('x', 'z'):
            column = run.cpg_fields.index(row) if row in run.cpg_fields else None
            if column is not None:
                for k, limb in enumerate(LIMBS):
                    ax.plot(run.cpg_t, run.cpg[:, k, column], color=colours[k], lw=1, label=limb)
            ax.set_ylabel(f'CPG {row}')
            ax.legend(fontsize=7, ncol=4, loc='upper right')
        else:
            for k, limb in enumerate(LIMB_LOAD):
                if limb in run.loads:
                    t, force = run.loads[limb]
                    ax.plot(t, force, color=colours[k], lw=0.8, label=LIMB_LABELS[k])
            ax.axhline(CONTACT_N, color='k', lw=0.6, ls=':')
            ax.set_ylabel('load (N)')
            ax.legend(fontsize=7, ncol=4, loc='upper right')
        ax.grid(axis='x', alpha=0.3)
    axes[-1, 0].set_xlabel('time (s)')
    axes[-1, 0].set_xlim(0.0, max(run.duration_s, 1e-9))
    seen = list(dict.fromkeys(state for _, state in run.states))
    if seen:
        fig.legend(handles=[Patch(color=STATE_COLOURS.get(s, '#eeeeee'), label=s) for s in seen],
                   loc='upper center', ncol=len(seen), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.96 if seen else 1))
    _save(fig, out)


def plot_convergence(run: RunData, out: Union[str, Path]) -> None:
    """Write the colony's best length so far per generation of every plan request (generation-best as dots)."""
    plt = _pyplot()
    from matplotlib.cm import ScalarMappable
    cmap, norm = plt.get_cmap('viridis'), _time_norm(run)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for index, request in enumerate(run.convergence):
        colour = cmap(norm(request.t))
        generations = np.arange(len(request.best))
        final = _final(request.best_so_far)
        result = f'{final:g}' if final is not None else ('no path' if len(request.best) else 'no colony run')
        label = f'request {index + 1} at {request.t:.1f} s: {result}'
        ax.plot(generations, np.where(np.isinf(request.best_so_far), np.nan, request.best_so_far), color=colour,
                lw=1.5, label=label if len(run.convergence) <= 10 else None)
        ax.plot(generations, request.best, '.', color=colour, ms=2, alpha=0.5)
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label='request time (s)')
    ax.set_xlabel('generation')
    ax.set_ylabel('best path length so far (colony objective)')
    ax.set_title(f'planner convergence, {len(run.convergence)} request{"s" * (len(run.convergence) != 1)} '
                 '(dots: generation best)', fontsize=10)
    ax.grid(alpha=0.3)
    if len(run.convergence) <= 10:
        ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out)


def plot_pheromone(run: RunData, out: Union[str, Path]) -> None:
    """Write the colony's pheromone after the first and the last plan request, each with the path planned then."""
    from aco_crawl.analysis.plan_plot import draw_pheromone
    plt = _pyplot()
    shown = [run.pheromone[0]] + ([run.pheromone[-1]] if len(run.pheromone) > 1 else [])
    fig, axes = plt.subplots(1, len(shown), figsize=(6.2 * len(shown), 5.2), squeeze=False)
    for ax, grid, label in zip(axes[0], shown, ('first request', 'last request')):
        draw_pheromone(ax, grid.values, extent=grid.extent)
        planned = [p for p in run.paths if p.t <= grid.t + 1e-6]
        if planned and len(planned[-1].xy):
            ax.plot(planned[-1].xy[:, 0], planned[-1].xy[:, 1], '-o', color='tab:blue', lw=1.5, ms=3, alpha=0.8)
        ax.set_title(f'pheromone at the end of the {label} ({grid.t:.1f} s)', fontsize=9)
        ax.set_xlabel('x (m, map frame)')
    axes[0, 0].set_ylabel('y (m)')
    fig.suptitle(f'{_name(run)}: the colony\'s pheromone, {len(run.pheromone)} request'
                 f'{"s" * (len(run.pheromone) != 1)} (blue: the path planned)', fontsize=10)
    fig.tight_layout()
    _save(fig, out)


def _save(fig, out: Union[str, Path]) -> None:
    import matplotlib.pyplot as plt
    try:
        fig.savefig(out, dpi=90)
    finally:
        plt.close(fig)


def write_plots(run: RunData, out_dir: Union[str, Path]) -> Tuple[Dict[str, Path], List[str]]:
    """Write every plot the bag has the topics for into ``out_dir`` (created).

    Returns ({'board': path, ...} of the PNGs written, one-line notes on the plots skipped).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written, notes = {}, []
    plots = (('board', plot_board, run.maps or run.paths or len(run.odom_t),
              'no /map, /planned_path or /odom messages in the bag'),
             ('gait', plot_gait, run.loads or len(run.cpg_t), 'no /cpg_state or /load/* messages in the bag'),
             ('convergence', plot_convergence, run.convergence, 'no /planner_convergence messages in the bag'),
             ('pheromone', plot_pheromone, run.pheromone, 'no /pheromone messages in the bag'))
    for name, plot, has_data, missing in plots:
        if not has_data:
            notes.append(f'{PLOT_FILES[name]} skipped: {missing}')
            continue
        path = out_dir / PLOT_FILES[name]
        plot(run, path)
        written[name] = path
    if run.loads and not len(run.cpg_t):
        notes.append('gait.png without CPG outputs: no /cpg_state messages in the bag')
    elif len(run.cpg_t) and not run.loads:
        notes.append('gait.png without footfall and loads: no /load/* messages in the bag')
    if not run.maps and (run.paths or len(run.odom_t)):
        notes.append('board.png without cells: no /map message in the bag')
    return written, notes


@dataclass
class Report:
    """What :func:`analyze` did: the run's data, its summary, the plots written and the notes."""

    run: RunData
    summary: Dict[str, object]
    plots: Dict[str, Path]
    notes: List[str]


def analyze(bag: Union[str, Path], out_dir: Union[str, Path, None] = None) -> Report:
    """Read ``bag``, write its plots into ``out_dir`` (default: the folder holding the bag), summarise it."""
    run = load_run(bag)
    out = Path(out_dir) if out_dir is not None else Path(run.bag).resolve().parent
    plots, notes = write_plots(run, out)
    return Report(run, summarize(run), plots, notes)
