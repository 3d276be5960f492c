"""grid_publisher: the board as a latched nav_msgs/OccupancyGrid on /map, with obstacles that change.

Obstacles change at run time (a geometry_msgs/PointStamped on /clicked_point, e.g.
RViz's "Publish Point" tool, toggles the cell under it) and at the times of a
scenario file's events; /map is republished on every change. ``ros2 param set``
of ``map``, ``resolution``, ``frame_id`` or ``scenario`` loads the new map (its
scenario's times count from then) and publishes it, or is refused with the
reason when it does not load; a scenario written for another map (its ``map:``
key) is refused. A non-finite /clicked_point is ignored with a warning (the
first, then one per WARN_EVERY).
"""
import math
from pathlib import Path
from typing import List, Tuple

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import OccupancyGrid
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from aco_crawl.msgs.conversions import grid_to_msg
from aco_crawl.planning import board
from aco_crawl.planning.grid import Grid, MapError
from aco_crawl.planning.scenario import ObstacleEvent, Scenario
from aco_crawl.ros_common import ConfigError, declare, run_node
from aco_crawl.topics import CLICKED_POINT, MAP, QOS

#: The parameters that make the map; each can be set at run time (the map is reloaded and republished).
MAP_PARAMS = ('map', 'resolution', 'frame_id', 'scenario')
#: Warnings about refused /clicked_point messages: the first, then one per this many.
WARN_EVERY = 100


def load_board(map_name: str, resolution: float, frame_id: str, scenario: str) -> Tuple[Path, Grid, Scenario]:
    """planning.board.load_board with its MapError as the node's ConfigError (one line, exit 2 at start-up)."""
    try:
        return board.load_board(map_name, resolution, frame_id, scenario)
    except MapError as error:
        raise ConfigError(str(error)) from None


class GridPublisher(Node):
    def __init__(self):
        super().__init__('grid_publisher')
        settable = ' (settable at run time: the map is reloaded and republished)'
        values = {
            'map': declare(self, 'map', 'board8', 'map to publish: a text map or map_server YAML path, or a '
                           'board name in config/boards' + settable),
            'resolution': declare(self, 'resolution', 1.0, 'cell size in metres of a text map (a YAML map '
                                  'brings its own)' + settable, lo=1e-3, hi=100.0),
            'frame_id': declare(self, 'frame_id', 'map', 'frame of the published map (not empty)' + settable),
            'scenario': declare(self, 'scenario', '', 'scenario YAML with timed obstacle events: a path or a name '
                                'in config/scenarios ("" for none)' + settable),
        }
        self.values = values
        self.publisher = self.create_publisher(OccupancyGrid, MAP, QOS[MAP])
        self.create_subscription(PointStamped, CLICKED_POINT, self.on_clicked_point, QOS[CLICKED_POINT])
        self.events: List[ObstacleEvent] = []
        self.refused_points = 0
        self._apply(*load_board(values['map'], values['resolution'], values['frame_id'], values['scenario']))
        self.create_timer(0.05, self.on_scenario_tick)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)

    def _apply(self, path: Path, grid: Grid, scenario: Scenario) -> None:
        """Publish a newly loaded map; its scenario's times count from now."""
        self.grid, self.events = grid, list(scenario.events)
        self.started = self.get_clock().now()
        self.publish()
        self.get_logger().info(f'publishing {path.name} ({grid.width}x{grid.height}, '
                               f'{grid.resolution:g} m cells, {len(grid.obstacles())} obstacles) '
                               f'in frame {grid.frame_id!r} on /map; {len(self.events)} scenario events')

    def on_set_parameters(self, parameters) -> SetParametersResult:
        """Accept new map parameters only if the map they make loads (else refuse with the reason)."""
        values = dict(self.values)
        values.update({p.name: p.value for p in parameters if p.name in MAP_PARAMS})
        if values == self.values:
            return SetParametersResult(successful=True)
        try:
            self._pending = load_board(values['map'], values['resolution'], values['frame_id'], values['scenario'])
        except ConfigError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._pending_values = values
        return SetParametersResult(successful=True)

    def on_parameters_set(self, parameters) -> None:
        """Publish the map the accepted parameters make (clicked changes are dropped with the old map)."""
        pending = getattr(self, '_pending', None)
        if pending is None or not any(p.name in MAP_PARAMS for p in parameters):
            return
        self._pending = None
        self.values = self._pending_values
        self._apply(*pending)

    def publish(self) -> None:
        self.publisher.publish(grid_to_msg(self.grid, self.get_clock().now().to_msg()))

    def on_clicked_point(self, msg: PointStamped) -> None:
        if not (math.isfinite(msg.point.x) and math.isfinite(msg.point.y)):
            self.refused_points += 1
            if self.refused_points % WARN_EVERY == 1:
                self.get_logger().warning(f'ignoring a /clicked_point that is not finite ({msg.point.x}, '
                                          f'{msg.point.y}); {self.refused_points} so far')
            return
        if msg.header.frame_id not in ('', self.grid.frame_id):
            self.get_logger().warning(f'ignoring a point in frame {msg.header.frame_id!r}, '
                                      f'expected {self.grid.frame_id!r}')
            return
        cell = self.grid.world_to_cell(msg.point.x, msg.point.y)
        if cell is None:
            self.get_logger().warning(f'ignoring ({msg.point.x:.3g}, {msg.point.y:.3g}): outside the map')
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
