"""Integration: the simulator builds its boxes from grid_publisher's /map and rebuilds them on a change."""
import re

import pytest
from geometry_msgs.msg import PointStamped

from aco_crawl.orchestrate import RosClient
from aco_crawl.environment import ros_env
from aco_crawl.process import NodeProcess, wait_until
from aco_crawl.topics import CLICKED_POINT

pytestmark = pytest.mark.timeout(120)


def boxes_logged(path):
    return [int(n) for n in re.findall(r'/map: 8x8 cells of 1 m, (\d+) boxes', path.read_text())]


def test_simulator_puts_a_box_on_every_obstacle_and_follows_map_changes(tmp_path):
    env = ros_env()
    nodes = [NodeProcess('simulator', {'real_time_factor': 1.0, 'default_board': 'none'}, env=env,
                         run_dir=tmp_path).start(),
             NodeProcess('grid_publisher', {'map': 'board8'}, env=env, run_dir=tmp_path).start()]
    client = RosClient('sim_map_client')
    try:
        log = nodes[0].log_path
        assert wait_until(lambda: boxes_logged(log) == [5], 60), log.read_text()[-2000:]
        point = PointStamped()
        point.header.frame_id = 'map'
        point.point.x, point.point.y = 4.5, 0.5              # a free cell of board8
        publisher = client.publisher(PointStamped, CLICKED_POINT)
        assert client.wait_for_subscribers(publisher, 10)
        publisher.publish(point)
        assert wait_until(lambda: boxes_logged(log) == [5, 6], 30), log.read_text()[-2000:]
    finally:
        client.close()
        codes = [node.stop() for node in reversed(nodes)]
    assert codes == [0, 0]
