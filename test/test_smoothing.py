"""Path optimisations of thesis Fig. 4.4 and shortening: applied only where the result stays legal."""
import numpy as np
import pytest

from aco_crawl.planning.grid import DIRECTIONS, Grid, MoveRules, path_length
from aco_crawl.planning.smoothing import cut_right_angles, optimise, shortcut, straighten_double_steers

OPEN = Grid(np.zeros((6, 6), bool))


def test_double_steer_is_straightened():
    # Fig. 4.4 a: entering from the left, right then left again; the middle square moves onto the line
    path = [(0, 2), (1, 1), (2, 2), (3, 2)]
    assert straighten_double_steers(OPEN, path) == [(0, 2), (1, 2), (2, 2), (3, 2)]


def test_double_steer_stays_when_the_straight_square_is_an_obstacle():
    grid = OPEN.with_occupied([(1, 2)])
    path = [(0, 2), (1, 1), (2, 2)]
    assert straighten_double_steers(grid, path) == path


def test_double_steer_stays_when_straightening_breaks_the_heading_limit():
    # straight would be E, E, then a 135 degree turn to SW: over the 90 degree limit
    path = [(0, 1), (1, 2), (2, 1), (1, 0)]
    assert MoveRules().path_problem(OPEN, path) is None
    assert straighten_double_steers(OPEN, path) == path
    assert straighten_double_steers(OPEN, path, MoveRules(max_turn_deg=180.0)) == [(0, 1), (1, 1), (2, 1), (1, 0)]


def test_right_angle_becomes_a_diagonal():
    # Fig. 4.4 b: up, then left; the corner square is dropped
    path = [(2, 0), (2, 1), (1, 1), (0, 1)]
    assert cut_right_angles(OPEN, path) == [(2, 0), (1, 1), (0, 1)]


@pytest.mark.parametrize('corner_rule, expected', [('strict', 3), ('seed', 2)])
def test_right_angle_stays_where_the_diagonal_would_clip_an_obstacle(corner_rule, expected):
    grid = OPEN.with_occupied([(1, 0)])            # the other corner of the diagonal (0,0)->(1,1)
    path = [(0, 0), (0, 1), (1, 1)]
    assert len(cut_right_angles(grid, path, MoveRules(corner_rule))) == expected


def test_right_angle_stays_when_the_start_heading_forbids_the_diagonal():
    path = [(0, 0), (0, 1), (1, 1)]
    # facing north-west, a north-east diagonal first move is a 90 degree turn: allowed at 90
    assert cut_right_angles(OPEN, path, MoveRules(max_turn_deg=90.0), start_heading_deg=135.0) == [(0, 0), (1, 1)]
    assert cut_right_angles(OPEN, path, MoveRules(max_turn_deg=45.0), start_heading_deg=135.0) == path


def test_shortcut_removes_a_detour():
    path = [(0, 0), (1, 0), (2, 0), (3, 1), (3, 2), (2, 3), (1, 3), (1, 2), (2, 1), (3, 0), (4, 0)]
    short = shortcut(OPEN, path, MoveRules(max_turn_deg=180.0))
    # from (1, 0) the latest neighbouring path cell is (2, 1): the loop round (2, 2) is cut
    assert short == [(0, 0), (1, 0), (2, 1), (3, 0), (4, 0)]


def test_shortcut_refuses_paths_that_revisit_a_cell():
    with pytest.raises(ValueError):
        shortcut(OPEN, [(0, 0), (1, 0), (0, 0)])


def _random_walk(grid, rules, rng, length):
    """Return a legal self-avoiding random walk from (0, 0): a path full of detours."""
    path, heading = [(0, 0)], None
    for _ in range(length):
        x, y = path[-1]
        options = [k for k in rules.moves(grid, (x, y), heading)
                   if (x + DIRECTIONS[k][0], y + DIRECTIONS[k][1]) not in path]
        if not options:
            break
        k = options[rng.integers(len(options))]
        path.append((x + DIRECTIONS[k][0], y + DIRECTIONS[k][1]))
        heading = 45.0 * k
    return path


@pytest.mark.parametrize('seed', range(24))
def test_optimise_keeps_paths_legal_and_never_longer(seed):
    rng = np.random.default_rng(seed)
    grid = Grid(rng.random((10, 10)) < 0.2).with_occupied([(0, 0)], False)
    rules = MoveRules(['strict', 'seed'][seed % 2], [45.0, 90.0, 135.0, 180.0][seed % 4])
    path = _random_walk(grid, rules, rng, 40)
    better = optimise(grid, path, rules)
    assert better[0] == path[0] and better[-1] == path[-1]
    assert rules.path_problem(grid, better) is None
    assert len(better) <= len(path) and path_length(better) <= path_length(path) + 1e-9
    assert optimise(grid, better, rules) == better
