"""scene_publisher as a real process over DDS: /robot_description, the board markers, the robot's links.

Both link routes: ``links`` markers (the module's node) and ``links`` tf (a node of its own,
read by a real /tf and /tf_static subscriber); and tf2_msgs hidden from the node
(a ``tf2_msgs`` on its PYTHONPATH that fails to import), where ``links`` auto falls back
to the markers and ``links`` tf is refused.
"""
import math
import os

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
from aco_crawl.topics import BOARD_MARKERS, JOINT_STATES, MAP, ODOM, ROBOT_DESCRIPTION, ROBOT_MARKERS, TF, TF_STATIC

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


def start_following(client, timeout: float = 30.0):
    """Publish /joint_states until the node follows /odom, then feed both; return (joint_states, odom) publishers."""
    states, odom = client.publisher(JointState, JOINT_STATES), client.publisher(Odometry, ODOM)
    assert client.wait_for_subscribers(states, timeout)
    for _ in range(10):                               # the same stamp: a simulation that has not started
        states.publish(joint_states(1.0))
        client.spin_once(0.05)
    assert client.node.count_subscribers(ODOM) == 0   # a viewer never counts among the start's listeners
    states.publish(joint_states(2.0))
    assert client.wait_for_subscribers(odom, timeout), 'no /odom subscription once the stamps moved on'
    return states, odom


def without_tf2_msgs(folder) -> dict:
    """Return a node environment where ``import tf2_msgs.msg`` fails (a failing tf2_msgs first on PYTHONPATH)."""
    package = folder / 'tf2_msgs'
    package.mkdir()
    (package / '__init__.py').write_text("raise ImportError('tf2_msgs hidden by the test')\n")
    env = ros_env()
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(folder), env.get('PYTHONPATH', '')) if p)
    return env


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
    robot = client.subscribe(MarkerArray, ROBOT_MARKERS)
    states, odom = start_following(client)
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


def resolve(transforms, frame: str, fixed: str) -> np.ndarray:
    """Return ``frame``'s 4x4 pose in ``fixed`` by chaining ``transforms`` ({child: (parent, matrix)}) up the tree."""
    if frame == fixed:
        return np.eye(4)
    parent, local = transforms[frame]
    return resolve(transforms, parent, fixed) @ local


def test_links_tf_sends_every_links_transform_on_tf_and_the_fixed_joints_latched_on_tf_static(tmp_path):
    # tf2_msgs is importable: a ROS 2 install's, or the one make venv builds (tools/build_tf2_msgs.sh)
    from rosbags.typesys import Stores, get_typestore
    from tf2_msgs.msg import TFMessage
    node = NodeProcess('scene_publisher', {'rate': 20.0, 'links': 'tf'}, remap={'__ns': '/tf_route'},
                       env=ros_env(), run_dir=tmp_path).start()          # apart from the module's node
    client = RosClient('scene_tf_client', namespace='/tf_route')
    try:
        moving = client.subscribe(TFMessage, TF)
        robot = client.subscribe(MarkerArray, ROBOT_MARKERS)
        states, odom = start_following(client)
        ok = client.spin_until(lambda: (odom.publish(odometry(2.0)), states.publish(joint_states(3.0))) and moving, 30)
        assert ok, 'no /tf'
        # /tf_static is latched: a subscriber that comes after it was sent still gets it, once
        static = client.subscribe(TFMessage, TF_STATIC)
        assert client.spin_until(lambda: static, 10), 'no latched /tf_static'
        client.spin_until(lambda: False, 0.5)
        assert len(static) == 1
        hashes = {str(info.topic_type_hash) for topic in ('/tf_route/' + TF, '/tf_route/' + TF_STATIC)
                  for info in client.node.get_publishers_info_by_topic(topic)}
    finally:
        client.close()
        code = node.stop()
    assert code == 0, f'scene_publisher did not exit cleanly on SIGINT: {code}'
    # the type RViz on a real Jazzy install subscribes to: the same RIHS01 hash as Jazzy's tf2_msgs
    assert hashes == {get_typestore(Stores.ROS2_JAZZY).hash_rihs01('tf2_msgs/msg/TFMessage')}
    model = scene.robot_model()
    transforms = {}
    for t in moving[-1].transforms + static[0].transforms:
        assert t.child_frame_id not in transforms, f'{t.child_frame_id} has two parents'
        r, p = t.transform.rotation, t.transform.translation
        transforms[t.child_frame_id] = t.header.frame_id, scene.matrix_of((p.x, p.y, p.z), (r.x, r.y, r.z, r.w))
    # REP 105: map -> odom (the identity, static) -> base_link
    assert transforms['base_link'][0] == 'odom' and transforms['odom'][0] == 'map'
    assert transforms['odom'][1] == pytest.approx(np.eye(4))
    assert resolve(transforms, 'base_link', 'map') == pytest.approx(scene.matrix_of(*TRUNK), abs=1e-9)
    assert len(moving[-1].transforms) == 1 + len(model.joint_names)
    # every link where the forward kinematics puts it, at the joints and trunk pose sent
    expected = model.link_matrices(scene.matrix_of(*TRUNK), ANGLES)
    assert set(expected) <= set(transforms)
    for link, matrix in expected.items():
        assert resolve(transforms, link, 'map') == pytest.approx(matrix, abs=1e-9), link
    assert all(m.ns == scene_msgs.TRAIL_NS for batch in robot for m in batch.markers)     # the trail alone


def test_links_auto_without_tf2_msgs_sends_the_link_markers(tmp_path):
    node = NodeProcess('scene_publisher', {'rate': 20.0}, remap={'__ns': '/auto_route'},
                       env=without_tf2_msgs(tmp_path), run_dir=tmp_path).start()
    client = RosClient('scene_auto_client', namespace='/auto_route')
    try:
        robot = client.subscribe(MarkerArray, ROBOT_MARKERS)
        states, odom = start_following(client)
        ok = client.spin_until(lambda: (odom.publish(odometry(2.0)), states.publish(joint_states(3.0))) and robot, 30)
        assert ok, 'no /robot_markers'
        assert client.node.count_publishers(TF) == 0
    finally:
        client.close()
        code = node.stop()
    assert code == 0, f'scene_publisher did not exit cleanly on SIGINT: {code}'
    assert 'the links as markers' in node.log_text()
    assert any(m.ns == scene_msgs.ROBOT_NS for m in robot[-1].markers)


@pytest.mark.parametrize('params, message, hide_tf2_msgs', [
    ({'links': 'sideways'}, 'links must be one of auto, tf, markers', False),
    ({'rate': 0.0}, 'rate', False),
    ({'links': 'tf'}, 'links tf needs tf2_msgs', True),
])
def test_bad_parameters_end_the_node_with_one_line_and_status_2(params, message, hide_tf2_msgs, tmp_path):
    env = without_tf2_msgs(tmp_path) if hide_tf2_msgs else None
    code, err = refused_at_start('scene_publisher', params, tmp_path, env=env)
    assert code == 2
    assert message in err and len(err.splitlines()) == 1 and 'Traceback' not in err
