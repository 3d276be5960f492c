"""sim.pacer: when the simulator steps (start hold, lockstep, real-time pacing), without ROS or PyBullet."""
import pytest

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


def test_a_barrier_holds_every_state_from_its_time_until_it_answers_and_the_answer_steps_at_once():
    pacer = Pacer(0.0, lockstep=True, real_time_factor=0.0, barriers=('steering_ack',))
    assert pacer.answer(0.0, 0.0) is False                 # the gait answered; steering holds t = 0
    assert pacer.decide(0.1, 0.0) is Decision.HOLD
    assert pacer.barrier('steering_ack', 0.1, 0.0) is True  # its answer releases the state
    assert pacer.decide(0.1, 0.0) is Decision.STEP
    for t in (0.025, 0.05, 0.075):                         # before its next control time: the gait alone
        assert pacer.answer(t, t) is True and pacer.decide(0.1, t) is Decision.STEP
    assert pacer.answer(0.1, 0.1) is False and pacer.decide(0.2, 0.1) is Decision.HOLD


def test_a_barrier_that_holds_does_not_resend_the_state_and_no_state_is_resent_once_answered():
    pacer = Pacer(0.0, lockstep=True, lockstep_timeout=0.0, real_time_factor=0.0, barriers=('grid_ack',),
                  resend_after_start=False)
    assert pacer.answer(0.0, 0.0) is False
    assert [pacer.decide(0.3 * i, 0.0) for i in range(1, 6)] == [Decision.HOLD] * 5
    assert pacer.barrier('grid_ack', 2.0, 0.0) and pacer.decide(2.0, 0.0) is Decision.STEP
    assert [pacer.decide(2.0 + 0.3 * i, 0.025) for i in range(1, 6)] == [Decision.HOLD] * 5   # the gait is late


def test_an_older_or_unknown_barrier_answer_changes_nothing():
    pacer = Pacer(0.0, lockstep=True, real_time_factor=0.0, barriers=('steering_ack',))
    assert pacer.barrier('steering_ack', 0.1, 0.0) is False    # the gait has not answered yet
    assert pacer.barrier('steering_ack', 0.05, 0.0) is False and pacer.barriers['steering_ack'] == 0.1
    assert pacer.barrier('other', 5.0, 0.0) is False and 'other' not in pacer.barriers


def test_the_control_schedule_is_due_on_the_first_state_at_or_after_each_multiple_of_the_period():
    from aco_crawl.sim.pacer import ControlSchedule
    schedule = ControlSchedule(10.0)
    stamps = [round(0.025 * i, 9) for i in range(10)]
    assert [t for t in stamps if schedule.due(t)] == [0.0, 0.1, 0.2]
    assert schedule.next == 0.3 and not schedule.due(0.2)     # a state sent twice is not due twice


def test_pipelined_lockstep_steps_from_each_state_with_the_answer_to_the_state_before():
    pacer = Pacer(0.0, lockstep=True, real_time_factor=0.0, pipeline=True)
    assert pacer.decide(0.0, 0.0) is Decision.HOLD          # the first step waits for the initial answer
    assert pacer.answer(0.0, 0.0) is True
    assert pacer.decide(0.0, 0.0) is Decision.STEP
    assert pacer.command_until() == pytest.approx(0.0)      # ... and steps with it
    # From t = 0.025 the step needs the answer to t = 0, which is in: no wait for the gait.
    assert pacer.answered and pacer.decide(0.01, 0.025) is Decision.STEP
    assert pacer.command_until() == pytest.approx(0.0)      # the answer to 0.025 is not used yet
    assert pacer.decide(0.02, 0.05) is Decision.HOLD        # from 0.05 it needs the answer to 0.025
    assert pacer.answer(0.025, 0.05) is True
    assert pacer.decide(0.03, 0.05) is Decision.STEP and pacer.command_until() == pytest.approx(0.025)


def test_an_answer_that_came_early_waits_for_its_step_in_the_pipeline():
    pacer = Pacer(0.0, lockstep=True, real_time_factor=0.0, pipeline=True)
    assert pacer.answer(0.0, 0.0) and pacer.decide(0.0, 0.0) is Decision.STEP
    assert pacer.answer(0.025, 0.025) is False              # the step from 0.025 is not held by it
    assert pacer.decide(0.01, 0.025) is Decision.STEP
    assert pacer.command_until() == pytest.approx(0.0)      # it steps with the answer to 0
    assert pacer.decide(0.02, 0.05) is Decision.STEP and pacer.command_until() == pytest.approx(0.025)
    assert pacer.answer(0.0, 0.05) is False                 # an older answer changes nothing
