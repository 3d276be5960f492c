"""The gait analysis helpers: the contact sheet's projection and the push map's verdicts (no simulation)."""
import pybullet as p
import pytest

from aco_crawl.analysis.contact_sheet import project
from aco_crawl.analysis.push_map import TARGETS, target_verdicts


def test_the_point_a_camera_looks_at_lands_in_the_middle_of_the_frame_and_up_is_up():
    view = p.computeViewMatrixFromYawPitchRoll([1.0, 2.0, 0.2], 1.2, 30.0, -10.0, 0.0, 2)
    proj = p.computeProjectionMatrixFOV(60, 480 / 270, 0.05, 30)
    u, v = project([1.0, 2.0, 0.2], view, proj, 480, 270)
    assert (u, v) == (pytest.approx(240.0, abs=0.5), pytest.approx(135.0, abs=0.5))
    assert project([1.0, 2.0, 0.4], view, proj, 480, 270)[1] < v      # higher in the world, higher in the image


def cells(fell=()):
    out = []
    for direction in ('left', 'right', 'behind'):
        for duration in (0.3, 1.0):
            for force in (80.0, 150.0):
                out.append({'direction': direction, 'force_n': force, 'duration_s': duration,
                            'survived': (direction, force, duration) not in fell})
    return out


def test_every_side_meets_the_push_targets_when_it_rides_out_every_push_up_to_them():
    rows = target_verdicts(cells(fell={('left', 150.0, 1.0)}))      # beyond both targets
    assert len(rows) == 3 * len(TARGETS) and all(met for _, met in rows)


def test_a_fall_under_a_weaker_push_misses_the_target_it_is_under():
    rows = dict(target_verdicts(cells(fell={('right', 80.0, 0.3)})))
    assert not rows['right: 150 N for 0.3 s'] and not rows['right: 80 N for 1.0 s']
    assert rows['left: 150 N for 0.3 s'] and rows['behind: 80 N for 1.0 s']


def test_a_target_push_that_was_not_tried_is_not_met():
    rows = dict(target_verdicts([c for c in cells() if c['force_n'] != 150.0]))
    assert not rows['left: 150 N for 0.3 s'] and rows['left: 80 N for 1.0 s']
