"""The iCub crosses a board: plan with the ants, crawl the path, replan, record (thesis ch. 4).

Starts grid_publisher, aco_planner, simulator (lockstep, as fast as it can;
real time with --gui), cpg_gait, steering, scene_publisher and the recorder as processes on a
private ROS domain (aco_crawl.orchestrate.CrossingRun) and waits until the
robot reaches the goal cell, is trapped, or time runs out. S and G of a text
board are the default start and goal; cells are X,Y with X the column and Y
the row from the bottom (as in aco-crawl plan). The cell size defaults to 1.2 m:
the crawling iCub (0.92 m long, 0.57 m wide) reaches 0.47 m from its trunk and the
trunk moves about 0.15 m in a turn on the spot, so in 1 m cells a turn next to a box
touches it (crossing.CROSSING_CELL_M); smaller cells are refused.

A progress line goes to stderr once per second and on every steering state
change (simulated time, cell, state, replans, collisions). DIR (default a new
folder under ./out/) gets the bag (DIR/bag, rosbag2 MCAP), summary.json, one
log per node, the plots of aco-crawl analyze (DIR/plots; --no-plots skips them)
and with --gif the crossing as DIR/crossing.gif. --json prints summary.json as the last line of stdout.

The nodes run on a ROS domain of their own (--domain, default one from the
process id, 30-89), with discovery on loopback: a demo never talks to nodes
started by hand in the shell's domain.

--repeatable makes the run a function of its inputs and seed: the same summary
(outcome, simulated s, path, replans, collisions) and the same /odom in the bag,
stamp for stamp (CrossingRun's repeatable mode). A restarted node is not repeatable.

--view then shows the run's bag in Rerun's web viewer on 127.0.0.1 (aco-crawl view DIR/bag:
DIR/run.rrd, the URL on stderr) until Ctrl-C; the exit status stays the crossing's.

--live serves every topic of the run over the Foxglove WebSocket protocol on
ws://127.0.0.1:PORT (--port, 8765 by default; foxglove_server) while it runs: Foxglove
(app or web) shows the crossing live with docs/foxglove_layout.json.

--restart aco_planner restarts the planner when it dies (at most --max-restarts
times, with the same parameters) and the crossing goes on; any other node that
dies ends it.

Exit status: 0 the goal reached without a collision; 2 bad input; 3 trapped
(no path for 5 simulated s); 4 timed out (--timeout, or a node not up within
90 s); 5 a node died (named on stderr); 6 collided (the goal reached after
touching a box or the wall; a run that ends otherwise keeps its own status,
and summary.json counts the collisions); 7 the robot fell; 8 the simulation
exploded (a non-finite or impossibly fast trunk on /odom); 9 the trunk was thrown
off the board. None of 3-9 is a success.
"""
import argparse
import json
import os
import sys
from pathlib import Path

from aco_crawl.commands import InputError, cell_arg, int_between, new_out_dir, positive_arg, writable_folder
from aco_crawl.crossing import (CROSSING_CELL_M, DEFAULT_MAX_RESTARTS, EXIT_STATUS, RESTARTABLE, BoardError,
                                resolve_crossing)
from aco_crawl.environment import default_domain_id
from aco_crawl.live import DEFAULT_PORT as DEFAULT_LIVE_PORT
from aco_crawl.locomotion.cpg import GAITS

#: The simulator's GIF of a crossing (--gif): the board from above, 5x faster than simulated time.
GIF_NAME = 'crossing.gif'
GIF = {'record_view': 'board', 'record_width': 480, 'record_height': 360, 'record_fps': 2.0, 'record_speed': 5.0}
DEFAULT_BOARD = 'board8'
DEFAULT_TIMEOUT_S = 300.0
#: Wall seconds for every node to come up.
STARTUP_TIMEOUT_S = 90.0
#: ROS domain ids a demo takes: with discovery on loopback, 0-101 are safe on every machine.
MAX_DOMAIN_ID = 101


_seed = int_between(0, 2**31 - 1, '2^31 - 1')
_restarts = int_between(0, 1000)
_domain = int_between(0, MAX_DOMAIN_ID)
_port = int_between(1, 65535)


def add_arguments(parser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument('--board', default=DEFAULT_BOARD, metavar='FILE',
                        help='text board or map_server YAML, or a name in config/boards (default board8)')
    parser.add_argument('--start', type=cell_arg, metavar='X,Y', help='start cell (default: the board\'s S)')
    parser.add_argument('--goal', type=cell_arg, metavar='X,Y', help='goal cell (default: the board\'s G)')
    parser.add_argument('--scenario', metavar='FILE', default=None,
                        help='scenario YAML with timed obstacle events (a path or a name in config/scenarios)')
    parser.add_argument('--seed', type=_seed, default=0, metavar='N', help='the planner\'s random seed (default 0)')
    parser.add_argument('--gait', choices=tuple(GAITS), default=None,
                        help='cpg_gait\'s gait (default params.yaml\'s, the trot)')
    parser.add_argument('--cell', type=positive_arg, default=CROSSING_CELL_M, metavar='M',
                        help=f'cell size of a text board in m (default and smallest {CROSSING_CELL_M:g}: in 1 m '
                             'cells the crawling iCub turning on the spot touches a box beside it)')
    parser.add_argument('--domain', type=_domain, default=None, metavar='N',
                        help=f'ROS domain id of the run\'s nodes (0-{MAX_DOMAIN_ID}; default a private one '
                             'from the process id, never the shell\'s ROS_DOMAIN_ID)')
    parser.add_argument('--gui', action='store_true', help="open PyBullet's viewer and run in real time")
    parser.add_argument('--out', metavar='DIR', default=None,
                        help='folder for the bag, summary.json and the node logs (default: a new one under ./out/)')
    parser.add_argument('--json', action='store_true', help='print summary.json as the last line')
    parser.add_argument('--gif', action='store_true',
                        help=f'write DIR/{GIF_NAME}: the whole board from above, {GIF["record_width"]}x'
                             f'{GIF["record_height"]}, {GIF["record_fps"]:g} frames per simulated s played '
                             f'{GIF["record_speed"]:g}x faster (rendering costs wall time)')
    parser.add_argument('--no-plots', action='store_true',
                        help='skip the analysis of the bag (aco-crawl analyze) into DIR/plots')
    parser.add_argument('--timeout', type=positive_arg, default=DEFAULT_TIMEOUT_S, metavar='S',
                        help=f'wall seconds for the crossing (default {DEFAULT_TIMEOUT_S:g})')
    parser.add_argument('--restart', action='append', default=[], choices=RESTARTABLE, metavar='NODE',
                        help='restart this node when it dies, with the same parameters, and go on '
                             f'({" or ".join(RESTARTABLE)}; default: a dead node ends the run)')
    parser.add_argument('--repeatable', action='store_true',
                        help='the same seed gives the same crossing: every node on simulated time, the simulation '
                             'waiting for steering, the scenario and the planner (no planning time limit); '
                             'summary and bag /odom identical run after run (slower: see docs/crossing.md)')
    parser.add_argument('--live', action='store_true',
                        help='serve every topic live over the Foxglove WebSocket protocol on 127.0.0.1 (--port)')
    parser.add_argument('--port', type=_port, default=DEFAULT_LIVE_PORT, metavar='N',
                        help=f'port of the live Foxglove server (default {DEFAULT_LIVE_PORT})')
    parser.add_argument('--view', action='store_true',
                        help="then show the run's bag in Rerun's web viewer on 127.0.0.1 (as aco-crawl view DIR/bag) "
                             'until Ctrl-C')
    parser.add_argument('--max-restarts', type=_restarts, default=DEFAULT_MAX_RESTARTS, metavar='N',
                        help=f'restarts per --restart node (default {DEFAULT_MAX_RESTARTS})')


def _out_dir(args) -> Path:
    """Return the run folder, created and writable; InputError with one line if it cannot be."""
    if args.out is None:
        out = new_out_dir(f'demo_{Path(args.board).stem or "board"}')
    else:
        out = Path(args.out)
        if (out / 'bag').exists() or (out / 'summary.json').exists():
            raise InputError(f'--out {args.out} holds a run already (bag or summary.json): choose a new folder')
    return writable_folder(out, f'the run folder {out}')


def _progress_line(p) -> str:
    cell = f'[{p.cell[0]}, {p.cell[1]}]' if p.cell is not None else '-'
    return (f't={p.sim_s:7.1f} s  cell {cell:8s}  {p.state.value if p.state else "-":10s}  replans {p.replans}  '
            f'collisions {p.collisions}  ({p.wall_s:.0f} s wall)')


def _crossing(args):
    """Return the crossing the arguments describe (crossing.Crossing); InputError with one line if none."""
    try:
        return resolve_crossing(args.board, args.start, args.goal, args.scenario, args.cell)
    except BoardError as error:
        raise InputError(str(error)) from None


def run(args) -> int:
    from aco_crawl.crossing import Outcome
    from aco_crawl.orchestrate import CrossingRun, RunFailed
    if args.gui and not (os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')):
        raise InputError('--gui needs a display (DISPLAY is not set); run without --gui')
    crossing = _crossing(args)                   # bad input is found before any node starts
    if args.live:
        from aco_crawl.live import DEFAULT_HOST, port_problem
        problem = port_problem(DEFAULT_HOST, args.port)
        if problem:
            raise InputError(f'--live: {problem}; choose another --port')
    out = _out_dir(args)

    def tell(progress) -> None:
        print(_progress_line(progress), file=sys.stderr, flush=True)

    domain = args.domain if args.domain is not None else default_domain_id()
    print(f'aco-crawl demo: {crossing.path.name}, {crossing.grid.width}x{crossing.grid.height} cells of '
          f'{crossing.grid.resolution:g} m, start {list(crossing.start_cell)}, goal {list(crossing.goal_cell)}'
          f'{", scenario " + crossing.scenario if crossing.scenario else ""}; run folder {out}; ROS domain '
          f'{domain}', file=sys.stderr, flush=True)
    node_params = {}
    if args.gif:
        node_params['simulator'] = {'record_gif': str((out / GIF_NAME).resolve()), **GIF}
    if args.gait:
        node_params['cpg_gait'] = {'gait': args.gait}
    run_ = CrossingRun(domain_id=domain, run_dir=out, gui=args.gui,
                       restart={name: args.max_restarts for name in args.restart}, node_params=node_params,
                       repeatable=args.repeatable, live_port=args.port if args.live else None)
    with run_:
        try:
            run_.start(crossing, seed=args.seed, timeout=STARTUP_TIMEOUT_S)
            print(f'aco-crawl demo: every node up in {run_.startup_s:.1f} s', file=sys.stderr, flush=True)
            if args.live:
                print(f'aco-crawl demo: live on ws://127.0.0.1:{args.port} (Foxglove: Open connection, '
                      'Foxglove WebSocket; layout docs/foxglove_layout.json)', file=sys.stderr, flush=True)
            outcome = run_.wait_for_outcome(args.timeout, on_progress=tell)
        except RunFailed as error:
            outcome = run_.outcome or Outcome.NODE_DIED
            if outcome is not Outcome.NODE_DIED:         # a dead node is named below
                print(f'aco-crawl demo: {error}', file=sys.stderr)
        run_.shutdown()
    summary = run_.summary()
    _write_summary(out, summary.to_dict())
    for restart in run_.restarts:
        print(f'aco-crawl demo: {restart["node"]} {restart["exit"]} at t={restart["sim_s"]:.1f} s, restarted'
              + (f' (its last line: {restart["error"]})' if restart['error'] else ''), file=sys.stderr)
    if outcome is Outcome.NODE_DIED and run_.dead_node is not None:
        print(f'aco-crawl demo: {run_.dead_node} died: {run_.error}', file=sys.stderr)
    elif run_.reason is not None:
        print(f'aco-crawl demo: {run_.reason}', file=sys.stderr)
    if run_.bag_repaired is not None:
        print(f'aco-crawl demo: the recorder did not close its bag: repaired, {run_.bag_repaired} messages',
              file=sys.stderr)
    print(f'aco-crawl demo: {outcome.value}: {summary.collisions} collisions, {summary.replans} replans, '
          f'{summary.sim_s:.1f} simulated s in {summary.wall_s:.1f} wall s, '
          f'{summary.trajectory_length_m:.2f} m crawled; bag, summary.json and logs in {out}',
          file=sys.stderr, flush=True)
    if not args.no_plots and run_.record:
        _plots(run_.bag_path, out / 'plots')
    if args.json:
        print(json.dumps(summary.to_dict()), flush=True)
    if args.view and run_.record:
        _view(run_.bag_path, out)
    return EXIT_STATUS[outcome]


def _view(bag: Path, out: Path) -> None:
    """Write DIR/run.rrd and serve it in Rerun's web viewer until Ctrl-C (aco-crawl view); a failure is one line.

    What the viewer says goes to stderr: with --json the summary stays the last line of stdout.
    """
    from aco_crawl.commands.view import serve, write_recording
    try:
        write_recording(bag, out / 'run.rrd', sys.stderr)
        serve(out / 'run.rrd', 0, 0, sys.stderr)
    except InputError as error:
        print(f'aco-crawl demo: no view: {error}', file=sys.stderr)


def _write_summary(out: Path, summary: dict) -> None:
    """Write summary.json; a folder that went away or filled up meanwhile is said in one line, not fatal."""
    try:
        (out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    except OSError as error:
        print(f'aco-crawl demo: cannot write {out / "summary.json"}: {error.strerror}', file=sys.stderr)


def _plots(bag: Path, folder: Path) -> None:
    """Analyse the run's bag (aco-crawl analyze) into ``folder``; a bag that cannot be read is said, not fatal."""
    from aco_crawl.analysis.bag_report import analyze
    from aco_crawl.bag import BagError
    try:
        report = analyze(bag, folder)
    except (BagError, OSError) as error:
        print(f'aco-crawl demo: no plots: {error}', file=sys.stderr)
        return
    if report.plots:
        print(f'aco-crawl demo: plots in {folder}: ' + ', '.join(p.name for p in report.plots.values()),
              file=sys.stderr, flush=True)
