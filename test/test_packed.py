"""msgs.packed: a message kept serialised holds what the message filled alike holds, bytes for bytes but padding.

The serialiser leaves alignment padding uninitialised (after a frame id), so the
bytes are compared through their message and their length.
"""
import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from aco_crawl.locomotion import icub
from aco_crawl.msgs.packed import Packed
from aco_crawl.msgs.sim_state import StateMessages


def test_writing_the_numbers_in_place_gives_the_bytes_of_the_message_filled_and_serialised():
    rng = np.random.default_rng(3)
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = 'map', 'base_link'
    packed = Packed(odom, {'pose.pose.position': 3, 'pose.pose.orientation': 4, 'twist.twist.linear': 3,
                           'twist.twist.angular': 3}, stamp='header.stamp')
    n = len(icub.JOINTS)
    joints = JointState(name=list(icub.JOINTS), position=[0.0] * n, velocity=[0.0] * n, effort=[0.0] * n)
    packed_joints = Packed(joints, {'position': n, 'velocity': n, 'effort': n}, stamp='header.stamp')
    for _ in range(20):
        sec, nanosec = int(rng.integers(0, 2 ** 31)), int(rng.integers(0, 10 ** 9))
        values = rng.normal(size=13) * 10.0 ** rng.integers(-300, 300, size=13)
        packed.set_stamp(sec, nanosec)
        for path, part in (('pose.pose.position', values[:3]), ('pose.pose.orientation', values[3:7]),
                           ('twist.twist.linear', values[7:10]), ('twist.twist.angular', values[10:])):
            packed.set(path, part)
        odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nanosec
        p, q, lin, ang = odom.pose.pose.position, odom.pose.pose.orientation, odom.twist.twist.linear, \
            odom.twist.twist.angular
        (p.x, p.y, p.z), (q.x, q.y, q.z, q.w) = values[:3], values[3:7]
        (lin.x, lin.y, lin.z), (ang.x, ang.y, ang.z) = values[7:10], values[10:]
        assert deserialize_message(packed.data, Odometry) == odom
        assert len(packed.data) == len(serialize_message(odom))
        arrays = rng.normal(size=(3, n))
        packed_joints.set_stamp(sec, nanosec)
        for path, array in zip(('position', 'velocity', 'effort'), arrays):
            packed_joints.set(path, array)
        joints.header.stamp.sec, joints.header.stamp.nanosec = sec, nanosec
        joints.position, joints.velocity, joints.effort = (a.tolist() for a in arrays)
        assert deserialize_message(packed_joints.data, JointState) == joints
    assert packed_joints.message().name == list(icub.JOINTS)


def test_a_layout_that_is_not_a_run_of_float64_or_a_wrong_length_is_refused_at_construction():
    with pytest.raises(ValueError, match='holds 0 values, not 3'):
        Packed(JointState(), {'position': 3})
    with pytest.raises(ValueError, match='not 3 float64 fields'):
        Packed(WrenchStamped(), {'header': 3})
    with pytest.raises(AttributeError):
        Packed(WrenchStamped(), {'wrench.force.w': 1})


def test_the_state_messages_published_are_the_messages_of_the_state():
    messages = StateMessages(icub.JOINTS, icub.LOAD_LINKS)
    assert set(messages.loads) == set(icub.LOAD_LINKS)
    for name, frame in icub.LOAD_LINKS.items():
        expected = WrenchStamped()
        expected.header.frame_id = frame
        assert messages.loads[name].message() == expected        # before the first fill
