"""Crawl the iCub for a while under a constant /cmd_vel and report speed, turn rate and stability.

Starts the `cpg_gait` and `simulator` nodes as separate processes (lockstep,
as fast as possible; real time with --gui), publishes a constant /cmd_vel,
runs the given simulated seconds and prints distance_m, speed_mps (mean
forward speed after start-up), yaw_rate_dps, max_roll_deg, max_pitch_deg,
fell, sim_s, wall_s and real_time_factor (plus lateral_m, the drift across
the start heading, and collisions). Exit status 0 unless the run failed or
the robot fell.
"""
import json
import math
import sys

GAITS = ('walk', 'trot', 'pace', 'bound')
#: Simulated seconds left out of the mean speed and turn rate (the gait's start-up).
STARTUP_S = 3.0


class RunFailed(Exception):
    """A node died or the run did not finish in time; the message is one line."""


class CrawlRun:
    """The two node processes and a small driver node: ``with CrawlRun() as c: c.run(10, 0.3, 0)``."""

    def __init__(self, gui: bool = False, lockstep: bool = True, real_time_factor: float = None,
                 gait_params: dict = None, sim_params: dict = None, domain_id: int = None):
        from aco_crawl.paths import config_dir
        from aco_crawl.process import NodeProcess, ros_env
        self.env = ros_env(domain_id)
        params_file = config_dir() / 'params.yaml'
        params_file = str(params_file) if params_file.is_file() else None
        rtf = real_time_factor if real_time_factor is not None else (1.0 if gui else 0.0)
        # An empty floor: the quick check measures the gait, not the board's walls.
        # The gait and this driver both see the first state: runs are repeatable.
        sim = {'gui': gui, 'lockstep': lockstep, 'real_time_factor': float(rtf), 'lockstep_timeout': 0.0,
               'default_board': 'none', 'wait_for_subscribers': 2}
        sim.update(sim_params or {})
        self.gait = NodeProcess('cpg_gait', gait_params or {}, params_file=params_file, env=self.env)
        self.sim = NodeProcess('simulator', sim, params_file=params_file, env=self.env)
        self.node = None

    def __enter__(self) -> 'CrawlRun':
        import os
        import rclpy
        os.environ.update(self.env)       # this process talks on the nodes' domain, on loopback
        rclpy.init()
        self.node = rclpy.create_node('crawl_driver')
        return self

    def __exit__(self, *exc) -> None:
        import rclpy
        self.sim.stop()
        self.gait.stop()
        if self.node is not None:
            self.node.destroy_node()
        rclpy.try_shutdown()

    def _failed(self, what: str) -> RunFailed:
        for proc in (self.gait, self.sim):
            if proc.proc is not None and not proc.alive:
                lines = [ln for ln in proc.stderr_text().splitlines() if ln.strip()]
                return RunFailed(f'{what}: {proc.name} exited ({proc.proc.returncode})'
                                 + (f': {lines[-1]}' if lines else ''))
        return RunFailed(what)

    def run(self, seconds: float, forward: float, turn: float, timeout: float = None) -> dict:
        """Crawl ``seconds`` simulated seconds under a constant /cmd_vel; return the summary."""
        import time
        import rclpy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from std_msgs.msg import UInt32
        from aco_crawl.ros_common import LATCHED_QOS, STREAM_QOS
        node = self.node
        samples = []
        collisions = [0]
        def on_odom(msg):
            sample = _sample(msg)
            if not samples or sample['t'] > samples[-1]['t']:     # the first state may come twice
                samples.append(sample)
        node.create_subscription(Odometry, '/odom', on_odom, STREAM_QOS)
        node.create_subscription(UInt32, '/collision_count', lambda m: collisions.__setitem__(0, m.data),
                                 LATCHED_QOS)
        pub = node.create_publisher(Twist, '/cmd_vel', STREAM_QOS)
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = float(forward), float(turn)
        # The gait first, with the command in hand, then the simulator: the crawl starts at t = 0.
        self.gait.start()
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0:
            if not self.gait.alive or time.monotonic() > deadline:
                raise self._failed('cpg_gait did not subscribe to /cmd_vel')
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(5):
            pub.publish(cmd)
            rclpy.spin_once(node, timeout_sec=0.05)
        self.sim.start()
        timeout = timeout if timeout is not None else 60.0 + 3.0 * seconds
        deadline = time.monotonic() + timeout
        wall0 = None
        last_cmd = 0.0
        while not samples or samples[-1]['t'] - samples[0]['t'] < seconds:
            if not (self.sim.alive and self.gait.alive):
                raise self._failed('a node stopped')
            if time.monotonic() > deadline:
                raise self._failed(f'the run did not reach {seconds} simulated s in {timeout:.0f} s')
            rclpy.spin_once(node, timeout_sec=0.05)
            if wall0 is None and samples:
                wall0 = time.monotonic()
            if time.monotonic() - last_cmd > 0.5:
                pub.publish(cmd)
                last_cmd = time.monotonic()
        wall = time.monotonic() - wall0
        return summarise(samples, wall, collisions[0])


def _sample(msg) -> dict:
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    roll = math.atan2(2 * (q.w * q.x + q.y * q.z), 1 - 2 * (q.x * q.x + q.y * q.y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (q.w * q.y - q.z * q.x))))
    yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
    return {'t': msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, 'x': p.x, 'y': p.y, 'z': p.z,
            'roll': roll, 'pitch': pitch, 'yaw': yaw}


def summarise(samples, wall_s: float, collisions: int = 0) -> dict:
    """The crawl's figures from odometry samples (dicts t, x, y, z, roll, pitch, yaw)."""
    from aco_crawl.locomotion.fall import has_fallen
    first, last = samples[0], samples[-1]
    sim_s = last['t'] - first['t']
    yaw, prev, unwrapped = first['yaw'], first['yaw'], []
    for s in samples:
        yaw += math.remainder(s['yaw'] - prev, 2 * math.pi)
        prev = s['yaw']
        unwrapped.append(yaw)
    startup = min(STARTUP_S, sim_s / 3.0)
    k = next(i for i, s in enumerate(samples) if s['t'] - first['t'] >= startup)
    mid = samples[k]
    span = max(last['t'] - mid['t'], 1e-9)
    # Forward speed: progress along the heading, integrated sample to sample.
    progress = 0.0
    for a, b in zip(samples[k:], samples[k + 1:]):
        progress += (b['x'] - a['x']) * math.cos(a['yaw']) + (b['y'] - a['y']) * math.sin(a['yaw'])
    h0 = first['yaw']
    dx, dy = last['x'] - first['x'], last['y'] - first['y']
    fell = any(has_fallen(s['roll'], s['pitch'], s['z']) for s in samples)
    return {
        'distance_m': round(math.hypot(dx, dy), 3),
        'speed_mps': round(progress / span, 3),
        'yaw_rate_dps': round(math.degrees(unwrapped[-1] - unwrapped[k]) / span, 2),
        'max_roll_deg': round(math.degrees(max(abs(s['roll']) for s in samples)), 1),
        'max_pitch_deg': round(math.degrees(max(abs(s['pitch']) for s in samples)), 1),
        'fell': bool(fell),
        'sim_s': round(sim_s, 2),
        'wall_s': round(wall_s, 2),
        'real_time_factor': round(sim_s / wall_s, 2) if wall_s > 0 else None,
        'lateral_m': round(-dx * math.sin(h0) + dy * math.cos(h0), 3),
        'collisions': int(collisions),
    }


def add_arguments(parser) -> None:
    parser.add_argument('--seconds', type=float, default=10.0, metavar='S', help='simulated seconds (default 10)')
    parser.add_argument('--forward', type=float, default=0.5, metavar='F',
                        help='/cmd_vel linear.x in m/s (default 0.5, the full crawl)')
    parser.add_argument('--turn', type=float, default=0.0, metavar='T',
                        help='/cmd_vel angular.z in rad/s, > 0 turns left (default 0)')
    parser.add_argument('--gait', choices=GAITS, default=None,
                        help='coupling of the CPG network (default: the cpg_gait parameter, trot)')
    parser.add_argument('--gui', action='store_true', help="open PyBullet's viewer and run in real time")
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


def run(args) -> int:
    _check(args)
    extra = {'gait': args.gait} if args.gait else {}
    try:
        with CrawlRun(gui=args.gui, gait_params=extra) as crawl:
            result = crawl.run(args.seconds, args.forward, args.turn)
    except RunFailed as error:
        print(f'aco-crawl crawl: error: {error}', file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f'{key:18s} {value}')
    return 1 if result['fell'] else 0
