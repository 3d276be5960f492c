"""Planner benchmark: ACO quality against the exact optimum, and planning speed.

Quality: on env1-3 and random 18x18 maps, 10 seeds each, the ACO's steps over the
optimum (exact Dijkstra): how many seeds hit it, best, mean, worst. Then random
128x128 maps with 25 % obstacles: per cent over the optimum. Speed: the median
planning time of 100 ants x 100 generations after warm-up on 18x18 and 128x128.
The thesis preset is run beside the defaults for comparison.

    .venv/bin/python bench/bench_planner.py            # full (a few minutes)
    .venv/bin/python bench/bench_planner.py --quick    # fewer maps, seeds and repeats
"""
import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from aco_crawl.planning import aco, exact
from aco_crawl.planning.grid import Grid, MoveRules, load_map

ROOT = Path(__file__).resolve().parents[1]

BOARDS = ROOT / 'config' / 'boards'
TARGET_18_HITS = 9          # optimum in at least 9 of 10 seeds
TARGET_128_OVER = 5.0       # per cent over the optimum
TARGET_18_MS = 20.0
TARGET_128_S = 1.0


def random_map(size: int, density: float, seed: int) -> Grid:
    """Return a random map, start top-left and goal bottom-right, with a path between them."""
    rng = np.random.default_rng(seed)
    while True:
        occ = rng.random((size, size)) < density
        occ[size - 1, 0] = occ[0, size - 1] = False
        grid = Grid(occ, start=(0, size - 1), goal=(size - 1, 0))
        if exact.reachable(grid, grid.start, grid.goal):
            return grid


def quality_18(maps, seeds, params, rules):
    rows = []
    for name, grid in maps:
        optimum = exact.optimum_steps(grid, grid.start, grid.goal, rules)
        steps = [aco.plan(grid, grid.start, grid.goal, params, rules, seed=s).steps for s in seeds]
        rows.append((name, optimum, steps))
    return rows


def print_quality_18(title, rows):
    print(f'\n{title}')
    print(f'  {"map":<10} {"optimum":>7} {"hits":>6} {"best":>5} {"mean":>6} {"worst":>6}  over optimum (mean)')
    all_ok = True
    for name, optimum, steps in rows:
        hits = sum(s == optimum for s in steps)
        mean = statistics.mean(steps)
        print(f'  {name:<10} {optimum:>7} {hits:>3}/{len(steps):<2} {min(steps):>5} {mean:>6.1f} {max(steps):>6}'
              f'  {100 * (mean - optimum) / optimum:5.1f} %')
        all_ok &= hits >= TARGET_18_HITS * len(steps) / 10
    return all_ok


def quality_128(grids, seeds, params, rules):
    print(f'\n128x128, 25 % obstacles, {len(grids)} maps x {len(seeds)} seeds ({params.preset} preset)')
    print(f'  {"map":<6} {"optimum":>7} {"ACO steps":<24} {"over (best/mean/worst)":<24} {"time s":>7}')
    overs, times = [], []
    for m, grid in enumerate(grids):
        optimum = exact.optimum_steps(grid, grid.start, grid.goal, rules)
        results = [aco.plan(grid, grid.start, grid.goal, params, rules, seed=s) for s in seeds]
        times += [r.elapsed_s for r in results]
        steps = [r.steps if r.found else None for r in results]
        over = [100.0 * (s - optimum) / optimum for s in steps if s is not None]
        overs += over if len(over) == len(steps) else [math.inf]
        summary = (f'{min(over):5.1f} / {statistics.mean(over):4.1f} / {max(over):4.1f} %' if over else 'no path')
        if over and len(over) < len(steps):
            summary += f' ({len(steps) - len(over)} without a path)'
        median_s = statistics.median(r.elapsed_s for r in results)
        print(f'  {m:<6} {optimum:>7} {str(steps):<24} {summary:<24} {median_s:7.3f}')
    finite = [o for o in overs if math.isfinite(o)]
    if finite:
        print(f'  all: mean {statistics.mean(finite):.2f} %, worst {max(overs):.2f} % over the optimum; '
              f'median time {statistics.median(times):.3f} s')
    else:
        print(f'  no run found a path; median time {statistics.median(times):.3f} s')
    return max(overs), statistics.median(times)


def median_time(grid, params, rules, repeats):
    times = [aco.plan(grid, grid.start, grid.goal, params, rules, seed=s).elapsed_s for s in range(repeats)]
    return statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer maps, seeds and repeats')
    parser.add_argument('--no-thesis', action='store_true', help='skip the thesis-preset rows')
    args = parser.parse_args(argv)

    rules = MoveRules()
    default = aco.AcoParams()
    thesis = aco.AcoParams.from_preset('thesis')
    seeds = range(10)
    n_random, n_128, seeds_128, repeats = (2, 1, range(2), 5) if args.quick else (5, 3, range(3), 21)

    t = time.perf_counter()
    aco.warm_up()
    print(f'numba: {aco.USE_NUMBA}; warm-up (compile or cache load) {time.perf_counter() - t:.2f} s')
    print(f'defaults: {default}')

    maps = [(name, load_map(BOARDS / f'{name}.txt')) for name in ('env1', 'env2', 'env3')]
    maps += [(f'random{i}', random_map(18, 0.3, 100 + i)) for i in range(n_random)]
    ok_18 = print_quality_18('18x18 quality, default preset (steps, 10 seeds)', quality_18(maps, seeds, default, rules))
    if not args.no_thesis:
        print_quality_18('18x18 quality, thesis preset (steps, 10 seeds)', quality_18(maps, seeds, thesis, rules))

    grids = [random_map(128, 0.25, 200 + i) for i in range(n_128)]
    worst_128, time_128 = quality_128(grids, seeds_128, default, rules)
    if not args.no_thesis:
        quality_128(grids[:1], range(1), thesis, rules)

    print('\nspeed: median planning time, 100 ants x 100 generations, after warm-up')
    times_18 = {name: median_time(grid, default, rules, repeats) for name, grid in maps[:3]}
    for name, value in times_18.items():
        print(f'  {name:<8} 18x18    {1000 * value:7.1f} ms   '
              f'(thesis preset {1000 * median_time(dict(maps)[name], thesis, rules, repeats):.1f} ms)')
    print(f'  random   128x128  {time_128:7.3f} s')

    print('\ntargets')
    print(f'  optimum in >= {TARGET_18_HITS}/10 seeds on every 18x18 map: {"met" if ok_18 else "NOT met"}')
    print(f'  128x128 within {TARGET_128_OVER:g} % (worst run {worst_128:.1f} %): '
          f'{"met" if worst_128 <= TARGET_128_OVER else "NOT met"}')
    slowest = max(times_18.values()) * 1000
    print(f'  18x18 <= {TARGET_18_MS:g} ms (slowest map {slowest:.1f} ms): '
          f'{"met" if slowest <= TARGET_18_MS else "NOT met"}')
    print(f'  128x128 <= {TARGET_128_S:g} s ({time_128:.3f} s): {"met" if time_128 <= TARGET_128_S else "NOT met"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
