"""The ground truth as diagnostic_msgs (msgs/diagnostics) and as crawl figures (analysis/crawl_metrics), no ROS."""
import math

import pybullet as p
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus

from aco_crawl.analysis.crawl_metrics import GROUND_TRUTH_FIGURES, ground_truth_figures
from aco_crawl.msgs.diagnostics import (GROUND_TRUTH_NAME, HARDWARE_ID, flatten, ground_truth_array,
                                        ground_truth_status, status_values, unflatten)
from aco_crawl.sim.ground_truth import GroundTruth

#: Shaped like GroundTruth.summary(): floats, ints, a list, dicts per limb and per joint, a nested record.
SUMMARY = {
    'seconds': 8.0, 'steps': 1920, 'limbs': ['LA', 'RA', 'LL', 'RL'],
    'limbs_down_share': [0.0, 0.003125, 0.6641, 0.3292, 0.003646],
    'two_plus_down_share': 0.996875,
    'stance_slip_median_mps': {'LA': 0.012131, 'RA': 0.0035, 'LL': 0.000952, 'RL': 0.000536},
    'torque_cap_worst': {'joint': 'l_wrist_pitch', 'share': 0.11406},
    'clipped_share': 0.0,
    'cost_of_transport': math.inf,
    'stride_hz_mean': 0.875, 'duty_factor_mean': 0.58333,
}


def test_flatten_names_nested_values_with_dotted_keys_and_floats_by_repr():
    pairs = dict(flatten(SUMMARY))
    assert pairs['stance_slip_median_mps.LA'] == repr(0.012131)
    assert pairs['limbs_down_share.4'] == repr(0.003646)
    assert pairs['limbs.0'] == 'LA'
    assert pairs['torque_cap_worst.joint'] == 'l_wrist_pitch'
    assert pairs['steps'] == '1920'
    assert pairs['cost_of_transport'] == 'inf'
    assert pairs['two_plus_down_share'] == '0.996875'
    assert len(pairs) == 1 + 1 + 4 + 5 + 1 + 4 + 2 + 1 + 1 + 2


def test_unflatten_gives_the_summary_back_exactly():
    assert unflatten(flatten(SUMMARY)) == SUMMARY


def test_a_crawl_that_is_up_and_unclipped_is_ok_with_the_summary_and_fallen_as_values():
    status = ground_truth_status(SUMMARY, fallen=False)
    assert (status.name, status.hardware_id) == (GROUND_TRUTH_NAME, HARDWARE_ID) == (
        'simulator: crawl ground truth', 'iCub (PyBullet)')
    assert status.level == DiagnosticStatus.OK
    assert status_values(status) == {**SUMMARY, 'fallen': False}


@pytest.mark.parametrize('fallen, clipped, words', [(True, 0.0, 'fallen'), (False, 0.01, 'clipped')])
def test_a_fall_or_clipped_targets_warn(fallen, clipped, words):
    status = ground_truth_status({**SUMMARY, 'clipped_share': clipped}, fallen=fallen)
    assert status.level == DiagnosticStatus.WARN
    assert words in status.message


def test_the_array_carries_the_stamp_and_the_one_status():
    array = ground_truth_array(SUMMARY, False, Time(sec=8, nanosec=500))
    assert (array.header.stamp.sec, array.header.stamp.nanosec) == (8, 500)
    assert [s.name for s in array.status] == [GROUND_TRUTH_NAME]


def test_a_real_ground_truth_summary_goes_through_the_message_unchanged():
    """A box resting on a plane, measured by GroundTruth: its summary survives the KeyValue round trip."""
    cid = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        plane = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid), physicsClientId=cid)
        box = p.createMultiBody(2.0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.1] * 3, physicsClientId=cid),
                                basePosition=[0, 0, 0.1], physicsClientId=cid)
        truth = GroundTruth(cid, box, [plane], {'LA': [-1]}, [], joint_ids=[], joint_names=[], lower=[], upper=[],
                            torque_caps=[], mass_kg=2.0, time_step=1.0 / 240.0)
        for _ in range(240):
            p.stepSimulation(physicsClientId=cid)
            truth.record((), ())
        summary = truth.summary()
    finally:
        p.disconnect(cid)
    back = status_values(ground_truth_status(summary, fallen=False))
    # Empty dicts (no joints here) have no KeyValue; everything else comes back equal.
    assert back == {**{k: v for k, v in summary.items() if v != {}}, 'fallen': False}
    assert back['limbs_down_share'][1] > 0.9          # the box rests: one "limb" down


def test_the_crawl_figures_take_the_issues_names_and_stay_plain_json():
    figures = ground_truth_figures(SUMMARY)
    assert set(figures) == {name for name, key in GROUND_TRUTH_FIGURES.items() if key in SUMMARY}
    assert figures['stride_hz'] == 0.875 and figures['duty_factor'] == 0.5833
    assert figures['limbs_down_share'] == [0.0, 0.003125, 0.6641, 0.3292, 0.003646]
    assert figures['torque_cap_worst'] == {'joint': 'l_wrist_pitch', 'share': 0.1141}
    assert figures['cost_of_transport'] is None           # did not move: no finite cost of transport
    assert figures['ground_truth_s'] == 8.0


def test_a_tiny_clipped_share_is_not_rounded_away():
    assert ground_truth_figures({'clipped_share': 1.23456e-7})['clipped_share'] == 1.235e-7
