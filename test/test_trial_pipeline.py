"""The in-process trial pipelined: each state stepped with the gait's answer to the state before, as the nodes."""
import numpy as np

from aco_crawl.analysis.trial import Trial, run_trial


def applied_and_answers(pipeline):
    seen = []
    run_trial(Trial(seconds=1.0, pipeline=pipeline),
              lambda world, gait: seen.append((world.commanded.copy(), gait.targets.copy())))
    return [a for a, _ in seen], [b for _, b in seen]


def test_a_pipelined_trial_steps_with_the_answer_to_the_state_before():
    applied, answers = applied_and_answers(True)
    assert len(applied) == 40
    for k in range(1, len(applied)):
        np.testing.assert_array_equal(applied[k], answers[k - 1])
    assert any(np.abs(a - b).max() > 1e-6 for a, b in zip(applied[1:], answers[1:]))   # not the same answer


def test_a_plain_trial_steps_with_the_answer_to_the_same_state():
    applied, answers = applied_and_answers(False)
    for a, b in zip(applied, answers):
        np.testing.assert_array_equal(a, b)
