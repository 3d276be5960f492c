"""The crossing of thesis ch. 4 as rules, without rclpy: outcomes, the board and its ends, the judge, a monitor.

A crossing is the iCub crawling a board from a start cell to a goal cell while
the ants plan and steering follows (``orchestrate.CrossingRun`` runs the nodes).
Everything here decides or describes a crossing and needs no process and no DDS:

- :class:`Outcome` and :data:`EXIT_STATUS` (what ``aco-crawl demo`` exits with);
- :func:`resolve_crossing`: a board (a path or a name in config/boards), its
  start and goal cells (the board's S and G by default) and the cell size, checked
  before any node starts (:class:`BoardError`, one line);
- :func:`judge_odom`: one /odom sample judged (EXPLODED, OFF_BOARD, FELL or sound);
- :class:`CrossingMonitor`: fed the crossing's events (odometry, steering states,
  plans, collisions) and asked :meth:`CrossingMonitor.decide`; it holds what a
  :class:`Progress` and a :class:`Summary` report.
"""
import math
from dataclasses import asdict, dataclass, field
from enum import Enum
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from aco_crawl.analysis.crawl_metrics import Way
from aco_crawl.locomotion.fall import has_fallen
from aco_crawl.locomotion.steering import State
from aco_crawl.msgs.conversions import quaternion_to_rpy
from aco_crawl.planning.board import YAML_SUFFIXES, load_board
from aco_crawl.planning.endpoints import check_cells
from aco_crawl.planning.grid import Cell, Grid, MapError


class Outcome(str, Enum):
    """How a crossing ended."""

    REACHED = 'REACHED'          # steering reached the goal cell, no collision
    TRAPPED = 'TRAPPED'          # steering found no path and stayed TRAPPED for ``trapped_s`` simulated s
    COLLIDED = 'COLLIDED'        # the goal reached after a collision (or any collision with stop_on_collision)
    TIMED_OUT = 'TIMED_OUT'      # none of these within the wall-clock timeout
    NODE_DIED = 'NODE_DIED'      # a node process ended (its name and last log line are the reason)
    FELL = 'FELL'                # the robot fell (locomotion.fall.has_fallen on /odom): never a success
    EXPLODED = 'EXPLODED'        # the simulation diverged: non-finite or impossibly fast /odom (judge_odom)
    OFF_BOARD = 'OFF_BOARD'      # the trunk thrown off the board: beyond its edge or high above it (judge_odom)


#: Outcomes that are a success of the crossing; every other one is a failure.
SUCCESS = frozenset({Outcome.REACHED})
#: ``aco-crawl demo``'s exit status by outcome; 2 is bad input (commands.BAD_INPUT).
EXIT_STATUS = {Outcome.REACHED: 0, Outcome.TRAPPED: 3, Outcome.TIMED_OUT: 4, Outcome.NODE_DIED: 5,
               Outcome.COLLIDED: 6, Outcome.FELL: 7, Outcome.EXPLODED: 8, Outcome.OFF_BOARD: 9}

#: The crossing's default and smallest cell size (m). The crawling iCub (0.92 m long, 0.57 m wide)
#: reaches 0.47 m from its trunk at most (hands ahead, knees behind), and a 90 degree turn on the spot
#: pivots about a point near the hips, so the trunk moves about 0.15 m: in 1.2 m cells that turn keeps
#: at least 0.08 m from the boxes ahead, behind and beside the robot (left and right turns, measured);
#: in 1 m cells it leaves 0.03 m at rest and touches the box ahead (random boards 6, 7 and 9 of
#: bench/bench_crossing.py, whose start cell has a box beside it). Smaller cells put the board's walls
#: and boxes inside the robot.
CROSSING_CELL_M = 1.2
#: The largest cell size a crossing takes (m): the board is built as one tile and a box per cell.
MAX_CELL_M = 100.0

#: Nodes a restart policy may name. The planner holds nothing of the crossing (the latched /map
#: comes back to it, steering asks again: TRAPPED_GRACE_S); a restarted simulator would lose the
#: world, the recorder its bag, grid_publisher the clicked cells and the scenario's clock,
#: steering its path and cpg_gait its oscillators' phase.
RESTARTABLE = ('aco_planner',)
DEFAULT_MAX_RESTARTS = 3
#: Wall s after a restart in which TRAPPED does not end the crossing: steering waits plan_timeout_s
#: (10 s in config/params.yaml) for the answer lost with the dead planner, is TRAPPED, and asks
#: again within its TRAPPED retry, of the restarted planner.
TRAPPED_GRACE_S = 20.0
#: Simulated s in TRAPPED (no new /map opening a path) before a crossing ends TRAPPED.
TRAPPED_S = 5.0


def restart_policy_of(restart: Union[Mapping[str, int], Sequence[str]]) -> Dict[str, int]:
    """Return the policy {node: most restarts} of ``restart`` (a mapping, or names: DEFAULT_MAX_RESTARTS each).

    ValueError naming what is wrong: a node not in crossing.RESTARTABLE, a count that
    is not a whole number >= 0.
    """
    policy = dict(restart) if isinstance(restart, Mapping) else {name: DEFAULT_MAX_RESTARTS for name in restart}
    for name, most in policy.items():
        if name not in RESTARTABLE:
            raise ValueError(f'cannot restart {name!r}: only {", ".join(RESTARTABLE)} can be restarted '
                             'during a crossing')
        if isinstance(most, bool) or not isinstance(most, int) or most < 0:
            raise ValueError(f'the restarts of {name} must be a whole number >= 0, not {most!r}')
    return policy


class BoardError(ValueError):
    """A board, endpoint, cell size or scenario that cannot make a crossing; the message is one line."""


# --- the board and its ends ------------------------------------------------------------------
@dataclass(frozen=True)
class Crossing:
    """A board and its checked ends: start and goal cells, and their centres in metres (map frame)."""

    path: Path
    grid: Grid                   # at the crossing's cell size, frame 'map'
    start_cell: Cell
    goal_cell: Cell
    scenario: str = ''

    @property
    def start_xy(self) -> Tuple[float, float]:
        return self.grid.cell_center(self.start_cell)

    @property
    def goal_xy(self) -> Tuple[float, float]:
        return self.grid.cell_center(self.goal_cell)

    @property
    def text_board(self) -> bool:
        """Whether the board is a text map (a map_server YAML brings its own cell size)."""
        return self.path.suffix.lower() not in YAML_SUFFIXES


def check_cell_size(cell: Any) -> float:
    """Return ``cell`` as a float if a crossing can use it (CROSSING_CELL_M to MAX_CELL_M m); BoardError if not."""
    if isinstance(cell, bool) or not isinstance(cell, (int, float)) or not math.isfinite(cell):
        raise BoardError(f'the cell size must be a number of metres, not {cell!r}')
    if not CROSSING_CELL_M <= cell <= MAX_CELL_M:
        raise BoardError(f'a crossing needs cells of {CROSSING_CELL_M:g} to {MAX_CELL_M:g} m, not {cell:g} m: '
                         f'the crawling iCub is 0.92 m long and turns on the spot within {CROSSING_CELL_M:g} m')
    return float(cell)


def resolve_crossing(board: Union[str, Path], start: Optional[Sequence[int]] = None,
                     goal: Optional[Sequence[int]] = None, scenario: Optional[str] = None,
                     cell: float = CROSSING_CELL_M) -> Crossing:
    """Load ``board`` as grid_publisher will (a path or a name in config/boards) and check the crossing.

    ``start`` and ``goal`` are cells (x, y), by default the board's S and G; each must be a
    free cell of the board and they must differ. ``cell`` is the cell size (m) of a text
    board (a map_server YAML brings its own, which must fit the robot too). BoardError
    with one line otherwise; nothing is started.
    """
    cell = check_cell_size(cell)
    try:
        path, grid, _ = load_board(str(board), cell, 'map', scenario or '')
    except MapError as error:
        raise BoardError(str(error)) from None
    if path.suffix.lower() in YAML_SUFFIXES:
        try:
            check_cell_size(grid.resolution)
        except BoardError as error:
            raise BoardError(f'{path.name}: {error}') from None
    ends = []
    for name, given, marker in (('start', start, grid.start), ('goal', goal, grid.goal)):
        if given is None and marker is None:
            raise BoardError(f'{path.name} has no {"S" if name == "start" else "G"}: give a {name} cell')
        ends.append(tuple(int(v) for v in given) if given is not None else tuple(marker))
    problem = check_cells(grid, ends[0], ends[1])
    if problem.code is not None:
        raise BoardError(problem.message)
    if ends[0] == ends[1]:
        raise BoardError(f'start and goal are the same cell {list(ends[0])}')
    return Crossing(path, grid, ends[0], ends[1], scenario or '')


# --- judging the trunk: a simulator explosion is never a success -----------------------------
#: The trunk beyond the board's edge by more than this (m) has left it: the wall around the board
#: keeps a crawling trunk (its centre) about 0.3 m inside the edge.
OFF_BOARD_MARGIN_M = 0.5
#: A trunk higher than this (m) has been thrown: it crawls at about 0.3 m, the standing iCub is 1.04 m tall.
MAX_TRUNK_HEIGHT_M = 2.0
#: A trunk faster than this (m/s) means the physics diverged: the crawl moves about 0.1 m/s, the largest
#: /push (700 N for the default 0.2 s on 33 kg) about 4 m/s.
MAX_TRUNK_SPEED_M_S = 10.0
#: The fields of an /odom sample judge_odom reads (:func:`odom_values`).
ODOM_FIELDS = ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw', 'vx', 'vy', 'vz', 'wx', 'wy', 'wz')


def odom_values(msg) -> Dict[str, float]:
    """Return the numbers of a nav_msgs/Odometry that judge_odom reads: position, orientation, twist."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    return dict(zip(ODOM_FIELDS, (p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z)))


def distance_off_board(grid: Grid, x: float, y: float) -> float:
    """Return how far (m) the point lies outside the board ``grid`` (0 on it), in the board's own axes."""
    ox, oy, yaw = grid.origin
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = c * (x - ox) + s * (y - oy), -s * (x - ox) + c * (y - oy)
    return max(0.0, -lx, lx - grid.width * grid.resolution, -ly, ly - grid.height * grid.resolution)


def judge_odom(values: Mapping[str, float], grid: Optional[Grid] = None,
               margin: float = OFF_BOARD_MARGIN_M) -> Optional[Tuple[Outcome, str]]:
    """Judge one /odom sample (:func:`odom_values`): None while the crawl is sound, else (outcome, one line).

    In this order: any non-finite number is EXPLODED (the simulation diverged); a trunk
    faster than MAX_TRUNK_SPEED_M_S too; a trunk higher than MAX_TRUNK_HEIGHT_M or more
    than ``margin`` m outside the board ``grid`` (None: not checked) is OFF_BOARD; a trunk
    past locomotion.fall's limits is FELL.
    """
    bad = [name for name in ODOM_FIELDS if not math.isfinite(values[name])]
    if bad:
        return Outcome.EXPLODED, f'the simulation diverged: /odom {", ".join(bad)} not finite'
    speed = math.sqrt(values['vx'] ** 2 + values['vy'] ** 2 + values['vz'] ** 2)
    if speed > MAX_TRUNK_SPEED_M_S:
        return Outcome.EXPLODED, f'the simulation diverged: the trunk moves at {speed:.3g} m/s'
    x, y, z = values['x'], values['y'], values['z']
    if z > MAX_TRUNK_HEIGHT_M:
        return Outcome.OFF_BOARD, f'the trunk was thrown {z:.3g} m high'
    off = distance_off_board(grid, x, y) if grid is not None else 0.0
    if off > margin:
        return Outcome.OFF_BOARD, f'the trunk at ({x:.3g}, {y:.3g}) is {off:.3g} m off the board'
    norm = math.sqrt(sum(values[k] ** 2 for k in ('qx', 'qy', 'qz', 'qw')))
    if norm < 1e-6:
        return Outcome.EXPLODED, 'the simulation diverged: /odom orientation is not a rotation (zero quaternion)'
    roll, pitch, _ = quaternion_to_rpy(SimpleNamespace(**{k[1]: values[k] / norm for k in ('qx', 'qy', 'qz', 'qw')}))
    if has_fallen(roll, pitch, z):
        return Outcome.FELL, f'the robot fell: roll {roll:.2f} rad, pitch {pitch:.2f} rad, trunk {z:.2f} m high'
    return None


# --- what a crossing reports ------------------------------------------------------------------
@dataclass(frozen=True)
class Progress:
    """A crossing's feedback: what ``CrossingRun.progress()`` returns and a progress callback gets."""

    sim_s: float                      # simulated s of the newest /odom
    cell: Optional[Cell]              # the trunk's cell (None before the first /odom)
    state: Optional[State]            # steering's state (None before the first)
    replans: int                      # stops to replan so far (REPLANNING entries)
    collisions: int                   # the simulator's /collision_count
    wall_s: float                     # wall s since start()


@dataclass
class Summary:
    """What a crossing's summary.json holds (:meth:`to_dict`); fields that do not apply are None."""

    outcome: Optional[Outcome]
    reached_goal: bool
    collisions: int
    replans: int
    sim_s: float
    wall_s: float
    startup_s: Optional[float]
    planned_cells: int                # cells of the first /planned_path
    plans: int                        # /planned_path messages
    trajectory_length_m: float        # the trunk's way, its sway left out (crawl_metrics.Way)
    bag: Optional[str]
    states: List[State]
    board: Optional[str] = None
    cell_m: Optional[float] = None
    start_cell: Optional[List[int]] = None
    goal_cell: Optional[List[int]] = None
    final_cell: Optional[List[int]] = None
    scenario: Optional[str] = None
    seed: Optional[int] = None
    domain_id: Optional[int] = None
    reason: Optional[str] = None      # why it failed, one line
    dead_node: Optional[str] = None
    error: Optional[str] = None       # the dead node's exit and last log line
    restarts: Optional[List[Dict[str, Any]]] = None
    bag_repaired: Optional[int] = None
    bag_error: Optional[str] = None
    exit_codes: Dict[str, Optional[int]] = field(default_factory=dict)

    #: Keys summary.json always has, even when None.
    ALWAYS = ('outcome', 'reached_goal', 'collisions', 'replans', 'sim_s', 'wall_s', 'startup_s',
              'planned_cells', 'plans', 'trajectory_length_m', 'bag', 'states', 'exit_codes')

    @property
    def success(self) -> bool:
        return self.outcome in SUCCESS

    def to_dict(self) -> Dict[str, Any]:
        """Return summary.json's content: plain JSON types, the optional fields only when set."""
        values = asdict(self)
        values['outcome'] = self.outcome.value if self.outcome is not None else None
        values['states'] = [state.value for state in self.states]
        return {key: value for key, value in values.items() if key in self.ALWAYS or value is not None}


# --- the monitor ----------------------------------------------------------------------------
class CrossingMonitor:
    """The crossing's state, fed its events, and the rule of how it ends (:meth:`decide`); no clock of its own.

    ``on_odom`` (an /odom sample and its simulated s), ``on_state`` (steering's
    state), ``on_plan`` (the cells of a /planned_path), ``on_collisions`` (the
    simulator's count) and ``restarted`` (a node started again, at wall s ``now``)
    feed it; ``decide(now)`` says how the crossing ended, or None while it goes on.
    """

    def __init__(self, grid: Optional[Grid] = None, trapped_s: float = TRAPPED_S, stop_on_collision: bool = False,
                 trapped_grace_s: float = TRAPPED_GRACE_S):
        self.grid = grid
        self.trapped_s = trapped_s
        self.stop_on_collision = stop_on_collision
        self.trapped_grace_s = trapped_grace_s
        self.states: List[Tuple[State, float]] = []     # (state, simulated s it began)
        self.plans: List[int] = []                       # cells of every /planned_path
        self.sim_s = 0.0
        self.trunk: Optional[Tuple[float, float]] = None
        self.way = Way()
        self.collisions = 0
        #: The first bad /odom: (outcome, one line, simulated s), from judge_odom.
        self.verdict: Optional[Tuple[Outcome, str, float]] = None
        self.ignored_states = 0                          # /steering_state messages that are no State
        self._restarted_at = -math.inf

    # -- events ------------------------------------------------------------------------
    def on_odom(self, values: Mapping[str, float], sim_s: float) -> None:
        self.sim_s = sim_s
        verdict = judge_odom(values, self.grid)
        if verdict is not None and self.verdict is None:
            self.verdict = (*verdict, sim_s)
        if verdict is not None and verdict[0] is Outcome.EXPLODED:
            return                                       # no way nor cell of a diverged state
        self.trunk = (values['x'], values['y'])
        self.way.add(values['x'], values['y'])

    def on_state(self, state: Union[str, State]) -> None:
        try:
            self.states.append((State(state), self.sim_s))
        except ValueError:
            self.ignored_states += 1

    def on_plan(self, cells: int) -> None:
        self.plans.append(int(cells))

    def on_collisions(self, count: int) -> None:
        self.collisions = max(self.collisions, int(count))

    def restarted(self, now: float) -> None:
        """Note a node started again at wall s ``now``: TRAPPED waits ``trapped_grace_s`` before it counts."""
        self._restarted_at = now

    # -- what it holds -------------------------------------------------------------------
    @property
    def state(self) -> Optional[State]:
        return self.states[-1][0] if self.states else None

    @property
    def replans(self) -> int:
        """Return the stops to replan so far (REPLANNING entries: a blocked path, off route)."""
        return sum(1 for state, _ in self.states if state is State.REPLANNING)

    @property
    def reached(self) -> bool:
        return any(state is State.REACHED for state, _ in self.states)

    @property
    def fell_at(self) -> Optional[float]:
        """Return the simulated s of the first fallen /odom, or None."""
        return self.verdict[2] if self.verdict is not None and self.verdict[0] is Outcome.FELL else None

    @property
    def cell(self) -> Optional[Cell]:
        return self.grid.cell_at(*self.trunk) if self.trunk is not None and self.grid is not None else None

    def progress(self, wall_s: float) -> Progress:
        return Progress(self.sim_s, self.cell, self.state, self.replans, self.collisions, wall_s)

    # -- the rule --------------------------------------------------------------------------
    def decide(self, now: float) -> Optional[Tuple[Outcome, Optional[str]]]:
        """Return (outcome, reason or None) once the crossing has ended, else None; ``now`` is wall s.

        In this order: a bad /odom (judge_odom's verdict); a collision when
        ``stop_on_collision``; REACHED (COLLIDED after any collision); TRAPPED for
        ``trapped_s`` simulated s, and not within ``trapped_grace_s`` wall s of a restart.
        """
        if self.verdict is not None:
            return self.verdict[0], self.verdict[1]
        if self.collisions and self.stop_on_collision:
            return Outcome.COLLIDED, f'{self.collisions} collisions (stop on collision)'
        state = self.state
        if state is State.REACHED:
            return (Outcome.COLLIDED, f'the goal reached after {self.collisions} collisions') if self.collisions \
                else (Outcome.REACHED, None)
        if state is State.TRAPPED and self.sim_s - self.states[-1][1] >= self.trapped_s \
                and now - self._restarted_at >= self.trapped_grace_s:
            return Outcome.TRAPPED, f'no path to the goal for {self.trapped_s:g} simulated s'
        return None
