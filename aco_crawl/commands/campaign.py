"""Run a campaign of crossings on Dask: boards x seeds x scenarios x gaits x cell sizes, a results table, a report.

Every combination is one crossing (aco_crawl.orchestrate.CrossingRun: every node,
the recorder included, lockstep, as fast as it can) run as a Dask task, one per
worker process at a time, each on a ROS domain id of its own on its machine
(discovery stays on loopback, so ids need only be unique per machine).

BOARD_OR_SPEC is a board file, a folder of boards, a name in config/boards, or
the generator random:WxH:K:N (N random WxH boards with K obstacles, start lower-left,
goal upper-right, seeded: random:8x8:5:N gives bench/bench_crossing.py's boards).
--seeds N crosses each with planner seeds 0..N-1; --scenario, --gait and --cell
may repeat (a scenario written for one board, its map:, goes with that board only;
--scenario none adds crossings without one). --repeatable runs every crossing in
repeatable mode (docs/crossing.md): one seed gives one run, on any machine.

By default a LocalCluster of --workers processes runs here, its scheduler and
workers on 127.0.0.1 and no dashboard. --address tcp://HOST:PORT uses a running
cluster (dask scheduler on one machine, dask worker tcp://HOST:PORT on each);
each run folder then comes back to DIR as an archive, unless --shared-out says
that DIR is the same path on every worker (a shared file system).

DIR (--out, default a new folder under ./out/) gets results.csv (one row per
crossing, written as each finishes), runs/NAME/ (summary.json, the node logs, the
bag, task.json, crossing.log), report.md with the success rate and its Wilson 95 %
interval per gait, scenario and cell size, the failures and plots/. --resume runs
only the crossings without a row in DIR/results.csv.

A crossing whose worker dies is rescheduled by Dask (3 times at most, the
scheduler's allowed-failures); one that could not run (a node died, the nodes did
not come up, its process ended without a result) runs again up to --retries times;
past that its row says how it failed (WORKER_DIED, ERROR, NODE_DIED ...). Only
REACHED is a success. Ctrl-C stops every crossing and its nodes (exit 130).

Progress goes to stderr (done/total, successes so far, ETA), the final table to
stdout; --json prints {"runs": [...], "summary": {...}} as the last line of stdout.
Exit status: 0 every crossing has its row; 2 bad input or no cluster; 130 stopped.
"""
import argparse
import json
import re
import sys
import time
from pathlib import Path

from aco_crawl.commands import InputError, int_between, new_out_dir, positive_arg, writable_folder
from aco_crawl.crossing import CROSSING_CELL_M

DEFAULT_WORKERS = 2
DEFAULT_RETRIES = 2
#: tcp://HOST:PORT or HOST:PORT (another scheme, tls://, is passed as given).
ADDRESS = re.compile(r'^(?:[a-z0-9+]+://)?\[?[A-Za-z0-9_.:-]+\]?:\d{1,5}$')


def _address(text: str) -> str:
    if not ADDRESS.match(text):
        raise argparse.ArgumentTypeError(f'expected tcp://HOST:PORT or HOST:PORT, not {text!r}')
    return text


def add_arguments(parser) -> None:
    from aco_crawl.campaign.spec import DEFAULT_TIMEOUT_S
    from aco_crawl.locomotion.cpg import GAITS
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument('specs', nargs='+', metavar='BOARD_OR_SPEC',
                        help='board file, folder of boards, name in config/boards, or random:WxH:K:N')
    parser.add_argument('--seeds', type=int_between(1, 100000), default=1, metavar='N',
                        help='planner seeds 0..N-1 per combination (default 1)')
    parser.add_argument('--scenario', action='append', default=[], metavar='FILE',
                        help='scenario YAML (a path or a name in config/scenarios; "none": none); repeatable')
    parser.add_argument('--gait', action='append', default=[], choices=list(GAITS), metavar='G',
                        help=f'cpg_gait gait ({", ".join(GAITS)}; default params.yaml\'s); repeatable')
    parser.add_argument('--cell', action='append', type=positive_arg, default=[], metavar='M',
                        help=f'cell size of a text board in m (default {CROSSING_CELL_M:g}); repeatable')
    parser.add_argument('--workers', type=int_between(1, 256), default=None, metavar='N',
                        help=f'worker processes of the local cluster (default {DEFAULT_WORKERS}: one per core)')
    parser.add_argument('--address', type=_address, default=None, metavar='HOST:PORT',
                        help='a running Dask scheduler (tcp://HOST:PORT) instead of a local cluster')
    parser.add_argument('--shared-out', action='store_true',
                        help='with --address: DIR is the same path on every worker; write run folders there')
    parser.add_argument('--retries', type=int_between(0, 100), default=DEFAULT_RETRIES, metavar='N',
                        help=f'runs again of a crossing that could not run (default {DEFAULT_RETRIES})')
    parser.add_argument('--timeout', type=positive_arg, default=DEFAULT_TIMEOUT_S, metavar='S',
                        help=f'wall s per crossing before it is TIMED_OUT (default {DEFAULT_TIMEOUT_S:g})')
    parser.add_argument('--repeatable', action='store_true',
                        help='every crossing in repeatable mode (CrossingRun(repeatable=True)): the same seed '
                             'gives the same run, at about 1.3x the wall time')
    parser.add_argument('--resume', action='store_true',
                        help='skip the crossings that have a row in DIR/results.csv')
    parser.add_argument('--out', metavar='DIR', default=None,
                        help='campaign folder (default: a new one under ./out/)')
    parser.add_argument('--no-plots', action='store_true', help='report.md without its plots')
    parser.add_argument('--json', action='store_true', help='print {"runs": [...], "summary": {...}} as the last line')


def _out_dir(args) -> Path:
    if args.out is None:
        out = new_out_dir('campaign')
    else:
        out = Path(args.out)
        if (out / 'results.csv').is_file() and not args.resume:
            raise InputError(f'--out {args.out} holds a campaign already (results.csv): --resume to go on '
                             'with it, or choose a new folder')
    return writable_folder(out, f'--out {out}')


def _check(args) -> None:
    if args.address is not None and args.workers is not None:
        raise InputError('--workers is for the local cluster: with --address the cluster\'s workers run')
    if args.shared_out and args.address is None:
        raise InputError('--shared-out is for --address: a local cluster writes into DIR anyway')


def run(args) -> int:
    from aco_crawl.campaign.engine import Campaign, ClusterError
    from aco_crawl.campaign.report import format_table, write_report
    from aco_crawl.campaign.results import ResultsFile, pending, summary_of
    from aco_crawl.campaign.spec import expand
    from aco_crawl.crossing import BoardError
    _check(args)
    out = _out_dir(args)
    scenarios = [None if s == 'none' else s for s in args.scenario]
    try:
        named = [s for s in scenarios if s is not None]
        tasks = _expand(expand, args, named, out) if named else []
        if None in scenarios or not named:
            tasks += _expand(expand, args, [], out)
    except BoardError as error:
        raise InputError(str(error)) from None
    names = {task.name for task in tasks}
    done = [row for row in ResultsFile(out / 'results.csv').read() if row['name'] in names] if args.resume else []
    todo = pending(tasks, done)
    campaign = Campaign(todo, out, workers=args.workers or DEFAULT_WORKERS, address=args.address,
                        retries=args.retries, shared_out=args.shared_out, done_rows=done)
    started = time.monotonic()
    try:
        if todo:
            campaign.run()
        else:
            print(f'aco-crawl campaign: all {len(tasks)} crossings have a row in {out / "results.csv"}',
                  file=sys.stderr)
    except ClusterError as error:
        raise InputError(str(error)) from None
    finally:
        rows = _in_order(tasks, done + campaign.rows)
        meta = {'workers': campaign.workers, 'cluster': args.address or 'local (127.0.0.1)',
                'wall': f'{time.monotonic() - started:.0f} s'}
        if rows:
            report = write_report(out, rows, meta, plots=not args.no_plots)
            print(f'aco-crawl campaign: {len(rows)} rows in {out / "results.csv"}, report {report}',
                  file=sys.stderr, flush=True)
    print(format_table(rows))
    if args.json:
        keys = ('name', 'board', 'seed', 'scenario', 'gait', 'cell_m', 'outcome', 'success', 'reached_goal',
                'collisions', 'replans', 'sim_s', 'wall_s', 'attempts', 'dir')
        summary = {**summary_of(rows), 'out': str(out), 'workers': campaign.workers,
                   'wall_s': round(time.monotonic() - started, 1)}
        print(json.dumps({'runs': [{k: row.get(k) for k in keys} for row in rows], 'summary': summary}))
    return 0


def _expand(expand, args, scenarios, out):
    return expand(args.specs, seeds=args.seeds, scenarios=scenarios, gaits=args.gait,
                  cells=args.cell or [CROSSING_CELL_M], timeout_s=args.timeout, boards_dir=out / 'boards',
                  repeatable=args.repeatable)


def _in_order(tasks, rows):
    """Return the rows in the order of the tasks (the campaign's order, whatever order they finished in)."""
    index = {task.name: i for i, task in enumerate(tasks)}
    return sorted(rows, key=lambda row: index.get(row['name'], len(index)))
