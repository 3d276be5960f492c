"""The ACO planner core: thesis rules (§2.1-2.5), improvements, determinism, no-path and bad input."""
import json
import math
import os
import subprocess
import sys
import threading
from dataclasses import fields, replace

import numpy as np
import pytest

from aco_crawl.planning import aco, exact
from aco_crawl.paths import board_path
from aco_crawl.planning.aco import AcoParams, SpinCost, plan, plan_from_heading
from aco_crawl.planning.grid import Grid, MoveRules, load_map, parse_text_map, path_length, turn_deg

SMALL = AcoParams(ants=20, generations=20)
THESIS = AcoParams.from_preset('thesis')


def random_grid(size, density, seed):
    """Return a random map whose corners (0, size-1) and (size-1, 0) are free and connected."""
    rng = np.random.default_rng(seed)
    while True:
        occ = rng.random((size, size)) < density
        occ[size - 1, 0] = occ[0, size - 1] = False
        grid = Grid(occ)
        if exact.reachable(grid, (0, size - 1), (size - 1, 0)):
            return grid


# A corridor straight towards the goal, closed at its end: the Euclidean heuristic
# leads a greedy ant into it; the way round is above or below.
POCKET = parse_text_map('''
...........
...#####...
S.......#.G
...#####...
...........''')


# -- parameters --------------------------------------------------------------
def test_defaults_are_the_thesis_values():
    p = AcoParams()
    assert (p.ants, p.generations, p.alpha, p.beta, p.q0, p.rho, p.tau0) == (100, 100, 2.0, 1.0, 0.5, 0.1, 10.0)
    assert p.objective == 'steps' and p.preset == 'default' and p.executions == 1


def test_every_field_declares_help_and_range():
    for f in fields(AcoParams):
        assert set(f.metadata) >= {'help', 'min', 'max'}, f.name
        assert f.metadata['help'] and '\n' not in f.metadata['help']


def test_thesis_preset_turns_every_improvement_off():
    default, thesis = AcoParams(), AcoParams.from_preset('thesis')
    assert thesis.preset == 'thesis'
    for name in AcoParams.improvement_fields():
        assert getattr(thesis, name) != getattr(default, name), name
        assert not getattr(thesis, name)
    # the thesis values themselves are the same
    assert replace(thesis, **{n: getattr(default, n) for n in AcoParams.improvement_fields()},
                   preset='default') == default


def test_from_preset_applies_overrides_on_top():
    p = AcoParams.from_preset('thesis', ant_shortcut=True, ants=7)
    assert p.ant_shortcut and p.ants == 7 and not p.max_min


@pytest.mark.parametrize('bad', [{'preset': 'fast'}, {'no_such_field': 1}])
def test_from_preset_rejects_unknown_names(bad):
    preset = bad.pop('preset', 'default')
    with pytest.raises(ValueError):
        AcoParams.from_preset(preset, **bad)


@pytest.mark.parametrize('bad', [
    {'ants': 0}, {'ants': -3}, {'ants': 2.5}, {'generations': 0}, {'executions': 0},
    {'alpha': math.nan}, {'beta': -1.0}, {'q0': 1.5}, {'rho': 0.0}, {'rho': 1.1},
    {'tau0': 0.0}, {'time_limit_s': -1.0}, {'time_limit_s': math.inf}, {'objective': 'time'},
    {'preset': 'x'}, {'restart_after': -1}, {'tau_min_ratio': 2.0}, {'dead_ends': 'yes'},
])
def test_validate_rejects_bad_values_in_one_line(bad):
    with pytest.raises(ValueError) as error:
        replace(AcoParams(), **bad).validate()
    assert '\n' not in str(error.value)
    with pytest.raises(ValueError):
        plan(Grid(np.zeros((3, 3), bool)), (0, 0), (2, 2), replace(AcoParams(), **bad))


# -- tables the kernels use -----------------------------------------------------
@pytest.mark.parametrize('corner_rule', ['strict', 'seed'])
def test_neighbour_table_matches_the_move_rules(corner_rule):
    grid = Grid(np.random.default_rng(3).random((7, 9)) < 0.35)
    rules = MoveRules(corner_rule)
    table = aco.neighbour_table(grid, rules)
    for y in range(grid.height):
        for x in range(grid.width):
            for k, (dx, dy) in enumerate(aco.DIRECTIONS):
                allowed = grid.is_free((x, y)) and rules.step_allowed(grid, (x, y), k)
                expected = (y + dy) * grid.width + x + dx if allowed else -1
                assert table[y * grid.width + x, k] == expected


@pytest.mark.parametrize('max_turn', [45.0, 90.0, 135.0, 180.0])
def test_connectivity_check_agrees_with_the_exact_planner(max_turn):
    rules = MoveRules('strict', max_turn)
    for seed in range(15):
        grid = Grid(np.random.default_rng(seed).random((8, 8)) < 0.4)
        free = [(x, y) for y in range(8) for x in range(8) if grid.is_free((x, y))]
        start, goal = free[0], free[-1]
        for heading in (None, 180.0):
            turn_ok = aco.turn_table(rules, heading)
            live = aco._live_moves(aco.neighbour_table(grid, rules), turn_ok, goal[1] * 8 + goal[0])
            got = bool(live[start[1] * 8 + start[0]] & aco.turn_masks(turn_ok)[aco.START_HEADING])
            assert got == exact.reachable(grid, start, goal, rules, heading), (seed, heading)


def test_heuristic_is_inverse_euclidean_distance_to_the_goal():
    grid = Grid(np.zeros((4, 5), bool))
    steps = aco.plain_moves(aco.neighbour_table(grid, MoveRules()))
    eta = aco.heuristic_table(grid, (4, 0), 1.0, steps, progress=False)
    # from (0, 0) east to (1, 0): h = 3; north-east to (1, 1): h = sqrt(10); west: no move
    assert eta[0, 0] == pytest.approx(1 / 3) and eta[0, 1] == pytest.approx(1 / math.sqrt(10))
    assert eta[0, 4] == 0.0
    assert aco.heuristic_table(grid, (4, 0), 2.0, steps, False)[0, 0] == pytest.approx(1 / 9)


def test_progress_heuristic_measures_the_distance_from_the_ant():
    grid = Grid(np.zeros((4, 5), bool))
    steps = aco.plain_moves(aco.neighbour_table(grid, MoveRules()))
    eta = aco.heuristic_table(grid, (4, 0), 1.0, steps, progress=True)
    offset = aco.PROGRESS_OFFSET
    assert eta[0, 0] == pytest.approx(1 / (offset + 3 - 4))                     # one step closer
    assert eta[0, 2] == pytest.approx(1 / (offset + math.hypot(4, 1) - 4))     # sideways
    # 199 cells from the goal, a step towards it still weighs 3x a step sideways; 1/h: 1.005x
    far = Grid(np.zeros((3, 200), bool))
    far_steps = aco.plain_moves(aco.neighbour_table(far, MoveRules()))
    progress = aco.heuristic_table(far, (199, 0), 1.0, far_steps, True)
    thesis = aco.heuristic_table(far, (199, 0), 1.0, far_steps, False)
    assert progress[0, 0] / progress[0, 2] > 2.9 and thesis[0, 0] / thesis[0, 2] < 1.01


# -- the thesis's rules ----------------------------------------------------------
def test_greedy_rule_follows_the_heuristic_when_q0_is_one():
    # q0 = 1: every step is the argmax of τ^α η^β; with τ uniform that is the neighbour
    # nearest the goal, so the first generation's path is the straight diagonal.
    grid = Grid(np.zeros((6, 6), bool))
    p = AcoParams.from_preset('thesis', q0=1.0, ants=3, generations=1)
    for seed in range(3):
        result = plan(grid, (0, 5), (5, 0), p, seed=seed)
        assert result.path == [(i, 5 - i) for i in range(6)]


def test_thesis_ants_die_in_a_dead_end_and_ours_back_out():
    start, goal = POCKET.start, POCKET.goal
    greedy = dict(q0=1.0, ants=5, generations=3)
    thesis = plan(POCKET, start, goal, AcoParams.from_preset('thesis', **greedy))
    assert not thesis.found and thesis.reason == 'NO_VALID_PATH' and thesis.generations == 3
    assert all(math.isnan(v) for v in thesis.history_best)
    ours = plan(POCKET, start, goal, AcoParams.from_preset('default', **greedy))
    assert ours.found and MoveRules().path_problem(POCKET, ours.path) is None


def _colony(params, grid, start, goal, seed=0):
    """One execution of the colony on an open problem, not run yet (no dead-end check)."""
    steps = aco.plain_moves(aco.neighbour_table(grid, MoveRules()))
    tables = aco.KernelTables(
        moves=steps, steps=steps, turns=aco.turn_masks(aco.turn_table(MoveRules(), None)),
        offset=aco.offsets(grid.width),
        eta_beta=aco.heuristic_table(grid, goal, params.beta, steps, params.progress_heuristic),
        start=start[1] * grid.width + start[0], goal=goal[1] * grid.width + goal[0])
    return aco._Execution(tables, params, seed, 0)


def _one_generation(params, grid, start, goal, seed=0):
    run = _colony(params, grid, start, goal, seed)
    run.run(1)
    return run


def test_evaporation_on_every_cell_and_elitist_deposit_of_one_over_squares():
    grid = Grid(np.zeros((5, 5), bool))
    p = AcoParams.from_preset('thesis', ants=10, generations=1)
    run = _one_generation(p, grid, (0, 0), (4, 4))
    best = set(run.best_path[:run.ints[aco.BEST_SIZE]].tolist())
    squares = run.ints[aco.BEST_SIZE]
    for c in range(25):
        # generation-best and best-so-far are the same ant here: it deposits twice
        expected = p.tau0 * (1 - p.rho) + (2.0 / squares if c in best else 0.0)
        assert run.tau[c] == pytest.approx(expected)


def test_max_min_keeps_pheromone_within_bounds():
    grid = Grid(np.zeros((6, 6), bool))
    p = AcoParams(ants=10, generations=5, normalised_deposit=False, tau_min_ratio=0.1)
    run = _one_generation(p, grid, (0, 0), (5, 5))
    tau_max = 1.0 / (p.rho * run.ints[aco.RESTART_BEST_SIZE])
    assert run.tau.max() <= tau_max + 1e-12 and run.tau.min() >= 0.1 * tau_max - 1e-12
    assert run.tau.max() == pytest.approx(tau_max)


def test_normalised_deposit_keeps_the_best_path_at_tau0():
    grid = Grid(np.zeros((6, 6), bool))
    p = AcoParams(ants=10, generations=1, max_min=False)
    run = _one_generation(p, grid, (0, 0), (5, 5))
    on_best = run.best_path[:run.ints[aco.BEST_SIZE]]
    # ρ·τ0·J/J from the generation-best plus the same from the best-so-far
    assert run.tau[on_best] == pytest.approx(p.tau0 * (1 - p.rho) + 2 * p.rho * p.tau0)


def test_stagnation_restart_resets_the_pheromone():
    grid = Grid(np.zeros((4, 4), bool))
    p = AcoParams(ants=5, generations=30, restart_after=3)
    run = _colony(p, grid, (0, 0), (3, 3))
    resets = 0
    while not run.finished:
        before = run.ints[aco.RESTARTS]
        run.run(1)
        if run.ints[aco.RESTARTS] > before:
            resets += 1
            # τ = τ0 on every cell and the restart-best forgotten; the best path is kept
            assert np.all(run.tau == p.tau0)
            assert run.ints[aco.RESTART_BEST_SIZE] == 0 and run.ints[aco.STAGNATION] == 0
            assert run.ints[aco.BEST_SIZE] == 4
        else:
            assert not np.all(run.tau == p.tau0)      # deposits and evaporation move τ off τ0
    assert resets >= 5
    result = plan(grid, (0, 0), (3, 3), p)
    assert result.found and result.restarts >= 5
    # no restart when fewer than restart_after generations would remain after it
    assert plan(grid, (0, 0), (3, 3), AcoParams(ants=5, generations=30, restart_after=16)).restarts == 0
    assert plan(grid, (0, 0), (3, 3), AcoParams(ants=5, generations=30, restart_after=0)).restarts == 0


def test_walk_limit_makes_wandering_ants_give_up():
    grid = Grid(np.zeros((8, 8), bool))
    result = plan(grid, (0, 0), (7, 7), AcoParams(ants=10, generations=4, walk_limit=0.5))
    # generation 0 has no best yet; afterwards no ant may walk the 4 moves half of 8 cells allow
    assert result.history_best[0] == 7 and all(math.isnan(b) for b in result.history_best[1:])
    unlimited = plan(grid, (0, 0), (7, 7), AcoParams(ants=10, generations=4, walk_limit=0.0))
    assert all(b == 7 for b in unlimited.history_best)


# -- results -----------------------------------------------------------------------
@pytest.mark.parametrize('rules', [MoveRules('strict'), MoveRules('seed'), MoveRules('strict', 45.0),
                                   MoveRules('seed', 180.0)])
def test_paths_obey_the_move_rules_and_reach_the_goal(rules):
    grid = random_grid(12, 0.25, seed=5)
    assert exact.reachable(grid, (0, 11), (11, 0), rules)          # the map has a path under every rule set
    for params in (SMALL, replace(THESIS, ants=20, generations=20)):
        result = plan(grid, (0, 11), (11, 0), params, rules, seed=1)
        assert result.found, result.message
        assert result.path[0] == (0, 11) and result.path[-1] == (11, 0)
        assert rules.path_problem(grid, result.path) is None
        assert result.steps == len(result.path) - 1
        assert result.length == pytest.approx(path_length(result.path))


def test_start_heading_limits_the_first_move():
    grid = Grid(np.zeros((5, 5), bool))
    rules = MoveRules('strict', 90.0)
    result = plan(grid, (2, 2), (4, 2), SMALL, rules, start_heading_deg=180.0)
    assert result.found and rules.path_problem(grid, result.path, 180.0) is None
    assert result.path[1][0] <= 2          # facing -x, it cannot step towards +x at once
    assert result.steps > 2


def test_open_grid_gives_the_optimum():
    grid = Grid(np.zeros((10, 10), bool))
    result = plan(grid, (0, 0), (9, 3), SMALL)
    assert result.found and result.steps == 9 and result.reason == '' and result.best_generation >= 0


def test_length_objective_minimises_euclidean_length():
    grid = random_grid(10, 0.2, seed=11)
    best = exact.shortest_path(grid, (0, 9), (9, 0), objective='length')
    result = plan(grid, (0, 9), (9, 0), replace(SMALL, objective='length'), seed=2)
    assert result.found and result.length == pytest.approx(path_length(best))


def test_the_same_seed_gives_the_same_plan():
    grid = random_grid(14, 0.3, seed=2)
    runs = [plan(grid, (0, 13), (13, 0), SMALL, seed=s) for s in (4, 4, 5)]
    assert runs[0].path == runs[1].path and runs[0].history_mean == runs[1].history_mean
    thesis = [plan(grid, (0, 13), (13, 0), replace(THESIS, ants=20, generations=20), seed=4) for _ in range(2)]
    assert np.array_equal(thesis[0].history_mean, thesis[1].history_mean, equal_nan=True)


def test_more_executions_never_do_worse():
    grid = random_grid(14, 0.3, seed=8)
    p = replace(THESIS, ants=10, generations=10)
    one = plan(grid, (0, 13), (13, 0), p, seed=3)
    three = plan(grid, (0, 13), (13, 0), replace(p, executions=3), seed=3)
    assert three.executions == 3 and three.steps <= one.steps


def test_history_has_one_entry_per_generation():
    grid = random_grid(10, 0.2, seed=1)
    result = plan(grid, (0, 9), (9, 0), SMALL)
    assert result.generations == 20 and len(result.history_best) == len(result.history_mean) == 20
    finite = [b for b in result.history_best if not math.isnan(b)]
    assert finite and min(finite) <= result.colony_steps
    assert all(b <= m + 1e-9 for b, m in zip(result.history_best, result.history_mean) if not math.isnan(b))


def test_progress_is_called_after_every_generation():
    calls = []
    plan(Grid(np.zeros((6, 6), bool)), (0, 0), (5, 5), AcoParams(ants=5, generations=7),
         progress=lambda g, best: calls.append((g, best)))
    assert [g for g, _ in calls] == list(range(1, 8)) and calls[-1][1] == 5


# -- failures ------------------------------------------------------------------------
def test_unreachable_goal_is_answered_without_running_the_colony():
    grid = random_grid(20, 0.2, seed=0).with_occupied([(18, 0), (18, 1), (19, 1)])
    result = plan(grid, (0, 19), (19, 0), AcoParams(ants=1000, generations=1000))
    assert not result.found and result.reason == 'NO_VALID_PATH' and result.generations == 0
    assert result.elapsed_s < 0.5 and result.path == []


def test_goal_unreachable_only_because_of_the_heading_limit():
    corridor = Grid(np.array([[False, False, False]]))    # 3x1: facing +x, the goal is behind
    rules = MoveRules('strict', 90.0)
    assert plan(corridor, (1, 0), (0, 0), SMALL, rules, start_heading_deg=0.0).reason == 'NO_VALID_PATH'
    assert plan(corridor, (1, 0), (0, 0), SMALL, rules).found


@pytest.mark.parametrize('start, goal, reason', [
    ((-1, 0), (4, 4), 'START_OUTSIDE_MAP'), ((0, 0), (5, 4), 'GOAL_OUTSIDE_MAP'),
    ((2, 2), (4, 4), 'START_OCCUPIED'), ((0, 0), (2, 2), 'GOAL_OCCUPIED'),
])
def test_bad_endpoints_use_the_nav2_vocabulary(start, goal, reason):
    grid = Grid(np.zeros((5, 5), bool)).with_occupied([(2, 2)])
    result = plan(grid, start, goal, SMALL)
    assert not result.found and result.reason == reason and result.message


def test_start_equal_to_goal_is_a_zero_step_path():
    result = plan(Grid(np.zeros((3, 3), bool)), (1, 1), (1, 1))
    assert result.found and result.path == [(1, 1)] and result.steps == 0


def test_time_limit_ends_the_search():
    grid = random_grid(40, 0.2, seed=3)
    # the first plan of a process loads the compiled kernels: on a loaded machine that alone took
    # longer than the limit ("ended before planning"), so one plan comes first and the limit is the search's
    plan(grid, (0, 39), (39, 0), AcoParams(generations=1))
    result = plan(grid, (0, 39), (39, 0), AcoParams(generations=100000, time_limit_s=0.2))
    assert result.found and 0 < result.generations < 100000 and result.elapsed_s < 1.0
    none = plan(grid, (0, 39), (39, 0), AcoParams(time_limit_s=1e-9))
    assert not none.found and none.reason == 'TIMEOUT'


def test_time_limit_is_shared_by_the_executions():
    grid = random_grid(40, 0.2, seed=3)
    result = plan(grid, (0, 39), (39, 0), AcoParams(generations=100000, executions=3, time_limit_s=0.3))
    assert result.found and result.executions == 3 and result.elapsed_s < 1.0


def test_to_json_is_plain_json():
    grid = random_grid(10, 0.2, seed=1)
    data = json.loads(json.dumps(plan(grid, (0, 9), (9, 0), SMALL).to_json(), allow_nan=False))
    assert data['found'] and data['path'][0] == [0, 9] and len(data['history']['best']) == 20
    fail = plan(POCKET, POCKET.start, POCKET.goal, AcoParams.from_preset('thesis', q0=1.0, ants=2, generations=2))
    assert json.loads(json.dumps(fail.to_json(), allow_nan=False))['history']['best'] == [None, None]


# -- implementation properties -----------------------------------------------------
def test_concurrent_calls_give_the_sequential_results():
    grid = random_grid(14, 0.3, seed=6)
    expected = [plan(grid, (0, 13), (13, 0), SMALL, seed=s).path for s in range(4)]
    got = [None] * 4

    def work(s):
        got[s] = plan(grid, (0, 13), (13, 0), SMALL, seed=s).path
    threads = [threading.Thread(target=work, args=(s,)) for s in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert got == expected


def test_python_fallback_gives_the_same_plans_as_numba():
    assert aco.USE_NUMBA                                           # requirements.txt pins numba: it is in use
    script = ('import json, numpy as np\n'
              'from aco_crawl.planning import aco\n'
              'from aco_crawl.planning.grid import Grid\n'
              'assert not aco.USE_NUMBA\n'
              'grid = Grid(np.random.default_rng(4).random((9, 9)) < 0.25)\n'
              'out = [aco.plan(grid, (0, 0), (8, 8), aco.AcoParams(ants=10, generations=6), seed=s).to_json()'
              ' for s in range(2)]\n'
              'print(json.dumps(out))\n')
    env = dict(os.environ, ACO_CRAWL_NO_NUMBA='1')
    proc = subprocess.run([sys.executable, '-c', script], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    python = json.loads(proc.stdout)
    grid = Grid(np.random.default_rng(4).random((9, 9)) < 0.25)
    for s in range(2):
        numba = plan(grid, (0, 0), (8, 8), AcoParams(ants=10, generations=6), seed=s).to_json()
        for key in ('found', 'path', 'history', 'best_generation'):
            assert python[s][key] == numba[key], key


# -- a turn on the spot at the start (plan_from_heading) ------------------------------
#: board8 at the crossing's 1.2 m cells; at [7, 1] "facing east" is a hair south of it, as the crawl measures.
BOARD8 = replace(load_map(board_path('board8')), resolution=1.2)
EAST = -1.0


def spin_total(grid, result, spin=SpinCost()):
    """Return the objective of an answer with its turn on the spot priced in (cells)."""
    return result.steps + spin.metres(result.spin_deg) / grid.resolution


def test_facing_east_at_7_1_the_planner_turns_on_the_spot_for_the_6_moves_north_not_9_south():
    within = plan(BOARD8, (7, 1), (7, 7), AcoParams(), MoveRules(), EAST)
    assert within.steps == 9 and within.path[1] == (7, 0)           # the heading limit alone: south first
    result = plan_from_heading(BOARD8, (7, 1), (7, 7), AcoParams(), MoveRules(), EAST)
    assert result.found and result.steps == 6 and result.path[1] == (7, 2)
    assert result.spin_deg == pytest.approx(91.0) and 'turn on the spot +91 deg' in result.message
    assert MoveRules().path_problem(BOARD8, result.path) is None
    spin = SpinCost()
    reference = exact.shortest_path(BOARD8, (7, 1), (7, 7), MoveRules(), first_move_cost=lambda k: (
        0.0 if MoveRules().turn_allowed(EAST, k) else spin.metres(turn_deg(EAST, k)) / BOARD8.resolution))
    assert spin_total(BOARD8, result) == pytest.approx(
        len(reference) - 1 + spin.metres(91.0) / BOARD8.resolution)     # the exact optimum of the rule


def test_a_turn_on_the_spot_not_worth_its_time_keeps_the_path_within_the_heading_limit():
    open_floor = Grid(np.zeros((3, 5), bool))        # facing east at (3, 1), the goal (0, 1) 3 moves behind
    result = plan_from_heading(open_floor, (3, 1), (0, 1), SMALL, MoveRules(), 0.0)
    assert result.steps == 4 and result.spin_deg == 0.0               # 3 moves + 180 deg (1.2 m) would cost 4.2
    assert MoveRules().path_problem(open_floor, result.path, start_heading_deg=0.0) is None
    quick = plan_from_heading(open_floor, (3, 1), (0, 1), SMALL, MoveRules(), 0.0, spin=SpinCost(
        spin_turn_rate_deg_s=60.0))                                   # 180 deg in 3 s: 0.3 m, worth it
    assert quick.steps == 3 and abs(quick.spin_deg) == pytest.approx(180.0)


def test_a_goal_only_a_turn_on_the_spot_reaches_is_planned_with_it():
    corridor = Grid(np.array([[False, False, False]]))    # 3x1: facing +x, the goal is behind
    result = plan_from_heading(corridor, (1, 0), (0, 0), SMALL, MoveRules(), 0.0)
    assert result.found and result.path == [(1, 0), (0, 0)] and abs(result.spin_deg) == pytest.approx(180.0)


def test_with_spin_cost_off_the_heading_limit_binds_the_first_move():
    result = plan_from_heading(BOARD8, (7, 1), (7, 7), AcoParams(), MoveRules(), EAST,
                               spin=SpinCost(spin_cost=False))
    assert result.steps == 9 and result.spin_deg == 0.0


def test_a_path_no_turn_could_beat_is_planned_once(monkeypatch):
    calls = []
    monkeypatch.setattr(aco, 'plan', lambda *args, **kwargs: calls.append(args) or plan(*args, **kwargs))
    result = aco.plan_from_heading(Grid(np.zeros((8, 8), bool)), (0, 0), (7, 7), SMALL, MoveRules(), 45.0)
    assert result.steps == 7 and result.spin_deg == 0.0 and len(calls) == 1


def test_the_spin_costs_rates_must_be_positive():
    assert SpinCost().metres(90.0) == pytest.approx(0.6)          # 90 deg at 15 deg/s: 6 s at 0.1 m/s
    for bad in (SpinCost(spin_turn_rate_deg_s=0.0), SpinCost(crawl_speed_m_s=math.nan)):
        with pytest.raises(ValueError, match='must be a positive number'):
            bad.validate()
    for f in fields(SpinCost):
        assert f.metadata['help'] and '\n' not in f.metadata['help'], f.name


def test_plan_returns_the_colonys_final_pheromone_the_update_rule_left():
    grid = Grid(np.zeros((5, 5), bool))
    p = AcoParams.from_preset('thesis', ants=10, generations=1, optimise_path=False)
    result = plan(grid, (0, 0), (4, 4), p, seed=4)
    run = _one_generation(p, grid, (0, 0), (4, 4), seed=4)
    assert result.found and result.pheromone.shape == (25,)
    assert np.array_equal(result.pheromone, run.tau)           # the same colony, the same seed: the same τ
    squares = run.ints[aco.BEST_SIZE]
    on_path = {y * 5 + x for x, y in result.path}
    for c in range(25):
        assert result.pheromone[c] == pytest.approx(p.tau0 * (1 - p.rho) + (2.0 / squares if c in on_path else 0.0))


def test_a_colony_that_found_nothing_still_returns_its_pheromone_and_an_endpoint_error_none():
    lost = plan(POCKET, POCKET.start, POCKET.goal, AcoParams.from_preset('thesis', q0=1.0, ants=5, generations=3))
    assert not lost.found and lost.generations == 3
    assert lost.pheromone.shape == (POCKET.width * POCKET.height,) and np.all(lost.pheromone > 0)
    walled = Grid(np.array([[False, True, False]] * 3))
    assert plan(walled, (1, 1), (2, 2)).pheromone is None        # START_OCCUPIED: no colony ran
    assert plan(walled, (0, 0), (2, 2)).pheromone is None        # no path under the move rules: none either
