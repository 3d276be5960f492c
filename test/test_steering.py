"""The path follower (locomotion/steering.py) on a kinematic crawler: following, turning, reaching, replanning."""
import math

import numpy as np
import pytest

from aco_crawl.locomotion.steering import STOP, PathFollower, State, SteeringParams, wrap
from aco_crawl.planning.grid import Grid, MoveRules

DT = 0.1


def open_grid(width=8, height=8, resolution=1.0, obstacles=()):
    grid = Grid(np.zeros((height, width), dtype=bool), resolution=resolution)
    return grid.with_occupied(obstacles) if obstacles else grid


def centres(grid, cells):
    return [grid.cell_center(c) for c in cells]


def crawl(follower, pose, seconds, yaw_rate=None):
    """Integrate a unicycle under the follower's commands; the yaw rate is a non-linear map of the command.

    Like the gait (docs/crawl.md, cpg_gait): the full turn (0.25 rad/s) gives about 16 deg/s, in
    proportion on the spot and less while crawling (0.1 rad/s about 4-5 deg/s, 0.05 rad/s about
    1 deg/s: a power 1.5 map). Returns the poses.
    """
    if yaw_rate is None:
        def yaw_rate(cmd):
            share = max(-1.0, min(1.0, cmd.turn / 0.25))
            full = math.radians(16.0)
            return full * math.copysign(abs(share) ** 1.5, share) if cmd.forward > 0 else full * share
    x, y, yaw = pose
    poses = [pose]
    for _ in range(int(round(seconds / DT))):
        cmd = follower.update((x, y, yaw))
        x += cmd.forward * math.cos(yaw) * DT
        y += cmd.forward * math.sin(yaw) * DT
        yaw = wrap(yaw + yaw_rate(cmd) * DT)
        poses.append((x, y, yaw))
    return poses


def following(grid, cells, pose, **kw):
    follower = PathFollower(grid, **kw)
    follower.set_goal(cells[-1])
    follower.update(pose)
    follower.set_path(centres(grid, cells))
    return follower


def test_straight_following_converges_to_the_line():
    grid = open_grid(10, 3, resolution=0.5)
    cells = [(x, 1) for x in range(10)]
    line_y = grid.cell_center((0, 1))[1]
    follower = following(grid, cells, (0.25, line_y + 0.15, 0.0))
    poses = crawl(follower, (0.25, line_y + 0.15, 0.0), 30.0)
    late = [p for p in poses if p[0] > 2.0]
    assert late, 'the robot did not crawl along the line'
    assert max(abs(p[1] - line_y) for p in late) < 0.03
    assert all(abs(p[2]) < math.radians(10) for p in late)
    assert follower.state in (State.FOLLOWING, State.REACHED)


@pytest.mark.parametrize('side, sign', [(1, 1.0), (-1, -1.0)])
def test_a_corner_turns_the_right_way_on_the_spot(side, sign):
    grid = open_grid(6, 6)
    cells = [(1, 2), (2, 2), (3, 2), (3, 2 + side), (3, 2 + 2 * side)]
    follower = following(grid, cells, (1.5, 2.5, 0.0))
    # At the corner cell's centre, facing +x, the next segment is 90 degrees to the side.
    cmd = follower.update((3.45, 2.5, 0.0))
    assert follower.state is State.TURNING
    assert cmd.forward == 0.0 and math.copysign(1.0, cmd.turn) == sign
    assert abs(cmd.turn) == pytest.approx(SteeringParams().max_turn)
    poses = crawl(follower, (3.45, 2.5, 0.0), 20.0)
    assert poses[-1][1] * sign > 2.5 * sign + 0.8         # it went the way of the turn
    assert follower.state in (State.FOLLOWING, State.REACHED)


def test_a_small_heading_error_steers_while_crawling():
    grid = open_grid(8, 3)
    follower = following(grid, [(x, 1) for x in range(8)], (0.5, 1.5, 0.0))
    cmd = follower.update((1.5, 1.5, math.radians(15)))      # pointing left of the line: steer right
    assert follower.state is State.FOLLOWING
    assert cmd.forward > 0.08 and cmd.turn < 0
    assert abs(cmd.turn) >= SteeringParams().turn_min       # the gait barely turns below it


def test_reaching_the_goal_cell_stops():
    grid = open_grid(6, 6, resolution=0.5)
    cells = [(0, 0), (1, 1), (2, 1), (3, 1)]
    follower = following(grid, cells, (0.25, 0.25, 0.0))
    poses = crawl(follower, (0.25, 0.25, 0.0), 60.0)
    assert follower.state is State.REACHED
    assert grid.cell_at(*poses[-1][:2]) == (3, 1)
    assert follower.update(poses[-1]) == STOP
    # It stopped inside the cell by the margin, not at the far edge.
    cx, _ = grid.cell_center((3, 1))
    assert abs(poses[-1][0] - cx) <= (0.5 - SteeringParams().goal_margin) * 0.5 + 0.02


def test_a_toggled_cell_on_the_rest_of_the_path_needs_a_replan():
    grid = open_grid()
    cells = [(0, 0), (1, 1), (2, 1), (3, 1), (4, 1)]
    follower = following(grid, cells, (0.5, 0.5, 0.0))
    assert not follower.needs_replan(grid)
    assert follower.needs_replan(grid.toggled((3, 1)))               # a cell ahead
    assert follower.needs_replan(grid.toggled((1, 0)))               # a corner of the diagonal (strict)
    assert not MoveRules('seed').path_problem(grid.toggled((1, 0)), cells)
    assert not follower.needs_replan(grid.toggled((5, 5)))           # elsewhere
    crawl(follower, (0.5, 0.5, 0.0), 35.0)                           # on the straight part now
    assert follower.segment >= 2
    assert not follower.needs_replan(grid.toggled((1, 0)))           # behind the robot: no longer matters


def test_off_route_when_the_robot_leaves_the_path():
    grid = open_grid()
    follower = following(grid, [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)], (0.5, 0.5, 0.0))
    follower.update((1.5, 0.6, 0.0))
    assert not follower.off_route()
    follower.update((1.5, 1.3, 0.0))          # next to the segment, a little off: still steering back
    assert not follower.off_route()
    follower.update((1.5, 2.5, 0.0))          # two rows away: neither on the path nor next to it
    assert follower.off_route()


def test_off_route_beyond_the_distance_threshold():
    grid = open_grid()
    follower = following(grid, [(0, 0), (1, 0), (2, 0), (3, 0)], (0.5, 0.5, 0.0))
    follower.update((1.5, 1.4, 0.0))          # an adjacent cell, but 0.9 cells from the path
    assert follower.off_route()


def test_replan_is_due_every_n_cells():
    grid = open_grid(10, 3)
    follower = following(grid, [(x, 1) for x in range(10)], (0.5, 1.5, 0.0), replan_every_cells=3)
    due = []
    x = 0.5
    while x < 5.0:
        follower.update((x, 1.5, 0.0))
        due.append((math.floor(x), follower.replan_due()))
        x += 0.1
    first = next(cell for cell, d in due if d)
    assert first == 3
    follower.accept(centres(grid, [(c, 1) for c in range(3, 10)]))    # the same path: count restarts
    assert not follower.replan_due()


def test_stable_replanning_keeps_the_path_for_an_equal_alternative_and_takes_a_shorter_one():
    grid = open_grid(6, 6)
    current = [(0, 0), (1, 0), (2, 0), (3, 1), (3, 2)]
    follower = following(grid, current, (0.5, 0.5, 0.0))
    equal = [(0, 0), (1, 1), (2, 1), (3, 1), (3, 2)]          # the same length, other cells
    assert not follower.accept(centres(grid, equal))
    assert follower.cells == current
    assert not follower.accept([])                              # no answer: a valid path stays
    assert follower.cells == current and follower.state in (State.FOLLOWING, State.TURNING)
    shorter = [(0, 0), (1, 1), (2, 2), (3, 2)]
    assert follower.accept(centres(grid, shorter))
    assert follower.cells == shorter and follower.segment == 0


def test_a_blocked_path_takes_any_replan_even_a_longer_one():
    grid = open_grid(6, 6)
    follower = following(grid, [(0, 0), (1, 0), (2, 0), (3, 0)], (0.5, 0.5, 0.0))
    follower.set_grid(grid.toggled((2, 0)))
    detour = [(0, 0), (0, 1), (1, 2), (2, 2), (3, 1), (3, 0)]
    assert follower.accept(centres(grid, detour))
    assert follower.cells == detour


def test_no_path_is_trapped_and_stopped():
    grid = open_grid()
    follower = PathFollower(grid)
    follower.set_goal((5, 5))
    follower.set_path([])
    assert follower.state is State.TRAPPED
    assert follower.update((0.5, 0.5, 0.0)) == STOP


def test_inconsistent_gains_are_refused():
    with pytest.raises(ValueError):
        PathFollower(open_grid(), params=SteeringParams(spin_deg=10.0, resume_deg=20.0))


def test_a_path_through_an_obstacle_of_the_newest_map_is_recognised():
    from aco_crawl.locomotion.steering import PathFollower
    from aco_crawl.planning.grid import MoveRules, parse_text_map
    grid = parse_text_map('....\n....\n....\n')
    follower = PathFollower(grid, MoveRules())
    path = [grid.cell_center(c) for c in [(0, 0), (1, 0), (2, 0), (3, 0)]]
    assert not follower.crosses_obstacles(path)
    follower.set_grid(grid.toggled((2, 0)))                  # a box dropped on the path
    assert follower.crosses_obstacles(path)
    detour = [(0, 0), (1, 1), (2, 1), (3, 1), (3, 0)]
    assert not follower.crosses_obstacles([grid.cell_center(c) for c in detour])
    assert follower.crosses_obstacles([grid.cell_center(c) for c in [(0, 0), (1, 1), (2, 1), (3, 0)]])  # clips (2, 0)
