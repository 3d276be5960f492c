"""scene_publisher as a real process over DDS: /robot_description, the board markers and the robot's link markers."""
import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from aco_crawl import scene
from aco_crawl.environment import ros_env
from aco_crawl.msgs import scene as scene_msgs
from aco_crawl.msgs.conversions import grid_to_msg
from aco_crawl.orchestrate import RosClient
from aco_crawl.planning.grid import parse_text_map
from aco_crawl.process import NodeProcess
from aco_crawl.testing.nodes import refused_at_start
from aco_crawl.topics import BOARD_MARKERS, JOINT_STATES, MAP, ODOM, ROBOT_DESCRIPTION, ROBOT_MARKERS

pytestmark = pytest.mark.timeout(120)
BOARD = parse_text_map("""
..#.
#...
""")
ANGLES = {'l_elbow': 0.9, 'r_knee': -1.7, 'torso_pitch': 0.2}
TRUNK = ((1.2, 0.8, 0.35), (0.0, 0.0, math.sin(0.4), math.cos(0.4)))


def joint_states(t: float) -> JointState:
    msg = JointState(name=list(ANGLES), position=list(ANGLES.values()))
    msg.header.stamp = Time(sec=int(t), nanosec=0)
    return msg


def odometry(t: float) -> Odometry:
    msg = Odometry(child_frame_id='base_link')
    msg.header.frame_id, msg.header.stamp = 'map', Time(sec=int(t), nanosec=0)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    (p.x, p.y, p.z), (q.x, q.y, q.z, q.w) = TRUNK
    return msg


@pytest.fixture(scope='module')
def running(tmp_path_factory):
    node = NodeProcess('scene_publisher', {'rate': 20.0, 'links': 'markers'}, env=ros_env(),
                       run_dir=tmp_path_factory.mktemp('logs')).start()
    client = RosClient('scene_test_client')
    try:
        yield node, client
    finally:
        client.close()
        code = node.stop()
    assert code == 0, f'scene_publisher did not exit cleanly on SIGINT: {code}'


def test_the_robot_description_is_latched_with_package_uris(running):
    _, client = running
    got = client.subscribe(String, ROBOT_DESCRIPTION)
    assert client.spin_until(lambda: got, 30), 'no /robot_description'
    assert got[-1].data == scene.robot_description()


def test_each_map_becomes_the_board_markers_latched(running):
    _, client = running
    maps = client.publisher(OccupancyGrid, MAP)
    boards = client.subscribe(MarkerArray, BOARD_MARKERS)
    maps.publish(grid_to_msg(BOARD, Time()))
    assert client.spin_until(lambda: boards, 30), 'no /board_markers'
    first = boards[-1].markers
    assert first[0].action == Marker.DELETEALL and len(first) == 1 + 8 + 4 + 2
    moved = BOARD.toggled((3, 0))
    maps.publish(grid_to_msg(moved, Time()))
    assert client.spin_until(lambda: len(boards) >= 2, 10), 'the board markers did not follow /map'
    obstacles = sorted(m.id for m in boards[-1].markers if m.ns == scene.OBSTACLES)
    assert obstacles == sorted(y * 4 + x for x, y in moved.obstacles())


def test_the_links_wait_for_the_simulation_to_run_then_follow_the_joints_and_the_trunk(running):
    _, client = running
    states, odom = client.publisher(JointState, JOINT_STATES), client.publisher(Odometry, ODOM)
    robot = client.subscribe(MarkerArray, ROBOT_MARKERS)
    assert client.wait_for_subscribers(states, 30)
    for _ in range(10):                               # the same stamp: a simulation that has not started
        states.publish(joint_states(1.0))
        client.spin_once(0.05)
    assert client.node.count_subscribers(ODOM) == 0   # a viewer never counts among the start's listeners
    states.publish(joint_states(2.0))
    assert client.wait_for_subscribers(odom, 30), 'no /odom subscription once the stamps moved on'
    ok = client.spin_until(lambda: (odom.publish(odometry(2.0)), states.publish(joint_states(3.0))) and robot, 30)
    assert ok, 'no /robot_markers'
    msg = robot[-1]
    model = scene.robot_model()
    frames = model.link_matrices(scene.matrix_of(*TRUNK), ANGLES)
    expected = scene_msgs.RobotMarkers(model).update(frames, Time(), 'map').markers
    links = [m for m in msg.markers if m.ns == scene_msgs.ROBOT_NS]
    assert len(links) == len(model.visuals)
    for got, want in zip(links, expected):
        assert (got.type, got.mesh_resource, got.header.frame_id) == (want.type, want.mesh_resource, 'map')
        assert np.allclose([got.pose.position.x, got.pose.position.y, got.pose.position.z],
                           [want.pose.position.x, want.pose.position.y, want.pose.position.z], atol=1e-9)
    trails = [m for batch in robot for m in batch.markers if m.ns == scene_msgs.TRAIL_NS]
    assert trails and (trails[-1].points[0].x, trails[-1].points[0].y) == pytest.approx(TRUNK[0][:2])


@pytest.mark.parametrize('params, message', [
    ({'links': 'sideways'}, 'links must be one of auto, tf, markers'),
    ({'rate': 0.0}, 'rate'),
] + ([] if scene_msgs.tf2_available() else [({'links': 'tf'}, 'links tf needs tf2_msgs')]))
def test_bad_parameters_end_the_node_with_one_line_and_status_2(params, message, tmp_path):
    code, err = refused_at_start('scene_publisher', params, tmp_path)
    assert code == 2
    assert message in err and len(err.splitlines()) == 1 and 'Traceback' not in err
