"""aco_crawl.msgs.scene: the pheromone grid, the board markers, the robot's link markers and transforms."""
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker

from aco_crawl import scene
from aco_crawl.msgs import scene as scene_msgs
from aco_crawl.planning.grid import parse_text_map

BOARD = parse_text_map("""
..#.
#...
...#
""")
STAMP = Time(sec=3, nanosec=5)


@pytest.fixture(scope='module')
def model():
    return scene.robot_model()


def test_the_pheromone_grid_has_the_maps_geometry_and_0_to_100():
    tau = np.arange(12, dtype=float) + 1.0
    msg = scene_msgs.pheromone_to_msg(BOARD, tau, STAMP)
    assert (msg.info.width, msg.info.height, msg.header.frame_id, msg.header.stamp) == (4, 3, 'map', STAMP)
    assert list(msg.data) == scene.pheromone_values(tau, 4, 3, BOARD.occupied).tolist()
    assert max(msg.data) == 100 and list(msg.data).count(-1) == len(BOARD.obstacles())


def test_the_board_markers_clear_the_last_board_then_draw_every_box():
    msg = scene_msgs.board_markers(BOARD, STAMP)
    assert msg.markers[0].action == Marker.DELETEALL
    boxes = scene.board_boxes(BOARD)
    assert len(msg.markers) == 1 + len(boxes) == 1 + 12 + 4 + 3
    for marker, box in zip(msg.markers[1:], boxes):
        assert (marker.ns, marker.id, marker.type, marker.header.frame_id) == (box.ns, box.id, Marker.CUBE, 'map')
        assert (marker.pose.position.x, marker.pose.position.y, marker.pose.position.z) == pytest.approx(box.centre)
        assert (marker.scale.x, marker.scale.y, marker.scale.z) == pytest.approx(box.size)
        assert (marker.color.r, marker.color.g, marker.color.b, marker.color.a) == pytest.approx(box.colour)


def test_the_robot_markers_are_every_links_mesh_at_its_pose_and_the_trail(model):
    markers = scene_msgs.RobotMarkers(model)
    angles = {'l_elbow': 0.8, 'torso_yaw': -0.2}
    base = scene.matrix_of((1.0, 2.0, 0.4), (0.0, 0.0, math.sin(0.3), math.cos(0.3)))
    frames = model.link_matrices(base, angles)
    msg = markers.update(frames, STAMP, 'map', trail=[(0, 0, 0.4), (1.0, 2.0, 0.4)])
    robot, trail = msg.markers[:-1], msg.markers[-1]
    assert len(robot) == len(model.visuals)
    assert all(m.header.frame_id == 'map' and m.header.stamp == STAMP for m in msg.markers)
    meshes = [m for m in robot if m.type == Marker.MESH_RESOURCE]
    assert meshes and all(m.mesh_resource.startswith('package://iCub/meshes/') for m in meshes)
    assert all(scene.resolve_package_uri(m.mesh_resource).is_file() for m in meshes)
    for marker, (visual, (position, quaternion)) in zip(robot, model.visual_poses(frames)):
        assert (marker.pose.position.x, marker.pose.position.y, marker.pose.position.z) == pytest.approx(position)
    assert trail.type == Marker.LINE_STRIP and [(p.x, p.y) for p in trail.points] == [(0, 0), (1.0, 2.0)]
    again = markers.update(frames, STAMP, 'map')
    assert len(again.markers) == len(model.visuals)                 # no new trail: the viewer keeps its own


def test_the_transforms_chain_back_to_every_links_pose(model):
    angles = {'r_knee': -1.5, 'l_shoulder_pitch': -1.0}
    base = scene.matrix_of((0.5, 0.5, 0.35), (0.0, 0.1, 0.0, math.sqrt(1 - 0.01)))
    moving, static = scene_msgs.link_transforms(model, 'map', base, angles, STAMP)
    # REP 105: map -> odom (the identity: the odometry is the ground truth) -> base_link
    assert (moving[0].header.frame_id, moving[0].child_frame_id) == ('odom', 'base_link')
    assert (static[0].header.frame_id, static[0].child_frame_id) == ('map', 'odom')
    assert len(moving) == 1 + len(model.joint_names) and len(static) == 2 + 6
    parents = {}
    for t in moving + static:
        r, p = t.transform.rotation, t.transform.translation
        parents[t.child_frame_id] = t.header.frame_id, scene.matrix_of((p.x, p.y, p.z), (r.x, r.y, r.z, r.w))

    def resolve(name):
        if name == 'map':
            return np.eye(4)
        parent, local = parents[name]
        return resolve(parent) @ local
    expected = model.link_matrices(base, angles)
    for link, matrix in expected.items():
        assert resolve(link) == pytest.approx(matrix, abs=1e-9)


def test_tf_message_holds_the_transforms_and_is_jazzys_tf2_msgs(model):
    # tf2_msgs is importable: a ROS 2 install's, or the one make venv builds (tools/build_tf2_msgs.sh)
    from rosbags.typesys import Stores, get_typestore
    from tf2_msgs.msg import TFMessage
    assert scene_msgs.tf2_available()
    moving, _ = scene_msgs.link_transforms(model, 'map', np.eye(4), {}, STAMP)
    msg = scene_msgs.tf_message(moving)
    assert isinstance(msg, TFMessage) and list(msg.transforms) == moving
    # its type description (the RIHS01 hash rclpy sends with every /tf publisher) is Jazzy's
    import tf2_msgs                                                 # PREFIX/lib/pythonX.Y/site-packages/tf2_msgs
    description = Path(tf2_msgs.__file__).parents[4] / 'share' / 'tf2_msgs' / 'msg' / 'TFMessage.json'
    hashes = {h['type_name']: h['hash_string'] for h in json.loads(description.read_text())['type_hashes']}
    store = get_typestore(Stores.ROS2_JAZZY)
    assert hashes == {name: store.hash_rihs01(name) for name in hashes}
    assert set(hashes) >= {'tf2_msgs/msg/TFMessage', 'geometry_msgs/msg/TransformStamped'}


def test_tf_message_is_none_without_tf2_msgs(monkeypatch):
    monkeypatch.setitem(sys.modules, 'tf2_msgs', None)            # import tf2_msgs fails
    monkeypatch.setitem(sys.modules, 'tf2_msgs.msg', None)
    assert not scene_msgs.tf2_available()
    assert scene_msgs.tf_message([]) is None
