"""sim.pacer: when the simulator steps (start hold, lockstep, real-time pacing), without ROS or PyBullet."""
from aco_crawl.sim.pacer import Decision, Pacer


def test_free_running_steps_on_every_tick():
    pacer = Pacer(0.0, real_time_factor=0.0)
    assert [pacer.decide(0.001 * i, 0.025 * i) for i in range(3)] == [Decision.STEP] * 3


def test_lockstep_waits_for_the_answer_to_the_initial_state_then_steps_once_per_answer():
    pacer = Pacer(0.0, lockstep=True, real_time_factor=0.0)
    assert pacer.decide(0.1, 0.0) is Decision.HOLD
    assert pacer.answer(0.0, 0.0) is True               # the answer itself asks for the step
    assert pacer.decide(0.1, 0.0) is Decision.STEP
    assert pacer.decide(0.11, 0.025) is Decision.HOLD   # the new state is not answered yet


def test_lockstep_ignores_an_answer_to_an_older_state_and_a_second_answer():
    pacer = Pacer(0.0, lockstep=True, real_time_factor=0.0)
    assert pacer.answer(0.0, 0.0) and pacer.decide(0.0, 0.0) is Decision.STEP
    assert pacer.answer(0.0, 0.025) is False            # stamped before the current state
    assert pacer.answer(0.025, 0.025) is True
    assert pacer.answer(0.025, 0.025) is False


def test_lockstep_resends_an_unanswered_state_every_quarter_second():
    pacer = Pacer(0.0, lockstep=True, lockstep_timeout=0.0, real_time_factor=0.0)
    decisions = [pacer.decide(0.1 * i, 0.0) for i in range(1, 8)]
    assert decisions.count(Decision.RESEND) == 2 and Decision.STEP not in decisions


def test_lockstep_steps_on_unanswered_after_the_timeout():
    pacer = Pacer(0.0, lockstep=True, lockstep_timeout=2.0, real_time_factor=0.0)
    assert pacer.decide(1.0, 0.0) is not Decision.STEP_UNANSWERED
    assert pacer.decide(2.9, 0.0) is not Decision.STEP_UNANSWERED
    assert pacer.decide(3.1, 0.0) is Decision.STEP_UNANSWERED


def test_the_start_waits_for_the_subscribers_and_then_sends_the_initial_state_again():
    pacer = Pacer(0.0, wait_for_subscribers=2, real_time_factor=0.0)
    assert pacer.decide(0.1, 0.0, subscribers=1) is Decision.HOLD
    assert pacer.decide(0.3, 0.0, subscribers=1) is Decision.RESEND
    assert pacer.decide(0.4, 0.0, subscribers=2) is Decision.START
    assert pacer.started and pacer.decide(0.5, 0.0) is Decision.STEP


def test_in_lockstep_the_answer_before_the_start_does_not_count():
    pacer = Pacer(0.0, lockstep=True, wait_for_subscribers=1, real_time_factor=0.0)
    assert pacer.answer(0.0, 0.0) is False              # not started: no step
    assert pacer.decide(0.1, 0.0, subscribers=1) is Decision.START
    assert pacer.decide(0.2, 0.0) is Decision.HOLD      # waits for the answer to the re-sent state
    assert pacer.answer(0.0, 0.0) and pacer.decide(0.2, 0.0) is Decision.STEP


def test_real_time_pacing_steps_only_when_the_simulated_time_is_due():
    pacer = Pacer(10.0, real_time_factor=2.0)
    assert pacer.decide(10.0, 0.0) is Decision.STEP
    assert pacer.decide(10.01, 0.025) is Decision.HOLD      # due 0.02 s: not yet
    assert pacer.decide(10.013, 0.025) is Decision.STEP


def test_real_time_pacing_does_not_race_to_catch_up_after_a_pause():
    pacer = Pacer(0.0, real_time_factor=1.0)
    assert pacer.decide(5.0, 0.0) is Decision.STEP          # 5 s behind: the clock restarts here
    assert pacer.decide(5.001, 0.025) is Decision.HOLD
