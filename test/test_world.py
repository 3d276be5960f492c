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


def test_joint_map_names_the_models_joints_with_their_limits(world):
    import pybullet as p
    names = [p.getJointInfo(world.robot, i, physicsClientId=world.client)[1].decode() for i in world.joint_ids]
    assert names == list(icub.JOINTS)
    for name, (lo, hi) in zip(icub.JOINTS, world.limits):
        assert icub.JOINT_LIMITS[name] == pytest.approx((lo, hi), abs=1e-4), name


def test_crawl_posture_is_inside_every_joint_limit_with_the_margin():
    for name, q in icub.CRAWL_POSTURE.items():
        lo, hi = icub.JOINT_LIMITS[name]
        assert lo + icub.LIMIT_MARGIN <= q <= hi - icub.LIMIT_MARGIN, name


def test_the_hands_collide_as_palm_boxes(world):
    import pybullet as p
    for name in world_module().PALM_BOXES:
        shape = p.getCollisionShapeData(world.robot, world._link_index[name], physicsClientId=world.client)
        assert shape[0][2] == p.GEOM_BOX, name


def test_wrist_levelling_keeps_the_palm_level_while_the_arm_sweeps(world):
    import pybullet as p
    k = {name: i for i, name in enumerate(icub.JOINTS)}

    def palm_normal(sweep, level):
        q = icub.posture()
        q[k['l_shoulder_pitch']] += sweep
        for joint, gain in icub.WRIST_LEVELLING.items():
            q[k[f'l_{joint}']] += level * gain * sweep
        world.reset_robot(0.0, 0.0, 0.0, pitch=-0.2, height=0.32, joints=q)
        state = p.getLinkState(world.robot, world._link_index['l_hand'], computeForwardKinematics=1,
                               physicsClientId=world.client)
        return np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)[:, 1]   # the palm normal

    level = palm_normal(0.0, 1.0)
    for sweep in (-0.2, 0.2):
        tilt = np.degrees(np.arccos(np.clip(np.dot(level, palm_normal(sweep, 1.0)), -1, 1)))
        unlevelled = np.degrees(np.arccos(np.clip(np.dot(level, palm_normal(sweep, 0.0)), -1, 1)))
        assert tilt < 2.0 and unlevelled > 8.0, (sweep, tilt, unlevelled)


def test_motors_never_move_faster_than_the_velocity_limits(settled):
    k = icub.JOINTS.index('l_hip_pitch')
    q = settled.targets.copy()
    q[k] = q[k] - 1.0                                   # a 1 rad jump of the target
    settled.set_targets(q)
    fastest = 0.0
    for _ in range(60):
        settled.step()
        fastest = max(fastest, abs(settled.joint_states()[1][k]))
    assert 0.5 * icub.VELOCITY_LIMITS['l_hip_pitch'] < fastest <= 1.05 * icub.VELOCITY_LIMITS['l_hip_pitch']


def test_the_motor_targets_set_by_position_step_as_the_keyword_call_with_pybullets_defaults_does(world):
    """World.set_targets passes targetVelocity 0 and velocityGain 1 by position: PyBullet's defaults, bit for bit."""
    import pybullet as p

    def by_keyword(positions, names=None):
        world.commanded = np.asarray(positions, float).copy()
        world.targets = np.clip(world.commanded, world.limits[:, 0], world.limits[:, 1])
        for i, q, force, speed in zip(world.joint_ids, world.targets.tolist(), world.forces, world.max_velocities):
            p.setJointMotorControl2(world.robot, i, p.POSITION_CONTROL, targetPosition=q, force=force,
                                    positionGain=world._step_gain, maxVelocity=speed, **world._p)

    def run(set_targets):
        world.set_grid(np.zeros((1, 1), bool), 20.0, (-10.0, -10.0, 0.0))
        world.reset_robot(0.0, 0.0, 0.0)
        world.settle(0.3)
        for k in range(100):
            set_targets(icub.posture() + 0.1 * np.sin(0.05 * k))
            for _ in range(3):
                world.step()
        return (p.getBasePositionAndOrientation(world.robot, **world._p),
                [np.asarray(values).tolist() for values in world.joint_states()])
    assert run(world.set_targets) == run(by_keyword)


def test_ground_truth_sees_the_robot_supported_at_rest(settled):
    for _ in range(240):
        settled.step()
    summary = settled.truth.summary()
    assert summary['limbs_down_share'][4] == pytest.approx(1.0)
    assert summary['feet_down_share'] == 0.0
    assert summary['stance_slip_median_max_mps'] < 0.005
    assert summary['normal_force_p95_bw'] == pytest.approx(1.0, abs=0.15)
    assert summary['clipped_share'] == 0.0


def world_module():
    from aco_crawl.sim import world
    return world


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


def test_a_build_told_to_stop_ends_with_build_cancelled_before_its_boxes(world):
    from aco_crawl.sim.world import BuildCancelled
    asked = []

    def cancelled():
        asked.append(1)
        return len(asked) > 3                       # partway through the board's tiles
    with pytest.raises(BuildCancelled):
        world.set_grid(np.ones((6, 6), bool), 0.5, cancelled=cancelled)
    assert world.boxes == []
    world.set_grid(np.ones((2, 2), bool), 0.5)     # the next build starts afresh
    assert world.boxes == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_the_physics_real_time_factor_times_step_simulation_alone(settled):
    import time
    steps, sim0, physics0 = 240, settled.sim_time, settled.physics_wall_s
    wall0 = time.perf_counter()
    for _ in range(steps):
        settled.step()
    wall = time.perf_counter() - wall0
    physics = settled.physics_wall_s - physics0
    assert settled.sim_time - sim0 == pytest.approx(steps * settled.time_step)
    assert 0.0 < physics < wall                     # the contact queries and the loads are left out
    assert settled.physics_real_time_factor > 0.0


def test_a_timed_step_splits_its_cpu_time_and_steps_as_an_untimed_one_does(world):
    """cpu_timing only reads clocks: two runs from one state, one timed, end in the same state bit for bit."""
    import pybullet as p

    def run(timing: bool):
        world.set_grid(np.zeros((1, 1), bool), 20.0, (-10.0, -10.0, 0.0))
        world.reset_robot(0.0, 0.0, 0.0)
        world.settle(0.5)
        before = dict(world.cpu_s)
        world.cpu_timing = timing
        for k in range(120):
            world.set_targets(icub.posture() + 0.05 * np.sin(0.1 * k))
            world.step()
        world.cpu_timing = False
        spent = {part: world.cpu_s[part] - before[part] for part in before}
        joints = [np.asarray(values).tolist() for values in world.joint_states()]
        state = p.getBasePositionAndOrientation(world.robot, **world._p), joints, dict(world.loads)
        return spent, state
    untimed, state = run(False)
    timed, timed_state = run(True)
    assert timed_state == state
    assert all(value == 0.0 for value in untimed.values())
    assert timed['physics'] > timed['ground_truth'] > 0.0 and timed['world_other'] > 0.0


def test_collision_with_a_box_is_detected_and_counted(world):
    occupied = np.zeros((4, 4), bool)
    occupied[1, 3] = True                               # a box on cell (3, 1): x 1.5-2.0, y 0.5-1.0
    world.set_grid(occupied, 0.5, (0.0, 0.0, 0.0))
    world.reset_robot(0.6, 0.75, 0.0)                   # facing the box, its head about 0.2 m short of it
    before = world.collision_count
    for _ in range(120):
        world.step()
    assert world.collision_count == before, world.last_collision   # near a box is no collision
    world.reset_robot(1.75, 0.75, 0.0)                  # inside the box: certainly touching
    world.step()
    assert world.collision_count > before
    assert world.last_collision.obstacle == 'box 3,1'


def test_render_gives_an_rgb_image(world):
    image = world.render(64, 48)
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8 and image.std() > 1.0


def test_a_gif_is_written_from_arrays_and_from_frames_kept_on_a_palette(world, tmp_path):
    from PIL import Image

    from aco_crawl.sim.world import gif_frame, save_gif
    rgb = world.render(64, 48)
    kept = gif_frame(255 - rgb)                             # another picture: Pillow merges identical frames
    assert kept.mode == 'P' and kept.size == (64, 48)
    save_gif([rgb, kept, rgb], str(tmp_path / 'run.gif'), fps=4.0)
    with Image.open(tmp_path / 'run.gif') as gif:
        assert gif.n_frames == 3 and gif.size == (64, 48)


def test_every_new_contact_is_taken_once_and_agrees_with_the_count(world):
    world.set_grid(np.ones((3, 3), bool), 0.5, (0.0, 0.0, 0.0))    # boxes all around and under the robot
    world.reset_robot(0.75, 0.75, 0.0)
    world.take_collisions()
    before = world.collision_count
    world.step()
    taken = world.take_collisions()
    assert len(taken) > 1                                          # many contacts start in one step
    assert [hit.count for hit in taken] == list(range(before + 1, world.collision_count + 1))
    assert world.take_collisions() == []                           # each is taken once


def test_a_box_on_the_robots_cells_waits_until_the_robot_has_left_them(world):
    occupied = np.zeros((8, 10), bool)
    world.set_grid(occupied, 1.0, (0.0, 0.0, 0.0))
    world.reset_robot(7.5, 5.5, 0.0)
    world.settle(0.5)
    occupied[5, 7] = occupied[2, 2] = True                          # one box onto the robot, one far from it
    assert world.set_grid(occupied, 1.0, (0.0, 0.0, 0.0), spare_robot=True) == [(7, 5)]
    assert world.boxes == [(2, 2)] and world.deferral.pending == {(7, 5)}
    world.take_collisions()
    count = world.collision_count
    for _ in range(48):
        world.step()
    assert world.collision_count == count and world.build_deferred() == []    # still on it: no box
    world.place_trunk(4.5, 2.5)
    assert world.build_deferred() == [(7, 5)]
    assert world.boxes == [(2, 2), (7, 5)] and not world.deferral.pending


def test_an_impedance_joint_gets_its_spring_and_damper_torque_and_the_ground_truth_sees_it():
    from aco_crawl.sim.world import World
    k = icub.JOINTS.index('torso_yaw')
    with World(impedance={'torso_yaw': (400.0, 5.0)}) as w:
        w.reset_robot()
        w.settle(0.5)
        q = w.targets.copy()
        q[k] += 0.05
        w.set_targets(q)
        angle, speed = (float(v[k]) for v in w.joint_states()[:2])
        w.step()
        expected = 400.0 * (w.targets[k] - angle) - 5.0 * speed
        assert w.joint_states()[2][k] == pytest.approx(expected) and abs(expected) > 10.0
        for _ in range(240):
            w.step()
        assert abs(w.joint_states()[0][k] - w.targets[k]) < 0.05      # it moves towards its target
        q[k] += 1.0                                                    # a 1 rad step: held at the 40 N·m cap
        w.set_targets(q)
        w.truth.reset()
        w.step()
        assert w.joint_states()[2][k] == pytest.approx(icub.FORCE_LIMITS['torso_yaw'])
        assert w.truth.summary()['torque_cap_share']['torso_yaw'] == 1.0
    with pytest.raises(ValueError, match='not a joint'):
        World(impedance={'tail': (1.0, 0.0)})


def test_targets_by_name_take_the_named_joints_and_refuse_one_the_icub_has_not(settled):
    before = settled.commanded.copy()
    settled.set_targets([0.1, -0.2], ['torso_yaw', 'l_elbow'])
    changed = np.flatnonzero(settled.commanded != before)
    assert sorted(icub.JOINTS[k] for k in changed) == ['l_elbow', 'torso_yaw']
    assert settled.commanded[icub.JOINTS.index('l_elbow')] == -0.2
    with pytest.raises(ValueError, match="'tail' is not a joint of the iCub"):
        settled.set_targets([0.0], ['tail'])
