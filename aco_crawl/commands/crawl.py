"""Crawl the iCub for a while under a constant /cmd_vel and report speed, turn rate, stability and ground truth.

Starts the `cpg_gait` and `simulator` nodes as separate processes (lockstep,
as fast as possible; real time with --gui; aco_crawl.orchestrate.CrawlRun,
node logs in a temporary folder), publishes a constant /cmd_vel (linear.x in
m/s: 0.1, the gait's speed_full, is the full crawl of about 0.09 m/s), runs
the given simulated seconds and prints, from the odometry, distance_m,
speed_mps (mean forward speed after start-up), yaw_rate_dps, max_roll_deg,
max_pitch_deg, fell, sim_s, wall_s and real_time_factor (plus lateral_m, the
drift across the start heading, and collisions); and from the simulator's
ground truth on /diagnostics (measured every physics step over the whole run):
limbs_down_share (shares of time with 0..4 limbs down), two_plus_down_share,
diagonal_pair_share, stance_slip_median_mps (per limb, m/s) and
stance_slip_median_max_mps, slip_over_2cm_share, normal_force_p95_bw (floor
load in body weights), torque_cap_worst (the joint most often at its torque
cap and that share), clipped_share (joint targets clipped to the limits),
stride_hz, duty_factor, power_w, cost_of_transport, feet_down_share and
ground_truth_s (the simulated seconds it covers); and physics_real_time_factor,
the real-time factor of pybullet.stepSimulation alone in the same run: how fast
the machine is at the moment, against which real_time_factor is judged; and
state_budget_ms, where the simulator's thread spent a state (ms: physics,
ground_truth, world_other, commands, publishing, rest, and cpu in all). Exit
status 0 unless the run failed or the robot fell.

The nodes run on a private ROS domain (30..89 from the process id, discovery
on loopback) unless ``--domain N`` says which: a simulator already running on
the shell's ROS_DOMAIN_ID is never driven by mistake. The domain is said on
stderr. ``--gui`` without a display is bad input (exit 2).
"""
import json
import math
import os
import sys

from aco_crawl.locomotion.cpg import GAITS


def add_arguments(parser) -> None:
    parser.add_argument('--seconds', type=float, default=10.0, metavar='S', help='simulated seconds (default 10)')
    parser.add_argument('--forward', type=float, default=0.1, metavar='F',
                        help='/cmd_vel linear.x in m/s (default 0.1, the full crawl: the gait\'s speed_full)')
    parser.add_argument('--turn', type=float, default=0.0, metavar='T',
                        help='/cmd_vel angular.z in rad/s, > 0 turns left (default 0)')
    parser.add_argument('--gait', choices=tuple(GAITS), default=None,
                        help='coupling of the CPG network (default: the cpg_gait parameter, trot)')
    parser.add_argument('--gui', action='store_true', help="open PyBullet's viewer and run in real time")
    parser.add_argument('--domain', type=int, default=None, metavar='N',
                        help='ROS domain of the nodes (default: a private one, 30..89 from the process id)')
    parser.add_argument('--json', action='store_true', help='print one JSON object only')


def _check(args) -> None:
    from aco_crawl.commands import InputError
    for name in ('seconds', 'forward', 'turn'):
        if not math.isfinite(getattr(args, name)):
            raise InputError(f'--{name} must be a finite number')
    if not 0.5 <= args.seconds <= 3600.0:
        raise InputError('--seconds must be between 0.5 and 3600')
    if abs(args.forward) > 5.0 or abs(args.turn) > 10.0:
        raise InputError('--forward must be within ±5 m/s and --turn within ±10 rad/s')
    if args.domain is not None and not 0 <= args.domain <= 232:
        raise InputError('--domain must be a ROS domain id between 0 and 232')
    if args.gui and not (os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')):
        raise InputError('--gui needs a display (DISPLAY is not set); run without --gui')


def run(args) -> int:
    from aco_crawl.orchestrate import CrawlRun, RunFailed
    from aco_crawl.environment import default_domain_id
    _check(args)
    extra = {'gait': args.gait} if args.gait else {}
    domain = args.domain if args.domain is not None else default_domain_id()
    print(f'aco-crawl crawl: ROS domain {domain} '
          f'({"--domain" if args.domain is not None else "private; --domain N to choose"})', file=sys.stderr)
    try:
        with CrawlRun(gui=args.gui, gait_params=extra, domain_id=domain) as crawl:
            result = crawl.run(args.seconds, args.forward, args.turn)
    except RunFailed as error:
        print(f'aco-crawl crawl: error: {error}', file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f'{key:26s} {_text(value)}')
    return 1 if result['fell'] else 0


def _text(value) -> str:
    """Return a summary value for the text output: a dict as key=value pairs, a list space-separated."""
    if isinstance(value, dict):
        return ' '.join(f'{k}={_text(v)}' for k, v in value.items())
    if isinstance(value, list):
        return ' '.join(_text(v) for v in value)
    return str(value)
