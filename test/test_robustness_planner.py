"""Robustness of aco_planner (issue 10): bad /plan requests, the time limit inside a generation, preset precedence.

Pure checks are unit tests; that the node translates their answers, and its time
limit, are tested on one aco_planner process per module (a /map published by the
test client), plus one start with ``preset: thesis`` over the package's params file (config/params.yaml).
"""
import math
import os
import subprocess
import sys
import time

import pytest
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import GetPlan

from aco_crawl.msgs.conversions import grid_to_msg, quaternion_to_yaw, seconds_to_stamp
from aco_crawl.paths import board_path, config_dir
from aco_crawl.planning.aco import THESIS_OVERRIDES, AcoParams, plan
from aco_crawl.planning.endpoints import check_request, goal_within_tolerance, nonfinite_pose
from aco_crawl.planning.grid import load_map

pytestmark = pytest.mark.timeout(120)
PARAMS = str(config_dir() / 'params.yaml')
BOARD = load_map(board_path('board8'))          # 1 m cells
OBSTACLE = BOARD.obstacles()[0]
OBSTACLE_CENTRE = (OBSTACLE[0] + 0.5, OBSTACLE[1] + 0.5)
BAD = (math.nan, math.inf, -math.inf)


# --- pure checks --------------------------------------------------------------------
@pytest.mark.parametrize('value', BAD)
def test_a_non_finite_coordinate_anywhere_in_a_pose_is_refused_with_its_name(value):
    for axis in range(3):
        position = [0.5, 0.5, 0.0]
        position[axis] = value
        refusal = nonfinite_pose('start', position, (0.0, 0.0, 0.0, 1.0))
        assert refusal.code == 'START_OUTSIDE_MAP' and f'position.{"xyz"[axis]}' in refusal.message
    for axis in range(4):
        orientation = [0.0, 0.0, 0.0, 1.0]
        orientation[axis] = value
        refusal = nonfinite_pose('goal', (0.5, 0.5, 0.0), orientation)
        assert refusal.code == 'GOAL_OUTSIDE_MAP' and f'orientation.{"xyzw"[axis]}' in refusal.message
    assert nonfinite_pose('start', (0.5, 0.5, 0.0), (0.0, 0.0, 0.0, 1.0)) is None


def test_a_far_away_start_is_reported_in_a_short_message():
    ends = check_request(BOARD, (1e300, 0.5), (7.5, 7.5))
    assert ends.code == 'START_OUTSIDE_MAP'
    assert ends.message == 'start (1e+300, 0.5) is outside the map'
    assert len(check_request(BOARD, (0.5, 0.5), (-1e300, 1e300)).message) < 60


@pytest.mark.timeout(10)
@pytest.mark.parametrize('tolerance', [math.inf, math.nan, 1e9, -math.inf, 1e300])
def test_any_tolerance_with_an_occupied_goal_ends_at_once(tolerance):
    t0 = time.monotonic()
    ends = check_request(BOARD, (0.5, 0.5), OBSTACLE_CENTRE, tolerance)
    assert time.monotonic() - t0 < 3.0              # milliseconds; unbounded it never ended
    if tolerance > 0:                       # a huge tolerance is bounded by the map: some free cell
        assert ends.code is None and BOARD.is_free(ends.goal)
    else:                                   # NaN and negative tolerances count as 0
        assert ends.code == 'GOAL_OCCUPIED'


def test_the_tolerance_search_picks_the_nearest_free_cell_first_in_x_order():
    # the reference: the loop over x, then y, that the search replaced
    def reference(x, y, tolerance):
        best, best_d = None, math.inf
        for gx in range(BOARD.width):
            for gy in range(BOARD.height):
                if BOARD.is_free((gx, gy)):
                    d = math.dist(BOARD.cell_center((gx, gy)), (x, y))
                    if d <= tolerance and d < best_d:
                        best, best_d = (gx, gy), d
        return best
    for cell in BOARD.obstacles():
        for tolerance in (0.5, 1.0, 1.5, 3.0):
            x, y = cell[0] + 0.5, cell[1] + 0.3
            assert goal_within_tolerance(BOARD, x, y, tolerance) == reference(x, y, tolerance), (cell, tolerance)


def test_a_frame_other_than_the_maps_is_refused_with_both_frames():
    ends = check_request(BOARD, (0.5, 0.5), (7.5, 7.5), 0.0, 'odom', 'map')
    assert ends.code == 'START_OUTSIDE_MAP' and "'odom'" in ends.message and "'map'" in ends.message


@pytest.mark.parametrize('q', [(0.0, 0.0, 1e300, 1e300), (0.0, 0.0, 2.0, 2.0)])
def test_an_unnormalised_quaternion_gives_its_yaw(q):
    from geometry_msgs.msg import Quaternion
    assert quaternion_to_yaw(Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])) == pytest.approx(math.pi / 2)


@pytest.mark.timeout(30)
# One generation of 1e8 ants takes about 44 s: an answer within a few seconds of a 0.5 s limit
# shows the limit holds inside the generation (the bound is loose: CI machines are noisy).
def test_the_time_limit_holds_inside_a_generation():
    plan(BOARD, BOARD.start, BOARD.goal, AcoParams(ants=2, generations=1), seed=1)    # compiled first
    t0 = time.perf_counter()
    result = plan(BOARD, BOARD.start, BOARD.goal, AcoParams(ants=100_000_000, time_limit_s=0.5), seed=1)
    assert time.perf_counter() - t0 < 6.0
    assert result.found and 'time limit reached' in result.message     # the partial generation's ants count


@pytest.mark.timeout(60)
def test_the_time_limit_holds_inside_a_generation_without_numba():
    code = ('import time; from aco_crawl.planning.aco import AcoParams, plan, USE_NUMBA; '
            'from aco_crawl.planning.grid import load_map; from aco_crawl.paths import board_path; '
            'g = load_map(board_path("board8")); assert not USE_NUMBA; t0 = time.perf_counter(); '
            'r = plan(g, g.start, g.goal, AcoParams(ants=100_000_000, time_limit_s=0.5)); '
            'print(time.perf_counter() - t0, r.found)')
    out = subprocess.run([sys.executable, '-c', code], env={**os.environ, 'ACO_CRAWL_NO_NUMBA': '1'},
                         capture_output=True, text=True, timeout=50)
    assert out.returncode == 0, out.stderr
    elapsed, found = out.stdout.split()
    assert float(elapsed) < 6.0 and found == 'True'


# --- the node -----------------------------------------------------------------------
def request(start, goal, tolerance=0.0, frames=('map', 'map'), orientation=(0.0, 0.0, 0.0, 0.0)):
    req = GetPlan.Request()
    req.start.header.frame_id, req.goal.header.frame_id = frames
    req.start.pose.position.x, req.start.pose.position.y = start
    req.goal.pose.position.x, req.goal.pose.position.y = goal
    q = req.start.pose.orientation
    q.x, q.y, q.z, q.w = orientation
    req.tolerance = tolerance
    return req


@pytest.fixture(scope='module')
def planner(tmp_path_factory):
    from aco_crawl.orchestrate import RosClient
    from aco_crawl.environment import ros_env
    from aco_crawl.process import NodeProcess, wait_until
    from aco_crawl.topics import MAP
    node = NodeProcess('aco_planner', {'seed': 3, 'time_limit_s': 1.0}, params_file=PARAMS, env=ros_env(),
                       run_dir=tmp_path_factory.mktemp('logs')).start()
    client = RosClient('robustness_planner_client')
    pub = client.publisher(OccupancyGrid, MAP)
    pub.publish(grid_to_msg(BOARD, seconds_to_stamp(0.0)))
    try:
        assert wait_until(lambda: client.call(GetPlan, 'plan', request((0.5, 0.5), (7.5, 7.5))).plan.poses, 40), \
            'the planner got no /map'
        yield client, node
    finally:
        client.close()
        code = node.stop()
    assert code == 0, f'aco_planner did not exit cleanly: {code}'


def _refused(planner, req, code):
    client, node = planner
    t0 = time.monotonic()
    response = client.call(GetPlan, 'plan', req, timeout=10.0)
    assert not response.plan.poses and time.monotonic() - t0 < 5.0
    assert node.alive
    assert f'planning failed: {code}' in node.log_text()


def test_the_node_answers_a_refused_request_at_once_empty_with_the_code_and_message_and_stays_up(planner):
    """The node translates both checks' refusals (the pure tests above hold every case)."""
    _refused(planner, request((0.5, 0.5), (7.5, 7.5), orientation=(0.0, 0.0, math.nan, 1.0)), 'START_OUTSIDE_MAP')
    assert 'start orientation.z is nan, not a finite number' in planner[1].log_text()
    _refused(planner, request((0.5, 0.5), (7.5, 7.5), frames=('odom', 'map')), 'START_OUTSIDE_MAP')
    assert "start is in frame 'odom', plans are in 'map'" in planner[1].log_text()


def test_the_node_answers_within_its_time_limit_whatever_the_ants(planner):
    client, node = planner
    assert client.set_parameters('aco_planner', {'ants': 100_000_000})['ants'].successful
    try:
        t0 = time.monotonic()
        response = client.call(GetPlan, 'plan', request((0.5, 0.5), (7.5, 7.5)), timeout=20.0)
        assert time.monotonic() - t0 < 8.0                      # time_limit_s 1 here, not 44 s
        assert response.plan.poses
    finally:
        assert client.set_parameters('aco_planner', {'ants': 100})['ants'].successful


@pytest.mark.timeout(60)
def test_preset_thesis_wins_over_the_params_files_switches(tmp_path):
    from aco_crawl.environment import default_domain_id, ros_env
    from aco_crawl.process import NodeProcess
    from aco_crawl.orchestrate import RosClient
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    # A domain of its own: the module's planner has the same name.
    domain = default_domain_id(os.getpid() + 1)
    node = NodeProcess('aco_planner', {'preset': 'thesis', 'ant_shortcut': True}, params_file=PARAMS,
                       env=ros_env(domain), run_dir=tmp_path).start()
    client = RosClient('robustness_preset_client', domain)
    try:
        names = sorted(THESIS_OVERRIDES)
        response = client.call(GetParameters, 'aco_planner/get_parameters', GetParameters.Request(names=names),
                               timeout=40.0)
        values = dict(zip(names, (parameter_value_to_python(v) for v in response.values)))
        assert values == THESIS_OVERRIDES
        assert client.spin_until(lambda: 'serving /plan' in node.log_text(), 30)
        log = node.log_text()
        assert 'preset thesis overrules' in log and 'ant_shortcut=True' in log
        assert 'preset thesis' in log and 'ant_shortcut False' in log        # the effective values
    finally:
        client.close()
        assert node.stop() == 0
