"""grid_publisher: the board as a latched nav_msgs/OccupancyGrid on /map, with obstacles that change.

Obstacles change at run time (a geometry_msgs/PointStamped on /clicked_point, e.g.
RViz's "Publish Point" tool, toggles the cell under it) and at the times of a
scenario file's events; /map is republished on every change.
"""
from dataclasses import replace
from pathlib import Path

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node

from aco_crawl.nodes.conversions import grid_to_msg
from aco_crawl.paths import board_path
from aco_crawl.planning.grid import MapError, load_map
from aco_crawl.planning.scenario import Scenario, load_scenario
from aco_crawl.ros_common import ConfigError, declare, run_node
from aco_crawl.topics import CLICKED_POINT, MAP, QOS


class GridPublisher(Node):
    def __init__(self):
        super().__init__('grid_publisher')
        map_name = declare(self, 'map', 'board8',
                           'map to publish: a text map or map_server YAML path, or a board name in config/boards')
        resolution = declare(self, 'resolution', 1.0,
                             'cell size in metres of a text map (a YAML map brings its own)', lo=1e-3, hi=100.0)
        frame_id = declare(self, 'frame_id', 'map', 'frame of the published map')
        scenario = declare(self, 'scenario', '',
                           'scenario YAML with timed obstacle events ("" for none)')
        path = Path(map_name) if Path(map_name).is_file() else board_path(map_name)
        if not path.is_file():
            raise ConfigError(f'map {map_name!r} not found (neither a file nor a board in config/boards)')
        try:
            grid = load_map(path)
            events = load_scenario(scenario) if scenario else Scenario(())
            events.check(grid, scenario)
        except MapError as error:
            raise ConfigError(str(error)) from None
        self.events = list(events.events)
        if path.suffix.lower() not in ('.yaml', '.yml'):
            grid = replace(grid, resolution=resolution)
        self.grid = replace(grid, frame_id=frame_id)

        self.publisher = self.create_publisher(OccupancyGrid, MAP, QOS[MAP])
        self.create_subscription(PointStamped, CLICKED_POINT, self.on_clicked_point, QOS[CLICKED_POINT])
        self.started = self.get_clock().now()
        if self.events:
            self.create_timer(0.05, self.on_scenario_tick)
        self.publish()
        self.get_logger().info(f'publishing {path.name} ({self.grid.width}x{self.grid.height}, '
                               f'{self.grid.resolution:g} m cells, {len(self.grid.obstacles())} obstacles) '
                               f'on /map; {len(self.events)} scenario events')

    def publish(self) -> None:
        self.publisher.publish(grid_to_msg(self.grid, self.get_clock().now().to_msg()))

    def on_clicked_point(self, msg: PointStamped) -> None:
        if msg.header.frame_id not in ('', self.grid.frame_id):
            self.get_logger().warning(f'ignoring a point in frame {msg.header.frame_id!r}, '
                                      f'expected {self.grid.frame_id!r}')
            return
        cell = self.grid.world_to_cell(msg.point.x, msg.point.y)
        if cell is None:
            self.get_logger().warning(f'ignoring ({msg.point.x:.2f}, {msg.point.y:.2f}): outside the map')
            return
        self.grid = self.grid.toggled(cell)
        state = 'obstacle' if not self.grid.is_free(cell) else 'free'
        self.get_logger().info(f'cell {list(cell)} is now {state}')
        self.publish()

    def on_scenario_tick(self) -> None:
        elapsed = (self.get_clock().now() - self.started).nanoseconds * 1e-9
        changed = False
        while self.events and self.events[0].time_s <= elapsed:
            event = self.events.pop(0)
            self.grid = event.apply(self.grid)
            self.get_logger().info(f'scenario event at {event.time_s:g} s: add {list(map(list, event.add))}, '
                                   f'remove {list(map(list, event.remove))}, '
                                   f'toggle {list(map(list, event.toggle))}')
            changed = True
        if changed:
            self.publish()


def main(args=None):
    run_node(GridPublisher, args, 'grid_publisher')


if __name__ == '__main__':
    main()
