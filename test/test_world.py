"""The PyBullet world: the real iCub's mass, its hands and knees on the floor, boxes from a grid, collisions."""
import numpy as np
import pytest

from aco_crawl.locomotion import icub
from aco_crawl.planning.grid import parse_text_map

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope='module')
def world():
    from aco_crawl.sim.world import World
    w = World()
    yield w
    w.close()


@pytest.fixture
def settled(world):
    world.set_grid(np.zeros((1, 1), bool), 20.0, (-10.0, -10.0, 0.0))   # a floor with far walls
    world.reset_robot(0.0, 0.0, 0.0)
    world.settle(1.5)
    return world


def test_total_mass_is_the_real_icub(world):
    assert world.mass == pytest.approx(33.06, abs=0.1)


def test_every_crawl_joint_is_in_the_model(world):
    assert len(world.joint_ids) == len(icub.JOINTS)


def test_robot_rests_on_hands_and_knees(settled):
    links = set(settled.contact_links())
    assert {'l_hand', 'r_hand', 'l_lower_leg', 'r_lower_leg'} <= links
    assert not links & {'chest', 'root_link', 'head', 'l_foot', 'r_foot'}
    assert not settled.fallen()


def test_load_sensors_carry_the_body_weight(settled):
    loads = settled.loads
    assert all(loads[name] > 10.0 for name in icub.LIMB_LOAD), loads
    assert sum(loads.values()) == pytest.approx(33.06 * 9.81, rel=0.25)


def test_trunk_frame_points_forward_and_reports_head_up_pitch(settled):
    trunk = settled.trunk()
    head = settled.link_position('head')
    forward = trunk.rotation[:, 0]
    assert np.dot(head[:2] - trunk.position[:2], forward[:2]) > 0.05      # the head is ahead
    assert -0.6 < trunk.rpy[1] < 0.0                                      # pitched head-up


def test_reset_robot_faces_the_given_heading(world):
    world.set_grid(np.zeros((1, 1), bool), 20.0, (-10.0, -10.0, 0.0))
    world.reset_robot(1.0, 2.0, 1.2)
    trunk = world.trunk()
    assert trunk.heading == pytest.approx(1.2, abs=0.02)
    assert trunk.position[:2] == pytest.approx([1.0, 2.0], abs=0.02)


def test_boxes_follow_the_grid(world):
    grid = parse_text_map('#..\n...\n.##\n')
    world.set_map(grid)
    assert world.boxes == [(0, 2), (1, 0), (2, 0)]
    assert world.cell_centre(1, 0) == pytest.approx((1.5, 0.5))
    world.set_map(grid.toggled((0, 2)).toggled((1, 1)))
    assert world.boxes == [(1, 0), (1, 1), (2, 0)]


def test_collision_with_a_box_is_detected_and_counted(world):
    world.set_grid(np.array([[False, True]]), 0.5, (0.0, 0.0, 0.0))    # a box on cell (1, 0)
    before = world.collision_count
    world.reset_robot(0.05, 0.25, 0.0)                  # facing the box, 0.2 m short of it
    for _ in range(600):
        world.step()
        if world.collision_count > before:
            break
    world.reset_robot(0.75, 0.25, 0.0)                  # inside the box: certainly touching
    world.step()
    assert world.collision_count > before
    assert world.last_collision.obstacle == 'box 1,0'


def test_render_gives_an_rgb_image(world):
    image = world.render(64, 48)
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8 and image.std() > 1.0
