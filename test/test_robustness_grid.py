"""Robustness of grid_publisher (issue 10): bad clicked points, an empty frame, run-time map parameters, scenarios."""
import math
import time

import pytest
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import OccupancyGrid

from aco_crawl.paths import board_path, config_dir
from aco_crawl.planning.board import load_board
from aco_crawl.planning.grid import MapError
from aco_crawl.planning.scenario import scenario_path

pytestmark = pytest.mark.timeout(120)
SCENARIO = str(config_dir() / 'scenarios' / 'board8_block.yaml')


# --- pure checks --------------------------------------------------------------------
def test_a_scenario_is_found_by_its_name_in_config_scenarios():
    assert scenario_path('board8_block') == config_dir() / 'scenarios' / 'board8_block.yaml'
    assert scenario_path('board8_block.yaml') == config_dir() / 'scenarios' / 'board8_block.yaml'
    _, _, scenario = load_board('board8', 1.0, 'map', 'board8_block')
    assert scenario.events


def test_a_scenario_written_for_another_map_is_refused_with_the_reason():
    other = next(p.stem for p in sorted(board_path('board8').parent.glob('*.txt')) if p.stem != 'board8')
    with pytest.raises(MapError, match=f"written for map 'board8', not '{other}'"):
        load_board(other, 1.0, 'map', SCENARIO)


def test_an_empty_frame_is_refused():
    with pytest.raises(MapError, match='frame_id must not be empty'):
        load_board('board8', 1.0, '', '')


# --- the node -----------------------------------------------------------------------
@pytest.fixture(scope='module')
def publisher(tmp_path_factory):
    from aco_crawl.orchestrate import RosClient
    from aco_crawl.environment import ros_env
    from aco_crawl.process import NodeProcess
    from aco_crawl.topics import CLICKED_POINT, MAP
    node = NodeProcess('grid_publisher', env=ros_env(), run_dir=tmp_path_factory.mktemp('logs')).start()
    client = RosClient('robustness_grid_client')
    maps = client.subscribe(OccupancyGrid, MAP)
    clicks = client.publisher(PointStamped, CLICKED_POINT)
    try:
        assert client.spin_until(lambda: maps, 30), 'no /map'
        assert client.wait_for_subscribers(clicks, 10)
        yield client, node, maps, clicks
    finally:
        client.close()
        code = node.stop()
    assert code == 0, f'grid_publisher did not exit cleanly: {code}'


def _point(x, y):
    msg = PointStamped()
    msg.header.frame_id = 'map'
    msg.point.x, msg.point.y = x, y
    return msg


def test_non_finite_clicked_points_are_refused_and_the_node_stays_up(publisher):
    client, node, maps, clicks = publisher
    for x, y in ((math.nan, 1.5), (1.5, math.inf), (-math.inf, math.nan)):
        clicks.publish(_point(x, y))
    clicks.publish(_point(0.5, 0.5))        # a good one after them is still served
    count = len(maps)
    assert client.spin_until(lambda: len(maps) > count, 10), 'the good point got no /map'
    assert node.alive and 'ignoring a /clicked_point that is not finite' in node.log_text()
    clicks.publish(_point(0.5, 0.5))        # toggle back
    assert client.spin_until(lambda: len(maps) > count + 1, 10)


def test_a_run_time_map_change_is_loaded_and_published(publisher):
    client, node, maps, _ = publisher
    count = len(maps)
    assert client.set_parameters('grid_publisher', {'resolution': 0.5})['resolution'].successful
    assert client.spin_until(lambda: len(maps) > count and maps[-1].info.resolution == 0.5, 10)
    assert client.set_parameters('grid_publisher', {'frame_id': 'world'})['frame_id'].successful
    assert client.spin_until(lambda: maps[-1].header.frame_id == 'world', 10)
    results = client.set_parameters('grid_publisher', {'frame_id': 'map', 'resolution': 1.0})
    assert all(r.successful for r in results.values())
    assert client.spin_until(lambda: maps[-1].header.frame_id == 'map' and maps[-1].info.resolution == 1.0, 10)


@pytest.mark.parametrize('values, reason', [
    ({'map': '/nonexistent/board.txt'}, 'not found'),
    ({'frame_id': ''}, 'frame_id must not be empty'),
    ({'scenario': '/nonexistent.yaml'}, 'scenario file not found'),
])
def test_a_run_time_map_change_that_does_not_load_is_refused_with_the_reason(publisher, values, reason):
    client, node, maps, _ = publisher
    count = len(maps)
    result = client.set_parameters('grid_publisher', values)[next(iter(values))]
    assert not result.successful and reason in result.reason
    time.sleep(0.3)
    client.spin_once(0.1)
    assert len(maps) == count and node.alive


def test_a_run_time_scenario_for_another_map_is_refused(publisher):
    client, _, _, _ = publisher
    other = next(p.stem for p in sorted(board_path('board8').parent.glob('*.txt')) if p.stem != 'board8')
    try:
        # set_parameters sets one after the other: the map loads, the scenario for board8 is refused on it
        results = client.set_parameters('grid_publisher', {'map': other, 'scenario': 'board8_block'})
        assert results['map'].successful
        assert not results['scenario'].successful and "written for map 'board8'" in results['scenario'].reason
    finally:
        assert client.set_parameters('grid_publisher', {'map': 'board8'})['map'].successful


def test_an_empty_frame_at_start_exits_2_with_one_line(tmp_path):
    from aco_crawl.environment import ros_env
    from aco_crawl.process import NodeProcess
    node = NodeProcess('grid_publisher', {'frame_id': "''"}, env=ros_env(), run_dir=tmp_path).start()
    assert node.wait(30) == 2
    assert node.error_line() == "grid_publisher: error: frame_id must not be empty (a /map needs a frame, e.g. 'map')"
