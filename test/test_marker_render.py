"""analysis.marker_render: a bag's /board_markers and /robot_markers (or /tf) drawn offscreen, its one-line errors."""
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from PIL import Image
from rclpy.serialization import serialize_message

from aco_crawl import scene
from aco_crawl.analysis import marker_render
from aco_crawl.bag import BagWriter
from aco_crawl.msgs import scene as scene_msgs
from aco_crawl.planning.grid import parse_text_map

BOARD = parse_text_map("""
.#.
...
""")
MARKERS = 'visualization_msgs/msg/MarkerArray'


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    model = scene.robot_model()
    robot = scene_msgs.RobotMarkers(model)
    base = scene.matrix_of((1.5, 0.5, 0.35), (0.0, 0.0, 0.0, 1.0))
    path = tmp_path_factory.mktemp('markers') / 'bag'
    with BagWriter(path) as writer:
        writer.add_topic('/board_markers', MARKERS)
        writer.add_topic('/robot_markers', MARKERS)
        writer.write('/board_markers', 0, serialize_message(scene_msgs.board_markers(BOARD, Time())))
        for k in range(3):
            frames = model.link_matrices(base, {'l_elbow': 0.3 * k})
            msg = robot.update(frames, Time(sec=k), 'map', trail=[(0.5 + 0.1 * i, 0.5, 0.35) for i in range(10)])
            writer.write('/robot_markers', (k + 1) * 10**9, serialize_message(msg))
    return path


def test_the_markers_at_a_time_are_the_last_board_and_the_robot_then(bag):
    board, robot, when = marker_render.scene_markers(bag, at_s=1.5)
    assert len(board) == 6 + 4 + 1 and when == pytest.approx(1.0)
    assert len(robot) == len(scene.robot_model().visuals) + 1          # the links and the trail


def test_the_picture_shows_the_obstacle_box_and_the_robot(bag, tmp_path):
    png = tmp_path / 'scene.png'
    board, robot, _ = marker_render.scene_markers(bag)
    marker_render.render(board, robot, png, size=(320, 240))
    pixels = np.asarray(Image.open(png).convert('RGB')).astype(int)
    assert pixels.shape == (240, 640, 3)
    box = (abs(pixels - np.array(scene.BOX_COLOUR[:3]) * 255).max(axis=2) < 60).mean()
    assert box > 0.002, box                                            # the obstacle's colour is drawn
    assert (pixels.std(axis=(0, 1)) > 20).all()                        # not a blank picture


def test_a_bag_of_tf_gets_its_robot_from_the_description_at_the_transforms_then(bag, tmp_path):
    # scene_publisher's links tf: /robot_description, /tf_static once, /tf, the trail alone on /robot_markers
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage
    model = scene.robot_model()
    base = scene.matrix_of((1.5, 0.5, 0.35), (0.0, 0.0, 0.0, 1.0))
    path = tmp_path / 'bag'
    with BagWriter(path) as writer:
        for topic, msgtype in (('/board_markers', MARKERS), ('/robot_markers', MARKERS),
                               ('/robot_description', 'std_msgs/msg/String'), ('/tf', 'tf2_msgs/msg/TFMessage'),
                               ('/tf_static', 'tf2_msgs/msg/TFMessage')):
            writer.add_topic(topic, msgtype)
        writer.write('/robot_description', 0, serialize_message(String(data=scene.robot_description())))
        writer.write('/board_markers', 0, serialize_message(scene_msgs.board_markers(BOARD, Time())))
        trail = scene_msgs.RobotMarkers(model).trail_message([(0.5, 0.5, 0.35), (1.5, 0.5, 0.35)], Time(), 'map')
        for k in range(3):
            moving, static = scene_msgs.link_transforms(model, 'map', base, {'l_elbow': 0.3 * k}, Time(sec=k))
            if k == 0:
                writer.write('/tf_static', 10**9, serialize_message(TFMessage(transforms=static)))
            writer.write('/tf', (k + 1) * 10**9, serialize_message(TFMessage(transforms=moving)))
            writer.write('/robot_markers', (k + 1) * 10**9, serialize_message(trail))
    board, robot, when = marker_render.scene_markers(path, at_s=1.5)
    _, from_markers, _ = marker_render.scene_markers(bag, at_s=1.5)           # the markers route, the same pose
    assert len(board) == 6 + 4 + 1 and when == pytest.approx(1.0)
    assert len(robot) == len(model.visuals) + 1                              # the links and the trail
    for got, want in zip(robot[:-1], from_markers[:-1]):
        assert (got.type, got.mesh_resource) == (want.type, want.mesh_resource)
        assert [got.pose.position.x, got.pose.position.y, got.pose.position.z] == pytest.approx(
            [want.pose.position.x, want.pose.position.y, want.pose.position.z], abs=1e-9)


def test_a_bag_without_markers_or_no_bag_is_one_line_and_status_2(tmp_path, capsys):
    empty = tmp_path / 'empty'
    with BagWriter(empty) as writer:
        writer.add_topic('/odom', 'nav_msgs/msg/Odometry')
    assert marker_render.main([str(empty), str(tmp_path / 'a.png')]) == 2
    assert marker_render.main([str(tmp_path / 'none'), str(tmp_path / 'a.png')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and 'no /board_markers' in err[0] and 'no bag at' in err[1]
