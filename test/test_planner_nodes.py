"""Integration: grid_publisher and aco_planner as real processes, a client over DDS."""
import math

import pytest
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import OccupancyGrid, Path
from nav_msgs.srv import GetPlan

from aco_crawl.msgs.conversions import msg_to_grid
from aco_crawl.paths import board_path, config_dir
from aco_crawl.planning import exact
from aco_crawl.planning.grid import MoveRules, load_map
from aco_crawl.orchestrate import RosClient
from aco_crawl.environment import ros_env
from aco_crawl.process import NodeProcess, wait_until
from aco_crawl.testing.nodes import refused_at_start
from aco_crawl.topics import CLICKED_POINT, MAP, PHEROMONE, PLAN, PLANNED_PATH

pytestmark = pytest.mark.timeout(120)
PARAMS = str(config_dir() / 'params.yaml')
BOARD = load_map(board_path('board8'))   # 1 m cells: cell (x, y) has its centre at (x + 0.5, y + 0.5)


def request(start, goal, tolerance=0.0, start_yaw=None):
    req = GetPlan.Request()
    req.start.header.frame_id = req.goal.header.frame_id = 'map'
    req.start.pose.position.x, req.start.pose.position.y = start
    req.goal.pose.position.x, req.goal.pose.position.y = goal
    if start_yaw is None:
        req.start.pose.orientation.w = 0.0       # no orientation: any first move
    else:
        req.start.pose.orientation.z, req.start.pose.orientation.w = math.sin(start_yaw / 2), math.cos(start_yaw / 2)
    req.tolerance = tolerance
    return req


def cells_of(path: Path):
    return [(math.floor(p.pose.position.x), math.floor(p.pose.position.y)) for p in path.poses]


@pytest.fixture(scope='module')
def stack(tmp_path_factory):
    logs = tmp_path_factory.mktemp('logs')
    env = ros_env()
    nodes = [NodeProcess('grid_publisher', params_file=PARAMS, env=env, run_dir=logs).start(),
             NodeProcess('aco_planner', {'seed': 3}, params_file=PARAMS, env=env, run_dir=logs).start()]
    client = RosClient('test_client')
    maps = client.subscribe(OccupancyGrid, MAP)
    paths = client.subscribe(Path, PLANNED_PATH)
    try:
        assert client.spin_until(lambda: maps, 30), 'no /map from grid_publisher'
        # The service can be up before the planner's /map subscription has matched the publisher.
        assert wait_until(lambda: client.call(GetPlan, PLAN, request((0.5, 0.5), (7.5, 7.5))).plan.poses, 30), \
            'the planner got no /map'
        yield client, maps, paths, logs
    finally:
        client.close()
        codes = [node.stop() for node in nodes]
    assert codes == [0, 0], f'nodes did not exit cleanly on SIGINT: {codes}'


def test_plan_service_returns_an_optimal_legal_path(stack):
    client, _, paths, _ = stack
    response = client.call(GetPlan, PLAN, request((0.5, 0.5), (7.5, 7.5)))
    cells = cells_of(response.plan)
    assert response.plan.header.frame_id == 'map'
    assert cells[0] == BOARD.start and cells[-1] == BOARD.goal
    assert MoveRules().path_problem(BOARD, cells) is None
    assert len(cells) - 1 == exact.optimum_steps(BOARD, BOARD.start, BOARD.goal)
    assert client.spin_until(lambda: paths and cells_of(paths[-1]) == cells, 10), '/planned_path not published'


def test_every_plan_latches_the_colonys_pheromone_on_the_maps_cells_0_to_100(stack):
    client, maps, _, _ = stack
    response = client.call(GetPlan, PLAN, request((0.5, 0.5), (7.5, 7.5)))
    late = client.subscribe(OccupancyGrid, PHEROMONE)           # after the plan: latched, it still comes
    assert client.spin_until(lambda: late, 10), 'no latched /pheromone'
    grid, board = late[-1], maps[-1]
    assert grid.header.frame_id == 'map' and (grid.info.width, grid.info.height) == (8, 8)
    assert grid.info.resolution == board.info.resolution
    values = list(grid.data)
    assert max(values) == 100 and min(v for v in values if v >= 0) >= 0
    assert [i for i, v in enumerate(values) if v == -1] == [i for i, v in enumerate(board.data) if v >= 65]
    on_path = [values[y * 8 + x] for x, y in cells_of(response.plan)]
    free = [v for v in values if v >= 0]
    assert sum(on_path) / len(on_path) > 2 * sum(free) / len(free)     # the ants' trail is on the answer


def test_start_heading_limits_the_first_move(stack):
    client, _, _, _ = stack
    # Facing -y (south) at (0, 7): the first move must stay within 90 degrees of south.
    response = client.call(GetPlan, PLAN, request((0.5, 7.5), (7.5, 0.5), start_yaw=-math.pi / 2))
    cells = cells_of(response.plan)
    assert MoveRules().path_problem(BOARD, cells, start_heading_deg=-90.0) is None
    assert cells[1][1] <= cells[0][1]


def test_facing_east_at_7_1_the_planner_turns_on_the_spot_for_the_shorter_path_and_its_first_pose_says_so(stack):
    client, _, _, logs = stack
    yaw = math.radians(-1.0)                 # east, a hair south: north is 91 degrees off, beyond the limit
    response = client.call(GetPlan, PLAN, request((7.5, 1.5), (7.5, 7.5), start_yaw=yaw))
    cells = cells_of(response.plan)
    assert len(cells) - 1 == 6 and cells[1] == (7, 2)            # within the heading limit: 9 moves south first
    q = response.plan.poses[0].pose.orientation
    assert math.degrees(2.0 * math.atan2(q.z, q.w)) == pytest.approx(90.0)    # it faces north, not the yaw
    assert wait_until(lambda: 'turn on the spot +91 deg first' in (logs / 'aco_planner.log').read_text(), 5)


def test_goal_tolerance_moves_an_occupied_goal_to_a_free_cell(stack):
    client, _, _, _ = stack
    obstacle = BOARD.obstacles()[0]
    centre = (obstacle[0] + 0.5, obstacle[1] + 0.5)
    assert not client.call(GetPlan, PLAN, request((0.5, 0.5), centre)).plan.poses
    cells = cells_of(client.call(GetPlan, PLAN, request((0.5, 0.5), centre, tolerance=1.0)).plan)
    assert cells and BOARD.is_free(cells[-1])
    assert math.dist(cells[-1], obstacle) == 1.0


def test_bad_requests_get_an_empty_path_a_nav2_reason_and_the_node_stays_up(stack):
    client, _, _, logs = stack
    obstacle = BOARD.obstacles()[0]
    assert not client.call(GetPlan, PLAN, request((0.5, 0.5), (30.0, 2.0))).plan.poses
    assert not client.call(GetPlan, PLAN, request((-1.0, 0.5), (7.5, 7.5))).plan.poses
    assert not client.call(GetPlan, PLAN, request((obstacle[0] + 0.5, obstacle[1] + 0.5), (7.5, 7.5))).plan.poses
    assert client.call(GetPlan, PLAN, request((0.5, 0.5), (7.5, 7.5))).plan.poses
    log = (logs / 'aco_planner.log').read_text()
    for code in ('GOAL_OUTSIDE_MAP', 'START_OUTSIDE_MAP', 'START_OCCUPIED'):
        assert f'planning failed: {code}' in log


def test_toggling_an_obstacle_on_the_path_republishes_the_map_and_the_plan_avoids_it(stack):
    client, maps, _, _ = stack
    before = cells_of(client.call(GetPlan, PLAN, request((0.5, 0.5), (7.5, 7.5))).plan)
    blocked = before[len(before) // 2]
    point = PointStamped()
    point.header.frame_id = 'map'
    point.point.x, point.point.y = blocked[0] + 0.5, blocked[1] + 0.5
    publisher = client.publisher(PointStamped, CLICKED_POINT)
    seen = len(maps)
    assert client.wait_for_subscribers(publisher, 10)
    publisher.publish(point)
    assert client.spin_until(lambda: len(maps) > seen, 10), 'no new /map after /clicked_point'
    grid = msg_to_grid(maps[-1])
    assert not grid.is_free(blocked)
    after = cells_of(client.call(GetPlan, PLAN, request((0.5, 0.5), (7.5, 7.5))).plan)
    assert after and blocked not in after
    assert MoveRules().path_problem(grid, after) is None
    publisher.publish(point)                        # toggle back: the board is as it was
    assert client.spin_until(lambda: msg_to_grid(maps[-1]).is_free(blocked), 10)


def test_scenario_events_change_the_map_on_time(tmp_path):
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text('events:\n  - time: 0.5\n    add: [[2, 0]]\n')
    node = NodeProcess('grid_publisher', {'map': str(board_path('board8')), 'scenario': str(scenario)},
                       run_dir=tmp_path).start()
    client = RosClient('scenario_client')
    maps = client.subscribe(OccupancyGrid, MAP)
    try:
        assert client.spin_until(lambda: maps and not msg_to_grid(maps[-1]).is_free((2, 0)), 30)
    finally:
        client.close()
        assert node.stop() == 0


@pytest.mark.parametrize('name, params, message', [
    ('grid_publisher', {'map': 'no_such_board'}, "map 'no_such_board' not found"),
    ('aco_planner', {'ants': 0}, 'ants'),
    ('aco_planner', {'corner_rule': 'sideways'}, 'corner rule'),
])
def test_bad_parameters_end_the_node_with_one_line_and_status_2(name, params, message, tmp_path):
    code, err = refused_at_start(name, params, tmp_path, timeout=30)
    assert code == 2
    assert message in err and len(err.splitlines()) == 1 and 'Traceback' not in err


def test_a_namespace_moves_every_topic(tmp_path):
    node = NodeProcess('grid_publisher', {'map': 'board8'}, remap={'__ns': '/icub'}, run_dir=tmp_path).start()
    client = RosClient('namespaced_client', namespace='/icub')
    maps = client.subscribe(OccupancyGrid, MAP)
    try:
        assert client.spin_until(lambda: maps, 30), node.log_text()[-2000:]
        assert '/icub/map' in dict(client.node.get_topic_names_and_types())
    finally:
        client.close()
        assert node.stop() == 0
