"""Repeatable crossings on board8: two runs with one seed, the same? And what repeatable mode costs.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=47 .venv/bin/python bench/bench_repeatable.py
        [--board board8] [--scenario board8_drop] [--seed 0] [--json]

For the board from S to G and for the scenario (a dynamic obstacle), one after the
other (never two simulations at once): two crossings in repeatable mode with one
seed, compared figure for figure and /odom state for state
(aco_crawl.testing.repeat), and one in the default mode, whose wall time the
repeatable runs' is divided by (ratios of one run: this machine's speed moves).
"""
import argparse
import json
import os
import sys
import tempfile
from pathlib import Path


def case(board: str, scenario, seed: int, folder: Path) -> dict:
    from aco_crawl.testing.repeat import crossing, differences
    runs = [crossing(folder / f'repeatable_{i}', board, scenario, seed) for i in range(2)]
    default, _ = crossing(folder / 'default', board, scenario, seed, repeatable=False)
    (a, track), (b, _) = runs
    return {'board': board, 'scenario': scenario, 'seed': seed, 'outcome': a['outcome'], 'sim_s': a['sim_s'],
            'states': len(track), 'differences': differences(*runs),
            'wall_s': [a['wall_s'], b['wall_s']], 'default_wall_s': default['wall_s'],
            'default_outcome': default['outcome'], 'default_sim_s': default['sim_s'],
            'wall_over_default': round((a['wall_s'] + b['wall_s']) / 2 / default['wall_s'], 2),
            'wall_per_sim_s_over_default': round((a['wall_s'] + b['wall_s']) / 2 / a['sim_s']
                                                 / (default['wall_s'] / default['sim_s']), 2)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--board', default='board8', help='board name or file (default board8)')
    parser.add_argument('--scenario', default='board8_drop', help="scenario name or file ('' for none; "
                        'default board8_drop: a box dropped onto the path at 25 s)')
    parser.add_argument('--seed', type=int, default=0, help='the seed of every run (default 0)')
    parser.add_argument('--json', action='store_true', help='print the figures as one JSON object at the end')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    results = []
    with tempfile.TemporaryDirectory(prefix='bench_repeatable_') as folder:
        for scenario in [None] + ([args.scenario] if args.scenario else []):
            name = f'{args.board}' + (f' + {scenario}' if scenario else '')
            r = case(args.board, scenario, args.seed, Path(folder) / (scenario or 'board'))
            results.append(r)
            same = 'the same' if not r['differences'] else 'DIFFERENT: ' + '; '.join(r['differences'])
            print(f'{name}: {r["outcome"]} in {r["sim_s"]:.2f} simulated s, {r["states"]} /odom states, '
                  f'2 repeatable runs {same}; wall {r["wall_s"][0]:.1f} / {r["wall_s"][1]:.1f} s against '
                  f'{r["default_wall_s"]:.1f} s by default ({r["default_outcome"]} in {r["default_sim_s"]:.1f} '
                  f'simulated s): {r["wall_over_default"]:.2f}x, per simulated s '
                  f'{r["wall_per_sim_s_over_default"]:.2f}x', flush=True)
    if args.json:
        print(json.dumps({'cases': results}))
    return 0 if all(not r['differences'] for r in results) else 1


if __name__ == '__main__':
    sys.exit(main())
