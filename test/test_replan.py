"""The replan policy (locomotion/replan.py) without DDS: when steering asks for a plan, what it does with the answer.

The board is 6x3 free cells of 1 m; the robot sits in (0, 1) facing +x and the goal
is (5, 1), five moves east. Times are the caller's seconds: any origin will do.
"""
import math
import time

import numpy as np
import pytest

from aco_crawl.locomotion.replan import (EMPTY_RETRY_S, MAX_EMPTY_ANSWERS, MAX_STALE_ANSWERS, PERIODIC,
                                         TRAPPED_RETRY_S, Do, ReplanParams, ReplanPolicy, resolve_goal, start_goal)
from aco_crawl.locomotion.steering import STOP, PathFollower, State
from aco_crawl.planning.grid import Grid, MoveRules

BOARD = Grid(np.zeros((3, 6), dtype=bool))
START = (0.5, 1.5, 0.0)
GOAL = (5.5, 1.5)
ROW = [(x, 1) for x in range(6)]
T0 = 1000.0


def centres(cells, grid=BOARD):
    return [grid.cell_center(c) for c in cells]


def policy_on(grid=BOARD, **params) -> ReplanPolicy:
    follower = PathFollower(grid, MoveRules())
    return ReplanPolicy(follower, MoveRules(), ReplanParams(**params))


def kinds(actions):
    return [action.do for action in actions]


def logged(*actions) -> str:
    return '\n'.join(f'{level}: {line}' for action in actions for level, line in action.log)


def asked(policy, now=T0, pose=START, ready=True):
    """Tick once; return the one ASK the tick made."""
    tick = policy.tick(now, pose, ready)
    asks = [a for a in tick.actions if a.do is Do.ASK]
    assert len(asks) == 1, tick.actions
    return asks[0]


def following(**params):
    """Return a policy whose robot follows the row's path to the goal (asked and answered at T0)."""
    policy = policy_on(**params)
    policy.set_goal(*GOAL)
    ask = asked(policy)
    assert policy.answer(ask.ticket, centres(ROW), T0).do is Do.FOLLOW
    return policy


def answered_empty(policy, now=T0):
    ask = asked(policy, now)
    return policy.answer(ask.ticket, [], now)


# -- asking -------------------------------------------------------------------------
def test_a_goal_is_asked_for_with_the_robots_heading_once_the_service_is_up():
    policy = policy_on()
    policy.set_goal(*GOAL)
    assert policy.follower.state is State.PLANNING and policy.follower.goal == (5, 1)
    assert policy.tick(T0, START, service_ready=False).actions == ()
    ask = asked(policy, T0 + 0.1)
    assert (ask.why, ask.with_heading) == ('goal', True) and policy.in_flight == ask.ticket


def test_one_request_is_in_flight_at_a_time():
    policy = policy_on()
    policy.set_goal(*GOAL)
    asked(policy)
    assert kinds(policy.tick(T0 + 0.1, START).actions) == []


def test_the_answer_is_followed():
    policy = policy_on()
    policy.set_goal(*GOAL)
    action = policy.answer(asked(policy).ticket, centres(ROW), T0)
    assert action.do is Do.FOLLOW and policy.follower.state is State.FOLLOWING
    assert 'following a path of 5 moves (goal)' in logged(action)
    assert policy.tick(T0 + 0.1, START).command != STOP


def test_an_answer_to_a_superseded_request_is_ignored():
    policy = policy_on()
    policy.set_goal(*GOAL)
    old = asked(policy)
    policy.set_goal(2.5, 1.5)                          # a new goal while the first answer is on its way
    assert policy.answer(old.ticket, centres(ROW), T0).do is Do.NOTHING
    assert policy.follower.state is State.PLANNING and policy.follower.goal == (2, 1)
    assert asked(policy).why == 'goal'


# -- empty answers ------------------------------------------------------------------
def test_an_empty_answer_while_our_map_has_a_path_is_asked_again_after_a_pause():
    policy = policy_on()
    policy.set_goal(*GOAL)
    action = answered_empty(policy)
    assert action.do is Do.WAIT and 'the map has one' in logged(action)
    assert policy.follower.state is State.PLANNING
    assert kinds(policy.tick(T0 + EMPTY_RETRY_S - 0.1, START).actions) == []
    assert asked(policy, T0 + EMPTY_RETRY_S).why == 'goal'


def test_a_put_off_plan_is_asked_again_at_once_at_the_same_time_when_asked_to():
    policy = policy_on()
    policy.set_goal(*GOAL)
    assert answered_empty(policy).do is Do.WAIT
    (again,) = policy.ask_again(T0)               # repeatable steering: the wait was in wall time
    assert again.do is Do.ASK and again.why == 'goal' and policy.in_flight == again.ticket
    assert policy.ask_again(T0) == ()             # one request at a time
    assert policy.answer(again.ticket, centres(ROW), T0).do is Do.FOLLOW
    assert policy.ask_again(T0) == ()             # nothing is put off any more


def test_empty_answers_are_believed_after_max_empty_answers():
    policy = policy_on()
    policy.set_goal(*GOAL)
    now = T0
    for _ in range(MAX_EMPTY_ANSWERS):
        assert answered_empty(policy, now).do is Do.WAIT
        now += EMPTY_RETRY_S
    action = answered_empty(policy, now)
    assert action.do is Do.TRAPPED and policy.follower.state is State.TRAPPED
    assert logged(action) == 'warning: no path to the goal: TRAPPED until a path opens'


def test_an_empty_answer_when_our_map_has_no_path_is_trapped_at_once():
    walled = BOARD.with_occupied([(4, 0), (4, 1), (4, 2)])
    policy = policy_on(walled)
    policy.set_goal(*GOAL)
    assert answered_empty(policy).do is Do.TRAPPED
    assert policy.tick(T0 + 0.1, START).command == STOP


def test_trapped_asks_again_every_trapped_retry_s_and_a_path_ends_it():
    walled = BOARD.with_occupied([(4, 0), (4, 1), (4, 2)])
    policy = policy_on(walled)
    policy.set_goal(*GOAL)
    answered_empty(policy)
    assert kinds(policy.tick(T0 + TRAPPED_RETRY_S - 0.1, START).actions) == []
    ask = asked(policy, T0 + TRAPPED_RETRY_S + 0.1)
    assert ask.why == 'trapped'
    policy.map_changed(BOARD)                         # the wall opens; the answer to 'trapped' is superseded
    assert policy.answer(ask.ticket, [], T0 + 2.2).do is Do.NOTHING
    action = policy.answer(asked(policy, T0 + 2.3).ticket, centres(ROW), T0 + 2.4)
    assert action.do is Do.FOLLOW and policy.follower.state is State.FOLLOWING


def test_no_answer_within_the_timeout_counts_as_an_empty_one():
    policy = policy_on(plan_timeout_s=3.0)
    policy.set_goal(*GOAL)
    ask = asked(policy)
    assert kinds(policy.tick(T0 + 3.0, START).actions) == []
    tick = policy.tick(T0 + 3.1, START)
    assert kinds(tick.actions) == [Do.WAIT] and policy.in_flight is None
    assert logged(*tick.actions).startswith('warning: no answer from /plan within 3 s')
    assert policy.answer(ask.ticket, centres(ROW), T0 + 3.2).do is Do.NOTHING      # too late


def test_the_spin_fallback_asks_again_with_any_first_move():
    policy = policy_on(spin_fallback=True)
    policy.set_goal(*GOAL)
    action = answered_empty(policy)
    assert action.do is Do.ASK and not action.with_heading and action.why == 'goal'
    assert 'no path within the heading limit: planning with a turn on the spot' in logged(action)
    assert policy.answer(action.ticket, [], T0).do is Do.WAIT           # no second fallback for that one


def test_without_the_spin_fallback_an_empty_answer_is_not_asked_twice_at_once():
    policy = policy_on()                             # aco_planner weighs the turn on the spot itself
    policy.set_goal(*GOAL)
    assert answered_empty(policy).do is Do.WAIT


# -- stale answers ------------------------------------------------------------------
def test_a_path_across_an_obstacle_of_the_newest_map_is_asked_again_never_followed():
    policy = policy_on(BOARD.with_occupied([(3, 1)]))
    policy.set_goal(*GOAL)
    action = policy.answer(asked(policy).ticket, centres(ROW), T0)
    assert action.do is Do.WAIT and 'crosses an obstacle of the newest map' in logged(action)
    assert policy.follower.state is State.PLANNING
    assert asked(policy, T0 + 0.1).why == 'goal'


def test_max_stale_answers_in_a_row_end_trapped():
    policy = policy_on(BOARD.with_occupied([(3, 1)]))
    policy.set_goal(*GOAL)
    for _ in range(MAX_STALE_ANSWERS):
        assert policy.answer(asked(policy).ticket, centres(ROW), T0).do is Do.WAIT
    action = policy.answer(asked(policy).ticket, centres(ROW), T0)
    assert action.do is Do.TRAPPED and f'{MAX_STALE_ANSWERS} paths in a row cross obstacles' in logged(action)


# -- replanning ---------------------------------------------------------------------
def crawl_to(policy, cell, now):
    return policy.tick(now, (cell[0] + 0.5, cell[1] + 0.5, 0.0))


def test_every_replan_every_cells_cells_a_periodic_replan_is_asked_and_the_count_restarts():
    policy = following(replan_every_cells=2)
    assert kinds(crawl_to(policy, (1, 1), T0 + 1).actions) == []
    tick = crawl_to(policy, (2, 1), T0 + 2)
    assert [(a.do, a.why) for a in tick.actions] == [(Do.ASK, PERIODIC)]
    assert policy.follower.cells_since_plan == 0 and policy.follower.state is State.FOLLOWING


def periodic_ask(policy, cell, now):
    asks = [a for a in crawl_to(policy, cell, now).actions if a.do is Do.ASK]
    assert [a.why for a in asks] == [PERIODIC]
    return asks[0]


def test_a_periodic_answer_no_shorter_keeps_the_path():
    policy = following(replan_every_cells=1)
    same = policy.answer(periodic_ask(policy, (1, 1), T0 + 1).ticket, centres(ROW[1:]), T0 + 1)
    assert same.do is Do.KEEP                                  # equal: no dithering
    detour = [(2, 1), (3, 2), (4, 2), (5, 1)]
    longer = policy.answer(periodic_ask(policy, (2, 1), T0 + 2).ticket, centres(detour), T0 + 2)
    assert longer.do is Do.KEEP and policy.follower.cells == ROW


def test_a_shorter_periodic_answer_is_taken():
    policy = policy_on(replan_every_cells=1)
    policy.set_goal(*GOAL)
    detour = [(0, 1), (1, 2), (2, 2), (3, 2), (4, 2), (5, 2), (5, 1)]
    policy.answer(asked(policy).ticket, centres(detour), T0)
    ask = periodic_ask(policy, (1, 2), T0 + 1)
    action = policy.answer(ask.ticket, centres([(1, 2), (2, 1), (3, 1), (4, 1), (5, 1)]), T0 + 1)
    assert action.do is Do.FOLLOW and 'a shorter path of 4 moves' in logged(action)


def test_a_map_that_blocks_the_path_stops_the_robot_to_replan():
    policy = following()
    action = policy.map_changed(BOARD.with_occupied([(3, 1)]))
    assert policy.follower.state is State.REPLANNING and 'blocks the path' in logged(action)
    tick = policy.tick(T0 + 1, START)
    assert tick.command == STOP and [a.why for a in tick.actions] == ['blocked']


def test_a_new_map_while_trapped_tries_again():
    walled = BOARD.with_occupied([(4, 0), (4, 1), (4, 2)])
    policy = policy_on(walled)
    policy.set_goal(*GOAL)
    answered_empty(policy)
    assert 'a new /map: trying again' in logged(policy.map_changed(walled))
    assert asked(policy, T0 + 0.1).why == 'map changed'


def test_leaving_the_route_stops_and_replans():
    policy = following()
    tick = policy.tick(T0 + 1, (3.5, 2.7, 0.0))              # a cell above the path, 1.2 m from it
    assert tick.command == STOP and policy.follower.state is State.REPLANNING
    assert 'off route in cell [3, 2]: replanning' in logged(*tick.actions)
    assert asked(policy, T0 + 1.1, (3.5, 2.7, 0.0)).why == 'off route'


# -- the goal -----------------------------------------------------------------------
def test_a_goal_outside_the_map_is_refused():
    policy = policy_on()
    action = policy.set_goal(9.0, 1.5)
    assert action.do is Do.REFUSE and logged(action) == 'warning: refusing goal (9, 1.5): outside the map'
    assert policy.follower.state is State.IDLE


def test_a_goal_on_an_obstacle_is_refused_naming_the_cell():
    policy = policy_on(BOARD.with_occupied([(5, 1)]))
    action = policy.set_goal(*GOAL)
    assert action.do is Do.REFUSE and policy.follower.state is State.IDLE
    assert 'refusing goal (5.5, 1.5): the goal cell [5, 1] is an obstacle' in logged(action)
    assert 'goal_tolerance' in logged(action)
    assert kinds(policy.tick(T0, START).actions) == []         # nothing asked, nothing trapped


def test_a_goal_on_an_obstacle_moves_to_the_nearest_free_cell_within_the_tolerance():
    policy = policy_on(BOARD.with_occupied([(5, 1)]), goal_tolerance=1.0)
    action = policy.set_goal(5.5, 1.7)
    assert policy.follower.goal == (5, 2)                      # 0.8 m away; (5, 0) is 1.2 m
    assert 'the goal moves to the nearest free cell [5, 2], within goal_tolerance 1 m' in logged(action)
    assert asked(policy).why == 'goal'


def test_the_tolerance_search_names_the_cell_when_nothing_free_is_within_it():
    cell, note = resolve_goal(BOARD.with_occupied([(5, 1)]), 5.5, 1.5, 0.5)
    assert cell is None and note == 'the goal cell [5, 1] is an obstacle and no free cell lies within ' \
        'goal_tolerance 0.5 m'


def test_a_goal_that_becomes_an_obstacle_is_trapped_goal_occupied_without_asking():
    policy = following()
    policy.map_changed(BOARD.with_occupied([(5, 1)]))         # the path is blocked: REPLANNING
    tick = policy.tick(T0 + 1, START)
    assert kinds(tick.actions) == [Do.TRAPPED] and policy.follower.state is State.TRAPPED
    assert 'the goal cell [5, 1] is an obstacle' in logged(*tick.actions)
    assert 'heading limit' not in logged(*tick.actions)
    assert kinds(policy.tick(T0 + 1 + 3 * TRAPPED_RETRY_S, START).actions) == []    # not asked every 2 s
    policy.map_changed(BOARD)                                 # freed: asked again
    assert asked(policy, T0 + 10).why == 'map changed'


def test_an_empty_answer_for_a_goal_that_became_an_obstacle_is_trapped_goal_occupied():
    policy = policy_on()
    policy.set_goal(*GOAL)
    ask = asked(policy)
    policy.follower.set_grid(BOARD.with_occupied([(5, 1)]))   # a /map the planner saw before the answer
    action = policy.answer(ask.ticket, [], T0)
    assert action.do is Do.TRAPPED and 'the goal cell [5, 1] is an obstacle' in logged(action)


def test_a_goal_that_becomes_an_obstacle_moves_within_the_tolerance():
    policy = following(goal_tolerance=1.0)
    policy.map_changed(BOARD.with_occupied([(5, 1)]))
    tick = policy.tick(T0 + 1, START)
    assert [a.do for a in tick.actions] == [Do.ASK] and policy.follower.goal in {(4, 1), (5, 0), (5, 2)}
    assert 'the goal moves to the nearest free cell' in logged(*tick.actions)


# -- the clock and the start-up goal ------------------------------------------------
def test_the_policy_reads_no_clock(monkeypatch):
    def no_clock():
        raise AssertionError('the policy read a clock')
    for name in ('monotonic', 'time', 'perf_counter'):
        monkeypatch.setattr(time, name, no_clock)
    for origin in (0.0, 1e9):                 # the same events at the same offsets: the same actions
        policy = policy_on()
        policy.set_goal(*GOAL)
        answered_empty(policy, origin)
        assert asked(policy, origin + EMPTY_RETRY_S).why == 'goal'


def test_the_start_up_goal_is_both_parameters_or_neither():
    assert start_goal(math.nan, math.nan) is None
    assert start_goal(1.0, 2.0) == (1.0, 2.0)
    for x, y in ((1.0, math.nan), (math.nan, 2.0)):
        with pytest.raises(ValueError, match='goal_x and goal_y give the start-up goal together'):
            start_goal(x, y)
    with pytest.raises(ValueError, match='finite'):
        start_goal(math.inf, 1.0)
