"""Contacts and slip per CPG phase (analysis.contact_phases), and the trial's nodes' start."""
import numpy as np
import pytest

pytestmark = pytest.mark.timeout(180)


@pytest.fixture(scope='module')
def trot():
    from aco_crawl.analysis.contact_phases import read_phases
    return read_phases('trot', seconds=8.0)


def test_a_trot_is_down_in_its_cpg_stance_and_up_in_its_swing(trot):
    for limb, rows in trot['phases']['limbs'].items():
        # the second half of the CPG stance and of its swing (a limb lands about an eighth late)
        stance = np.mean([rows[e]['down'] for e in (2, 3)])
        swing = np.mean([rows[e]['down'] for e in (6, 7)])
        assert stance > 0.9 and swing < 0.1, (limb, stance, swing)
    assert sum(r['samples'] for r in trot['phases']['limbs']['LA']) == trot['phases']['states']


def test_the_eighths_add_up_to_the_ground_truths_slipping_share(trot):
    ph = trot['phases']
    total = sum(r['slipping'] for rows in ph['limbs'].values() for r in rows)
    assert total == pytest.approx(ph['slipping_share'], abs=2e-3)
    # once a state against every physics step: the same crawl, sampled a sixth as often
    assert ph['slipping_share'] == pytest.approx(trot['trial']['slip_over_2cm_share'], abs=0.08)
    assert sum(ph['support'].values()) == pytest.approx(1.0, abs=0.01)


def test_shape_overrides_apply_and_are_restored():
    from aco_crawl.analysis.contact_phases import shape_overrides
    from aco_crawl.locomotion import cpg
    before = cpg.GAIT_SHAPES['walk']
    with shape_overrides('walk', {'stance': 0.8}):
        assert cpg.GAIT_SHAPES['walk'].stance == 0.8
        assert cpg.CrawlGait(cpg.GaitParams(gait='walk')).shape.stance == 0.8
    assert cpg.GAIT_SHAPES['walk'] is before
    with pytest.raises(ValueError, match='not a GaitShape field: nope'):
        with shape_overrides('walk', {'nope': 1.0}):
            pass
    assert cpg.GAIT_SHAPES['walk'] is before


@pytest.mark.parametrize('argv, message', [
    (['--shape', '{"nope": 1}'], 'not a GaitShape field: nope'),
    (['--shape', '{"stance": "slow"}'], 'must be finite numbers: stance'),
    (['--shape', '[1, 2]'], 'must be a JSON object'),
    (['--shape', '{oops'], 'is not JSON'),
    (['--seconds', '-1'], '--seconds must be in'),
    (['--gait', 'gallop'], 'invalid choice'),
])
def test_bad_arguments_get_one_line_and_status_2(argv, message, usage_error):
    from aco_crawl.analysis.contact_phases import main
    usage_error(main, argv, message)


def test_the_nodes_start_answers_the_first_state_before_the_cpg_steps():
    from aco_crawl.analysis.trial import Trial, run_trial
    from aco_crawl.locomotion.cpg import CrawlGait, GaitParams
    fresh = CrawlGait(GaitParams()).state()['z']
    first = {}

    def on_tick(world, gait):
        first.setdefault('z', gait.state()['z'])

    for nodes_start in (False, True):
        first.clear()
        run_trial(Trial(seconds=0.05, nodes_start=nodes_start), on_tick)
        assert np.array_equal(first['z'], fresh) == nodes_start, nodes_start
