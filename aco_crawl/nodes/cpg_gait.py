"""The `cpg_gait` node: /cmd_vel in, CPG joint targets out, with load feedback (a thin layer over locomotion.cpg)."""
import math

from geometry_msgs.msg import Twist, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy._rclpy_pybind11 import RCLError
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from aco_crawl.locomotion import icub
from aco_crawl.locomotion.cpg import GAITS, CrawlGait, GaitParams, LoadFeedback
from aco_crawl.locomotion.turning import TurningSchema
from aco_crawl.nodes.conversions import LOAD_TOPIC, quaternion_to_yaw, stamp_seconds
from aco_crawl.ros_common import STREAM_QOS, ConfigError, declare, run_node

#: The thesis's 0.025 turns this model only 3-5 deg/s on the spot; 0.05 turns it 21-26 deg/s
#: without falling, 0.1 rolls it over (bench/bench_crawl.py and a sweep, see the README).
TUNED_FACTOR_STEP = 0.05

#: Fields of /cpg_state, per cell (LA, RA, LL, RL): a Float64MultiArray [cell][field].
STATE_FIELDS = ('x', 'z', 'omega', 'm', 'u', 'mode', 'y', 'load')


class CpgGait(Node):
    def __init__(self):
        super().__init__('cpg_gait')
        d = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        g, f, t = GaitParams(), LoadFeedback(), TurningSchema()
        gait = d('gait', g.gait, f'coupling of the 4-cell network: {", ".join(GAITS)}', read_only=True)
        if gait not in GAITS:
            raise ConfigError(f'gait must be one of {", ".join(GAITS)}, not {gait!r}')
        params = GaitParams(
            gait=gait,
            arm_amplitude=d('arm_amplitude', g.arm_amplitude, 'full amplitude √m of the shoulder-pitch '
                            'units (rad)', lo=0.0, hi=0.8),
            leg_amplitude=d('leg_amplitude', g.leg_amplitude, 'full amplitude √m of the hip-pitch units (rad)',
                            lo=0.0, hi=0.8),
            omega_stance=d('omega_stance', g.omega_stance, 'ω_stance of eq. 3.6 (rad/s)', lo=0.1, hi=50.0),
            omega_swing=d('omega_swing', g.omega_swing, 'ω_swing of eq. 3.6 (rad/s)', lo=0.1, hi=50.0),
            alpha=d('alpha', g.alpha, 'α of eq. 3.4-3.5: convergence to the limit cycle', lo=0.1, hi=1000.0),
            f=d('f', g.f, 'f of eq. 3.6: steepness of the stance/swing switch', lo=0.1, hi=1000.0),
            coupling=d('coupling', g.coupling, 'scale of the gait couplings k_ij', lo=0.0, hi=10.0),
            b=d('b', g.b, 'b of eq. 3.3: discrete convergence speed', lo=0.1, hi=100.0),
            d=d('d', g.d, 'd of eq. 3.1: ramp rate of h', lo=0.1, hi=100.0),
            speed_full=d('speed_full', g.speed_full, '/cmd_vel linear.x (m/s) for the full amplitude',
                         lo=0.01, hi=5.0),
            turn_full=d('turn_full', g.turn_full, '/cmd_vel angular.z (rad/s) for the full turn schema',
                        lo=0.01, hi=10.0),
            turn_drive=d('turn_drive', g.turn_drive, 'amplitude scale when turning with no forward command',
                         lo=0.0, hi=1.0),
            min_drive=d('min_drive', g.min_drive, 'amplitude scale under which the crawl stops (m < 0)',
                        lo=0.0, hi=1.0),
            torso_yaw_sign=d('torso_yaw_sign', g.torso_yaw_sign, 'sign of torso_yaw for a left turn',
                             lo=-1.0, hi=1.0),
            torso_roll_sign=d('torso_roll_sign', g.torso_roll_sign, 'sign of torso_roll for a left turn',
                              lo=-1.0, hi=1.0),
            elbow_lift=d('elbow_lift', g.elbow_lift, 'extra elbow flexion at mid-swing (rad)', lo=-1.0, hi=1.0),
            knee_lift=d('knee_lift', g.knee_lift, 'extra knee angle at mid-swing (rad, < 0 flexes)',
                        lo=-1.0, hi=1.0),
            hip_roll_lift=d('hip_roll_lift', g.hip_roll_lift, 'extra hip abduction at mid-swing (rad)',
                            lo=-1.0, hi=1.0),
            heading_gain=d('heading_gain', g.heading_gain, 'torso yaw per rad of heading error while '
                           'going straight (0 = no heading hold)', lo=0.0, hi=10.0),
            heading_max=d('heading_max', g.heading_max, 'most torso yaw used to hold the heading (rad)',
                          lo=0.0, hi=0.8))
        feedback = LoadFeedback(
            enabled=d('load_feedback', f.enabled, 'load feedback u_i of §3.1 on (fast and stop transitions)'),
            F=d('feedback_F', f.F, 'F: speed of a fast transition', lo=0.0, hi=1000.0),
            contact_n=d('contact_n', f.contact_n, 'load (N) above which a limb is in contact', lo=0.0, hi=1000.0),
            unload_n=d('unload_n', f.unload_n, 'stance load (N) below which swing starts at once', lo=0.0,
                       hi=1000.0),
            support_n=d('support_n', f.support_n, 'load (N) above which the end of stance is held',
                        lo=0.0, hi=1000.0),
            edge=d('phase_edge', f.edge, '|z| under this fraction of √m is the end of a phase', lo=0.0, hi=1.0),
            max_hold_s=d('max_hold_s', f.max_hold_s, 'longest a stop transition holds (s)', lo=0.0, hi=10.0))
        turning = TurningSchema(
            yaw_step=d('turn_yaw_step', t.yaw_step, 'torso yaw added per crawl step (rad; thesis 0.05)',
                       lo=0.0, hi=0.5),
            roll_step=d('turn_roll_step', t.roll_step, 'torso roll added per crawl step (rad; thesis 0.012)',
                        lo=0.0, hi=0.5),
            factor_step=d('turn_factor_step', TUNED_FACTOR_STEP, 'outer/inner amplitude factor change '
                          'per crawl step (thesis 0.025)', lo=-0.5, hi=0.5),
            max_yaw=d('turn_max_yaw', t.max_yaw, 'largest torso yaw of a turn (rad; thesis 0.43)',
                      lo=0.0, hi=0.87))
        self.sync_inputs = d('sync_inputs', True, 'step on a /joint_states only together with the /odom and '
                             '/load/* of the same stamp (exact-time sync: deterministic lockstep runs)')
        self.gait = CrawlGait(params, feedback, turning)
        self.loads = {name: 0.0 for name in icub.LIMB_LOAD}
        self.heading = None
        # stamp (sec, nanosec) of the newest message of each input; a state waits for all of them
        self.stamps = {name: None for name in ('odom', *icub.LIMB_LOAD)}
        self.pending = None               # a /joint_states waiting for its /odom and /load/*
        self.last_time = None
        self.pub_cmd = self.create_publisher(JointState, '/joint_commands', STREAM_QOS)
        self.pub_state = self.create_publisher(Float64MultiArray, '/cpg_state', STREAM_QOS)
        self.create_subscription(Twist, '/cmd_vel', self.on_cmd_vel, STREAM_QOS)
        self.create_subscription(Odometry, '/odom', self.on_odom, STREAM_QOS)
        self.create_subscription(JointState, '/joint_states', self.on_joint_states, STREAM_QOS)
        for name in icub.LIMB_LOAD:
            self.create_subscription(WrenchStamped, LOAD_TOPIC.format(name),
                                     lambda msg, name=name: self.on_load(name, msg), STREAM_QOS)
        self.get_logger().info(f'{gait} gait, load feedback {"on" if feedback.enabled else "off"}')

    def on_cmd_vel(self, msg: Twist) -> None:
        if not (math.isfinite(msg.linear.x) and math.isfinite(msg.angular.z)):
            self.get_logger().warning('ignoring a /cmd_vel that is not finite')
            return
        self.gait.set_command(msg.linear.x, msg.angular.z)

    def on_odom(self, msg: Odometry) -> None:
        self.heading = quaternion_to_yaw(msg.pose.pose.orientation)
        self.stamps['odom'] = _key(msg.header.stamp)
        self.try_step()

    def on_load(self, name: str, msg: WrenchStamped) -> None:
        self.loads[name] = msg.wrench.force.z
        self.stamps[name] = _key(msg.header.stamp)
        self.try_step()

    def on_joint_states(self, msg: JointState) -> None:
        self.pending = msg
        self.try_step()

    def try_step(self) -> None:
        """Step once the pending state's inputs are all in (DDS orders no messages across topics)."""
        msg = self.pending
        if msg is None:
            return
        if self.sync_inputs and any(stamp != _key(msg.header.stamp) for stamp in self.stamps.values()):
            return
        self.pending = None
        self.step(msg)

    def step(self, msg: JointState) -> None:
        """One control step per simulator state: advance the CPG by the simulated time since the last."""
        if self.heading is not None:
            self.gait.set_heading(self.heading)
        now = stamp_seconds(msg.header.stamp)
        dt = 0.0 if self.last_time is None else now - self.last_time
        if dt < 0.0 or dt > 1.0:       # the simulation restarted or paused: do not integrate a jump
            dt = 0.0
        self.last_time = now
        loads = [self.loads[name] for name in icub.LIMB_LOAD]
        targets = self.gait.step(dt, loads) if dt > 0.0 else self.gait.targets
        cmd = JointState()
        cmd.header.stamp = msg.header.stamp
        cmd.name = list(icub.JOINTS)
        cmd.position = [float(q) for q in targets]
        try:
            self.pub_cmd.publish(cmd)
            self.publish_state(loads)
        except RCLError:
            if self.context.ok():
                raise                   # else SIGINT/SIGTERM shut the context down mid-callback

    def publish_state(self, loads) -> None:
        state = self.gait.state()
        state['load'] = loads
        out = Float64MultiArray()
        out.layout.dim = [MultiArrayDimension(label='cell:LA,RA,LL,RL', size=4, stride=4 * len(STATE_FIELDS)),
                          MultiArrayDimension(label='field:' + ','.join(STATE_FIELDS), size=len(STATE_FIELDS),
                                              stride=len(STATE_FIELDS))]
        out.data = [float(state[field][i]) for i in range(4) for field in STATE_FIELDS]
        self.pub_state.publish(out)


def _key(stamp):
    return stamp.sec, stamp.nanosec


def main(args=None) -> None:
    run_node(CpgGait, args, 'cpg_gait')


if __name__ == '__main__':
    main()
