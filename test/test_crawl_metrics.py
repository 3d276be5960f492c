"""analysis.crawl_metrics: the crawl's figures from odometry samples (pure, no ROS, no PyBullet)."""
import math
import subprocess
import sys

import pytest

from aco_crawl.analysis.crawl_metrics import STARTUP_S, summarise
from aco_crawl.locomotion.fall import FALL_HEIGHT


def samples(seconds=10.0, rate=40.0, speed=0.3, yaw_rate=0.0, z=0.3, roll=0.0, heading=0.0):
    out, x, y = [], 0.0, 0.0
    for i in range(int(seconds * rate) + 1):
        t = i / rate
        yaw = heading + yaw_rate * t
        out.append({'t': t, 'x': x, 'y': y, 'z': z, 'roll': roll, 'pitch': 0.1, 'yaw': yaw})
        x += speed / rate * math.cos(yaw)
        y += speed / rate * math.sin(yaw)
    return out


def test_a_straight_crawl_gives_its_speed_distance_and_no_drift():
    result = summarise(samples(heading=0.7), wall_s=2.0)
    assert result['speed_mps'] == pytest.approx(0.3, abs=1e-3)
    assert result['distance_m'] == pytest.approx(3.0, abs=0.01)
    assert result['lateral_m'] == pytest.approx(0.0, abs=1e-3)
    assert result['yaw_rate_dps'] == 0.0
    assert (result['sim_s'], result['wall_s'], result['real_time_factor']) == (10.0, 2.0, 5.0)
    assert result['max_pitch_deg'] == pytest.approx(math.degrees(0.1), abs=0.1)
    assert result['fell'] is False


def test_the_turn_rate_is_unwrapped_across_pi():
    result = summarise(samples(speed=0.0, yaw_rate=0.5, heading=3.0), wall_s=1.0)
    assert result['yaw_rate_dps'] == pytest.approx(math.degrees(0.5), abs=0.01)


def test_the_start_up_is_left_out_of_the_speed():
    run = samples(seconds=10.0)
    for s in run:                       # standing still during the start-up
        if s['t'] < STARTUP_S:
            s['x'] = 0.0
    assert summarise(run, 1.0)['speed_mps'] == pytest.approx(0.3, abs=0.01)


def test_a_collapsed_trunk_has_fallen():
    assert summarise(samples(z=FALL_HEIGHT - 0.01), 1.0)['fell'] is True
    assert summarise(samples(roll=1.2), 1.0)['fell'] is True


def test_the_module_loads_neither_rclpy_nor_pybullet():
    code = ('import sys, aco_crawl.analysis.crawl_metrics; '
            'print(sorted(m for m in ("rclpy", "pybullet") if m in sys.modules))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == '[]', out.stderr


def test_the_way_leaves_out_the_sway_of_the_crawl_steps():
    from aco_crawl.analysis.crawl_metrics import way_length
    straight = [(0.01 * k, 0.0) for k in range(103)]                  # 1.02 m in 1 cm steps
    assert way_length(straight) == pytest.approx(1.02)
    swaying = [(0.01 * k, 0.01 * (-1) ** k) for k in range(101)]       # the same, swaying ±1 cm
    assert way_length(swaying) == pytest.approx(1.0, rel=0.1)
    assert way_length(swaying, step=0.0) > 2.0                         # every step counted: the sway too
    assert way_length([(0.0, 0.0)]) == 0.0


def crawl_summary(**changes):
    summary = {'fell': False, 'speed_mps': 0.08, 'distance_m': 3.0, 'lateral_m': 0.1,
               'two_plus_down_share': 0.95, 'stance_slip_median_max_mps': 0.015, 'slip_over_2cm_share': 0.2,
               'clipped_share': 0.0, 'torque_cap_worst': {'joint': 'l_hip_pitch', 'share': 0.05}}
    summary.update(changes)
    return summary


def test_a_crawl_inside_every_gait_target_meets_them_all():
    from aco_crawl.analysis.crawl_metrics import GAIT_TARGETS, gait_verdicts
    rows = gait_verdicts(crawl_summary(), 'walk')
    assert len(rows) == 8 and len(GAIT_TARGETS) == 7
    assert all(met for _, _, met in rows) and all(t.startswith('walk: ') for t, _, _ in rows)


@pytest.mark.parametrize('change, missed', [
    ({'fell': True}, 'no fall'), ({'speed_mps': 0.049}, 'forward'), ({'lateral_m': -0.3}, 'drift'),
    ({'two_plus_down_share': 0.89}, '2+ limbs'), ({'stance_slip_median_max_mps': 0.021}, 'median stance slip'),
    ({'slip_over_2cm_share': 0.26}, 'slipping'), ({'clipped_share': 1e-4}, 'clipped'),
    ({'torque_cap_worst': {'joint': 'torso_yaw', 'share': 0.1}}, 'torque cap'),
    ({'slip_over_2cm_share': None}, 'slipping')])
def test_each_gait_target_is_missed_by_a_crawl_just_outside_it(change, missed):
    from aco_crawl.analysis.crawl_metrics import gait_verdicts
    misses = [t for t, _, met in gait_verdicts(crawl_summary(**change)) if not met]
    assert len(misses) == 1 and missed in misses[0], misses


def test_the_support_pattern_names_the_pair_a_gait_stands_on():
    from aco_crawl.analysis.crawl_metrics import support_pattern
    down = {'trot': (True, False, False, True), 'pace': (False, True, False, True),
            'bound': (False, False, True, True), 'fore': (True, True, False, False)}
    timeline = [(0.0, down['trot']), (0.1, down['pace']), (0.2, down['bound']), (0.3, down['fore']),
                (0.4, (True, True, True, False)), (0.5, (True,) * 4), (0.6, (False, False, True, False)),
                (0.7, down['trot'])]
    assert support_pattern(timeline) == {'diagonal': 0.25, 'lateral': 0.125, 'fore': 0.125, 'hind': 0.125,
                                         'three': 0.125, 'four': 0.125, 'other': 0.125}
    assert support_pattern([])['diagonal'] == 0.0


def gait_timeline(lags, duty=0.75, stride_s=1.0, seconds=10.0, rate=100.0):
    """Return an ideal footfall timeline: each limb down for ``duty`` of every stride from its lag on."""
    out = []
    for i in range(int(seconds * rate)):
        t = i / rate
        out.append((t, tuple(((t / stride_s - lag) % 1.0) < duty for lag in lags)))
    return out


@pytest.mark.parametrize('gait', ['trot', 'pace', 'bound', 'walk'])
def test_the_footfall_lags_of_an_ideal_gait_are_its_cells_lags(gait):
    from aco_crawl.analysis.crawl_metrics import footfall_error, footfall_lags
    from aco_crawl.locomotion.cpg import GAIT_PHASES
    floor = footfall_lags(gait_timeline(GAIT_PHASES[gait]))
    assert floor['strides'] >= 8 and floor['stride_s'] == pytest.approx(1.0, abs=0.02)
    for lag, want, lock in zip(floor['lags'], GAIT_PHASES[gait], floor['locking']):
        assert abs(math.remainder(lag - want, 1.0)) < 0.02 and lock > 0.95
    assert footfall_error(floor, gait) < 0.02
    other = {'trot': 'pace', 'pace': 'bound', 'bound': 'trot', 'walk': 'trot'}[gait]
    assert footfall_error(floor, other) >= 0.25      # a quarter or half a stride off


def test_a_flicker_is_not_a_touchdown_and_no_stride_has_no_lags():
    from aco_crawl.analysis.crawl_metrics import footfall_error, footfall_lags, touchdowns
    down, up = (True,) * 4, (False, True, True, True)
    timeline = [(0.0, down), (0.01, up), (0.02, down), (0.5, up), (0.7, down)]
    assert touchdowns(timeline) == [[0.7], [], [], []]     # up 0.01 s: a flicker; up 0.2 s: a touch-down
    assert footfall_lags(timeline)['lags'] is None and footfall_error(footfall_lags(timeline), 'trot') == 0.5
    assert footfall_lags([])['strides'] == 0


def test_pair_synchrony_is_high_for_the_gait_the_floor_shows_and_low_for_another():
    from aco_crawl.analysis.crawl_metrics import in_phase_pairs, pair_synchrony
    from aco_crawl.locomotion.cpg import GAIT_PHASES
    assert in_phase_pairs('trot') == [(0, 3), (1, 2)] and in_phase_pairs('pace') == [(0, 2), (1, 3)]
    assert in_phase_pairs('bound') == [(0, 1), (2, 3)] and in_phase_pairs('walk') == []
    pace = gait_timeline(GAIT_PHASES['pace'])
    assert pair_synchrony(pace, 'pace') == pytest.approx(1.0, abs=0.02)
    assert pair_synchrony(pace, 'trot') == 0.0 and pair_synchrony(pace, 'bound') == 0.0
    late = gait_timeline((0.1, 0.6, 0.0, 0.5))                  # the hands a tenth behind their knees
    assert pair_synchrony(late, 'pace') == pytest.approx(0.15 / 0.35, abs=0.03)   # up 0.25, 0.15 of it at once
    assert pair_synchrony(gait_timeline((0.25, 0.75, 0.0, 0.5)), 'pace') == 0.0    # a quarter: never up at once
    assert pair_synchrony(pace, 'walk') is None and pair_synchrony([(0.0, (True,) * 4)], 'pace') is None
