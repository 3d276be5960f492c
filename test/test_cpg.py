"""CPG core (thesis §3.1, eq. 3.1–3.6) and the §3.2 turning schema, without ROS or PyBullet."""
import math

import numpy as np
import pytest

from aco_crawl.locomotion.cpg import (GAIT_PHASES, GAITS, CrawlGait, DiscreteUnits, GaitParams,
                                      LoadFeedback, PhaseTimer, RhythmicNetwork)
from aco_crawl.locomotion.turning import TurningSchema

DT = 0.001


def run_network(net, seconds, y=None, loads=None):
    y = np.zeros(4) if y is None else y
    xs, zs = [], []
    for _ in range(int(seconds / DT)):
        net.step(DT, y, loads)
        xs.append(net.x.copy())
        zs.append(net.z.copy())
    return np.array(xs), np.array(zs)


def test_limit_cycle_amplitude_is_sqrt_m():
    net = RhythmicNetwork('trot', coupling=0.0, omega_stance=6.0, omega_swing=6.0)
    net.m[:] = [0.04, 0.09, 0.16, 0.25]
    xs, zs = run_network(net, 6.0)
    amplitude = np.sqrt(xs[-2000:] ** 2 + zs[-2000:] ** 2).mean(axis=0)
    assert amplitude == pytest.approx(np.sqrt(net.m), rel=0.02)
    assert xs[-2000:].max(axis=0) == pytest.approx(np.sqrt(net.m), rel=0.03)


def test_frequency_follows_stance_and_swing_omegas():
    net = RhythmicNetwork('trot', coupling=0.0, omega_stance=4.0, omega_swing=8.0)
    net.m[:] = 0.09
    timer = PhaseTimer()
    for k in range(int(10.0 / DT)):
        net.step(DT, np.zeros(4))
        timer.update(k * DT, net.z)
    timing = timer.summary()
    # Half a turn at each frequency: stance π/ω_stance, swing π/ω_swing.
    assert timing['stance_s'] == pytest.approx(math.pi / 4.0, rel=0.05)
    assert timing['swing_s'] == pytest.approx(math.pi / 8.0, rel=0.05)


def test_negative_m_stops_the_oscillation_hopf_bifurcation():
    net = RhythmicNetwork('trot')
    net.m[:] = 0.09
    run_network(net, 3.0)
    net.m[:] = -0.09
    xs, zs = run_network(net, 3.0)
    assert np.abs(xs[-1]).max() < 1e-3 and np.abs(zs[-1]).max() < 1e-3


def test_oscillation_is_centred_on_the_discrete_output():
    net = RhythmicNetwork('trot', coupling=0.0)
    net.m[:] = 0.04
    y = np.array([-1.5, -1.5, 1.4, 1.4])
    net.x = y + 0.01
    xs, _ = run_network(net, 5.0, y=y)
    assert xs[-3000:].mean(axis=0) == pytest.approx(y, abs=0.02)


def test_discrete_unit_converges_monotonically_to_its_goal():
    units = DiscreteUnits([0.0, 1.0], b=5.0)
    units.set_goals([0.8, -0.5])
    trace = np.array([units.step(DT).copy() for _ in range(int(4.0 / DT))])
    assert trace[-1] == pytest.approx([0.8, -0.5], abs=1e-3)
    assert np.all(np.diff(trace[:, 0]) >= -1e-12) and np.all(np.diff(trace[:, 1]) <= 1e-12)
    assert trace[:, 0].max() <= 0.8 + 1e-6 and trace[:, 1].min() >= -0.5 - 1e-6   # no overshoot


def test_discrete_velocity_profile_is_bell_shaped():
    units = DiscreteUnits([0.0], b=5.0, d=10.0)
    units.set_goals([1.0])
    trace = np.array([units.step(DT)[0] for _ in range(int(3.0 / DT))])
    speed = np.diff(trace) / DT
    peak = int(np.argmax(speed))
    assert speed[0] < 0.05 * speed[peak]          # starts slowly (h ramps from 0, eq. 3.1)
    assert 0 < peak < len(speed) - 1 and speed[-1] < 0.05 * speed[peak]


def phase_lags(gait, seconds=30.0):
    net = RhythmicNetwork(gait, omega_stance=6.0, omega_swing=6.0)
    net.m[:] = 0.09
    run_network(net, seconds)
    phase = np.arctan2(net.z, net.x)
    return ((phase[0] - phase) / (2 * math.pi)) % 1.0


def assert_gait_lags(gait, lags, tolerance):
    """Each cell's lag behind LA is the gait's (GAIT_PHASES) within ``tolerance`` of a period."""
    expected = np.array(GAIT_PHASES[gait])
    error = np.abs((lags - expected + 0.5) % 1.0 - 0.5)
    assert error.max() < tolerance, f'{gait}: lags {np.round(lags, 2)} instead of {expected}'


@pytest.mark.parametrize('gait', sorted(GAITS))
def test_each_gait_locks_into_its_phase_relation(gait):
    assert_gait_lags(gait, phase_lags(gait), 0.04)


def test_gaits_differ():
    assert len({tuple(np.round(phase_lags(g, 20.0), 1) % 1.0) for g in GAITS}) == 4


def test_fast_transition_cuts_stance_short_when_the_limb_unloads():
    def stance_time(feedback):
        net = RhythmicNetwork('trot', coupling=0.0, omega_stance=4.0, omega_swing=8.0, feedback=feedback)
        net.m[:] = 0.09
        timer = PhaseTimer()
        for k in range(int(8.0 / DT)):
            # Each limb carries weight in the first half of its stance (x > 0) and unloads after.
            loads = np.where((net.z > 0) & (net.x > 0), 50.0, 0.0)
            net.step(DT, np.zeros(4), loads=loads)
            timer.update(k * DT, net.z)
        return timer.summary()['stance_s']
    off = stance_time(LoadFeedback(enabled=False))
    on = stance_time(LoadFeedback(enabled=True, F=2.0, unload_n=10.0, contact_n=-1.0))
    assert on < 0.8 * off


def test_fast_transition_rule_is_minus_sign_z_times_F():
    net = RhythmicNetwork('trot', feedback=LoadFeedback(enabled=True, F=3.0, unload_n=10.0, contact_n=20.0))
    net.m[:] = 0.09
    net.x[:] = [-0.1, -0.1, 0.1, 0.1]        # second halves of stance (x falling) and swing (x rising)
    net.z[:] = [0.3, 0.3, -0.3, -0.3]
    net._lifted[:] = True
    net._loaded[:] = True
    u = net.load_feedback(np.zeros(4), loads=[0.0, 50.0, 50.0, 0.0], dt=DT)
    # stance & unloaded -> −F; stance & loaded -> 0; swing & touching down -> +F; swing in the air -> 0
    assert u == pytest.approx([-3.0, 0.0, 3.0, 0.0])
    net.x[:] = -net.x                        # first halves: no fast transition back across the edge
    assert net.load_feedback(np.zeros(4), loads=[0.0, 50.0, 50.0, 0.0], dt=DT) == pytest.approx([0.0] * 4)


def test_stop_transition_holds_the_end_of_stance_while_the_limb_carries_weight():
    fb = LoadFeedback(enabled=True, support_n=60.0, edge=0.2, max_hold_s=10.0)
    net = RhythmicNetwork('trot', coupling=0.0, feedback=fb)
    net.m[:] = 0.09
    net.x[:] = -0.3                 # end of stance: x − y at −√m, z just above 0
    net.z[:] = 0.01
    run_network(net, 1.0, loads=[100.0, 0.0, 100.0, 0.0])
    # Loaded cells 0 and 2 are held at the edge; the unloaded ones went on into swing and beyond.
    assert abs(net.z[0]) < 0.2 * 0.3 and abs(net.z[2]) < 0.2 * 0.3
    assert net.x[0] < -0.25
    u = net.load_feedback(np.zeros(4), [100.0, 0.0, 100.0, 0.0], DT)
    assert u[0] == pytest.approx(-net.omega()[0] * net.x[0] - (net.k @ net.z)[0])


def test_stop_transition_holds_the_end_of_swing_until_contact():
    fb = LoadFeedback(enabled=True, contact_n=20.0, edge=0.2, max_hold_s=10.0)
    net = RhythmicNetwork('trot', coupling=0.0, feedback=fb)
    net.m[:] = 0.09
    net.x[:] = 0.3                  # end of swing: x − y at +√m, z just below 0
    net.z[:] = -0.01
    run_network(net, 1.0, loads=[0.0, 0.0, 0.0, 0.0])
    assert np.all(net.x > 0.25) and np.all(np.abs(net.z) < 0.06)
    held = net.x.copy()
    run_network(net, 0.1, loads=[100.0] * 4)        # touch-down releases them into stance
    assert np.all(net.z > 0.06) and np.all(net.x < held)    # on into stance: z > 0, x − y falling


def test_turning_schema_with_the_thesis_values_ramps_per_step_up_to_its_limits():
    schema = TurningSchema(max_yaw=0.43, max_roll=9 * 0.012, factor_step=0.025,
                           outer_max=1 + 9 * 0.025, inner_min=1 - 9 * 0.025)
    schema.crawl_step(-1.0)                          # right turn: one step of the schema
    assert (schema.yaw, schema.roll) == (pytest.approx(-0.05), pytest.approx(-0.012))
    assert schema.left_factor == pytest.approx(1.025) and schema.right_factor == pytest.approx(0.975)
    for _ in range(30):
        schema.crawl_step(-1.0)
    assert schema.yaw == pytest.approx(-0.43)
    assert schema.roll == pytest.approx(-9 * 0.012)
    assert schema.left_factor == pytest.approx(1 + 9 * 0.025)     # outer (left) limbs step longer
    assert schema.right_factor == pytest.approx(1 - 9 * 0.025)


def test_turning_schema_resets_when_straight():
    schema = TurningSchema()
    for _ in range(4):
        schema.crawl_step(0.7)
    assert schema.roll > 0 and schema.left_factor < 1
    schema.crawl_step(0.0)
    assert (schema.yaw, schema.roll, schema.left_factor, schema.right_factor) == (0.0, 0.0, 1.0, 1.0)


def test_turning_schema_scales_the_limits_with_the_command():
    schema = TurningSchema(max_yaw=0.4)
    for _ in range(30):
        schema.crawl_step(0.5)
    assert schema.yaw == pytest.approx(0.2)
    assert schema.roll == pytest.approx(0.5 * schema.max_roll)
    assert schema.left_factor == pytest.approx(1 - 0.5 * (1 - schema.inner_min))


def test_turning_schema_reverses_the_inner_limbs_on_the_spot():
    schema = TurningSchema()
    schema.crawl_step(1.0, spin=1.0)                 # left turn, no forward command
    assert schema.left_factor == pytest.approx(1 - schema.factor_step)     # one small step at a time
    for _ in range(30):
        schema.crawl_step(1.0, spin=1.0)
    assert schema.left_factor == pytest.approx(schema.inner_min_spin)      # inner (left) limbs step back
    assert schema.right_factor == pytest.approx(schema.outer_max_spin)


def test_a_small_turn_on_the_spot_steps_little_instead_of_crawling_ahead():
    schema = TurningSchema()
    # On the spot the factors grow from 0 with the command, not from 1 (which would crawl forwards).
    assert schema.factor_targets(0.2, spin=1.0) == (pytest.approx(0.2 * schema.inner_min_spin),
                                                    pytest.approx(0.2 * schema.outer_max_spin))
    # Crawling they grow from 1; half-way between, the forward command's share is kept.
    assert schema.factor_targets(-0.2, spin=0.0) == (pytest.approx(1 + 0.2 * (schema.outer_max - 1)),
                                                     pytest.approx(1 + 0.2 * (schema.inner_min - 1)))
    inner, outer = schema.factor_targets(1.0, spin=0.5)
    assert inner + outer == pytest.approx(0.5 * 2 + 0.5 * (schema.inner_min + schema.outer_max - 2)
                                          + 0.5 * (schema.inner_min_spin + schema.outer_max_spin))


def test_gait_forward_command_starts_and_stops_the_crawl():
    gait = CrawlGait(GaitParams())
    gait.set_command(0.3, 0.0)
    assert np.all(gait.network.m > 0)
    for _ in range(300):
        gait.step(0.01)
    swing = np.ptp([gait.step(0.01)[gait._rhythmic[0]] for _ in range(250)])     # over a whole cycle
    assert swing > 1.6 * gait.params.arm_amplitude          # about ±√m (more with the couplings)
    gait.set_command(0.0, 0.0)
    assert np.all(gait.network.m < 0)
    for _ in range(600):
        gait.step(0.01)
    assert np.ptp([gait.step(0.01)[gait._rhythmic[0]] for _ in range(50)]) < 0.01


def test_gait_turn_command_applies_torso_roll_and_reverses_the_inner_limbs_on_the_spot():
    gait = CrawlGait(GaitParams())
    gait.set_command(0.0, gait.params.turn_full)      # full left turn on the spot
    for _ in range(1500):                             # the schema ramps once per crawl step, then holds
        gait.step(0.01)
    assert gait.turning.roll == pytest.approx(gait.turning.max_roll)
    k = {j: i for i, j in enumerate(gait.icub.JOINTS)}['torso_roll']
    assert gait.targets[k] == pytest.approx(gait.params.torso_roll_sign * gait.turning.roll, abs=0.02)
    np.testing.assert_array_equal(np.sign(gait._factor), [-1, 1, -1, 1])   # left (inner) limbs step back
    assert np.all(gait.network.m > 0)


def test_turn_factors_scale_the_limbs_sweep_not_their_units():
    from aco_crawl.locomotion import icub
    gait = CrawlGait(GaitParams())
    gait.set_command(0.0, gait.params.turn_full)      # full left turn on the spot: factors -0.25 / 0.35
    for _ in range(400):
        gait.step(0.025)
    k = {j: i for i, j in enumerate(icub.JOINTS)}
    q = np.array([gait.step(0.025) for _ in range(200)])       # 5 s: three cycles
    # Every arm unit keeps the full amplitude, so the units keep the rhythm whatever the factor.
    assert gait.network.m[0] == pytest.approx(gait.network.m[1])
    assert gait.network.m[0] == pytest.approx(gait.params.arm_amplitude ** 2)
    # The fore-aft sweep of each arm is its factor times the unit's, the sideways sweep the same on both.
    pitch = np.ptp(q[:, k['l_shoulder_pitch']]) / np.ptp(q[:, k['r_shoulder_pitch']])
    tr = gait.turning
    assert pitch == pytest.approx(abs(tr.inner_min_spin) / tr.outer_max_spin, rel=0.05)
    assert np.ptp(q[:, k['l_shoulder_roll']]) == pytest.approx(np.ptp(q[:, k['r_shoulder_roll']]), rel=0.05)
    assert np.ptp(q[:, k['l_shoulder_roll']]) > 0.5 * gait.params.turn_sweep_arm * 2 * gait.params.arm_amplitude


def test_applied_factors_reach_a_turn_on_the_spot_at_a_bounded_rate():
    from aco_crawl.locomotion.cpg import FACTOR_RATE
    gait = CrawlGait(GaitParams())
    gait.set_command(0.1, 0.0)
    for _ in range(200):
        gait.step(0.025)
    gait.set_command(0.0, -gait.params.turn_full)     # from the crawl to a full right turn on the spot
    target = np.array([gait.turning.left_factor, gait.turning.right_factor] * 2)
    factors = [gait._factor.copy()]
    for _ in range(80):
        gait.step(0.025)
        factors.append(gait._factor.copy())
    steps = np.abs(np.diff(factors, axis=0))
    assert steps.max() <= FACTOR_RATE * 0.025 + 1e-9                     # no jump of the pitch targets
    assert factors[-1] == pytest.approx(target)                            # there within 2 s
    assert steps[0].max() == pytest.approx(FACTOR_RATE * 0.025)           # and moving from the first step


def test_cpg_plot_writes_a_png_of_every_gait(tmp_path):
    from aco_crawl.analysis.cpg_plot import main
    out = tmp_path / 'cpg.png'
    assert main(['--out', str(out)]) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert main(['--out', str(tmp_path / 'missing' / 'cpg.png')]) == 2


@pytest.mark.parametrize('gait_name', sorted(GAITS))
def test_every_command_stays_inside_the_joint_limits_with_the_margin(gait_name):
    from aco_crawl.locomotion import icub
    lo = np.array([icub.JOINT_LIMITS[j][0] for j in icub.JOINTS]) + icub.LIMIT_MARGIN - 1e-9
    hi = np.array([icub.JOINT_LIMITS[j][1] for j in icub.JOINTS]) - icub.LIMIT_MARGIN + 1e-9
    gait = CrawlGait(GaitParams(gait=gait_name))
    rng = np.random.default_rng(0)
    full_turn = gait.params.turn_full
    for forward, turn in ((0.1, 0.0), (0.1, full_turn), (0.1, -full_turn), (0.0, full_turn),
                          (0.0, -full_turn), (0.05, 0.5 * full_turn), (0.0, 0.3 * full_turn),
                          (0.1, -0.6 * full_turn), (0.0, 2.0 * full_turn), (0.0, 0.0)):
        gait.set_command(forward, turn)
        for _ in range(400):                          # 10 s at the nodes' 40 Hz, load feedback on
            q = gait.step(0.025, rng.choice([0.0, 60.0, 200.0], size=4))
            bad = (q < lo) | (q > hi)
            assert not bad.any(), (gait_name, forward, turn, [icub.JOINTS[i] for i in np.flatnonzero(bad)])


def test_gait_holds_still_before_the_first_command():
    gait = CrawlGait(GaitParams())
    assert np.all(gait.network.m < 0)
    for _ in range(80):                                # 2 s: the oscillators' small start dies out
        settled = gait.step(0.025)
    for _ in range(120):                               # 3 s more with no command
        q = gait.step(0.025)
    assert np.abs(q - settled).max() < 0.002


def test_reversing_a_turn_moves_the_lateral_sweep_at_a_bounded_rate():
    gait = CrawlGait(GaitParams())
    gait.set_command(0.1, gait.params.turn_full)          # full left turn, then full right at once
    for _ in range(400):
        gait.step(0.025)
    assert gait.sweep == pytest.approx(1.0)
    gait.set_command(0.1, -gait.params.turn_full)
    sweeps = []
    for _ in range(400):
        gait.step(0.025)
        sweeps.append(gait.sweep)
    rate = gait.params.turn_sweep_rate
    assert max(abs(b - a) for a, b in zip([1.0] + sweeps, sweeps)) <= rate * 0.025 + 1e-9
    assert sweeps[int(1.9 / rate / 0.025)] > -1.0 and sweeps[-1] == pytest.approx(-1.0)   # 2 / rate s


def touchdown_lags(zs, dt):
    """Lags of each cell behind LA, as shares of LA's period: of its touch-down and lift-off, averaged.

    Times, not phase angles: with ω_stance ≠ ω_swing the angle does not advance evenly.
    Touch-down is z crossing up (swing to stance), lift-off z crossing down; their mean
    lag is the cell's, also when strong couplings stretch one phase against the other.
    """
    zs = np.asarray(zs)

    def lags(ups):
        period = np.mean(np.diff(ups[0]))
        ref = ups[0][1]
        return np.array([((up[up >= ref][0] - ref) / period) % 1.0 for up in ups])
    down = lags([np.flatnonzero((zs[:-1, i] < 0) & (zs[1:, i] >= 0)) * dt for i in range(4)])
    up = lags([np.flatnonzero((zs[:-1, i] > 0) & (zs[1:, i] <= 0)) * dt for i in range(4)])
    mean = np.angle(np.exp(2j * math.pi * down) + np.exp(2j * math.pi * up)) / (2 * math.pi)
    return mean % 1.0


def crawl_lags(gait_name, seconds=30.0, dt=0.005):
    """Touch-down lags in the whole controller, whose arms swing a smaller √m than its legs."""
    gait = CrawlGait(GaitParams(gait=gait_name))
    gait.set_command(gait.params.speed_full, 0.0)
    zs = []
    for _ in range(int(seconds / dt)):
        gait.step(dt)
        zs.append(gait.network.z.copy())
    return touchdown_lags(zs[len(zs) // 2:], dt)


@pytest.mark.parametrize('gait', sorted(GAITS))
def test_each_gait_keeps_its_phase_relation_with_unequal_arm_and_leg_amplitudes(gait):
    assert_gait_lags(gait, crawl_lags(gait), 0.05)


def test_unequal_amplitudes_skew_the_walk_unless_the_couplings_are_scaled():
    amplitudes = np.array([0.15, 0.15, 0.262, 0.262])
    lags = {}
    for scaled in (False, True):
        net = RhythmicNetwork('walk', omega_stance=3.1, omega_swing=4.9)
        net.m[:] = amplitudes ** 2
        if scaled:
            net.set_scale(amplitudes)
        _, zs = run_network(net, 30.0)
        lags[scaled] = touchdown_lags(zs[len(zs) // 2:], DT)
    assert abs(lags[False][2] - 0.75) > 0.08         # k_ij z_j as it is: a leg 0.12 behind its arm, not 0.25
    assert abs(lags[True][2] - 0.75) < 0.04 and abs(lags[True][3] - 0.25) < 0.04, lags[True]


def stance_speeds(linear_stance):
    """Return the left hip pitch's speed (rad/s) at each step of its stance phases, with that blend."""
    from aco_crawl.locomotion import cpg
    shape = cpg.GAIT_SHAPES['trot']
    cpg.GAIT_SHAPES['trot'] = cpg.GaitShape(linear_stance=linear_stance)
    try:
        gait = CrawlGait(GaitParams(gait='trot', f=1000.0))
        gait.set_command(gait.params.speed_full, 0.0)
        hip = gait._rhythmic[2]
        out, prev = [], None
        for _ in range(1200):
            q = gait.step(0.005)[hip]
            if prev is not None and gait.network.z[2] > 0.0:
                out.append((q - prev) / 0.005)
            prev = q
    finally:
        cpg.GAIT_SHAPES['trot'] = shape
    return np.abs(np.array(out[len(out) // 2:]))


def test_linear_stance_sweeps_the_stance_limb_back_at_one_speed():
    def spread(speeds):                 # fastest tenth over slowest tenth of the stance
        return np.percentile(speeds, 90) / np.percentile(speeds, 10)
    # A cosine starts and ends its stance slowly (7.6 here); the linear stance's speed varies only
    # with the phase speed, which the couplings modulate (2.1).
    assert spread(stance_speeds(0.0)) > 5.0
    assert spread(stance_speeds(1.0)) < 3.0


def test_a_gait_switch_applies_the_new_gaits_shape():
    from aco_crawl.locomotion.cpg import GAIT_SHAPES
    gait = CrawlGait(GaitParams(gait='trot'))
    gait.set_command(0.1, 0.0)
    gait.set_gait('pace')
    shape = GAIT_SHAPES['pace']
    assert gait.network.omega_stance == pytest.approx(gait.params.omega_stance * shape.stance)
    assert gait.network.omega_swing == pytest.approx(gait.params.omega_swing * shape.swing)
    assert gait.network.m[2] == pytest.approx((shape.amplitude * gait.params.leg_amplitude) ** 2)
    np.testing.assert_array_equal(gait.network.k != 0, GAITS['pace'] != 0)


@pytest.mark.parametrize('before, after', [('trot', 'walk'), ('walk', 'pace'), ('pace', 'bound'), ('bound', 'trot')])
def test_a_gait_switch_while_crawling_locks_into_the_new_gaits_phase_relation(before, after):
    dt = 0.005
    gait = CrawlGait(GaitParams(gait=before))
    gait.set_command(gait.params.speed_full, 0.0)
    for _ in range(int(10.0 / dt)):
        gait.step(dt)
    gait.set_gait(after)
    zs = []
    for _ in range(int(20.0 / dt)):
        gait.step(dt)
        zs.append(gait.network.z.copy())
    assert_gait_lags(after, touchdown_lags(zs[len(zs) // 2:], dt), 0.05)


def leg_roll_effect(turn, seconds=12.0, dt=0.005):
    """Return (unit phase θ, hip roll with the trot's leg_roll less without it) of both legs, after ``seconds``.

    Without loads the two gaits run the same network, so the difference is the leg roll alone.
    """
    import dataclasses
    from aco_crawl.locomotion import cpg
    from aco_crawl.locomotion.icub import JOINTS
    shape = cpg.GAIT_SHAPES['trot']
    shapes = (shape, dataclasses.replace(shape, leg_roll=0.0))
    gaits = [CrawlGait(GaitParams(gait='trot')) for _ in shapes]
    for gait in gaits:
        gait.set_command(gait.params.speed_full, turn)
    hips = [JOINTS.index('l_hip_roll'), JOINTS.index('r_hip_roll')]
    phases, extra = [], []
    try:
        for _ in range(int(seconds / dt)):
            out = []
            for gait, s in zip(gaits, shapes):
                cpg.GAIT_SHAPES['trot'] = s           # CrawlGait reads its gait's shape as it steps
                out.append(gait.step(dt))
            net = gaits[0].network
            phases.append(np.arctan2(net.z, net.x - gaits[0].discrete.y[gaits[0]._rhythmic])[2:])
            extra.append(out[0][hips] - out[1][hips])
    finally:
        cpg.GAIT_SHAPES['trot'] = shape
    return np.array(phases[-800:]), np.array(extra[-800:]), shape


def test_leg_roll_abducts_each_hip_after_its_touch_down_and_adducts_after_its_lift_off():
    theta, extra, shape = leg_roll_effect(turn=0.0)
    assert shape.leg_roll > 0.0
    expected = shape.leg_roll * np.cos(theta - shape.leg_roll_phase)
    np.testing.assert_allclose(extra, expected, atol=1e-9)
    assert extra.max() == pytest.approx(shape.leg_roll, rel=0.02)


def test_leg_roll_fades_out_of_a_full_turn():
    _, extra, _ = leg_roll_effect(turn=GaitParams().turn_full)     # the sweep reaches 1 within 2 s
    np.testing.assert_allclose(extra, 0.0, atol=1e-12)


def test_a_gaits_posture_offsets_move_its_goals_and_the_wrists_level_the_shoulders():
    from aco_crawl.analysis.contact_phases import shape_overrides
    from aco_crawl.locomotion import icub
    offsets = {'hip_roll_offset': -0.1, 'shoulder_roll_offset': -0.05, 'shoulder_pitch_offset': 0.12,
               'hip_pitch_offset': 0.08}
    targets = {}
    for name, shape in (('posture', {}), ('moved', offsets)):
        with shape_overrides('bound', shape):
            gait = CrawlGait(GaitParams(gait='bound'))
            for _ in range(800):                          # no command: the units settle on their goals
                q = gait.step(0.005)
        targets[name] = dict(zip(icub.JOINTS, q))
    moved = {j: targets['moved'][j] - targets['posture'][j] for j in icub.JOINTS}
    for side in 'lr':
        assert moved[f'{side}_hip_roll'] == pytest.approx(-0.1, abs=1e-3)
        assert moved[f'{side}_shoulder_roll'] == pytest.approx(-0.05, abs=1e-3)
        assert moved[f'{side}_shoulder_pitch'] == pytest.approx(0.12, abs=1e-3)
        assert moved[f'{side}_hip_pitch'] == pytest.approx(0.08, abs=1e-3)
        # levelled from the posture: the wrist follows the shoulder's offset as it follows its sweep
        assert moved[f'{side}_wrist_pitch'] == pytest.approx(icub.WRIST_LEVELLING['wrist_pitch'] * 0.12, abs=2e-3)
    untouched = [j for j in icub.JOINTS if not j.endswith(('_roll', '_pitch', 'wrist_prosup'))]
    assert max(abs(moved[j]) for j in untouched) < 1e-9


def arm_lift_peak(lead):
    """Return the left arm unit's phase θ (rad, 0..2π) where its elbow's lift peaks, with that lead."""
    from aco_crawl.analysis.contact_phases import shape_overrides
    from aco_crawl.locomotion import icub
    with shape_overrides('trot', {'arm_lift_lead': lead}):
        gait = CrawlGait(GaitParams(gait='trot'))
        gait.set_command(gait.params.speed_full, 0.0)
        elbow = icub.JOINTS.index('l_elbow')
        best = (-1.0, 0.0)
        for step in range(2400):
            q = gait.step(0.005)
            if step > 1200:
                s = gait.state()
                best = max(best, (q[elbow], float(np.mod(np.arctan2(s['z'][0], s['x'][0]), 2 * np.pi))))
    return best[1]


def test_the_arm_lift_lead_lifts_the_hands_earlier_in_their_swing():
    # In the swing (θ in π..2π) both; the couplings bend the unit's cycle, so not exactly at 3π/2.
    peaks = {lead: arm_lift_peak(lead) for lead in (0.0, 0.6)}
    assert all(np.pi < p < 2 * np.pi for p in peaks.values()), peaks
    assert peaks[0.0] - peaks[0.6] == pytest.approx(0.6, abs=0.2), peaks
