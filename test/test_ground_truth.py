"""GroundTruth measures contacts, slip, floor load, torque caps, clipping and gait phases on scripted scenes."""
import math

import numpy as np
import pybullet as p
import pytest

from aco_crawl.sim.ground_truth import GroundTruth

DT = 1.0 / 240.0
HALF = 0.1          # box half extent (m)
BOX_KG = 2.0


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=cid)
    p.setPhysicsEngineParameter(fixedTimeStep=DT, physicsClientId=cid)
    yield cid
    p.disconnect(cid)


def _floor(cid, friction=0.8):
    plane = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid), physicsClientId=cid)
    p.changeDynamics(plane, -1, lateralFriction=friction, physicsClientId=cid)
    return plane


def _box(cid, z=HALF, friction=0.8):
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[HALF] * 3, physicsClientId=cid)
    box = p.createMultiBody(BOX_KG, col, basePosition=[0, 0, z], physicsClientId=cid)
    p.changeDynamics(box, -1, lateralFriction=friction, physicsClientId=cid)
    return box


def _sphere(cid, radius=0.1, friction=0.8):
    col = p.createCollisionShape(p.GEOM_SPHERE, radius=radius, physicsClientId=cid)
    ball = p.createMultiBody(BOX_KG, col, basePosition=[0, 0, radius], physicsClientId=cid)
    p.changeDynamics(ball, -1, lateralFriction=friction, physicsClientId=cid)
    return ball


def _truth(cid, body, floor, limbs=None, **joints):
    """Return a GroundTruth of a jointless body whose base (link -1) is limb LA."""
    args = dict(joint_ids=[], joint_names=[], lower=[], upper=[], torque_caps=[])
    args.update(joints)
    return GroundTruth(cid, body, [floor], limbs or {'LA': [-1]}, [], mass_kg=BOX_KG, time_step=DT, **args)


def _run(cid, truth, steps, before=None, commanded=(), applied=()):
    for i in range(steps):
        if before:
            before(i)
        p.stepSimulation(physicsClientId=cid)
        truth.record(commanded, applied)


def test_a_box_resting_on_the_floor_is_down_without_slip(client):
    floor, box = _floor(client), _box(client)
    truth = _truth(client, box, floor)
    _run(client, truth, 120)          # settle
    truth.reset()
    _run(client, truth, 240)
    s = truth.summary()
    assert s['limbs_down_share'] == pytest.approx([0.0, 1.0])
    assert s['duty_factor']['LA'] == 1.0
    assert s['stance_slip_median_mps']['LA'] < 0.002
    assert s['slip_over_2cm_share'] == 0.0
    assert s['seconds'] == pytest.approx(1.0)


def test_normal_force_at_rest_is_one_body_weight(client):
    floor, box = _floor(client), _box(client)
    truth = _truth(client, box, floor)
    _run(client, truth, 120)
    truth.reset()
    _run(client, truth, 240)
    s = truth.summary()
    assert s['normal_force_p95_bw'] == pytest.approx(1.0, abs=0.02)
    assert s['normal_force_max_bw'] == pytest.approx(1.0, abs=0.05)


def _driven(client, body, floor, steps, linear, angular):
    """Return the ground truth of ``body`` held at (``linear``, ``angular``) for ``steps`` after settling."""
    truth = _truth(client, body, floor)
    _run(client, truth, 60)
    truth.reset()

    def drive(i):
        p.resetBaseVelocity(body, linear, angular, physicsClientId=client)
    _run(client, truth, steps, before=drive)
    return truth.summary()


def test_a_box_pushed_over_the_floor_slips_at_its_speed(client):
    floor, box = _floor(client, friction=0.05), _box(client, friction=0.05)   # μ = 0.0025: speed barely drops
    s = _driven(client, box, floor, 240, [0.3, 0, 0], [0, 0, 0])
    assert s['stance_slip_median_mps']['LA'] == pytest.approx(0.3, abs=0.003)
    assert s['slip_over_2cm_share'] == 1.0
    assert s['speed_mps'] == pytest.approx(0.3, abs=0.005)


def test_a_box_spinning_on_the_spot_slips_at_its_corners(client):
    floor, box = _floor(client, friction=0.05), _box(client, friction=0.05)
    s = _driven(client, box, floor, 120, [0, 0, 0], [0, 0, 3.0])
    corner_speed = 3.0 * HALF * math.sqrt(2.0)          # ω × r at the four corner contacts
    assert s['stance_slip_median_mps']['LA'] == pytest.approx(corner_speed, rel=0.02)


def test_a_rolling_ball_does_not_slip(client):
    floor, ball = _floor(client), _sphere(client)
    s = _driven(client, ball, floor, 120, [0.3, 0, 0], [0, 0.3 / 0.1, 0])
    assert s['speed_mps'] == pytest.approx(0.3, abs=0.01)             # it moves ...
    assert s['stance_slip_median_mps']['LA'] < 0.01                    # ... but its contact point does not


def test_motion_along_the_contact_normal_is_not_slip(client):
    floor, box = _floor(client), _box(client, z=1.0)
    truth = _truth(client, box, floor)
    p.resetBaseVelocity(box, [0.3, 0.0, 0.4], [0, 0, 0], physicsClientId=client)

    def contact(normal):
        return (0, box, floor, -1, -1, (0, 0, 1.0 - HALF), (0, 0, 0), normal, 0.0, 10.0)
    truth.record((), (), [contact((0, 0, 1))])          # 0.4 m/s along the normal, 0.3 m/s across it
    assert truth.summary()['stance_slip_median_mps']['LA'] == pytest.approx(0.3, abs=0.001)
    truth.reset()
    truth.record((), (), [contact((0.6, 0, 0.8))])      # the velocity is along this normal
    assert truth.summary()['stance_slip_median_mps']['LA'] < 0.001


def _arm(cid):
    """Return a 1 kg rod on a revolute joint about y, 0.3 m from a fixed base: 2.94 N·m of gravity torque."""
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.1, 0.02, 0.02], physicsClientId=cid)
    return p.createMultiBody(0, -1, basePosition=[0, 0, 1], linkMasses=[1], linkCollisionShapeIndices=[col],
                             linkVisualShapeIndices=[-1], linkPositions=[[0, 0, 0]],
                             linkOrientations=[[0, 0, 0, 1]], linkInertialFramePositions=[[0.3, 0, 0]],
                             linkInertialFrameOrientations=[[0, 0, 0, 1]], linkParentIndices=[0],
                             linkJointTypes=[p.JOINT_REVOLUTE], linkJointAxis=[[0, 1, 0]], physicsClientId=cid)


def _arm_truth(cid, arm, floor, cap):
    return GroundTruth(cid, arm, [floor], {'LA': [0]}, [], joint_ids=[0], joint_names=['pitch'],
                       lower=[-1.0], upper=[1.0], torque_caps=[cap], mass_kg=1.0, time_step=DT)


def _drive(cid, arm, truth, steps, commanded, cap):
    applied = min(max(commanded, -1.0), 1.0)
    for _ in range(steps):
        p.setJointMotorControl2(arm, 0, p.POSITION_CONTROL, targetPosition=applied, force=cap, physicsClientId=cid)
        p.stepSimulation(physicsClientId=cid)
        truth.record([commanded], [applied])


def test_a_target_past_the_limit_counts_as_clipped(client):
    floor, arm = _floor(client), _arm(client)
    truth = _arm_truth(client, arm, floor, cap=100.0)
    _drive(client, arm, truth, 60, 0.5, 100.0)        # inside the limits
    _drive(client, arm, truth, 60, 1.4, 100.0)        # past the 1.0 upper limit
    s = truth.summary()
    assert s['clipped_share'] == pytest.approx(0.5)
    assert s['clipped_worst'] == {'joint': 'pitch', 'share': pytest.approx(0.5)}
    assert s['limit_excess_max_rad']['pitch'] == pytest.approx(0.4)


def test_a_motor_too_weak_for_gravity_is_at_its_torque_cap(client):
    floor, arm = _floor(client), _arm(client)
    weak = _arm_truth(client, arm, floor, cap=0.5)
    _drive(client, arm, weak, 60, 0.0, 0.5)
    assert weak.summary()['torque_cap_worst'] == {'joint': 'pitch', 'share': pytest.approx(1.0)}
    p.resetJointState(arm, 0, 0.0, 0.0, physicsClientId=client)
    strong = _arm_truth(client, arm, floor, cap=100.0)
    _drive(client, arm, strong, 60, 0.0, 100.0)
    s = strong.summary()
    assert s['torque_cap_share']['pitch'] == 0.0
    assert s['power_w'] < 0.5                          # held still: no mechanical work


def test_a_falling_motor_does_mechanical_work(client):
    floor, arm = _floor(client), _arm(client)
    truth = _arm_truth(client, arm, floor, cap=0.5)
    _drive(client, arm, truth, 120, 0.0, 0.5)          # 0.5 N·m braking a swinging rod
    assert truth.summary()['power_w'] > 0.1


def _hop(cid, box, down_s=0.25, up_s=0.25, blips=()):
    """Hold the box up (z = 0.3 m) then down on the floor, alternately, starting up.

    ``blips``: step indices lifted anyway.
    """
    period = int(round((down_s + up_s) / DT))
    up_steps = int(round(up_s / DT))

    def before(i):
        up = (i % period) < up_steps or i in blips
        p.resetBasePositionAndOrientation(box, [0, 0, 0.3 if up else HALF], [0, 0, 0, 1], physicsClientId=cid)
        p.resetBaseVelocity(box, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
    return before


def test_stride_duty_and_phase_durations_of_a_hopping_box(client):
    floor, box = _floor(client), _box(client)
    truth = _truth(client, box, floor)
    _run(client, truth, 480, before=_hop(client, box))     # 2 s: up 0.25 s, down 0.25 s, four times
    s = truth.summary()
    assert s['stride_hz']['LA'] == pytest.approx(2.0)
    assert s['duty_factor']['LA'] == pytest.approx(0.5, abs=0.01)
    assert s['stance_s']['LA'] == pytest.approx(0.25, abs=0.01)
    assert s['swing_s']['LA'] == pytest.approx(0.25, abs=0.01)


def test_contacts_and_gaps_shorter_than_the_debounce_start_no_phase(client):
    floor, box = _floor(client), _box(client)
    truth = _truth(client, box, floor)
    blips = {90, 91, 210, 211, 212}                          # two short lifts during stance (8 and 12 ms)
    _run(client, truth, 480, before=_hop(client, box, blips=blips))
    s = truth.summary()
    assert s['stride_hz']['LA'] == pytest.approx(2.0)
    assert s['stance_s']['LA'] == pytest.approx(0.25, abs=0.01)


def test_limb_counts_diagonals_and_feet_from_the_contacts_given(client):
    floor = _floor(client)
    col = p.createCollisionShape(p.GEOM_SPHERE, radius=0.01, physicsClientId=client)
    body = p.createMultiBody(0, col, basePosition=[0, 0, 1], linkMasses=[0.1] * 5,
                             linkCollisionShapeIndices=[col] * 5, linkVisualShapeIndices=[-1] * 5,
                             linkPositions=[[0.1 * i, 0, 0] for i in range(1, 6)],
                             linkOrientations=[[0, 0, 0, 1]] * 5, linkInertialFramePositions=[[0, 0, 0]] * 5,
                             linkInertialFrameOrientations=[[0, 0, 0, 1]] * 5, linkParentIndices=[0] * 5,
                             linkJointTypes=[p.JOINT_FIXED] * 5, linkJointAxis=[[0, 0, 1]] * 5,
                             physicsClientId=client)
    limbs = {'LA': [0], 'RA': [1], 'LL': [2], 'RL': [3]}
    truth = GroundTruth(client, body, [floor], limbs, foot_links=[4], joint_ids=[], joint_names=[], lower=[],
                        upper=[], torque_caps=[], mass_kg=1.0, time_step=DT)

    def contact(link, force, other=floor):
        return (0, body, other, link, -1, (0.1 * (link + 1), 0, 0), (0, 0, 0), (0, 0, 1), 0.0, force)
    scenes = [[contact(0, 5), contact(3, 5)],                        # LA + RL: a diagonal pair
              [contact(1, 5), contact(2, 5), contact(0, 0.5)],       # RA + LL; LA below the threshold
              [contact(0, 5), contact(1, 5), contact(4, 5)],         # both hands, and a foot
              [contact(0, 5, other=body)]]                           # self-contact is not the floor
    for contacts in scenes:
        truth.record((), (), contacts)
    s = truth.summary()
    assert s['limbs_down_share'] == pytest.approx([0.25, 0, 0.75, 0, 0])
    assert s['diagonal_pair_share'] == pytest.approx(0.5)
    assert s['feet_down_share'] == pytest.approx(0.25)
    assert s['normal_force_max_bw'] == pytest.approx(15.0 / 9.81)


def test_cost_of_transport_uses_the_given_distance(client):
    floor, arm = _floor(client), _arm(client)
    truth = _arm_truth(client, arm, floor, cap=0.5)
    _drive(client, arm, truth, 240, 0.0, 0.5)
    s = truth.summary(distance_m=2.0)
    assert s['speed_mps'] == pytest.approx(2.0)
    assert s['cost_of_transport'] == pytest.approx(s['power_w'] / (1.0 * 9.81 * 2.0))
    assert truth.summary()['cost_of_transport'] == math.inf      # the fixed base never moves


def test_the_timeline_is_downsampled_and_bounded(client):
    floor, box = _floor(client), _box(client)
    truth = GroundTruth(client, box, [floor], {'LA': [-1]}, [], [], [], [], [], [], BOX_KG, DT,
                        timeline_every=4, timeline_max=50)
    _run(client, truth, 480, before=_hop(client, box))
    timeline = truth.timeline()
    assert len(timeline) < 50
    times = np.array([t for t, _ in timeline])
    assert times[-1] > 1.8 and np.all(np.diff(times) > 0)
    assert 0.3 < np.mean([down[0] for _, down in timeline]) < 0.7


def test_footfall_plot_writes_a_png(client, tmp_path):
    from aco_crawl.analysis.footfall_plot import plot_footfall
    floor, box = _floor(client), _box(client)
    truth = _truth(client, box, floor, limbs={'LA': [-1], 'RA': [], 'LL': [], 'RL': []})
    _run(client, truth, 240, before=_hop(client, box))
    out = tmp_path / 'footfall.png'
    plot_footfall(truth.timeline(), str(out), 'hopping box')
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
