"""Fuzz every input interface with hypothesis: 10,000 generated cases each, counting crashes and hangs.

The cases and the properties are test/test_fuzz.py's (aco_crawl.testing.fuzz's
strategies and check_* functions), with more cases: each interface returns its result or its documented
refusal, never another exception (a crash), and no case takes longer than
CASE_BOUND_S (a hang). Derandomized: the same cases every run. Prints, per
interface, the cases run, crashes, hangs, the slowest case, the time and what
the cases ended as (the share of inputs accepted and refused).

    .venv/bin/python bench/bench_fuzz.py [--cases 10000] [--only text_map,plan_node]
"""
import argparse
import reprlib
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from aco_crawl.testing import fuzz as fz


def interfaces(folder: Path, world):
    """(name, strategy, check of one drawn case) of every fuzzed interface."""
    return [
        ('text_map', fz.text_maps(), fz.check_text_map),
        ('map_file_bytes', st.tuples(st.binary(max_size=300) | fz.text_maps().map(
            lambda t: t.encode('utf-8', 'surrogatepass')), st.sampled_from(['.txt', '', '.map'])),
         lambda case: fz.check_map_file(*case, folder)),
        ('map_server_yaml_pgm', fz.map_server_files(), lambda case: fz.check_map_server(*case, folder)),
        ('scenario_data', fz.scenario_data, fz.check_scenario),
        ('scenario_file', st.text(max_size=200) | fz.scenario_data.map(yaml.safe_dump)
         | fz.alias_bombs(fz.SCENARIO_BOMBS),
         lambda text: fz.check_scenario_file(text, folder)),
        ('plan_request_checks', fz.plan_requests(), lambda case: fz.check_plan_request(*case[:6])),
        ('pose_and_quaternion', st.tuples(st.sampled_from(['start', 'goal']), st.tuples(*[fz.any_float] * 3),
                                          st.tuples(*[fz.any_float] * 4)),
         lambda case: fz.check_pose(*case) + ' / ' + fz.check_quaternion(case[2])),
        ('plan_node', fz.plan_requests(), lambda case: fz.check_node_plan(*case)),
        ('joint_command', fz.joint_commands(), lambda case: fz.check_joint_command(*case, world)),
    ]


def fuzz(strategy, check, cases: int) -> dict:
    """Run ``check`` on ``cases`` drawn cases; return counts, outcomes, times and the first crash."""
    outcomes, times, slowest = Counter(), [], [0.0, None]

    @settings(max_examples=cases, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def run(case):
        t0 = time.perf_counter()
        try:
            outcomes[check(case)] += 1
        finally:
            times.append(time.perf_counter() - t0)
            if times[-1] > slowest[0]:
                slowest[:] = [times[-1], case]

    t0 = time.perf_counter()
    crash = None
    try:
        run()
    except Exception:                   # hypothesis re-raises the (shrunk) failing case's exception
        import traceback
        crash = traceback.format_exc()[-1500:]
    return {'cases': len(times), 'crashes': int(crash is not None), 'crash': crash,
            'hangs': sum(t > fz.CASE_BOUND_S for t in times), 'slowest_ms': max(times, default=0.0) * 1e3,
            'time_s': time.perf_counter() - t0, 'outcomes': outcomes, 'slowest_case': reprlib.repr(slowest[1])}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--cases', type=int, default=10000, help='generated cases per interface')
    parser.add_argument('--only', default='', help='comma-separated interface names')
    parser.add_argument('--show-slowest', action='store_true', help="print each interface's slowest case")
    args = parser.parse_args(argv)
    from aco_crawl.planning.aco import warm_up
    from aco_crawl.sim.world import World
    warm_up()                           # numba's kernels compiled before the cases are timed, as in the node
    folder = Path(tempfile.mkdtemp(prefix='aco_crawl_bench_fuzz_'))
    world = World()
    wanted = set(filter(None, args.only.split(',')))
    total = Counter()
    print(f'{args.cases} cases per interface; a hang is a case over {fz.CASE_BOUND_S:g} s', flush=True)
    print(f'{"interface":22} {"cases":>6} {"crashes":>7} {"hangs":>5} {"slowest":>9} {"time":>7}  outcomes',
          flush=True)
    try:
        for name, strategy, check in interfaces(folder, world):
            if wanted and name not in wanted:
                continue
            r = fuzz(strategy, check, args.cases)
            shares = ', '.join(f'{k} {v}' for k, v in r['outcomes'].most_common())
            print(f'{name:22} {r["cases"]:6d} {r["crashes"]:7d} {r["hangs"]:5d} {r["slowest_ms"]:7.1f}ms '
                  f'{r["time_s"]:6.1f}s  {shares}', flush=True)
            if args.show_slowest:
                print(f'  slowest case: {r["slowest_case"]}', flush=True)
            if r['crash']:
                print(f'  crash: {r["crash"]}', flush=True)
            total.update({k: r[k] for k in ('cases', 'crashes', 'hangs', 'time_s')})
    finally:
        world.close()
        shutil.rmtree(folder, ignore_errors=True)
    print(f'{"total":22} {total["cases"]:6d} {total["crashes"]:7d} {total["hangs"]:5d} {"":9} '
          f'{total["time_s"]:6.1f}s', flush=True)
    return 1 if total['crashes'] or total['hangs'] else 0


if __name__ == '__main__':
    sys.exit(main())
