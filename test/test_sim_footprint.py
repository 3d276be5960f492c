"""The robot's footprint on the board's cells and the obstacles that wait for it to leave (issue 16 #1); pure."""
import math

import numpy as np

from aco_crawl.sim.footprint import AHEAD, BEHIND, HALF_WIDTH, MARGIN, ObstacleDeferral, footprint_cells

BOARD = (8, 10)                  # rows, columns: a 10x8 board of 1 m cells, its corner at the origin


def test_a_robot_in_the_middle_of_a_metre_cell_covers_it_and_the_cell_its_hands_reach():
    assert AHEAD + MARGIN > 0.5 > BEHIND + MARGIN and HALF_WIDTH + MARGIN < 0.5
    assert footprint_cells(7.5, 5.5, 0.0, 1.0, (0.0, 0.0, 0.0), BOARD) == {(7, 5), (8, 5)}
    assert footprint_cells(7.5, 5.5, math.pi, 1.0, (0.0, 0.0, 0.0), BOARD) == {(6, 5), (7, 5)}
    assert footprint_cells(7.5, 5.5, math.pi / 2, 1.0, (0.0, 0.0, 0.0), BOARD) == {(7, 5), (7, 6)}


def test_a_robot_on_a_cell_corner_covers_the_four_cells_around_it():
    assert footprint_cells(7.0, 5.0, 0.3, 1.0, (0.0, 0.0, 0.0), BOARD) == {(6, 4), (7, 4), (6, 5), (7, 5)}


def test_every_point_of_the_body_lies_in_a_covered_cell_on_small_turned_cells():
    rng = np.random.default_rng(1)
    origin, res = (-1.0, -2.0, 0.4), 0.25
    for _ in range(20):
        x, y, heading = rng.uniform(1.0, 3.0), rng.uniform(3.0, 5.0), rng.uniform(-math.pi, math.pi)
        cells = footprint_cells(x, y, heading, res, origin, (40, 40))
        c, s = math.cos(heading), math.sin(heading)
        for f, lat in rng.uniform((-BEHIND, -HALF_WIDTH), (AHEAD, HALF_WIDTH), (50, 2)):
            px, py = x + c * f - s * lat, y + s * f + c * lat
            ox, oy, yaw = origin
            bx = math.cos(yaw) * (px - ox) + math.sin(yaw) * (py - oy)
            by = -math.sin(yaw) * (px - ox) + math.cos(yaw) * (py - oy)
            assert (int(bx // res), int(by // res)) in cells


def test_a_cell_only_touched_at_an_edge_is_not_covered():
    x = 8.0 - (AHEAD + MARGIN)                     # the footprint's front edge on the line x = 8
    assert footprint_cells(x, 5.5, 0.0, 1.0, (0.0, 0.0, 0.0), BOARD) == {(6, 5), (7, 5)}


def test_cells_off_the_board_and_a_pose_that_is_not_finite_cover_nothing():
    assert footprint_cells(0.1, 0.1, 0.0, 1.0, (0.0, 0.0, 0.0), BOARD) == {(0, 0)}
    assert footprint_cells(math.nan, 1.0, 0.0, 1.0, (0.0, 0.0, 0.0), BOARD) == frozenset()
    assert footprint_cells(-5.0, -5.0, 0.0, 1.0, (0.0, 0.0, 0.0), BOARD) == frozenset()


def test_an_obstacle_added_under_the_robot_waits_until_it_has_left_the_cell():
    deferral = ObstacleDeferral()
    deferral.moved({(7, 5)})
    assert deferral.added([(7, 5), (2, 2)]) == [(7, 5)]         # (2, 2) is an obstacle at once
    assert deferral.pending == {(7, 5)}
    assert deferral.moved({(7, 5), (8, 5)}) == []               # still on it
    assert deferral.moved({(8, 5)}) == [(7, 5)]                 # left: now an obstacle
    assert deferral.pending == set()


def test_a_waiting_cell_is_deferred_once_and_forgotten_when_it_is_removed():
    deferral = ObstacleDeferral()
    deferral.moved({(7, 5)})
    assert deferral.added([(7, 5)]) == [(7, 5)]
    assert deferral.added([(7, 5)]) == []                       # one warning, not one per event
    deferral.removed([(7, 5)])                                  # clicked again: no obstacle wanted
    assert deferral.moved(set()) == []


def test_without_a_known_robot_nothing_waits():
    assert ObstacleDeferral().added([(7, 5)]) == []
