"""In-process crawl trials (analysis.trial): the nodes' figures from one process, deterministic."""
import json

import pytest

pytestmark = pytest.mark.timeout(120)


def test_a_short_trial_crawls_forward_supported_and_repeats_exactly():
    from aco_crawl.analysis.trial import Trial, run_trial
    runs = [run_trial(Trial(seconds=5.0)) for _ in range(2)]
    first = runs[0]
    assert not first['fell'] and first['distance_m'] > 0.05, first
    assert first['two_plus_down_share'] >= 0.9 and first['clipped_share'] == 0.0, first
    assert first['ground_truth_s'] == pytest.approx(2.0, abs=0.1)     # after the 3 s start-up
    drop = ('wall_s', 'real_time_factor', 'timeline', 'frames')
    same = [json.dumps({k: v for k, v in run.items() if k not in drop}, sort_keys=True) for run in runs]
    assert same[0] == same[1]                                         # (NaN compares equal as text)
