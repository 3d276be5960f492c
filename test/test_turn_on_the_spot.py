"""A turn on the spot starts with the amplitude factors at their targets: no lunge forwards first."""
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
