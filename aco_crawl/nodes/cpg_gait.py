"""The `cpg_gait` node: /cmd_vel in, CPG joint targets out, with load feedback (a thin layer over locomotion.cpg).

Repeatable mode (``repeatable:=true``, in a repeatable crossing): a /cmd_vel is not
taken when it arrives but at the first state after the control time it answers.
Steering publishes each control time's /cmd_vel and then its answer on
steering_ack (sensor_msgs/TimeReference, stamped with that state); the gait pairs
each answer with the /cmd_vel received just before it (one node's messages arrive
in the order it sent them), and before it steps a state later than a control time
it waits for that time's answer. Without this, steering's new command would be used
at its own control state in one run (steering was quicker than the gait's inputs)
and at the next in another.
"""
import math
from dataclasses import fields

import numpy as np
from geometry_msgs.msg import Twist, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from aco_crawl.locomotion import icub
from aco_crawl.locomotion.cpg import GAITS, CrawlGait, GaitParams, LoadFeedback
from aco_crawl.locomotion.turning import TurningSchema
from aco_crawl.msgs.barrier import barrier_times
from aco_crawl.msgs.conversions import quaternion_to_yaw, stamp_seconds
from aco_crawl.msgs.packed import Packed
from aco_crawl.ros_common import ConfigError, declare, declare_fields, publishing_guard, run_node
from aco_crawl.sim.pacer import Pacer
from aco_crawl.topics import (CMD_VEL, CPG_STATE, JOINT_COMMANDS, JOINT_STATES, ODOM, QOS, STEERING_ACK, load_topic,
                              publisher_qos)

#: Default cmd_vel_timeout (s). ROS velocity controllers use 0.5 s; 1.0 s is twice the 0.5 wall-s period at
#: which orchestrate.CrawlRun re-publishes its constant /cmd_vel (the gait runs on wall time there).
CMD_VEL_TIMEOUT = 1.0
#: Fields of /cpg_state, per cell (LA, RA, LL, RL): a Float64MultiArray [cell][field].
STATE_FIELDS = ('x', 'z', 'omega', 'm', 'u', 'mode', 'y', 'load')


class CpgGait(Node):
    """The CPG crawl behind /cmd_vel: one /joint_commands answer per /joint_states.

    Every parameter is read at start-up except ``gait``, the manager layer's
    switch (thesis §3.1): ``ros2 param set /cpg_gait gait walk`` changes the
    network's couplings while it crawls (an unknown gait is refused with the
    reason). No motion before the first /cmd_vel (the CPG starts with a zero
    command); ``cmd_vel_timeout`` seconds after the newest /cmd_vel the gait stops
    (also when its publisher went away), and the next /cmd_vel starts it again.
    """

    def __init__(self):
        super().__init__('cpg_gait')
        built_in = set(self.get_parameters_by_prefix(''))     # use_sim_time, ...: rclpy's own
        gait = _gait_field().metadata
        # gait is the one run-time parameter: declared here without GaitParams' read_only metadata.
        params = GaitParams(**declare_fields(self, GaitParams, skip=('gait',)),
                            gait=declare(self, 'gait', GaitParams.gait, gait['help'] + ' (settable at run time)'))
        if params.gait not in GAITS:
            raise ConfigError(f'gait must be one of {", ".join(GAITS)}, not {params.gait!r}')
        feedback = LoadFeedback(**declare_fields(self, LoadFeedback))
        turning = TurningSchema(**declare_fields(self, TurningSchema))
        self.cmd_vel_timeout = declare(self, 'cmd_vel_timeout', CMD_VEL_TIMEOUT, 'stop the gait when no /cmd_vel '
                                       'came for this many seconds of the node clock (simulated under '
                                       'use_sim_time), as ROS velocity controllers do; 0 = never', lo=0.0, hi=3600.0)
        self.sync_inputs = declare(self, 'sync_inputs', True, 'step on a /joint_states only together with '
                                   'the /odom and /load/* of the same stamp (exact-time sync: deterministic '
                                   'lockstep runs)')
        self.repeatable = declare(self, 'repeatable', False, 'take each /cmd_vel at the first state after the '
                                  'control time steering answered with it on steering_ack (repeatable crossings)',
                                  read_only=True)
        self.twist = None                 # repeatable: the newest /cmd_vel (forward, turn), not yet paired
        self.answers = []                 # repeatable: (control time, (forward, turn)) from steering_ack
        self.control = None               # repeatable: the newest control state stepped (its answer is due)
        self.next_control = 0.0           # repeatable: steering's next control time
        self.last_answer = -math.inf
        self.gait = CrawlGait(params, feedback, turning)     # starts stopped: no motion before /cmd_vel
        self.loads = {name: 0.0 for name in icub.LIMB_LOAD}
        self.heading = None
        # stamp (sec, nanosec) of the newest message of each input; a state waits for all of them
        self.stamps = {name: None for name in ('odom', *icub.LIMB_LOAD)}
        self.pending = None               # a /joint_states waiting for its /odom and /load/*
        self.last_time = None
        self.last_cmd_vel = None          # node-clock time of the newest /cmd_vel; None: none yet (no motion)
        self.timed_out = False
        self.pub_cmd = self.create_publisher(JointState, JOINT_COMMANDS, publisher_qos(JOINT_COMMANDS))
        self.pub_state = self.create_publisher(Float64MultiArray, CPG_STATE, publisher_qos(CPG_STATE))
        # Both kept serialised and refilled every state (msgs.packed): the joint names and the layout once.
        n = len(icub.JOINTS)
        self.cmd = Packed(JointState(name=list(icub.JOINTS), position=[0.0] * n), {'position': n},
                          stamp='header.stamp')
        state = Float64MultiArray(data=[0.0] * (4 * len(STATE_FIELDS)))
        state.layout.dim = [MultiArrayDimension(label='cell:LA,RA,LL,RL', size=4, stride=4 * len(STATE_FIELDS)),
                            MultiArrayDimension(label='field:' + ','.join(STATE_FIELDS), size=len(STATE_FIELDS),
                                                stride=len(STATE_FIELDS))]
        self.state_msg = Packed(state, {'data': 4 * len(STATE_FIELDS)})
        self.create_subscription(Twist, CMD_VEL, self.on_cmd_vel, QOS[CMD_VEL])
        self.create_subscription(Odometry, ODOM, self.on_odom, QOS[ODOM])
        self.create_subscription(JointState, JOINT_STATES, self.on_joint_states, QOS[JOINT_STATES])
        for name in icub.LIMB_LOAD:
            self.create_subscription(WrenchStamped, load_topic(name),
                                     lambda msg, name=name: self.on_load(name, msg), QOS[load_topic(name)])
        if self.repeatable:
            self.create_subscription(TimeReference, STEERING_ACK, self.on_steering_ack, QOS[STEERING_ACK])
        #: Parameters read once at start-up: a change would be accepted and silently ignored, so it is refused.
        self.fixed = set(self.get_parameters_by_prefix('')) - built_in - {'gait'}
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)
        self.get_logger().info(f'{params.gait} gait, load feedback {"on" if feedback.enabled else "off"}')

    def on_set_parameters(self, parameters) -> SetParametersResult:
        """Accept a known gait name; refuse any other of this node's parameters (read at start-up)."""
        for parameter in parameters:
            if parameter.name in self.fixed:
                return SetParametersResult(successful=False, reason=f'{parameter.name} is read at start-up only: '
                                           'restart cpg_gait to change it (gait can change while it runs)')
            if parameter.name == 'gait' and parameter.value not in GAITS:
                return SetParametersResult(successful=False, reason=f'unknown gait {parameter.value!r}: '
                                           f'one of {", ".join(GAITS)}')
        return SetParametersResult(successful=True)

    def on_parameters_set(self, parameters) -> None:
        """Switch the gait once the new value is accepted: new couplings, same oscillators, no restart."""
        for parameter in parameters:
            if parameter.name == 'gait' and parameter.value != self.gait.params.gait:
                previous = self.gait.params.gait
                self.gait.set_gait(parameter.value)
                self.get_logger().info(f'gait switched from {previous} to {parameter.value}')

    def on_cmd_vel(self, msg: Twist) -> None:
        if not (math.isfinite(msg.linear.x) and math.isfinite(msg.angular.z)):
            self.get_logger().warning('ignoring a /cmd_vel that is not finite')
            return
        if self.repeatable:
            self.twist = (msg.linear.x, msg.angular.z)    # taken with steering's answer (on_steering_ack)
            return
        self.last_cmd_vel = self.get_clock().now()
        if self.timed_out:
            self.timed_out = False
            self.get_logger().info('/cmd_vel again: the gait resumes')
        self.gait.set_command(msg.linear.x, msg.angular.z)

    def on_steering_ack(self, msg: TimeReference) -> None:
        """Repeatable: steering answered a control time; its /cmd_vel came just before."""
        handled, until = barrier_times(msg)
        if handled <= self.last_answer:
            return                          # the latched answer again
        self.last_answer = handled
        self.answers.append((handled, self.twist))
        self.next_control = max(self.next_control, until)
        self.try_step()

    def take_command(self, t: float) -> bool:
        """Repeatable: before stepping the state at ``t``, take the commands answered before it; False: wait."""
        eps = Pacer.EPS
        if self.control is not None and t > self.control + eps:
            if not any(abs(handled - self.control) < eps for handled, _ in self.answers):
                return False                # steering has not answered the control state before this one
            self.control = None
        while self.answers and self.answers[0][0] < t - eps:
            _, twist = self.answers.pop(0)
            if twist is not None:
                self.gait.set_command(*twist)
        if self.control is None and t >= self.next_control - eps:
            self.control = t                # a control state: the next state waits for its answer
        return True

    def check_cmd_vel_timeout(self) -> None:
        """Stop the gait (a zero command: the Hopf stop) when the newest /cmd_vel is older than the timeout."""
        if self.timed_out or self.last_cmd_vel is None or self.cmd_vel_timeout <= 0.0:
            return
        age = (self.get_clock().now() - self.last_cmd_vel).nanoseconds * 1e-9
        if age > self.cmd_vel_timeout:
            self.timed_out = True
            self.gait.set_command(0.0, 0.0)
            self.get_logger().warning(f'no /cmd_vel for {age:.2f} s (cmd_vel_timeout {self.cmd_vel_timeout:g} s): '
                                      'the gait stops')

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
        if self.repeatable and not self.take_command(stamp_seconds(msg.header.stamp)):
            return
        self.pending = None
        self.step(msg)

    def step(self, msg: JointState) -> None:
        """One control step per simulator state: advance the CPG by the simulated time since the last."""
        if not self.repeatable:             # repeatable: steering answers every control time, or all wait
            self.check_cmd_vel_timeout()
        if self.heading is not None:
            self.gait.set_heading(self.heading)
        now = stamp_seconds(msg.header.stamp)
        dt = 0.0 if self.last_time is None else now - self.last_time
        if dt < 0.0 or dt > 1.0:       # the simulation restarted or paused: do not integrate a jump
            dt = 0.0
        self.last_time = now
        loads = [self.loads[name] for name in icub.LIMB_LOAD]
        targets = self.gait.step(dt, loads) if dt > 0.0 else self.gait.targets
        self.cmd.set_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.cmd.set('position', targets)
        with publishing_guard(self):
            self.pub_cmd.publish(self.cmd.data)
            self.publish_state(loads)

    def publish_state(self, loads) -> None:
        """Publish /cpg_state: per cell (row) the STATE_FIELDS (column), the loads last."""
        state = self.gait.state()
        state['load'] = loads
        self.state_msg.set('data', np.column_stack([np.asarray(state[field], float) for field in STATE_FIELDS]).ravel())
        self.pub_state.publish(self.state_msg.data)


def _gait_field():
    return next(f for f in fields(GaitParams) if f.name == 'gait')


def _key(stamp):
    return stamp.sec, stamp.nanosec


def main(args=None) -> None:
    run_node(CpgGait, args, 'cpg_gait')


if __name__ == '__main__':
    main()
