"""sim.budget: a state's parts from the World's and the node's timed states, the rest from the thread's CPU time."""
import pytest

from aco_crawl.sim.budget import StateBudget


class FakeWorld:
    def __init__(self):
        self.cpu_timing = False
        self.cpu_s = {'physics': 0.0, 'ground_truth': 0.0, 'world_other': 0.0}


def test_one_state_in_every_is_timed_and_the_parts_are_means_over_the_timed_ones():
    world, budget = FakeWorld(), StateBudget(every=4)
    assert budget.summary(world) == {}
    timed = []
    for _ in range(12):
        budget.begin_state(world)
        timed.append(world.cpu_timing)
        assert budget.timing == world.cpu_timing
        if world.cpu_timing:
            world.cpu_s['physics'] += 0.002
            world.cpu_s['ground_truth'] += 0.0004
            budget.add('publishing', 0.0003)
    assert timed == [True, False, False, False] * 3
    parts = budget.summary(world)
    assert parts['physics'] == pytest.approx(2.0) and parts['ground_truth'] == pytest.approx(0.4)
    assert parts['publishing'] == pytest.approx(0.3) and parts['commands'] == 0.0
    assert parts['world_other'] == 0.0
    # no CPU was spent meanwhile, so the rest is what the parts claim beyond it
    assert parts['rest'] == pytest.approx(parts['cpu'] - 2.7, abs=1e-3)
    assert set(parts) == {'physics', 'ground_truth', 'world_other', 'commands', 'publishing', 'rest', 'cpu'}


def test_the_cpu_per_state_is_the_threads_own_time():
    world, budget = FakeWorld(), StateBudget(every=1)
    budget.begin_state(world)
    x = 0
    for i in range(200_000):       # some CPU time on this thread
        x += i
    parts = budget.summary(world)
    assert parts['cpu'] > 0.1      # ms: a loop of 200 000 additions takes well over 0.1 ms
