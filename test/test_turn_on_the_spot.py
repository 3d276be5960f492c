"""A turn on the spot starts with the amplitude factors at their targets: no lunge forwards first."""
import math

import pytest

from aco_crawl.locomotion.cpg import CrawlGait
from aco_crawl.locomotion.turning import TurningSchema


def test_factor_targets_mirror_and_straight():
    schema = TurningSchema()
    left, right = schema.factor_targets(1.0, spin=1.0)
    assert (left, right) == (schema.inner_min_spin, schema.outer_max_spin)  # left turn: left limbs inner
    assert schema.factor_targets(-1.0, spin=1.0) == (right, left)
    assert schema.factor_targets(0.0) == (1.0, 1.0)
    assert schema.factor_targets(1.0, spin=0.0)[0] == pytest.approx(schema.inner_min)


def test_turn_on_the_spot_starts_at_the_targets_and_a_crawling_turn_ramps():
    gait = CrawlGait()
    gait.set_command(0.0, 0.5)                                   # on the spot, from a stop
    schema = gait.turning
    assert (schema.left_factor, schema.right_factor) == schema.factor_targets(gait.turn_direction, 1.0)
    gait.set_command(0.1, 0.0)                                   # straight again: reset
    assert (schema.left_factor, schema.right_factor) == (1.0, 1.0)
    gait.set_command(0.1, 0.5)                                   # a turn while crawling keeps the ramp
    assert (schema.left_factor, schema.right_factor) == (1.0, 1.0)
    schema.crawl_step(gait.turn_direction, gait.spin)
    assert schema.left_factor == 1.0 - schema.factor_step


#: Each gait's turn on the spot over a short in-process trial (8 s, the yaw rate taken after the 3 s
#: start-up), left and right: at least issue 19's 6 deg/s (docs/crawl.md, Turning). The trot's
#: turning schema alone gave the walk 3-5 deg/s, the pace 0 and the bound 6 (20 s).
SPOT_TURN_DPS = 6.0


@pytest.mark.timeout(120)
@pytest.mark.parametrize('turn', [0.5, -0.5])
@pytest.mark.parametrize('gait', ['bound', 'pace', 'trot', 'walk'])
def test_each_gait_turns_on_the_spot_without_a_fall(gait, turn):
    from aco_crawl.analysis.trial import Trial, run_trial
    from aco_crawl.locomotion.cpg import GaitParams
    result = run_trial(Trial(seconds=8.0, forward=0.0, turn=turn, gait=GaitParams(gait=gait)))
    figures = {k: result[k] for k in ('yaw_rate_dps', 'fell', 'clipped_share', 'max_roll_deg')}
    assert not result['fell'], figures
    assert math.copysign(1.0, turn) * result['yaw_rate_dps'] >= SPOT_TURN_DPS, figures
    assert result['clipped_share'] == 0.0, figures
