"""Benchmark of the credible crawl (issue 8): support, slip, loads, limits, torques, gaits, turning, feedback, RTF.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=41 .venv/bin/python bench/bench_crawl.py
        [--figures docs] [--quick] [--json]
    ... bench/bench_crawl.py --gaits all [--seconds 40] [--in-process] [--switches]


The default trot crawls 60 s over DDS (the real simulator and cpg_gait nodes,
lockstep, as fast as possible; the figures are the simulator's ground truth from
/diagnostics). Every other trial runs the same cores in one process at the
nodes' rates (``aco_crawl.analysis.trial``), deterministic, two at a time. Each
target is printed with its figure and whether it is met; ``--figures DIR``
also writes the footfall diagrams of the trot and the walk and a side-view GIF.

``--gaits`` measures only the gaits named (``all``: walk, trot, pace, bound)
against issue 19's targets (``analysis.crawl_metrics.GAIT_TARGETS``), each
``--seconds`` over DDS (``--in-process``: the in-process trial), one after the
other; ``--switches`` adds a run-time switch between every ordered pair of gaits
(in process), judged by no fall.
"""
import argparse
import json
import math
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

#: Effective friction (PyBullet multiplies the robot's and the floor's coefficients).
FRICTIONS = (0.4, 0.64, 1.0)
GAITS = ('walk', 'trot', 'pace', 'bound')
RUNS = 5                                   # runs per condition of the feedback comparison
PUSH_N = 60.0
#: /cmd_vel angular.z (rad/s) of the turn-rate table (how the command maps, for the steering's tuning).
TURN_COMMANDS = (0.15, 0.3, 0.5)


def trial(spec: dict) -> dict:
    """Run one trial described by a plain dict (picklable for the process pool)."""
    from aco_crawl.locomotion.cpg import GaitParams, LoadFeedback
    from aco_crawl.analysis.trial import Trial, run_trial, turn_circle_m
    if spec.get('kind') == 'turn90':
        seconds, radius = turn_circle_m(seconds=spec['seconds'], forward=spec['forward'])
        return {'name': spec['name'], 'done_s': seconds, 'radius_m': round(radius, 3)}
    params = GaitParams(**spec.get('gait', {}))
    t = Trial(seconds=spec['seconds'], forward=spec.get('forward', 0.1), turn=spec.get('turn', 0.0), gait=params,
              feedback=LoadFeedback(enabled=spec.get('feedback', True)), world=spec.get('world', {}),
              push_n=spec.get('push_n'), push_at_s=spec.get('push_at_s', 8.0),
              gait_switch=spec.get('switch'), frames_every_s=spec.get('frames_every_s', 0.0),
              pipeline=spec.get('pipeline', False))
    result = run_trial(t)
    result['name'] = spec['name']
    frames = result.pop('frames')
    if spec.get('gif'):
        from aco_crawl.sim.world import save_gif
        save_gif(frames, spec['gif'], fps=1.0 / spec['frames_every_s'] / 2.0)   # half speed: a slow crawl
    if spec.get('footfall'):
        from aco_crawl.analysis.footfall_plot import plot_footfall
        timeline = [(t, down) for t, down in result['timeline'] if t <= result['timeline'][0][0] + 12.0]
        plot_footfall(timeline, spec['footfall'], spec.get('title', spec['name']))
    from aco_crawl.analysis.crawl_metrics import pair_synchrony, support_pattern
    timeline = result.pop('timeline')
    result['support_pattern'] = support_pattern(timeline)
    # one gait's synchrony needs a timeline of that gait alone (a switch run's params end in the new gait)
    result['pair_synchrony'] = None if spec.get('switch') else pair_synchrony(timeline, params.gait)
    return result


def specs(quick: bool, figures: str) -> list:
    """Every core trial of the benchmark."""
    long_s, mid_s = (20.0, 15.0) if quick else (60.0, 30.0)
    runs = 2 if quick else RUNS
    out = []
    for mu in FRICTIONS:
        out.append({'name': f'friction {mu}', 'seconds': mid_s, 'world': {'friction': round(math.sqrt(mu), 4)}})
    out.append({'name': 'half step', 'seconds': mid_s, 'world': {'time_step': 1.0 / 480.0}})
    out.append({'name': 'turn crawling', 'seconds': mid_s, 'forward': 0.1, 'turn': 0.5})
    out.append({'name': 'turn right crawling', 'seconds': mid_s, 'forward': 0.1, 'turn': -0.5})
    out.append({'name': 'turn in place', 'seconds': mid_s, 'forward': 0.0, 'turn': 0.5})
    out.append({'name': 'turn right in place', 'seconds': mid_s, 'forward': 0.0, 'turn': -0.5})
    for turn in TURN_COMMANDS:
        if turn != 0.5:
            out.append({'name': f'turn {turn} crawling', 'seconds': mid_s, 'forward': 0.1, 'turn': turn})
            out.append({'name': f'turn {turn} in place', 'seconds': mid_s, 'forward': 0.0, 'turn': turn})
    out.append({'name': 'turn 90 crawling', 'kind': 'turn90', 'seconds': 40.0, 'forward': 0.1})
    for gait in GAITS:
        spec = {'name': f'gait {gait}', 'seconds': long_s, 'gait': {'gait': gait}}
        if figures and gait in ('trot', 'walk'):
            spec['footfall'] = os.path.join(figures, f'footfall_{gait}.png')
            spec['title'] = f'{gait}: hands and knees on the ground (simulator ground truth)'
        out.append(spec)
    out.append({'name': 'switch trot->walk', 'seconds': mid_s + 10.0, 'switch': (mid_s / 2.0, 'walk')})
    for fb in (False, True):
        tag = 'on' if fb else 'off'
        out.append({'name': f'flat feedback {tag}', 'seconds': mid_s, 'feedback': fb})
        for k in range(runs):
            out.append({'name': f'rough feedback {tag} #{k}', 'seconds': mid_s, 'feedback': fb,
                        'world': {'rough_floor_m': 0.02, 'floor_seed': k}})
            side = 1.0 if k % 2 == 0 else -1.0
            out.append({'name': f'push feedback {tag} #{k}', 'seconds': 20.0, 'feedback': fb,
                        'push_n': (0.0, side * PUSH_N, 0.0), 'push_at_s': 6.0 + 1.3 * k})
    if figures:
        out.append({'name': 'gif', 'seconds': 16.0, 'frames_every_s': 0.125,
                    'gif': os.path.join(figures, 'crawl.gif')})
    return out


#: Runs over DDS whose real-time factors are taken: one 60 s run on this 2-core machine moved between
#: 3.2 and 5.3x with nothing changed, as the machine's own speed did (a physics step took 0.40 ms, and
#: 0.84 ms half an hour later).
DDS_RUNS = 3


def dds_runs(seconds: float, runs: int) -> dict:
    """Crawl the default trot over DDS ``runs`` times: the real nodes, the simulator's ground truth.

    Returns the first run's summary, with every run's real-time factor and that of
    its bare physics (``physics_real_time_factor``: pybullet.stepSimulation alone,
    timed by the simulator node in the same run), and the median of their ratios.
    """
    from aco_crawl.orchestrate import CrawlRun
    summaries = []
    for _ in range(runs):
        with CrawlRun() as crawl:
            summaries.append(crawl.run(seconds, 0.1, 0.0))
    dds = dict(summaries[0])
    dds['real_time_factor_runs'] = [r['real_time_factor'] for r in summaries]
    dds['physics_real_time_factor_runs'] = [r['physics_real_time_factor'] for r in summaries]
    dds['share_of_physics_median'] = round(statistics.median(
        r['real_time_factor'] / r['physics_real_time_factor'] for r in summaries), 3)
    return dds


def verdicts(dds: dict, core: dict) -> list:
    """(target, figure, met) for every target of the issue."""
    out = []

    def check(target, figure, met):
        out.append((target, figure, bool(met)))

    slip = dds['stance_slip_median_mps']
    check('trot 60 s: no fall', {'fell': dds['fell']}, not dds['fell'])
    check('>= 2 limbs down >= 95 %', dds['two_plus_down_share'], dds['two_plus_down_share'] >= 0.95)
    check('diagonal pair down >= 70 %', dds['diagonal_pair_share'], dds['diagonal_pair_share'] >= 0.70)
    check('stance slip median < 0.03 m/s at each hand and knee', slip, max(slip.values()) < 0.03)
    check('feet on the ground < 5 %', dds['feet_down_share'], dds['feet_down_share'] < 0.05)
    check('p95 total normal force <= 2 body weights', dds['normal_force_p95_bw'], dds['normal_force_p95_bw'] <= 2.0)
    check('0 % clipped commands', dds['clipped_share'], dds['clipped_share'] == 0.0)
    check('every joint < 10 % at its torque cap', dds['torque_cap_worst'], dds['torque_cap_worst']['share'] < 0.10)
    check('stride 0.3-0.8 Hz', dds['stride_hz'], 0.3 <= dds['stride_hz'] <= 0.8)
    check('speed >= 0.08 m/s', dds['speed_mps'], dds['speed_mps'] >= 0.08)
    drift = abs(dds['lateral_m']) / max(dds['distance_m'], 1e-9)
    check('drift < 5 % of the distance', round(drift, 4), drift < 0.05)
    rates = dds['real_time_factor_runs']
    check(f'real-time factor over DDS >= 4 (median of {len(rates)} runs)',
          {'rtf': rates, 'bare_physics_rtf': dds['physics_real_time_factor_runs'],
           'share_of_bare_physics': dds['share_of_physics_median']},
          statistics.median(rates) >= 4.0)
    base = core['friction 0.64']['speed_mps']
    for mu in FRICTIONS:
        r = core[f'friction {mu}']
        check(f'friction {mu}: speed within 30 % of {base}, no fall', r['speed_mps'],
              not r['fell'] and abs(r['speed_mps'] - base) <= 0.3 * abs(base))
    half = core['half step']['speed_mps']
    check('half step: speed change < 20 %', half, abs(half - base) < 0.2 * abs(base))
    for name in ('turn crawling', 'turn right crawling', 'turn in place', 'turn right in place'):
        r = core[name]
        ok = (abs(r['yaw_rate_dps']) >= 6.0 and not r['fell'] and r['two_plus_down_share'] >= 0.95
              and r['stance_slip_median_max_mps'] < 0.03 and r['clipped_share'] == 0.0
              and r['torque_cap_worst']['share'] < 0.10)
        check(f'{name}: >= 6 deg/s, no fall, support, slip, clipping and torque caps met',
              {k: r[k] for k in ('yaw_rate_dps', 'two_plus_down_share', 'stance_slip_median_mps',
                                 'clipped_share', 'torque_cap_worst')}, ok)
    t90 = core['turn 90 crawling']
    check('90 deg turn within a 0.5 m circle', t90, t90['done_s'] is not None and t90['radius_m'] <= 0.5)
    for gait in GAITS:
        r = core[f'gait {gait}']
        check(f'{gait}: no fall, >= 2 down >= 90 %, 0 % clipped',
              {k: r[k] for k in ('fell', 'two_plus_down_share', 'clipped_share', 'speed_mps')},
              not r['fell'] and r['two_plus_down_share'] >= 0.9 and r['clipped_share'] == 0.0)
    check('gait switch trot->walk at run time: no fall', {'fell': core['switch trot->walk']['fell']},
          not core['switch trot->walk']['fell'])
    off, on = core['flat feedback off'], core['flat feedback on']
    check('feedback on costs <= 20 % of the speed (flat)', (on['speed_mps'], off['speed_mps']),
          on['speed_mps'] >= 0.8 * off['speed_mps'])
    for kind in ('rough', 'push'):
        falls = {tag: sum(r['fell'] for n, r in core.items() if n.startswith(f'{kind} feedback {tag}'))
                 for tag in ('off', 'on')}
        check(f'{kind}: feedback on falls no more often than off', falls, falls['on'] <= falls['off'])
    return out


def turn_rates(core: dict) -> dict:
    """Yaw rate (deg/s) and the worst limb's stance slip (m/s) at each turn command, in place and crawling."""
    table = {}
    for turn in TURN_COMMANDS:
        for where, name in (('in place', 'turn in place'), ('crawling', 'turn crawling')):
            r = core[name if turn == 0.5 else f'turn {turn} {where}']
            table[f'{turn} rad/s {where}'] = {'yaw_rate_dps': r['yaw_rate_dps'], 'speed_mps': r['speed_mps'],
                                              'slip_max_mps': r['stance_slip_median_max_mps']}
    return table


def feedback_table(core: dict) -> dict:
    """Falls, mean speed and stance/swing durations of each feedback condition."""
    table = {}
    for kind in ('flat', 'rough', 'push'):
        for tag in ('off', 'on'):
            rs = [r for n, r in core.items() if n.startswith(f'{kind} feedback {tag}')]
            table[f'{kind} {tag}'] = {
                'runs': len(rs), 'falls': sum(r['fell'] for r in rs),
                'speed_mps': round(sum(r['speed_mps'] for r in rs) / len(rs), 3),
                'stance_s': round(sum(r['cpg_stance_s'] for r in rs) / len(rs), 3),
                'swing_s': round(sum(r['cpg_swing_s'] for r in rs) / len(rs), 3)}
    return table


def gait_runs(gaits: list, seconds: float, in_process: bool, pipeline: bool = False) -> dict:
    """Crawl each gait ``seconds`` over DDS or in process (pipelined as the nodes, if asked); return the summaries."""
    out = {}
    for gait in gaits:
        if in_process:
            out[gait] = trial({'name': gait, 'seconds': seconds, 'gait': {'gait': gait}, 'pipeline': pipeline})
        else:
            from aco_crawl.orchestrate import CrawlRun
            with CrawlRun(gait_params={'gait': gait}) as crawl:
                out[gait] = crawl.run(seconds, 0.1, 0.0)
    return out


def switch_runs(gaits: list, seconds: float = 20.0) -> dict:
    """Switch between every ordered pair of gaits at run time (in process), at half of ``seconds``."""
    out = {}
    for a in gaits:
        for b in gaits:
            if a != b:
                out[f'{a}->{b}'] = trial({'name': f'{a}->{b}', 'seconds': seconds, 'gait': {'gait': a},
                                          'switch': (seconds / 2.0, b)})
    return out


def gait_main(args, t0: float) -> int:
    """Run the ``--gaits`` benchmark: issue 19's targets for each gait, and the run-time switches."""
    from aco_crawl.analysis.crawl_metrics import gait_verdicts
    gaits = list(GAITS) if args.gaits == 'all' else args.gaits.split(',')
    bad = [g for g in gaits if g not in GAITS]
    if bad:
        print(f'bench_crawl: unknown gait {bad[0]!r}: one of {", ".join(GAITS)}', file=sys.stderr)
        return 2
    where = ('in process' + (', pipelined' if args.pipeline else '')) if args.in_process else 'over DDS'
    runs = gait_runs(gaits, args.seconds, args.in_process, args.pipeline)
    rows = []
    for gait, r in runs.items():
        slip = r.get('stance_slip_median_mps', {})
        print(f'[{time.monotonic() - t0:5.0f} s] {gait} {args.seconds:.0f} s {where}: '
              f'{r["speed_mps"]} m/s, lateral {r["lateral_m"]} m of {r["distance_m"]} m, '
              f'limbs down 0-4 {r.get("limbs_down_share")}, slip median {slip}, '
              f'> 2 cm/s {r.get("slip_over_2cm_share")}, stride {r.get("stride_hz")} Hz, '
              f'duty {r.get("duty_factor")}, CoT {r.get("cost_of_transport")}, '
              f'worst cap {r.get("torque_cap_worst")}'
              + (f', support {r["support_pattern"]}' if 'support_pattern' in r else '')
              + (f', pair synchrony {r["pair_synchrony"]}' if r.get('pair_synchrony') is not None else ''),
              flush=True)
        rows += gait_verdicts(r, gait)
    if args.switches:
        for name, r in switch_runs(gaits).items():
            rows.append((f'switch {name} at run time: no fall', {'fell': r['fell'], 'speed_mps': r['speed_mps']},
                         not r['fell']))
    for target, figure, met in rows:
        print(f'{"MET " if met else "MISS"}  {target}: {figure}')
    print(f'\n{sum(m for _, _, m in rows)}/{len(rows)} targets met; {time.monotonic() - t0:.0f} s')
    if args.json:
        print(json.dumps({'gaits': runs, 'targets': [{'target': t, 'figure': f, 'met': m} for t, f, m in rows]},
                         default=str))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--figures', default='', help='write footfall_trot.png, footfall_walk.png, crawl.gif here')
    parser.add_argument('--quick', action='store_true', help='shorter trials (a smoke run, not the figures)')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--json', action='store_true', help='print the whole result as JSON at the end')
    parser.add_argument('--gaits', default='',
                        help='only these gaits (comma-separated, or all) against issue 19\'s targets')
    parser.add_argument('--seconds', type=float, default=40.0, help='simulated s of each --gaits run')
    parser.add_argument('--in-process', action='store_true', help='--gaits in the in-process trial, not over DDS')
    parser.add_argument('--pipeline', action='store_true',
                        help='--in-process: step each state with the answer to the one before, as the nodes do')
    parser.add_argument('--switches', action='store_true', help='--gaits: also switch every ordered pair at run time')
    args = parser.parse_args()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', '41')
    if args.figures:
        os.makedirs(args.figures, exist_ok=True)
    t0 = time.monotonic()
    if args.gaits:
        return gait_main(args, t0)
    dds = dds_runs(20.0 if args.quick else 60.0, 1 if args.quick else DDS_RUNS)
    print(f'[{time.monotonic() - t0:5.0f} s] DDS trot: speed {dds["speed_mps"]} m/s, '
          f'RTF {dds["real_time_factor_runs"]} (bare physics {dds["physics_real_time_factor_runs"]})', flush=True)
    core = {}
    todo = specs(args.quick, args.figures)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for result in pool.map(trial, todo):
            core[result['name']] = result
            print(f'[{time.monotonic() - t0:5.0f} s] {len(core)}/{len(todo)} {result["name"]}', flush=True)
    rows = verdicts(dds, core)
    rates = turn_rates(core)
    print('\nturn command -> yaw rate (not targets: how /cmd_vel angular.z maps)')
    for name, row in rates.items():
        print(f'  {name:22s} {row}')
    for target, figure, met in rows:
        print(f'{"MET " if met else "MISS"}  {target}: {figure}')
    print(f'\n{sum(m for _, _, m in rows)}/{len(rows)} targets met; {time.monotonic() - t0:.0f} s')
    table = feedback_table(core)
    for name, row in table.items():
        print(f'  feedback {name:9s} {row}')
    if args.json:
        print(json.dumps({'dds': dds, 'core': core, 'feedback': table, 'turn_rates': rates,
                          'targets': [{'target': t, 'figure': f, 'met': m} for t, f, m in rows]}, default=str))
    return 0


if __name__ == '__main__':
    sys.exit(main())
