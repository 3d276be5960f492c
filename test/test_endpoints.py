"""planning.endpoints: a plan request's start and goal as cells, or Nav2's reason why not (no ROS)."""
import json
import math

import numpy as np
import pytest

from aco_crawl.planning import aco, endpoints
from aco_crawl.planning.endpoints import PlanError, check_cells, check_request, goal_within_tolerance
from aco_crawl.planning.grid import Grid

# 4x3 cells of 1 m; obstacles at (1, 1) and (3, 2)
OCC = np.zeros((3, 4), bool)
OCC[1, 1] = OCC[2, 3] = True
GRID = Grid(OCC)


def test_the_codes_are_nav2_strings_one_spelling_for_the_check_the_colony_and_the_cli():
    assert [str(code) for code in PlanError] == ['START_OUTSIDE_MAP', 'GOAL_OUTSIDE_MAP', 'START_OCCUPIED',
                                                 'GOAL_OCCUPIED', 'NO_VALID_PATH', 'TIMEOUT', 'NO_MAP']
    assert f'{PlanError.GOAL_OCCUPIED}' == 'GOAL_OCCUPIED' and json.dumps(PlanError.TIMEOUT) == '"TIMEOUT"'
    assert endpoints.GOAL_OCCUPIED is PlanError.GOAL_OCCUPIED


def test_the_colony_reports_the_cell_checks_code_and_message():
    result = aco.plan(GRID, (0, 0), (3, 2))
    assert (result.reason, result.message) == (check_cells(GRID, (0, 0), (3, 2)).code,
                                               'the goal cell [3, 2] is an obstacle')
    assert result.reason is PlanError.GOAL_OCCUPIED and result.to_json()['reason'] == 'GOAL_OCCUPIED'


def test_a_free_start_and_goal_become_their_cells():
    ends = check_request(GRID, (0.5, 0.5), (2.5, 2.5))
    assert (ends.code, ends.start, ends.goal) == (None, (0, 0), (2, 2))


@pytest.mark.parametrize('start, goal, code', [
    ((-0.5, 0.5), (2.5, 2.5), 'START_OUTSIDE_MAP'),
    ((1.5, 1.5), (2.5, 2.5), 'START_OCCUPIED'),
    ((0.5, 0.5), (9.5, 0.5), 'GOAL_OUTSIDE_MAP'),
    ((0.5, 0.5), (3.5, 2.5), 'GOAL_OCCUPIED'),
    ((math.nan, 0.5), (2.5, 2.5), 'START_OUTSIDE_MAP'),
    ((0.5, 0.5), (math.inf, 0.5), 'GOAL_OUTSIDE_MAP'),
])
def test_each_bad_endpoint_gets_its_nav2_code(start, goal, code):
    ends = check_request(GRID, start, goal)
    assert ends.code == code and ends.message and ends.start is None


def test_the_start_is_checked_before_the_goal():
    assert check_request(GRID, (1.5, 1.5), (9.0, 9.0)).code == 'START_OCCUPIED'


def test_a_frame_other_than_the_maps_is_outside_the_map():
    assert check_request(GRID, (0.5, 0.5), (2.5, 2.5), start_frame='odom').code == 'START_OUTSIDE_MAP'
    assert check_request(GRID, (0.5, 0.5), (2.5, 2.5), goal_frame='odom').code == 'GOAL_OUTSIDE_MAP'
    assert check_request(GRID, (0.5, 0.5), (2.5, 2.5), 0.0, 'map', 'map').code is None


def test_the_tolerance_moves_an_occupied_goal_to_the_nearest_free_cell_within_it():
    assert goal_within_tolerance(GRID, 3.5, 2.5, 0.0) is None
    assert goal_within_tolerance(GRID, 3.5, 2.4, 0.5) is None          # nearest centre is 0.9 m away
    assert goal_within_tolerance(GRID, 3.5, 2.4, 1.0) == (3, 1)
    assert check_request(GRID, (0.5, 0.5), (3.5, 2.5), tolerance=1.0).goal in {(2, 2), (3, 1)}


@pytest.mark.timeout(5)
@pytest.mark.parametrize('tolerance', [1e9, math.inf, 1e300])
def test_a_huge_tolerance_searches_only_the_map(tolerance):
    assert goal_within_tolerance(GRID, 3.5, 2.5, tolerance) in {(2, 2), (3, 1)}
    assert goal_within_tolerance(GRID, 1e6, 1e6, tolerance) == (2, 2)


def test_a_nan_tolerance_is_no_tolerance():
    assert goal_within_tolerance(GRID, 3.5, 2.5, math.nan) is None
