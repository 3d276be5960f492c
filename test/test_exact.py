"""The exact reference planner (Dijkstra over cell and heading) against brute force and known optima."""
import math
from pathlib import Path

import numpy as np
import pytest

from aco_crawl.planning import exact
from aco_crawl.planning.grid import DIRECTIONS, Grid, MoveRules, load_map, path_length

BOARDS = Path(__file__).resolve().parents[1] / 'config' / 'boards'


def brute_force(grid, start, goal, rules, heading, objective):
    """Return the best simple path by exhaustive search (tiny grids only)."""
    best = [math.inf, None]

    def cost(path):
        return len(path) - 1 if objective == 'steps' else path_length(path)

    def extend(path, heading):
        if cost(path) >= best[0]:
            return
        if path[-1] == goal:
            best[:] = [cost(path), list(path)]
            return
        for k in rules.moves(grid, path[-1], heading):
            nxt = (path[-1][0] + DIRECTIONS[k][0], path[-1][1] + DIRECTIONS[k][1])
            if nxt not in path:
                path.append(nxt)
                extend(path, 45.0 * k)
                path.pop()
    extend([start], heading)
    return best[0]


@pytest.mark.parametrize('seed', range(12))
def test_optimum_matches_brute_force_on_small_grids(seed):
    rng = np.random.default_rng(seed)
    grid = Grid(rng.random((4, 5)) < 0.3).with_occupied([(0, 0), (4, 3)], False)
    rules = MoveRules(['strict', 'seed'][seed % 2], [90.0, 135.0, 180.0][seed % 3])
    heading = [None, 0.0, 180.0][seed % 3]
    for objective in ('steps', 'length'):
        path = exact.shortest_path(grid, (0, 0), (4, 3), rules, heading, objective)
        expected = brute_force(grid, (0, 0), (4, 3), rules, heading, objective)
        if math.isinf(expected):
            assert path is None or not exact.is_simple(path)
        else:
            assert path is not None and rules.path_problem(grid, path, heading) is None
            cost = len(path) - 1 if objective == 'steps' else path_length(path)
            assert cost == pytest.approx(expected)


def test_open_grid_optimum_is_the_chebyshev_distance():
    grid = Grid(np.zeros((10, 10), bool))
    assert exact.optimum_steps(grid, (0, 0), (7, 3)) == 7
    path = exact.shortest_path(grid, (0, 0), (7, 3), objective='length')
    assert path_length(path) == pytest.approx(4 + 3 * math.sqrt(2))


def test_a_wall_forces_a_detour():
    grid = Grid(np.zeros((5, 5), bool)).with_occupied([(2, y) for y in range(4)])
    path = exact.shortest_path(grid, (0, 0), (4, 0))
    # strict corner rule: no diagonal may pass the wall's end, which costs two extra moves
    assert path is not None and (2, 4) in path and len(path) - 1 == 10
    assert exact.optimum_steps(grid, (0, 0), (4, 0), MoveRules('seed')) == 8


def test_unreachable_goal_gives_none():
    grid = Grid(np.zeros((3, 3), bool)).with_occupied([(1, 0), (1, 1), (1, 2)])
    assert exact.shortest_path(grid, (0, 0), (2, 2)) is None
    assert not exact.reachable(grid, (0, 0), (2, 2)) and exact.optimum_steps(grid, (0, 0), (2, 2)) is None


def test_occupied_endpoints_give_none():
    grid = Grid(np.zeros((3, 3), bool)).with_occupied([(1, 1)])
    assert exact.shortest_path(grid, (1, 1), (2, 2)) is None
    assert exact.shortest_path(grid, (0, 0), (1, 1)) is None


def test_start_heading_is_respected():
    grid = Grid(np.zeros((1, 4), bool))            # a corridor: facing +x the goal behind is unreachable
    assert exact.shortest_path(grid, (2, 0), (0, 0), MoveRules(), start_heading_deg=0.0) is None
    assert exact.shortest_path(grid, (2, 0), (0, 0), MoveRules(), start_heading_deg=180.0) == [(2, 0), (1, 0), (0, 0)]


def test_seed_corner_rule_allows_shorter_paths():
    grid = Grid(np.zeros((2, 2), bool)).with_occupied([(1, 0)])
    assert exact.optimum_steps(grid, (0, 0), (1, 1), MoveRules('seed')) == 1
    assert exact.optimum_steps(grid, (0, 0), (1, 1), MoveRules('strict')) == 2


def test_bad_objective_is_refused():
    with pytest.raises(ValueError):
        exact.shortest_path(Grid(np.zeros((2, 2), bool)), (0, 0), (1, 1), objective='time')


@pytest.mark.parametrize('name, optimum', [('env1', 21), ('env2', 32), ('env3', 34)])
def test_environment_optima_are_the_thesis_figures(name, optimum):
    grid = load_map(BOARDS / f'{name}.txt')
    assert exact.optimum_steps(grid, grid.start, grid.goal) == optimum


def test_a_first_move_cost_replaces_the_start_heading_limit():
    corridor = Grid(np.zeros((1, 3), bool))           # 3x1: facing +x at (1, 0), the goal (0, 0) behind
    rules = MoveRules('strict', 90.0)
    assert exact.shortest_path(corridor, (1, 0), (0, 0), rules, 0.0) is None
    assert exact.shortest_path(corridor, (1, 0), (0, 0), rules, 0.0, first_move_cost=lambda k: 0.5) == [(1, 0), (0, 0)]
    refused = exact.shortest_path(corridor, (1, 0), (0, 0), rules, first_move_cost=lambda k: math.inf if k == 4 else 0)
    assert refused is None                            # direction 4 (-x) refused, and +x leads away for good
