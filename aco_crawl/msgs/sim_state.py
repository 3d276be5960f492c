"""The simulator's outgoing messages, built once and refilled every state: odometry, joints, loads, clock, contacts.

:class:`StateMessages` holds one message per state topic, with the parts that never
change (frames, joint names) filled in at construction, kept serialised
(:class:`aco_crawl.msgs.packed.Packed`): :meth:`StateMessages.fill` writes a state's
numbers into the bytes, which the simulator publishes as they are (``.data``), so
rclpy never converts or serialises a state message. No rclpy context is needed.
"""
from typing import Dict, Iterable, Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt32

from aco_crawl.msgs.packed import Packed

#: Frames of the simulator's messages.
MAP_FRAME = 'map'
BASE_FRAME = 'base_link'


class StateMessages:
    """/odom, /joint_states, /load/<limb> and /clock of one state, serialised once and refilled in place.

    ``load_frames`` maps each load sensor's name (a /load/<name> topic) to the link
    whose frame its WrenchStamped names. Each of :attr:`odom`, :attr:`joints`,
    :attr:`loads` (by name) and :attr:`clock` is a :class:`Packed`: ``.data`` the
    bytes to publish, ``.message()`` the message they hold.
    """

    def __init__(self, joint_names: Sequence[str], load_frames: Mapping[str, str]):
        odom = Odometry()
        odom.header.frame_id = MAP_FRAME
        odom.child_frame_id = BASE_FRAME
        self.odom = Packed(odom, {'pose.pose.position': 3, 'pose.pose.orientation': 4,
                                  'twist.twist.linear': 3, 'twist.twist.angular': 3}, stamp='header.stamp')
        n = len(joint_names)
        joints = JointState(name=list(joint_names), position=[0.0] * n, velocity=[0.0] * n, effort=[0.0] * n)
        self.joints = Packed(joints, {'position': n, 'velocity': n, 'effort': n}, stamp='header.stamp')
        self.loads: Dict[str, Packed] = {}
        for name, frame in load_frames.items():
            msg = WrenchStamped()
            msg.header.frame_id = frame
            self.loads[name] = Packed(msg, {'wrench.force.z': 1}, stamp='header.stamp')
        self.clock = Packed(Clock(), {}, stamp='clock')

    def fill(self, stamp: Time, trunk, joints, loads: Mapping[str, float]) -> None:
        """Write a state stamped ``stamp`` into the messages.

        ``trunk`` has ``position`` (m), ``orientation`` (quaternion x, y, z, w),
        ``rotation`` (base_link's axes in the map frame, 3x3), ``linear`` (m/s) and
        ``angular`` (rad/s) in the map frame (sim.world.TrunkState); the twist is
        published in the child frame base_link, as nav_msgs/Odometry specifies.
        ``joints`` is (positions rad, velocities rad/s, efforts N·m) in the order of
        the joint names; ``loads`` the vertical load (N) of each sensor.
        """
        sec, nanosec = stamp.sec, stamp.nanosec
        for name, force in loads.items():
            msg = self.loads[name]
            msg.set_stamp(sec, nanosec)
            msg.set('wrench.force.z', force)
        odom = self.odom
        odom.set_stamp(sec, nanosec)
        odom.set('pose.pose.position', trunk.position)
        odom.set('pose.pose.orientation', trunk.orientation)
        rot = trunk.rotation
        odom.set('twist.twist.linear', rot.T @ np.asarray(trunk.linear))
        odom.set('twist.twist.angular', rot.T @ np.asarray(trunk.angular))
        pos, vel, eff = joints
        js = self.joints
        js.set_stamp(sec, nanosec)
        js.set('position', pos)
        js.set('velocity', vel)
        js.set('effort', eff)
        self.clock.set_stamp(sec, nanosec)


def collision_points(stamp: Time, points: Iterable[Sequence[float]]) -> list:
    """Return one PointStamped (map frame, stamped ``stamp``) per contact point (x, y, z in m)."""
    msgs = []
    for point in points:
        msg = PointStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = MAP_FRAME
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in point)
        msgs.append(msg)
    return msgs


def collision_count(count: int) -> UInt32:
    """Return the /collision_count message: the contacts with a wall or a box since the start."""
    return UInt32(data=int(count))
