"""The simulator's parameters (SimulatorParams), its state messages and its request rules; no ROS graph."""
import math
from dataclasses import replace

import numpy as np
import pytest
from geometry_msgs.msg import Quaternion

from aco_crawl.msgs.conversions import msg_to_grid, requested_heading, seconds_to_stamp, yaw_to_quaternion
from aco_crawl.planning.grid import MapError
from aco_crawl.ros_common import parameter_fields
from aco_crawl.sim.params import SimulatorParams


def test_every_parameter_is_described_in_a_sentence():
    for name, f in parameter_fields(SimulatorParams):
        text = f.metadata['help']
        assert text[0].isupper() and text.endswith('.'), name


def test_the_defaults_are_valid_and_step_six_times_per_state():
    params = SimulatorParams()
    params.validate()
    assert params.steps_per_state == 6 and params.publish_clock


@pytest.mark.parametrize('changes, reason', [
    ({'record_view': 'side'}, "record_view must be 'follow' or 'board', not 'side'"),
    ({'time_step': 0.02, 'state_rate': 100.0}, 'state_rate (100 Hz) must not exceed the physics rate'),
    ({'record_gif': '/nonexistent/dir/x.gif'}, "record_gif: folder '/nonexistent/dir' does not exist"),
    ({'lockstep_barriers': 'steering_ack'}, "lockstep_barriers ('steering_ack') needs lockstep:=true"),
    ({'lockstep': True, 'lockstep_barriers': 'steering_ack,9x'}, "lockstep_barriers: '9x' is not a topic name"),
])
def test_fields_that_disagree_are_one_line_errors(changes, reason):
    with pytest.raises(ValueError, match=reason.replace('(', r'\(').replace(')', r'\)')):
        replace(SimulatorParams(), **changes).validate()


def test_a_default_orientation_keeps_the_heading_and_a_negated_identity_asks_for_heading_0():
    assert requested_heading(Quaternion()) is None                          # w = 1: the ROS default
    assert requested_heading(Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)) is None
    assert requested_heading(Quaternion(x=0.0, y=0.0, z=0.0, w=-1.0)) == pytest.approx(0.0)
    assert requested_heading(yaw_to_quaternion(1.2)) == pytest.approx(1.2)
    assert requested_heading(Quaternion(x=0.0, y=0.0, z=2.0, w=2.0)) == pytest.approx(math.pi / 2)   # not unit
    with pytest.raises(ValueError):
        requested_heading(Quaternion(x=0.0, y=0.0, z=math.nan, w=1.0))


def test_a_map_whose_origin_is_not_finite_is_refused():
    from nav_msgs.msg import OccupancyGrid
    msg = OccupancyGrid()
    msg.info.width = msg.info.height = 1
    msg.info.resolution = 1.0
    msg.data = [0]
    msg.info.origin.orientation.z = math.nan
    with pytest.raises(MapError, match='origin is not finite'):
        msg_to_grid(msg)


def test_the_state_messages_carry_the_frames_and_the_twist_in_base_link():
    from types import SimpleNamespace

    from aco_crawl.locomotion import icub
    from aco_crawl.msgs.sim_state import StateMessages, collision_count, collision_points
    messages = StateMessages(icub.JOINTS, icub.LOAD_LINKS)
    c, s = math.cos(math.pi / 2), math.sin(math.pi / 2)
    trunk = SimpleNamespace(position=np.array([1.0, 2.0, 0.3]), orientation=np.array([0.0, 0.0, s / c, 1.0]),
                            rotation=np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]),
                            linear=np.array([0.0, 0.1, 0.0]), angular=np.array([0.0, 0.0, 0.2]))
    n = len(icub.JOINTS)
    stamp = seconds_to_stamp(1.5)
    messages.fill(stamp, trunk, (np.zeros(n), np.ones(n), np.full(n, 2.0)), {name: 10.0 for name in icub.LOAD_LINKS})
    odom = messages.odom.message()
    assert (odom.header.frame_id, odom.child_frame_id, odom.header.stamp) == ('map', 'base_link', stamp)
    assert odom.twist.twist.linear.x == pytest.approx(0.1) and abs(odom.twist.twist.linear.y) < 1e-12
    assert (odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z) == (1.0, 2.0, 0.3)
    assert odom.pose.pose.orientation.w == 1.0 and odom.twist.twist.angular.z == pytest.approx(0.2)
    joints = messages.joints.message()
    assert joints.name == list(icub.JOINTS) and list(joints.velocity) == [1.0] * n
    assert list(joints.effort) == [2.0] * n and joints.header.stamp == stamp
    for name, frame in icub.LOAD_LINKS.items():
        load = messages.loads[name].message()
        assert (load.header.frame_id, load.header.stamp, load.wrench.force.z) == (frame, stamp, 10.0)
    assert messages.clock.message().clock == stamp
    points = collision_points(stamp, [(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)])
    assert [(p.header.frame_id, p.point.z) for p in points] == [('map', 3.0), ('map', 6.0)]
    assert collision_count(43).data == 43


def test_the_barrier_topics_are_the_comma_separated_names_in_order():
    params = replace(SimulatorParams(), lockstep=True, lockstep_barriers=' steering_ack, grid_ack,,')
    params.validate()
    assert params.barrier_topics == ('steering_ack', 'grid_ack')
