"""aco_crawl.scene: the URDF with package:// meshes, the board as boxes, the pheromone as 0-100, the trail."""
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from aco_crawl import scene
from aco_crawl.planning.grid import Grid, parse_text_map

BOARD = parse_text_map("""
..#.
#...
...#
""")


def test_scene_imports_neither_rclpy_nor_pybullet():
    source = Path(scene.__file__).read_text()
    module_level = [line for line in source.splitlines() if line.startswith(('import ', 'from '))]
    assert not [line for line in module_level if 'rclpy' in line or 'pybullet' in line or 'sim.world' in line]


def test_the_board_geometry_is_the_simulators():
    from aco_crawl.sim import world
    assert (scene.BOX_HEIGHT, scene.WALL_HEIGHT, scene.WALL_THICKNESS) == \
        (world.BOX_HEIGHT, world.WALL_HEIGHT, world.WALL_THICKNESS)


@pytest.fixture(scope='module')
def description():
    return scene.robot_description()


def test_robot_description_is_the_simulated_urdf_with_package_mesh_uris(description):
    from aco_crawl.sim.world import stripped_urdf
    share = str(scene.icub_share())
    simulated = Path(stripped_urdf()).read_text()
    assert share not in description
    assert description == simulated.replace(f'filename="{share}/', 'filename="package://iCub/')
    meshes = [m.get('filename') for m in ET.fromstring(description).iter('mesh')]
    assert meshes and all(name.startswith('package://iCub/meshes/') for name in meshes)


def test_robot_description_has_only_links_with_inertia(description):
    links = ET.fromstring(description).findall('link')
    assert len(links) == 213 - 174
    assert all(link.find('inertial') is not None for link in links)


def test_every_mesh_uri_of_the_description_resolves_to_a_file_of_icub_models(description):
    share = scene.icub_share().resolve()
    for name in {m.get('filename') for m in ET.fromstring(description).iter('mesh')}:
        path = scene.resolve_package_uri(name)
        assert path.is_file() and share in path.parents


@pytest.mark.parametrize('uri', [
    'package://iCub/../iCub/meshes', 'package://iCub/meshes/../../../etc/passwd', 'package://../etc/passwd',
    'package://other/meshes/a.stl', 'file:///etc/passwd', 'package://iCub//etc/passwd', 'package://iCub/',
    'package://iCub/meshes/simmechanics/no_such_mesh.stl', 'package://iCub/meshes'])
def test_resolve_package_uri_refuses_anything_but_a_file_inside_the_package(uri):
    with pytest.raises(ValueError):
        scene.resolve_package_uri(uri)


def test_an_obstacle_box_stands_on_each_obstacle_cell_with_the_cells_occupancy_index():
    boxes = scene.obstacle_boxes(BOARD)
    assert [(b.id % BOARD.width, b.id // BOARD.width) for b in boxes] == \
        sorted(BOARD.obstacles(), key=lambda c: (c[1], c[0]))
    for box in boxes:
        cell = (box.id % BOARD.width, box.id // BOARD.width)
        assert box.centre == pytest.approx((*BOARD.cell_center(cell), scene.BOX_HEIGHT / 2))
        assert box.size == (BOARD.resolution, BOARD.resolution, scene.BOX_HEIGHT)
        assert box.ns == scene.OBSTACLES and box.colour == scene.BOX_COLOUR


def test_a_free_board_has_no_obstacle_boxes():
    assert scene.obstacle_boxes(Grid(np.zeros((2, 3), bool))) == []


def test_the_walls_close_the_board_outside_its_cells():
    grid = Grid(np.zeros((3, 4), bool), resolution=0.5)        # 2 m by 1.5 m
    walls = scene.wall_boxes(grid)
    t = scene.WALL_THICKNESS
    spans = [(b.centre[0] - b.size[0] / 2, b.centre[0] + b.size[0] / 2,
              b.centre[1] - b.size[1] / 2, b.centre[1] + b.size[1] / 2) for b in walls]   # x0, x1, y0, y1
    assert [b.id for b in walls] == [0, 1, 2, 3]
    assert spans == [pytest.approx((-t, 2 + t, -t, 0)), pytest.approx((-t, 2 + t, 1.5, 1.5 + t)),
                     pytest.approx((-t, 0, 0, 1.5)), pytest.approx((2, 2 + t, 0, 1.5))]
    assert all(b.centre[2] == scene.WALL_HEIGHT / 2 and b.size[2] == scene.WALL_HEIGHT for b in walls)


def test_the_floor_is_a_chess_board_of_one_tile_per_cell():
    tiles = scene.floor_boxes(BOARD)
    assert len(tiles) == BOARD.width * BOARD.height
    assert [t.id for t in tiles] == list(range(len(tiles)))
    assert tiles[0].colour == scene.DARK_TILE_COLOUR and tiles[1].colour == scene.LIGHT_TILE_COLOUR
    assert tiles[BOARD.width].colour == scene.LIGHT_TILE_COLOUR
    assert all(t.centre[2] + t.size[2] / 2 == pytest.approx(scene.TILE_THICKNESS) for t in tiles)


def test_board_boxes_follow_a_rotated_and_shifted_origin():
    grid = Grid(np.array([[False, True]]), resolution=0.4, origin=(1.0, 2.0, math.pi / 2))
    (box,) = scene.obstacle_boxes(grid)
    assert box.centre[:2] == pytest.approx(grid.cell_center((1, 0)))
    assert box.centre[:2] == pytest.approx((1.0 - 0.2, 2.0 + 0.6))
    assert box.quaternion == pytest.approx((0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)))
    south = scene.wall_boxes(grid)[0]
    assert south.centre[:2] == pytest.approx((1.0 + scene.WALL_THICKNESS / 2, 2.0 + 0.4))
    assert {len(scene.board_boxes(grid))} == {2 + 4 + 1}


def test_pheromone_is_scaled_proportionally_to_its_maximum():
    tau = [0.0, 1.0, 2.5, 5.0, 4.999, 0.04]
    assert scene.pheromone_values(tau, 3, 2).tolist() == [0, 20, 50, 100, 100, 1]
    assert scene.pheromone_values(tau, 3, 2).dtype == np.int8


def test_pheromone_in_rows_is_the_same_as_flat():
    tau = np.arange(6.0).reshape(2, 3)
    assert scene.pheromone_values(tau, 3, 2).tolist() == scene.pheromone_values(tau.ravel(), 3, 2).tolist()


def test_uniform_pheromone_is_100_everywhere_and_none_is_0():
    assert scene.pheromone_values(np.full(4, 10.0), 2, 2).tolist() == [100] * 4
    assert scene.pheromone_values(np.zeros(4), 2, 2).tolist() == [0] * 4


def test_pheromone_on_obstacles_is_unknown():
    values = scene.pheromone_values(np.full(12, 3.0), BOARD.width, BOARD.height, BOARD.occupied)
    assert [(i % BOARD.width, i // BOARD.width) for i in np.nonzero(values == -1)[0]] == \
        sorted(BOARD.obstacles(), key=lambda c: (c[1], c[0]))


@pytest.mark.parametrize('tau, width, height', [
    ([1.0, 2.0, 3.0], 2, 2), ([1.0, -1.0], 2, 1), ([1.0, math.nan], 2, 1), ([math.inf, 1.0], 2, 1), ([], 0, 0)])
def test_bad_pheromone_is_a_value_error(tau, width, height):
    with pytest.raises(ValueError):
        scene.pheromone_values(tau, width, height)


def test_a_trail_keeps_a_point_per_spacing_and_at_most_max_points():
    trail = scene.Trail(spacing=0.1, max_points=3)
    kept = [trail.add(x, 0.0, 0.3) for x in (0.0, 0.05, 0.1, 0.3, 0.31, 0.5, 0.7)]
    assert kept == [True, False, True, True, False, True, True]
    assert trail.points == [(0.3, 0.0, 0.3), (0.5, 0.0, 0.3), (0.7, 0.0, 0.3)]
    assert trail.add(math.nan, 0.0, 0.0) is False


# --- the robot's links ------------------------------------------------------------
@pytest.fixture(scope='module')
def model(description):
    return scene.RobotModel(description)


def test_base_link_in_the_root_link_is_the_simulators_frame():
    from aco_crawl.sim import world
    assert np.array_equal(scene.ROOT_TO_BASE, world._ROOT_TO_BASE)


def test_the_model_has_every_link_joint_and_visual_of_the_urdf(model):
    assert len(model.links) == 39 and len(model.joints) == 38 and model.root == scene.ROOT_LINK
    assert len(model.joint_names) == 32 and len(model.visuals) == 39
    meshes = [v.mesh for v in model.visuals if v.mesh]
    assert meshes and all(m.startswith('package://iCub/meshes/') for m in meshes)
    from aco_crawl.locomotion import icub
    assert set(icub.JOINTS) <= set(model.joint_names)


def test_link_poses_are_pybullets_link_frames_for_any_joints_and_trunk_pose(model):
    """The forward kinematics against PyBullet's own (getLinkStates' URDF link frames), 1e-6 m and rad."""
    import pybullet as p
    from aco_crawl.sim.world import stripped_urdf
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(stripped_urdf(), [0, 0, 0], useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                          physicsClientId=client)
        rng = np.random.default_rng(3)
        angles, links = {}, {}
        for i in range(p.getNumJoints(body, physicsClientId=client)):
            info = p.getJointInfo(body, i, physicsClientId=client)
            links[i] = info[12].decode()
            if info[2] == p.JOINT_REVOLUTE:
                angles[info[1].decode()] = float(rng.uniform(-1.2, 1.2))
                p.resetJointState(body, i, angles[info[1].decode()], physicsClientId=client)
        position, quaternion = (1.5, -0.7, 0.42), p.getQuaternionFromEuler((0.1, -0.3, 2.2))
        root = scene.matrix_of(position, quaternion) @ scene.root_in_base()
        root_pos, root_q = scene.pose_of(root)
        inertial = p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
        p.resetBasePositionAndOrientation(body, *p.multiplyTransforms(root_pos, root_q, *inertial),
                                          physicsClientId=client)
        states = p.getLinkStates(body, list(links), physicsClientId=client)
    finally:
        p.disconnect(client)
    poses = model.link_poses(position, quaternion, angles)
    for i, link in links.items():
        assert poses[link][0] == pytest.approx(states[i][4], abs=1e-6)
        assert abs(np.dot(poses[link][1], states[i][5])) == pytest.approx(1.0, abs=1e-6)


def test_a_joint_not_given_or_not_finite_stays_at_zero(model):
    zero = model.link_poses((0, 0, 0), (0, 0, 0, 1), {})
    odd = model.link_poses((0, 0, 0), (0, 0, 0, 1), {'l_elbow': math.nan})
    assert all(np.allclose(zero[k][0], odd[k][0]) for k in zero)


def test_matrix_and_quaternion_round_trip():
    for rpy in ((0.0, 0.0, 0.0), (math.pi, 0.0, 0.0), (0.3, -1.2, 2.9), (0.0, math.pi / 2, 0.0)):
        m = scene.rpy_matrix(*rpy)
        assert scene.quaternion_matrix(scene.matrix_quaternion(m)) == pytest.approx(m, abs=1e-12)


def test_a_urdf_that_is_not_one_tree_is_a_value_error():
    with pytest.raises(ValueError):
        scene.RobotModel('<robot name="r"><link name="a"/><link name="b"/></robot>')
    with pytest.raises(ValueError):
        scene.RobotModel('not xml')
