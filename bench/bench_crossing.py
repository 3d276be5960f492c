"""Benchmark of whole crossings (issue 9, "Targets"): random boards, board8, dynamic obstacles, trapped, env1-3.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python bench/bench_crossing.py
        [--quick] [--boards N] [--envs env1,env2,env3] [--workers 2] [--out DIR] [--json]

Every crossing is ``aco_crawl.orchestrate.CrossingRun`` (all six nodes as processes,
the recorder included, 1.2 m cells, lockstep, as fast as it can), run by the campaign
engine (``aco_crawl.campaign.engine.Campaign``: a Dask LocalCluster on 127.0.0.1 of
``--workers`` processes, each crossing on a ROS domain id of its own, its folder
DIR/runs/NAME, DIR/results.csv) with :func:`crossing` as the task function: the
clicks, the move off route and the checks of each run happen in its crossing's
process (its lines go to DIR/runs/NAME/crossing.log). The runs:

- board8 alone (nothing else running): its wall time is the issue's 90 s target;
- ``--boards`` random 8x8 boards with 5 obstacles (seeded), start (0, 0) and goal (7, 7),
  each solvable under the robot's move rules (strict corners, 90 degree heading limit,
  start heading east: ``planning.exact``), written as text maps into the run folder:
  the campaign's generator ``random:8x8:5:N`` (``aco_crawl.campaign.spec.random_board``);
- ``config/scenarios/board8_drop.yaml``: a box drops onto the path at 25 s, for good;
- a /clicked_point from this script onto a cell of the current path once FOLLOWING;
- ``config/scenarios/board8_walled_in.yaml``: walled in at 15 s, must end TRAPPED with a
  complete bag (``bag.bag_info`` readable, /odom up to the end);
- env1-3 (18x18), long crossings with a generous timeout.

- off route: once FOLLOWING (at least ``KIDNAP_AFTER_S`` in), the robot is moved one cell
  sideways off its path through the simulator's /teleport (posture kept); steering must
  notice (REPLANNING, "off route" in its log), replan from there and reach the goal.

Why a teleport and not a push: a push strong enough to shove the crawling robot off its
route rolls it over first (the simulator's /push: 60-80 N for 1 s moves it < 5 cm, 60 N
for 3 s or 120 N for 1 s roll it; README, simulator). ``--quick`` runs 3 random boards
and the scenarios.
Each target is printed MET or MISS with its figures; the run folder keeps every
crossing's bag and node logs.
"""
import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

from aco_crawl.campaign.spec import BOARD_SEED  # random board k uses random.Random(BOARD_SEED + k)

BENCH_DIR = os.path.dirname(os.path.abspath(__file__))

SIZE, OBSTACLES = 8, 5
START, GOAL = (0, 0), (SIZE - 1, SIZE - 1)
DROP_SCENARIO, DROP_AT_S, DROP_CELL = 'board8_drop', 25.0, (5, 3)
WALL_SCENARIO, WALL_AT_S = 'board8_walled_in', 15.0
CLICK_AFTER_S = 8.0                   # click once FOLLOWING and at least this far into the crossing
CLICK_CLEARANCE_M = 1.8               # the clicked cell's centre at least this far from the trunk
KIDNAP_AFTER_S = 12.0                 # move the robot off its route once FOLLOWING and this far in
OFF_ROUTE_MARGIN_CELLS = 0.1          # the cell it is moved to lies this much beyond steering's off_route_cells
BOARD8_WALL_TARGET_S = 90.0
TRAPPED_WITHIN_S = 5.0                # simulated s from the wall to the TRAPPED state
TIMEOUT_8X8_S, TIMEOUT_ENV_S = 360.0, 1200.0
PROGRESS_EVERY_S = 30.0               # wall s between a crossing's progress lines
#: The task function the campaign engine runs in each crossing's process (this file on its sys.path).
TASK_FUNCTION = 'bench_crossing:crossing'

T0 = time.monotonic()


def stamp() -> str:
    return f'[{time.monotonic() - T0:5.0f} s]'


# --- boards -------------------------------------------------------------------------------
def rules():
    from aco_crawl.planning.grid import MoveRules
    return MoveRules('strict', 90.0)


def random_board(k: int):
    """Return (grid, obstacles, optimum moves, boards refused) of random board ``k``: the campaign's random:8x8:5."""
    from aco_crawl.campaign.spec import random_board as campaign_board
    return campaign_board(k, SIZE, SIZE, OBSTACLES)


def board_optimum(board: str, scenario_cells=()) -> int:
    """Return the exact optimum (moves) of a board in config/boards from S heading east (+ extra obstacles)."""
    from aco_crawl.crossing import resolve_crossing
    from aco_crawl.planning.exact import optimum_steps
    crossing = resolve_crossing(board)
    grid = crossing.grid.with_occupied(scenario_cells)
    return optimum_steps(grid, crossing.start_cell, crossing.goal_cell, rules(), start_heading_deg=0.0)


# --- one crossing (in a worker process) -----------------------------------------------------
def _click_target(grid, path_cells, cell, trunk):
    """Return a cell of the path ahead of the robot whose box leaves the goal reachable, or None."""
    from aco_crawl.planning.exact import reachable
    index = path_cells.index(cell) if cell in path_cells else 0
    for target in path_cells[index + 2:-1]:
        centre = grid.cell_center(target)
        if math.dist(centre, trunk) < CLICK_CLEARANCE_M:
            continue
        if reachable(grid.with_occupied([target]), cell, path_cells[-1], rules()):
            return target
    return None


def _kidnap_targets(grid, path_cells, cell, heading):
    """Return free cells next to the robot's, off the path and from which the goal is reachable, sideways first.

    Off the path means farther from its polyline than steering's ``off_route_cells``
    (with a margin): a cell beside a diagonal move is only 0.71 cells from it, and
    steering rightly keeps following from there.
    """
    from aco_crawl.locomotion.steering import SteeringParams, distance_to_polyline
    from aco_crawl.planning.exact import reachable
    far = SteeringParams().off_route_cells + OFF_ROUTE_MARGIN_CELLS
    side = (-math.sin(heading), math.cos(heading))
    around = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if (dx, dy) != (0, 0)]
    # Most sideways first: the largest component across the heading.
    around.sort(key=lambda d: -abs(d[0] * side[0] + d[1] * side[1]) / math.hypot(*d))
    out = []
    for dx, dy in around:
        target = (cell[0] + dx, cell[1] + dy)
        if grid.in_bounds(target) and not grid.occupied[target[1], target[0]] and target not in path_cells \
                and distance_to_polyline(target, path_cells) > far and reachable(grid, target, path_cells[-1], rules()):
            out.append(target)
    return out


def _bag_check(bag: Path, end_sim_s: float) -> dict:
    """Return the bag's figures: readable, message count, /odom count and its last stamp beside the run's end."""
    from aco_crawl.bag import bag_info, read_bag
    try:
        info = bag_info(bag)
    except Exception as error:            # noqa: B902 - any failure to read is the figure
        return {'readable': False, 'error': f'{error.__class__.__name__}: {error}'}
    odom = info['topics'].get('/odom', {}).get('count', 0)
    last = None
    for _, _, stamp_ns, _ in read_bag(bag, ['/odom']):
        last = stamp_ns
    last_s = last * 1e-9 if last is not None else None
    return {'readable': True, 'messages': info['message_count'], 'odom': odom,
            'odom_last_s': round(last_s, 3) if last_s is not None else None,
            'odom_gap_to_end_s': round(end_sim_s - last_s, 3) if last_s is not None else None}


def _paths_after(bag: Path, t_s: float, grid) -> list:
    """Return [(bag s, cells, holds the dropped box)] of every /planned_path recorded from ``t_s`` on."""
    from aco_crawl.bag import read_bag
    out = []
    for _, _, stamp_ns, msg in read_bag(bag, ['/planned_path']):
        if stamp_ns * 1e-9 >= t_s:
            cells = [grid.cell_at(p.pose.position.x, p.pose.position.y) for p in msg.poses]
            out.append((round(stamp_ns * 1e-9, 2), [list(c) for c in cells], DROP_CELL in cells))
    return out


def crossing(task, run_dir: Path, domain: int) -> dict:
    """Run one crossing of the benchmark (a campaign Task, its bench spec in ``extra``); return its figures.

    The campaign engine's task function: ``run_dir`` and the ROS ``domain`` are the
    crossing's own (aco_crawl.campaign.run).
    """
    from geometry_msgs.msg import PointStamped, PoseStamped
    from nav_msgs.msg import Odometry, Path as PathMsg

    from aco_crawl.msgs.conversions import quaternion_to_yaw
    from aco_crawl.crossing import Outcome
    from aco_crawl.locomotion.steering import State
    from aco_crawl.orchestrate import CrossingRun, RunFailed
    from aco_crawl.topics import CLICKED_POINT, ODOM, PLANNED_PATH, TELEPORT
    spec = task.extra
    name = spec['name']
    run_dir = Path(run_dir)
    result = {'name': name, 'domain': domain, 'run_dir': str(run_dir)}
    told = {'wall': -math.inf, 'state': None}
    event_s = spec.get('event_s')

    def say(text):
        print(f'{stamp()} {name:10s} d{domain}  {text}', flush=True)

    run = CrossingRun(domain_id=domain, run_dir=run_dir)
    with run:
        paths = []
        try:
            if spec.get('click') or spec.get('kidnap'):
                run.client.subscribe(PathMsg, PLANNED_PATH, callback=lambda m: paths.append(
                    [(p.pose.position.x, p.pose.position.y) for p in m.poses]))
                clicker = run.client.publisher(PointStamped, CLICKED_POINT)
                teleport = run.client.publisher(PoseStamped, TELEPORT)
                heading = []
                run.client.subscribe(Odometry, ODOM, callback=lambda m: heading.append(
                    quaternion_to_yaw(m.pose.pose.orientation)))
            crossing_ = run.start(spec['board'], scenario=spec.get('scenario'), seed=spec.get('seed', 0))
            grid = crossing_.grid
            say(f'up in {run.startup_s:.1f} s: {crossing_.path.name}, {grid.width}x{grid.height}, '
                f'start {list(crossing_.start_cell)}, goal {list(crossing_.goal_cell)}'
                + (f', scenario {spec["scenario"]}' if spec.get('scenario') else ''))

            def on_progress(p):
                if event_s is not None and 'event_cell' not in result and p.sim_s >= event_s:
                    result['event_cell'], result['event_state'] = list(p.cell), p.state.value if p.state else None
                if spec.get('click') and 'clicked_cell' not in result and p.state == 'FOLLOWING' \
                        and p.sim_s >= CLICK_AFTER_S and paths and p.cell is not None:
                    path_cells = [grid.cell_at(x, y) for x, y in paths[-1]]
                    target = _click_target(grid, path_cells, p.cell, run.monitor.trunk)
                    if target is not None:
                        msg = PointStamped()
                        msg.header.frame_id = grid.frame_id
                        msg.point.x, msg.point.y = grid.cell_center(target)
                        clicker.publish(msg)
                        result.update(clicked_cell=list(target), clicked_at_s=round(p.sim_s, 2),
                                      clicked_from_cell=list(p.cell), replans_before_click=p.replans)
                        say(f'clicked cell {list(target)} of the path {[list(c) for c in path_cells]} '
                            f'at t={p.sim_s:.1f} s from cell {list(p.cell)}')
                if spec.get('kidnap') and 'kidnap_cell' not in result and p.state == 'FOLLOWING' \
                        and p.sim_s >= KIDNAP_AFTER_S and paths and p.cell is not None and heading:
                    tries = result.setdefault('kidnap_tries', [])
                    if tries and p.cell == tuple(tries[-1]['to']):           # it is there: moved
                        result.update(kidnap_cell=tries[-1]['to'], kidnap_at_s=tries[-1]['at_s'],
                                      kidnap_from_cell=tries[-1]['from'],
                                      replans_before_kidnap=tries[-1]['replans_before'])
                        say(f'moved the robot from cell {tries[-1]["from"]} to {tries[-1]["to"]}, off its path, '
                            f'at t={tries[-1]["at_s"]} s')
                    elif not tries or (p.sim_s - tries[-1]['at_s'] > 2.0 and len(tries) < 5):
                        # The simulator refuses a place where the robot would touch a box or the wall:
                        # then try another neighbour, from where the robot is now.
                        path_cells = [grid.cell_at(x, y) for x, y in paths[-1]]
                        targets = [t for t in _kidnap_targets(grid, path_cells, p.cell, heading[-1] or 0.0)
                                   if list(t) not in [x['to'] for x in tries]]
                        if targets:
                            msg = PoseStamped()                  # orientation unset: the heading is kept
                            msg.header.frame_id = grid.frame_id
                            msg.pose.position.x, msg.pose.position.y = grid.cell_center(targets[0])
                            teleport.publish(msg)
                            tries.append({'from': list(p.cell), 'to': list(targets[0]), 'at_s': round(p.sim_s, 2),
                                          'replans_before': p.replans})
                changed = p.state != told['state'] and p.state in ('REPLANNING', 'TRAPPED', 'REACHED')
                if changed or time.monotonic() - told['wall'] >= PROGRESS_EVERY_S:
                    told['wall'] = time.monotonic()
                    say(f't={p.sim_s:7.1f} s  cell {list(p.cell) if p.cell else "-"}  '
                        f'{p.state.value if p.state else "-":10s} '
                        f'replans {p.replans}  collisions {p.collisions}  ({p.wall_s:.0f} s wall)')
                told['state'] = p.state
            outcome = run.wait_for_outcome(spec['timeout'], on_progress=on_progress)
        except RunFailed as error:
            outcome = run.outcome or Outcome.NODE_DIED
            result['error'] = str(error)
        run.shutdown()
    summary = run.summary().to_dict()
    (run_dir / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    result.update(outcome=outcome.value, **{k: summary[k] for k in (
        'reached_goal', 'collisions', 'replans', 'sim_s', 'wall_s', 'startup_s', 'planned_cells', 'plans',
        'trajectory_length_m', 'final_cell', 'states')})
    result['trapped_at_s'] = next((t for s, t in run.monitor.states if s is State.TRAPPED), None)
    if run.dead_node:
        result.update(dead_node=run.dead_node, node_error=run.error)
    result['bag'] = _bag_check(run.bag_path, run.sim_s)
    if spec['kind'] == 'drop' and result['bag'].get('readable'):
        result['paths_after_drop'] = _paths_after(run.bag_path, DROP_AT_S, run.crossing.grid)
    if spec.get('kidnap'):
        log = run_dir / 'steering.log'
        result['off_route_logged'] = log.is_file() and 'off route' in log.read_text()
    if outcome.value != spec.get('expect', 'REACHED') or result['collisions']:
        log = run_dir / 'steering.log'
        result['steering_log'] = log.read_text().splitlines()[-12:] if log.is_file() else []
    say(f'{outcome.value}: {result["collisions"]} collisions, {result["replans"]} replans, '
        f'{result["sim_s"]:.1f} sim s, {result["wall_s"]:.1f} wall s')
    return result


# --- the benchmark ----------------------------------------------------------------------------
def plan_runs(args, out: Path) -> tuple:
    """Return (board8 spec or None, pooled specs, random boards' notes) of this benchmark."""
    boards = {}
    specs = []
    n_random = 3 if args.quick else args.boards
    for k in range(args.board_offset, args.board_offset + n_random):
        grid, obstacles, optimum, refused = random_board(k)
        path = out / f'random{k}.txt'
        path.write_text(f'; random {SIZE}x{SIZE} board {k} (seed {BOARD_SEED + k}), {OBSTACLES} obstacles\n'
                        + grid.to_text())
        name = f'random{k}'
        boards[name] = {'obstacles': [list(c) for c in obstacles], 'optimum': optimum, 'refused': refused}
        specs.append({'name': name, 'board': str(path.resolve()), 'timeout': TIMEOUT_8X8_S, 'kind': 'random'})
    scenarios = []
    scenarios.append({'name': 'drop', 'board': 'board8', 'scenario': DROP_SCENARIO, 'event_s': DROP_AT_S,
                      'timeout': TIMEOUT_8X8_S, 'kind': 'drop'})
    scenarios.append({'name': 'click', 'board': 'board8', 'click': True, 'timeout': TIMEOUT_8X8_S, 'kind': 'click'})
    scenarios.append({'name': 'off_route', 'board': 'board8', 'kidnap': True, 'timeout': TIMEOUT_8X8_S,
                      'kind': 'off_route'})
    scenarios.append({'name': 'walled_in', 'board': 'board8', 'scenario': WALL_SCENARIO, 'event_s': WALL_AT_S,
                      'timeout': TIMEOUT_8X8_S, 'kind': 'trapped', 'expect': 'TRAPPED'})
    if args.quick or not args.no_scenarios:
        specs += scenarios
    board8 = None
    if not args.quick:
        board8 = {'name': 'board8', 'board': 'board8', 'timeout': TIMEOUT_8X8_S, 'kind': 'board8'}
        envs = [e for e in args.envs.split(',') if e]
        specs[:0] = [{'name': e, 'board': e, 'timeout': args.env_timeout, 'kind': 'env'} for e in envs]
    return board8, specs, boards


#: The figures of a crossing that gave none (its process or worker died past its retries).
EMPTY_FIGURES = {'collisions': 0, 'replans': 0, 'sim_s': 0.0, 'wall_s': 0.0, 'startup_s': None, 'planned_cells': 0,
                 'plans': 0, 'trajectory_length_m': 0.0, 'states': [], 'trapped_at_s': None, 'bag': {}}


def task_of(spec: dict):
    """Return the campaign Task of a bench spec (the spec itself in ``extra`` for :func:`crossing`)."""
    from aco_crawl.campaign.spec import Task
    return Task(spec['name'], spec['board'], spec['name'], seed=spec.get('seed', 0), scenario=spec.get('scenario'),
                timeout_s=spec['timeout'], extra=dict(spec))


def run_campaign(specs: list, out: Path, workers: int) -> dict:
    """Run the specs' crossings on the campaign engine (a local Dask cluster); return {name: figures}."""
    from aco_crawl.campaign.engine import Campaign
    campaign = Campaign([task_of(spec) for spec in specs], out, workers=workers, retries=0,
                        function=TASK_FUNCTION, task_path=BENCH_DIR)
    campaign.run()
    results = {}
    for row in campaign.rows:                 # a crossing that could not run has its row's outcome and reason
        figures = {**EMPTY_FIGURES, 'outcome': row['outcome'], 'error': row['reason'],
                   **campaign.full[row['name']]}
        results[row['name']] = {**figures, 'name': row['name'], 'run_dir': row['dir'], 'attempts': row['attempts']}
    return results


def verdicts(results: dict, boards: dict, optima: dict) -> list:
    """(target, figure, met) for every target of the issue that was run."""
    out = []

    def check(target, figure, met):
        out.append((target, figure, bool(met)))

    def ok(r):
        return r['outcome'] == 'REACHED' and r['collisions'] == 0

    randoms = [r for n, r in results.items() if n in boards]
    if randoms:
        good = sum(ok(r) for r in randoms)
        check(f'random 8x8 boards, 5 obstacles: REACHED with 0 collisions {len(randoms)} of {len(randoms)}',
              f'{good}/{len(randoms)}', good == len(randoms))
    b8 = results.get('board8')
    if b8:
        check('board8: REACHED with 0 collisions', f'{b8["outcome"]}, {b8["collisions"]} collisions', ok(b8))
        check(f'board8 wall time <= {BOARD8_WALL_TARGET_S:g} s (alone, every node and the recorder)',
              f'{b8["wall_s"]} s ({b8["sim_s"]} sim s, start-up {b8["startup_s"]} s)',
              ok(b8) and b8['wall_s'] <= BOARD8_WALL_TARGET_S)
    drop = results.get('drop')
    if drop:
        check(f'box dropped onto the path ({DROP_SCENARIO}): stops, replans >= 1, REACHED, 0 collisions',
              f'{drop["outcome"]}, replans {drop["replans"]}, {drop["collisions"]} collisions, at '
              f'{DROP_AT_S:g} s the robot was in {drop.get("event_cell")} ({drop.get("event_state")})',
              ok(drop) and drop['replans'] >= 1)
        for t, cells, through in drop.get('paths_after_drop', []):
            mark = f'  <- through the dropped box {list(DROP_CELL)}' if through else ''
            print(f'  drop: path published at {t} s {cells}{mark}')
    click = results.get('click')
    if click:
        clicked = click.get('clicked_cell')
        stopped = click['replans'] - click.get('replans_before_click', 0)
        check('/clicked_point onto the path once FOLLOWING: replans >= 1, REACHED, 0 collisions',
              f'{click["outcome"]}, clicked {clicked} at {click.get("clicked_at_s")} s from '
              f'{click.get("clicked_from_cell")}, replans after the click {stopped}, {click["collisions"]} collisions',
              ok(click) and clicked is not None and stopped >= 1)
    kidnap = results.get('off_route')
    if kidnap:
        moved = kidnap.get('kidnap_cell')
        after = kidnap['replans'] - kidnap.get('replans_before_kidnap', 0)
        check('moved off its route (/teleport, one cell sideways): notices (off route), replans, REACHED, '
              '0 collisions',
              f'{kidnap["outcome"]}, moved from {kidnap.get("kidnap_from_cell")} to {moved} at '
              f'{kidnap.get("kidnap_at_s")} s, off route logged {kidnap.get("off_route_logged")}, replans after '
              f'{after}, {kidnap["collisions"]} collisions',
              ok(kidnap) and moved is not None and kidnap.get('off_route_logged') and after >= 1)
    wall = results.get('walled_in')
    if wall:
        trapped = wall['trapped_at_s']
        after = round(trapped - WALL_AT_S, 2) if trapped is not None else None
        check(f'walled in at {WALL_AT_S:g} s: TRAPPED within {TRAPPED_WITHIN_S:g} s',
              f'{wall["outcome"]}, TRAPPED state {after} s after the wall (robot in {wall.get("event_cell")}), '
              f'run ended at {wall["sim_s"]} s', wall['outcome'] == 'TRAPPED' and after is not None
              and after <= TRAPPED_WITHIN_S)
        bag = wall['bag']
        check('walled in: the bag complete (bag_info readable, /odom up to the end)', bag,
              bag.get('readable') and bag.get('odom', 0) > 0 and bag['odom_gap_to_end_s'] <= 0.5)
    for env in ('env1', 'env2', 'env3'):
        r = results.get(env)
        if r:
            check(f'{env} crossed end to end: REACHED, 0 collisions',
                  f'{r["outcome"]}, {r["collisions"]} collisions, {r["sim_s"]} sim s in {r["wall_s"]} wall s, '
                  f'{r["trajectory_length_m"]} m, first path {max(r["planned_cells"] - 1, 0)} moves '
                  f'(optimum {optima.get(env)}), replans {r["replans"]}', ok(r))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='3 random boards and the scenarios only')
    parser.add_argument('--boards', type=int, default=10, help='random 8x8 boards (default 10)')
    parser.add_argument('--board-offset', type=int, default=0, help='first random board (its seed: 1000 + it)')
    parser.add_argument('--no-scenarios', action='store_true',
                        help='skip the drop, click, off-route and walled-in runs')
    parser.add_argument('--envs', default='env1,env2,env3', help='18x18 boards to cross ("" for none)')
    parser.add_argument('--env-timeout', type=float, default=TIMEOUT_ENV_S, help='wall s per env crossing')
    parser.add_argument('--no-board8', action='store_true', help='skip the board8 crossing alone')
    parser.add_argument('--workers', type=int, default=2, help='crossings at once (default 2: two cores)')
    parser.add_argument('--only', default='', help='run only these crossings, by name (e.g. off_route,random3)')
    parser.add_argument('--out', default='', help='run folder (default: a new temporary one)')
    parser.add_argument('--json', action='store_true', help='print every result as JSON at the end')
    args = parser.parse_args()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if args.workers < 1:
        parser.error(f'--workers must be at least 1, not {args.workers}')
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix='bench_crossing_'))
    out.mkdir(parents=True, exist_ok=True)
    board8, specs, boards = plan_runs(args, out)
    if args.no_board8:
        board8 = None
    if args.only:
        only = set(args.only.split(','))
        unknown = only - {s['name'] for s in specs} - ({'board8'} if board8 else set())
        if unknown:
            parser.error(f'--only: no crossing named {", ".join(sorted(unknown))} in this run')
        board8 = board8 if board8 and 'board8' in only else None
        specs = [s for s in specs if s['name'] in only]
        boards = {name: b for name, b in boards.items() if name in only}
    print(f'{stamp()} run folder {out}; {len(specs) + bool(board8)} crossings, {args.workers} at a time '
          '(the campaign engine: a Dask LocalCluster on 127.0.0.1)', flush=True)
    for name, b in boards.items():
        print(f'  {name}: obstacles {b["obstacles"]}, optimum {b["optimum"]} moves '
              f'({b["refused"]} unsolvable draws refused)', flush=True)
    optima = {name: b['optimum'] for name, b in boards.items()}
    for spec in specs + ([board8] if board8 else []):
        if spec['name'] not in optima:
            optima[spec['name']] = board_optimum(spec['board']) if spec['kind'] != 'trapped' else None
    results = {}
    if board8:                               # alone: its wall time is a target
        results.update(run_campaign([board8], out / 'board8_alone', 1))
    if specs:
        results.update(run_campaign(specs, out, args.workers))
    order = ['board8'] + list(boards) + ['drop', 'click', 'walled_in', 'env1', 'env2', 'env3']
    print(f'\n{"crossing":10s} {"outcome":9s} {"coll":>4s} {"sim s":>7s} {"wall s":>7s} {"replans":>7s} '
          f'{"plans":>5s} {"moves":>5s} {"optimum":>7s} {"crawled m":>9s}')
    for name in [n for n in order if n in results]:
        r = results[name]
        moves = max(r['planned_cells'] - 1, 0)
        print(f'{name:10s} {r["outcome"]:9s} {r["collisions"]:4d} {r["sim_s"]:7.1f} {r["wall_s"]:7.1f} '
              f'{r["replans"]:7d} {r["plans"]:5d} {moves:5d} {str(optima.get(name)):>7s} '
              f'{r["trajectory_length_m"]:9.2f}')
    print('(moves: the first path; optimum: exact, strict corners, 90 deg heading limit, from heading east; '
          'drop: without its box, like the first path)')
    for name in [n for n in order if n in results]:
        r = results[name]
        if r.get('steering_log') or r.get('error') or r.get('dead_node'):
            print(f'\n{name}: {r["outcome"]} in {r["run_dir"]}; states {" ".join(r["states"])}')
            for key in ('error', 'dead_node', 'node_error'):
                if r.get(key):
                    print(f'  {key}: {r[key]}')
            for line in r.get('steering_log', []):
                print(f'  steering.log: {line}')
    rows = verdicts(results, boards, optima)
    print()
    for target, figure, met in rows:
        print(f'{"MET " if met else "MISS"}  {target}: {figure}')
    print('NOTE  off the route by /teleport, not /push: a push strong enough to move the crawling robot a cell '
          'rolls it over first (README, simulator)')
    skipped = [e for e in ('env1', 'env2', 'env3') if e not in results]
    if skipped and not args.quick:
        print(f'SKIP  {", ".join(skipped)}: not run (--envs)')
    print(f'\n{sum(m for _, _, m in rows)}/{len(rows)} targets met; {time.monotonic() - T0:.0f} s; '
          f'bags and logs in {out}')
    if args.json:
        print(json.dumps({'results': results, 'boards': boards, 'optima': optima,
                          'targets': [{'target': t, 'figure': f, 'met': m} for t, f, m in rows]}, default=str))
    return 0


if __name__ == '__main__':
    sys.exit(main())
