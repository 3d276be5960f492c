"""Faults in a crossing: every node killed once, the planner killed under the restart policy, a violent push.

Each case is one ``aco_crawl.orchestrate.CrossingRun`` on board8 (all six nodes as
processes, the recorder's bag in the case's folder):

- ``kill <node>``: SIGKILL to the node after ``--kill-at`` simulated s. The crossing
  must end NODE_DIED naming that node, every other node must exit 0 on the
  orchestrator's SIGINT, and the bag must open with every /odom from t = 0 up to
  the kill (none missing: the simulator publishes at 40 Hz; a state may come twice
  in lockstep). A killed recorder's bag is repaired at shutdown and holds what it
  had flushed: every /odom up to at most ``bag.FLUSH_PERIOD_S`` (1 s) of wall time
  before the kill (the messages' reception times, ``bag.receive_times``).
- ``restart aco_planner``: the same kill with ``restart={'aco_planner': 1}`` on the
  board8_drop scenario (a box drops onto the path at 25 s): the planner is started
  again with its parameters, steering's replan around the box is answered by the
  restarted planner, and the crossing must reach the goal.
- ``restart aco_planner, answer lost``: the same, killed 0.5 simulated s before the
  drop, so that steering's replan goes out while the planner is starting again and
  is never answered: steering waits its plan_timeout_s (10 s), is TRAPPED, asks
  again within 2 s and gets the restarted planner's path (CrossingRun.TRAPPED_GRACE_S
  keeps that TRAPPED from ending the crossing); it must still reach the goal.
- ``push``: a 700 N upward force on the trunk for 3 simulated s over the simulator's
  own /push topic (push_duration 3): the robot is thrown; the crossing must end in
  a failure outcome (FELL, OFF_BOARD or EXPLODED), never as a success.

A false success is a case that should fail but ended REACHED (or COLLIDED, the goal
reached). The targets (issue 10): 0 unreadable bags, 0 false successes.

    .venv/bin/python bench/bench_faults.py [--board board8] [--kill-at 8] [--only kill_simulator] [--out DIR]
"""
import argparse
import json
import os
import re
import signal
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional

from aco_crawl.environment import LOCALHOST_ENV, default_domain_id

from aco_crawl.process import new_run_dir

os.environ.update(LOCALHOST_ENV)
os.environ.setdefault('ROS_DOMAIN_ID', str(default_domain_id()))

NODES = ('grid_publisher', 'aco_planner', 'cpg_gait', 'simulator', 'steering', 'recorder')
#: The simulator's state rate (Hz, config/params.yaml): /odom stamps 1/40 s apart.
STATE_RATE_HZ = 40.0
#: The push case: the largest force the simulator takes on /push, straight up, for this long.
PUSH_FORCE_N = (0.0, 0.0, 700.0)
PUSH_S = 3.0
#: When board8_drop's box drops onto the path (simulated s, config/scenarios/board8_drop.yaml).
DROP_AT_S = 25.0


def cases(board: str) -> List[dict]:
    result = [{'name': f'kill {node}', 'kill': node} for node in NODES]
    result.append({'name': 'restart aco_planner', 'kill': 'aco_planner', 'restart': {'aco_planner': 1},
                   'scenario': 'board8_drop' if board == 'board8' else None})
    if board == 'board8':
        result.append({'name': 'restart aco_planner, answer lost', 'kill': 'aco_planner',
                       'restart': {'aco_planner': 1}, 'scenario': 'board8_drop', 'kill_at': DROP_AT_S - 0.5})
    result.append({'name': 'push 700 N up, 3 s', 'push': PUSH_FORCE_N,
                   'node_params': {'simulator': {'push_duration': PUSH_S}}})
    return result


def odom_check(bag: Path, until_s: Optional[float]) -> Dict[str, object]:
    """Return the /odom stamps' figures: count, last, missing periods (gaps), and whether they reach ``until_s``."""
    from aco_crawl.bag import read_bag
    stamps = [m.message.header.stamp.sec + m.message.header.stamp.nanosec * 1e-9 for m in read_bag(bag, ['odom'])]
    if not stamps:
        return {'odom': 0, 'odom_last_s': None, 'odom_gaps': 0, 'from_start': False, 'to_kill': False}
    period = 1.0 / STATE_RATE_HZ
    gaps = [b - a for a, b in zip(stamps, stamps[1:]) if b != a and not 0.5 * period < b - a < 1.5 * period]
    last = stamps[-1] if stamps else None
    # the state the simulator was sending at the kill may be cut (test_faults says why): two periods
    reaches = last is not None and (until_s is None or last >= until_s - 2 * period)
    return {'odom': len(stamps), 'odom_last_s': last, 'odom_gaps': len(gaps),
            'from_start': bool(stamps) and stamps[0] < period, 'to_kill': reaches}


def run_case(case: dict, board: str, kill_at: float, timeout: float, out: Path) -> dict:
    """Run one case; return its row of figures and checks."""
    from geometry_msgs.msg import WrenchStamped

    from aco_crawl.bag import FLUSH_PERIOD_S, BagError, bag_info, receive_times
    from aco_crawl.crossing import SUCCESS, Outcome
    from aco_crawl.orchestrate import CrossingRun, RunFailed
    from aco_crawl.topics import PUSH
    run_dir = out / re.sub(r'[^a-z0-9]+', '_', case['name'].lower()).strip('_')
    kill_at = case.get('kill_at', kill_at)
    wall0 = time.monotonic()
    run = CrossingRun(run_dir=run_dir, restart=case.get('restart', ()), node_params=case.get('node_params'))
    killed_at, killed_wall, error = None, None, None
    with run:
        try:
            run.start(board, scenario=case.get('scenario'), timeout=90.0)
            run.client.spin_until(lambda: run.sim_s >= kill_at or run.poll(), 60.0)
            if run.outcome is None:
                killed_at, killed_wall = run.sim_s, time.time()
                if 'kill' in case:
                    run.nodes.nodes[case['kill']].send_signal(signal.SIGKILL)
                else:
                    push = WrenchStamped()
                    push.header.frame_id = 'map'
                    push.wrench.force.x, push.wrench.force.y, push.wrench.force.z = case['push']
                    run.client.publisher(WrenchStamped, PUSH).publish(push)
            run.wait_for_outcome(timeout)
        except RunFailed as failed:
            error = str(failed)
        codes = run.shutdown()
        summary = run.summary().to_dict()
    outcome = run.outcome or Outcome.NODE_DIED
    note = (run.error or '').split(':')[0] if run.dead_node else (run.reason or error or '')
    row = {'case': case['name'], 'outcome': outcome.value, 'note': note, 'killed_at_s': killed_at,
           'sim_s': summary['sim_s'], 'wall_s': round(time.monotonic() - wall0, 1),
           'restarts': [r['node'] for r in summary.get('restarts', [])], 'replans': summary['replans'],
           'bag_repaired': summary.get('bag_repaired'), 'trapped': summary['states'].count('TRAPPED'),
           'run_dir': str(run_dir)}
    killed = case.get('kill')
    if case.get('restart'):
        row['named'] = row['restarts'] == [killed]
        row['false_success'] = False
        row['goes_on'] = outcome in SUCCESS or outcome is Outcome.COLLIDED
    elif killed:
        row['named'] = outcome is Outcome.NODE_DIED and run.dead_node == killed
        row['false_success'] = summary['reached_goal'] or outcome in SUCCESS
    else:
        row['named'] = outcome in (Outcome.FELL, Outcome.OFF_BOARD, Outcome.EXPLODED) and bool(run.reason)
        row['false_success'] = summary['reached_goal'] or outcome in SUCCESS
    row['others_clean'] = all(code == 0 for name, code in codes.items() if name != killed or case.get('restart'))
    try:
        info = bag_info(run.bag_path)
        row.update(bag_readable=True, messages=info['message_count'],
                   **odom_check(run.bag_path, killed_at if killed and not case.get('restart') else None))
        if killed == 'recorder' and killed_wall is not None:
            # what a killed recorder keeps: up to its last flush, FLUSH_PERIOD_S before the kill at most
            received = receive_times(run.bag_path, 'odom')
            row['lost_wall_s'] = round(killed_wall - received[-1][1] * 1e-9, 2) if received else None
            row['to_kill'] = received and row['lost_wall_s'] <= FLUSH_PERIOD_S + 0.25
    except BagError as bag_error:
        row.update(bag_readable=False, messages=0, bag_error=str(bag_error))
    return row


def table(rows: List[dict]) -> str:
    head = (f'{"case":32s} {"outcome":10s} {"named":6s} {"others":7s} {"bag":5s} {"messages":>8s} '
            f'{"/odom":>6s} {"to kill":8s} {"false":6s} {"wall":>6s}  note')
    lines = [head, f'{"":32s} {"":10s} {"":6s} {"exit 0":7s} {"opens":5s} {"":>8s} {"gaps":>6s} {"":8s} '
                   f'{"succ.":6s} {"s":>6s}']
    for r in rows:
        note = r['note']
        if r.get('bag_repaired') is not None:
            note += f'; bag repaired: {r["bag_repaired"]} messages, the last /odom {r["lost_wall_s"]} wall s ' \
                    'before the kill'
        if r['restarts']:
            note = f'restarted {", ".join(r["restarts"])} at {r["killed_at_s"]:.1f} s, {r["replans"]} replans ' \
                   f'after, {r["sim_s"]:.0f} simulated s' + (f', TRAPPED {r["trapped"]}x' if r['trapped'] else '') \
                + (f'; {note}' if note else '')
        to_kill = '-' if r.get('to_kill') is None or r['killed_at_s'] is None else \
            ('yes' if r['to_kill'] and r.get('from_start') else 'NO')
        lines.append(f'{r["case"]:32s} {r["outcome"]:10s} {yes(r["named"]):6s} {yes(r["others_clean"]):7s} '
                     f'{yes(r["bag_readable"]):5s} {r["messages"]:8d} {r.get("odom_gaps", "-")!s:>6s} '
                     f'{to_kill:8s} {yes(r["false_success"]):6s} {r["wall_s"]:6.1f}  {note[:110]}')
    return '\n'.join(lines)


def yes(flag) -> str:
    return 'yes' if flag else 'no'


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--board', default='board8', help='board name or file (default board8)')
    parser.add_argument('--kill-at', type=float, default=8.0, help='simulated s before the kill or the push')
    parser.add_argument('--timeout', type=float, default=240.0, help='wall s for each crossing after the kill')
    parser.add_argument('--only', action='append', default=[], metavar='CASE',
                        help='run only cases whose name contains this (repeatable)')
    parser.add_argument('--out', default=None, help='folder for the cases\' run folders (default: a new one)')
    parser.add_argument('--json', action='store_true', help='print every row as JSON too')
    args = parser.parse_args(argv)
    out = Path(args.out) if args.out else new_run_dir('aco_crawl_faults_')
    chosen = [c for c in cases(args.board) if not args.only or any(o in c['name'] for o in args.only)]
    print(f'{len(chosen)} crossings on {args.board}, fault at {args.kill_at:g} simulated s, ROS domain '
          f'{os.environ["ROS_DOMAIN_ID"]}; run folders in {out}', flush=True)
    rows = []
    for case in chosen:
        rows.append(run_case(case, args.board, args.kill_at, args.timeout, out))
        print(f'  {case["name"]}: {rows[-1]["outcome"]} in {rows[-1]["wall_s"]:.0f} s', flush=True)
    print(table(rows))
    unreadable = sum(1 for r in rows if not r['bag_readable'])
    false = sum(1 for r in rows if r['false_success'])
    wrong = [r['case'] for r in rows if not r['named'] or not r['others_clean'] or not r.get('goes_on', True)
             or (r.get('to_kill') is False) or r.get('odom_gaps')]
    print(f'unreadable bags {unreadable}, false successes {false}; cases off target: {", ".join(wrong) or "none"}')
    if args.json:
        for r in rows:
            print(json.dumps(r))
    return 0 if not unreadable and not false and not wrong else 1


if __name__ == '__main__':
    sys.exit(main())
