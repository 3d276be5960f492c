"""A box dropped on the robot (issue 16 #1): grid_publisher and the simulator over DDS keep it off the robot."""
import re

import pytest
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import UInt32

from aco_crawl.environment import ros_env
from aco_crawl.msgs.conversions import grid_to_msg, msg_to_grid
from aco_crawl.orchestrate import RosClient
from aco_crawl.paths import board_path
from aco_crawl.planning.grid import load_map
from aco_crawl.process import NodeProcess, wait_until
from aco_crawl.topics import CLICKED_POINT, COLLISION_COUNT, COLLISIONS, MAP

pytestmark = pytest.mark.timeout(180)


def boxes_logged(sim):
    return [int(n) for n in re.findall(r'/map: 8x8 cells of 1 m, (\d+) boxes', sim.log_text())]


def test_an_obstacle_on_the_robots_cell_is_not_built_inside_it_whatever_its_source(tmp_path):
    board = load_map(board_path('board8'))            # the robot starts on S = [0, 0], facing east
    env = ros_env()
    sim = NodeProcess('simulator', {'real_time_factor': 1.0}, env=env, run_dir=tmp_path).start()
    grid = NodeProcess('grid_publisher', {'map': 'board8'}, env=env, run_dir=tmp_path).start()
    client = RosClient('grid_robot_cell_client')
    try:
        maps = client.subscribe(OccupancyGrid, MAP)
        counts = client.subscribe(UInt32, COLLISION_COUNT)
        hits = client.subscribe(PointStamped, COLLISIONS)
        clicks = client.publisher(PointStamped, CLICKED_POINT)
        assert wait_until(lambda: boxes_logged(sim)[-1:] == [5], 60), sim.log_text()[-2000:]
        assert client.spin_until(lambda: clicks.get_subscription_count() > 0, 30)
        client.spin_once(1.0)                        # grid_publisher has the robot's pose from /odom
        point = PointStamped()
        point.header.frame_id = 'map'
        point.point.x, point.point.y = board.cell_center((0, 0))       # the click onto the robot
        clicks.publish(point)
        assert client.spin_until(lambda: 'cell [0, 0] is under the robot: the box appears once it has left'
                                 in grid.log_text(), 20), grid.log_text()[-2000:]
        client.spin_once(2.0)
        assert not msg_to_grid(maps[-1]).occupied[0, 0]           # the map says free, as the world is
        # A /map published by hand with obstacles on the robot's cells [0, 0] (its trunk) and [1, 0]
        # (its hands) and on a free cell away from it: the simulator keeps the first two off, builds the third.
        by_hand = client.publisher(OccupancyGrid, MAP)
        assert client.wait_for_subscribers(by_hand, 10)
        by_hand.publish(grid_to_msg(board.with_occupied([(0, 0), (1, 0), (4, 0)]), maps[-1].header.stamp))
        assert wait_until(lambda: boxes_logged(sim)[-1:] == [6], 30), sim.log_text()[-2000:]
        client.spin_once(2.0)
        log = sim.log_text()
        assert '/map: cell [0, 0] is under the robot' in log and '/map: cell [1, 0] is under the robot' in log
        assert hits == [] and (not counts or counts[-1].data == 0), log[-2000:]
        assert 'collision' not in log and sim.alive and grid.alive
    finally:
        client.close()
        codes = [grid.stop(), sim.stop()]
    assert codes == [0, 0]
