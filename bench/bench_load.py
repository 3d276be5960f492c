"""Load: concurrent /plan requests from several client processes, a storm of /clicked_point toggles, the recorder.

The runs are aco_crawl.testing.load's (its docstring says what each one checks), at
the sizes of issue 10: 4 client processes x 25 requests in flight at once; 1,000
toggles/s for 3 s; the recorder at 250, 500 and 1,000 messages/s on each of 8 topics;
and a whole crossing of corner4x3, every simulator state in the bag.

    .venv/bin/python bench/bench_load.py [--clients 4] [--requests 25] [--rate 1000] [--seconds 3]
                                         [--recorder-rates 250,500,1000] [--recorder-topics 8] [--recorder-depth 100]

test/test_load.py runs the first two at a smaller size.
"""
import argparse
import os
import sys

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', '86')

from aco_crawl.testing import load  # noqa: E402  (rclpy reads the environment above)
from aco_crawl.topics import STREAM_HISTORY  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--clients', type=int, default=4)
    parser.add_argument('--requests', type=int, default=25, help='requests per client process')
    parser.add_argument('--rate', type=float, default=1000.0, help='/clicked_point toggles per second')
    parser.add_argument('--seconds', type=float, default=3.0, help='seconds of toggling')
    parser.add_argument('--timeout', type=float, default=120.0)
    parser.add_argument('--recorder-rates', default='250,500,1000',
                        help='messages per second per topic for the recorder runs (comma-separated)')
    parser.add_argument('--recorder-topics', type=int, default=8, help='topics published at once to the recorder')
    parser.add_argument('--recorder-depth', type=int, default=STREAM_HISTORY,
                        help=f'history depth of the publishers (default {STREAM_HISTORY}, the real streams\')')
    parser.add_argument('--skip', action='append', default=[], choices=('plan', 'toggle', 'recorder', 'crossing'),
                        help='leave a part out (repeatable)')
    args = parser.parse_args(argv)
    ok = True
    if 'plan' not in args.skip:
        p = load.plan_load(args.clients, args.requests, timeout=args.timeout)
        lat = p['latency_ms']
        print(f'/plan: {p["requests"]} concurrent requests from {p["clients"]} client processes '
              f'({args.requests} each, all in flight at once) on {load.BOARD_NAME}')
        print(f'  answered {p["answered"]}, lost {p["lost"]}, bad paths {p["bad_paths"]}, planner alive '
              f'{p["planner_alive"]}, exit codes {p["exit_codes"]}' + (f', client errors {p["client_errors"]}'
                                                                       if p['client_errors'] else ''))
        print(f'  latency p50 {lat[50]:.0f} ms, p90 {lat[90]:.0f} ms, p99 {lat[99]:.0f} ms, max {lat[100]:.0f} ms; '
              f'planner time per request median {p["service_ms"]["median"]:.1f} ms')
        print(f'  first request to last answer {p["span_s"]:.2f} s, planner busy {p["busy_s"]:.2f} s: served '
              + ('in parallel' if p['parallel'] else 'one at a time (the executor runs one callback at a time), '
                                                     'not in parallel'))
        ok &= not p['lost'] and not p['bad_paths'] and p['planner_alive']
    if 'toggle' not in args.skip:
        t = load.toggle_load(args.rate, args.seconds)
        print(f'/clicked_point: {t["toggles"]} toggles at {t["rate"]:.0f}/s for {t["sent_s"]:.1f} s; '
              f'processed {t["processed"]}, grid_publisher alive {t["alive"]} (exit {t["exit_code"]})')
        print(f'  final /map consistent: {t["consistent"]} ({t["odd_cells"]} cells clicked an odd number of times, '
              f'{t["wrong_cells"]} cells wrong)')
        ok &= t['consistent'] and t['alive']
    if 'recorder' not in args.skip:
        real = ' as the real streams' if args.recorder_depth == STREAM_HISTORY else ''
        print(f'recorder: {args.recorder_topics} topics at once ({", ".join(load.RECORDER_KINDS)} in turn; reliable, '
              f'keep last {args.recorder_depth}{real}), {args.seconds:g} s per rate')
        print(f'  {"per topic":>9s} {"total":>7s} {"achieved":>8s} {"published":>9s} {"recorded":>8s} '
              f'{"missing":>7s} {"twice":>5s} exit')
        for rate in (float(r) for r in args.recorder_rates.split(',')):
            r = load.recorder_load(rate, args.seconds, args.recorder_topics, depth=args.recorder_depth)
            print(f'  {rate:7.0f}/s {rate * args.recorder_topics:5.0f}/s {r["achieved_rate"]:6.0f}/s '
                  f'{r["published"]:9d} {r["recorded"]:8d} {r["missing"]:7d} {r["duplicated"]:5d} {r["exit_code"]}')
            ok &= r['missing'] == 0 and r['duplicated'] == 0 and r['exit_code'] == 0
    if 'crossing' not in args.skip:
        c = load.crossing_counts()
        print(f'recorder in a whole crossing of {c["board"]}: {c["outcome"]}, {c["messages"]} messages in '
              f'{c["sim_s"]:.1f} simulated s ({c["rate"]:.0f} per simulated s), {c["wall_s"]:.0f} s wall')
        for topic, st in c['streams'].items():
            again = st['recorded'] - st['distinct']
            print(f'  {topic:16s} states sent {st["sent"]:5d}, in the bag {st["distinct"]:5d}, missing {st["missing"]}'
                  + (f' ({again} sent twice: lockstep sends a state again when no command answers it)'
                     if again else ''))
        print(f'  /joint_commands: states without a recorded answer {c["commands_missing"]}; exit codes '
              f'{c["exit_codes"]}')
        # Pipelined lockstep: the simulator publishes state k+1 while the gait answers k, so the last two
        # states can be unanswered when the nodes stop.
        ok &= all(st['missing'] == 0 for st in c['streams'].values()) and c['commands_missing'] <= 2
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
