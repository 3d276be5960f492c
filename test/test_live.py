"""aco_crawl.live: the ros2msg schemas, the assets a live server gives out, the stamp of raw CDR, the layout."""
import json
import socket
from pathlib import Path

import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from aco_crawl import live, scene

DOCS = Path(__file__).resolve().parent.parent / 'docs'


@pytest.mark.parametrize('msgtype', ['nav_msgs/msg/Odometry', 'nav_msgs/msg/OccupancyGrid', 'std_msgs/msg/String',
                                     'visualization_msgs/msg/MarkerArray', 'tf2_msgs/msg/TFMessage'])
def test_a_schema_is_the_ros2_definition_with_its_dependencies(msgtype):
    text = live.ros2msg_schema(msgtype).decode()
    assert 'time stamp' not in text                          # ROS 1's dialect is not what Foxglove decodes as ros2msg
    if msgtype != 'std_msgs/msg/String':
        assert '\nMSG: ' in text and '=' * 80 in text


def test_an_unknown_type_has_no_schema():
    with pytest.raises(KeyError):
        live.ros2msg_schema('no_pkg/msg/Nothing')


def test_an_asset_is_a_mesh_of_the_package_and_nothing_else():
    mesh = next(v.mesh for v in scene.robot_model().visuals if v.mesh)
    assert live.asset(mesh) == scene.resolve_package_uri(mesh).read_bytes()
    for uri in ('package://../etc/passwd', 'package://iCub/../../etc/passwd', 'file:///etc/passwd', '/etc/passwd',
                'package://iCub/meshes/none.stl', '', None):
        assert live.asset(uri) is None


def test_the_stamp_of_raw_cdr_is_the_headers_or_the_clocks():
    states = JointState()
    states.header.stamp = Time(sec=12, nanosec=345)
    assert live.cdr_stamp(serialize_message(states)) == (12, 345)
    assert live.cdr_stamp(serialize_message(Clock(clock=Time(sec=7, nanosec=8)))) == (7, 8)
    assert live.cdr_stamp(b'\x00\x01') is None and live.cdr_stamp(b'\xff' * 16) is None


def test_the_start_watch_says_running_once_when_the_stamps_move_on():
    watch = scene.StartWatch()
    assert [watch.seen(s) for s in [(0, 0), None, (0, 0), (0, 25000000), (0, 50000000)]] == \
        [False, False, False, True, False]
    assert watch.running


def test_a_port_in_use_is_a_problem_and_a_free_one_none():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert 'cannot listen on 127.0.0.1:' in live.port_problem('127.0.0.1', port)
    assert live.port_problem('127.0.0.1', 0) is None


def test_the_docs_foxglove_layout_is_the_generated_one():
    assert json.loads((DOCS / 'foxglove_layout.json').read_text()) == json.loads(live.foxglove_layout())
