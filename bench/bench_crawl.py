"""Benchmark of the crawl (issue 3 targets): straight speed, drift and falls, turn rate, DDS real-time factor, load feedback.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=41 .venv/bin/python bench/bench_crawl.py [--gif docs/crawl.gif]

Straight and turning runs use the two real node processes over DDS
(aco_crawl.orchestrate.CrawlRun: lockstep, as fast as possible); the
load-feedback comparison runs the same cores in one process (sim.world and
locomotion.cpg), deterministic, with the feedback off and on.
"""
import argparse
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

TARGETS = {'speed_mps': 0.25, 'drift': 0.05, 'yaw_rate_dps': 15.0, 'real_time_factor': 3.0}


def dds_runs(straight_s: float, turn_s: float) -> dict:
    from aco_crawl.orchestrate import CrawlRun
    with CrawlRun() as crawl:
        straight = crawl.run(straight_s, 0.5, 0.0)
    with CrawlRun() as crawl:
        turning = crawl.run(turn_s, 0.0, 0.35)
    return {'straight': straight, 'turning': turning}


def core_run(seconds: float, feedback: bool, frames=None, fps: float = 8.0) -> dict:
    """World + CrawlGait in one process at the simulator node's rates; optional frames for a GIF."""
    from aco_crawl.locomotion import icub
    from aco_crawl.locomotion.cpg import CrawlGait, LoadFeedback
    from aco_crawl.sim.world import World
    with World() as world:
        gait = CrawlGait(feedback=LoadFeedback(enabled=feedback))
        world.reset_robot()
        world.settle(0.5)
        gait.set_command(0.5, 0.0)
        start = world.trunk()
        per_tick = 6                                   # 240 Hz physics, 40 Hz control (the nodes' rates)
        dt = world.time_step * per_tick
        fell, next_frame = False, 0.0
        for tick in range(int(seconds / dt)):
            trunk = world.trunk()
            gait.set_heading(trunk.heading)
            world.set_targets(gait.step(dt, [world.loads[n] for n in icub.LIMB_LOAD]))
            for _ in range(per_tick):
                world.step()
            fell = fell or world.fallen()
            if frames is not None and tick * dt >= next_frame:
                next_frame += 1.0 / fps
                frames.append(world.render(240, 180, distance=1.4, yaw=60.0, pitch=-25.0))
        end = world.trunk()
        h = start.heading
        dx, dy = end.position[0] - start.position[0], end.position[1] - start.position[1]
        timing = gait.timer.summary()
        return {'feedback': feedback, 'forward_m': round(dx * math.cos(h) + dy * math.sin(h), 3),
                'speed_mps': round((dx * math.cos(h) + dy * math.sin(h)) / seconds, 3), 'fell': fell,
                'stance_s': round(timing['stance_s'], 3), 'swing_s': round(timing['swing_s'], 3),
                'duty_factor': round(timing['duty_factor'], 3), 'phases': timing['stance_n']}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--straight', type=float, default=60.0, help='simulated s of the straight run')
    parser.add_argument('--turn', type=float, default=20.0, help='simulated s of the turning run')
    parser.add_argument('--feedback', type=float, default=20.0, help='simulated s of each feedback run')
    parser.add_argument('--gif', default=None, help='also render a short crawl to this GIF')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', '41')
    t0 = time.monotonic()
    out = dds_runs(args.straight, args.turn)
    out['feedback_off'] = core_run(args.feedback, False)
    out['feedback_on'] = core_run(args.feedback, True)
    s, t = out['straight'], out['turning']
    drift = abs(s['lateral_m']) / max(s['distance_m'], 1e-9)
    off, on = out['feedback_off'], out['feedback_on']
    checks = {
        f'straight speed >= {TARGETS["speed_mps"]} m/s': s['speed_mps'] >= TARGETS['speed_mps'],
        f'no fall in {args.straight:.0f} s': not s['fell'],
        f'lateral drift <= {TARGETS["drift"]:.0%}': drift <= TARGETS['drift'],
        f'turn rate >= {TARGETS["yaw_rate_dps"]} deg/s, no fall': abs(t['yaw_rate_dps']) >= TARGETS['yaw_rate_dps']
        and not t['fell'],
        f'real-time factor >= {TARGETS["real_time_factor"]} (2 nodes, DDS)':
            s['real_time_factor'] >= TARGETS['real_time_factor'],
        'load feedback changes stance/swing timing': abs(on['stance_s'] - off['stance_s']) > 0.02
        or abs(on['swing_s'] - off['swing_s']) > 0.02,
    }
    out['drift'] = round(drift, 3)
    out['checks'] = checks
    if args.gif:
        frames = []
        core_run(6.0, False, frames=frames)
        from aco_crawl.sim.world import save_gif
        save_gif(frames, args.gif, fps=8.0)
        out['gif'] = {'path': args.gif, 'frames': len(frames), 'bytes': os.path.getsize(args.gif)}
    out['bench_wall_s'] = round(time.monotonic() - t0, 1)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f'straight {args.straight:.0f} s : speed {s["speed_mps"]} m/s, distance {s["distance_m"]} m, '
          f'lateral {s["lateral_m"]} m (drift {drift:.1%}), max roll {s["max_roll_deg"]} deg, '
          f'max pitch {s["max_pitch_deg"]} deg, fell {s["fell"]}, RTF {s["real_time_factor"]}')
    print(f'turning  {args.turn:.0f} s : yaw rate {t["yaw_rate_dps"]} deg/s, speed {t["speed_mps"]} m/s, '
          f'max roll {t["max_roll_deg"]} deg, fell {t["fell"]}, RTF {t["real_time_factor"]}')
    for run in (off, on):
        print(f'feedback {"on " if run["feedback"] else "off"}     : stance {run["stance_s"]} s, '
              f'swing {run["swing_s"]} s, duty {run["duty_factor"]}, speed {run["speed_mps"]} m/s, '
              f'fell {run["fell"]}')
    if args.gif:
        print(f'gif      : {out["gif"]}')
    for name, ok in checks.items():
        print(f'  [{"met" if ok else "NOT met"}] {name}')
    print(f'bench took {out["bench_wall_s"]} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
