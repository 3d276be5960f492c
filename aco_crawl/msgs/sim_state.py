"""The simulator's outgoing messages, built once and refilled every state: odometry, joints, loads, clock, contacts.

:class:`StateMessages` holds one message per topic, with the parts that never
change (frames, joint names) filled in at construction; :meth:`StateMessages.fill`
writes a state into them. rclpy serialises a message when it is published, so
the same objects are published again every state. No rclpy context is needed.
"""
from typing import Dict, Iterable, Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt32

#: Frames of the simulator's messages.
MAP_FRAME = 'map'
BASE_FRAME = 'base_link'


class StateMessages:
    """/odom, /joint_states, /load/<limb> and /clock of one state, refilled in place.

    ``load_frames`` maps each load sensor's name (a /load/<name> topic) to the link
    whose frame its WrenchStamped names.
    """

    def __init__(self, joint_names: Sequence[str], load_frames: Mapping[str, str]):
        self.odom = Odometry()
        self.odom.header.frame_id = MAP_FRAME
        self.odom.child_frame_id = BASE_FRAME
        self.joints = JointState()
        self.joints.name = list(joint_names)
        self.loads: Dict[str, WrenchStamped] = {}
        for name, frame in load_frames.items():
            msg = WrenchStamped()
            msg.header.frame_id = frame
            self.loads[name] = msg
        self.clock = Clock()

    def fill(self, stamp: Time, trunk, joints, loads: Mapping[str, float]) -> None:
        """Write a state stamped ``stamp`` into the messages.

        ``trunk`` has ``position`` (m), ``orientation`` (quaternion x, y, z, w),
        ``rotation`` (base_link's axes in the map frame, 3x3), ``linear`` (m/s) and
        ``angular`` (rad/s) in the map frame (sim.world.TrunkState); the twist is
        published in the child frame base_link, as nav_msgs/Odometry specifies.
        ``joints`` is (positions rad, velocities rad/s, efforts N·m) in the order of
        the joint names; ``loads`` the vertical load (N) of each sensor.
        """
        for name, force in loads.items():
            msg = self.loads[name]
            msg.header.stamp = stamp
            msg.wrench.force.z = float(force)
        odom = self.odom
        odom.header.stamp = stamp
        pose = odom.pose.pose
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in trunk.position)
        q = pose.orientation
        q.x, q.y, q.z, q.w = (float(v) for v in trunk.orientation)
        rot = trunk.rotation
        lin, ang = rot.T @ np.asarray(trunk.linear), rot.T @ np.asarray(trunk.angular)
        t = odom.twist.twist
        t.linear.x, t.linear.y, t.linear.z = (float(v) for v in lin)
        t.angular.x, t.angular.y, t.angular.z = (float(v) for v in ang)
        pos, vel, eff = joints
        js = self.joints
        js.header.stamp = stamp
        js.position, js.velocity, js.effort = (np.asarray(v, float).tolist() for v in (pos, vel, eff))
        self.clock.clock = stamp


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
