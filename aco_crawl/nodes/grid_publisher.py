"""grid_publisher: the board as a latched nav_msgs/OccupancyGrid on /map, with obstacles that change.

Obstacles change at run time (a geometry_msgs/PointStamped on /clicked_point, e.g.
RViz's "Publish Point" tool, toggles the cell under it) and at the times of a
scenario file's events; /map is republished on every change. ``ros2 param set``
of ``map``, ``resolution``, ``frame_id`` or ``scenario`` loads the new map (its
scenario's times count from then) and publishes it, or is refused with the
reason when it does not load; a scenario written for another map (its ``map:``
key) is refused. A non-finite /clicked_point is ignored with a warning (the
first, then one per WARN_EVERY); a point whose frame_id is '' counts as in the
map's frame.

No obstacle lands on the robot: the node follows the robot on /odom (the
simulator's, map frame) and, whatever adds an obstacle (a click, a scenario
event, a newly loaded map), an obstacle on a cell under the robot's footprint
(sim.footprint: the crawling iCub's 0.92 x 0.57 m, grown by a margin) is kept
off /map, with one warning, until the robot has left that cell; /map is then
published with it. The simulator applies the same rule to a /map published by
hand, so the map and the boxes agree. Clicking a waiting cell again cancels its
obstacle. Without /odom (no simulator) obstacles are published at once.

Repeatable mode (``repeatable:=true``, with a simulator whose ``lockstep_barriers``
include ``grid_ack``): the scenario runs on the /odom stamps instead of a timer.
An event applies at the first state stamped at or after its time, and every
/map is stamped with the state it was made at (steering applies it at its first
control step after that stamp). After such a state the node answers it on
``grid_ack`` (sensor_msgs/TimeReference: the stamp handled, and the time of the
next event, or of the next state while an obstacle waits for the robot to leave
its cells), having published the /map first, and the simulator does not step from
an event's state before that answer: the boxes, the map steering plans on and the
planner's map all change at the same state in every run. A /clicked_point comes
from a user at a time of its own: a crossing with clicks is not repeatable.
"""
import math
from pathlib import Path
from typing import List, Optional, Tuple

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import TimeReference

from aco_crawl.msgs.barrier import FOREVER, barrier_msg
from aco_crawl.msgs.conversions import grid_to_msg, quaternion_to_yaw, seconds_to_stamp, stamp_seconds
from aco_crawl.planning import board
from aco_crawl.planning.grid import Grid, MapError
from aco_crawl.planning.scenario import ObstacleEvent, Scenario
from aco_crawl.ros_common import ConfigError, declare, run_node
from aco_crawl.sim.footprint import ObstacleDeferral, footprint_cells
from aco_crawl.sim.pacer import Pacer
from aco_crawl.topics import CLICKED_POINT, GRID_ACK, MAP, ODOM, QOS, publisher_qos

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
        self.repeatable = declare(self, 'repeatable', False, 'run the scenario on the /odom stamps and answer '
                                  'each event\'s state on grid_ack once its /map is out (with a simulator whose '
                                  'lockstep_barriers has grid_ack: repeatable crossings)', read_only=True)
        self.values = values
        self.handled = 0.0                # repeatable: the stamp of the newest state handled
        self.until = 0.0                  # repeatable: the next state to answer on grid_ack
        self.ack_pub = (self.create_publisher(TimeReference, GRID_ACK, publisher_qos(GRID_ACK)) if self.repeatable
                        else None)
        self.publisher = self.create_publisher(OccupancyGrid, MAP, publisher_qos(MAP))
        self.create_subscription(PointStamped, CLICKED_POINT, self.on_clicked_point, QOS[CLICKED_POINT])
        self.events: List[ObstacleEvent] = []
        self.refused_points = 0
        self.grid: Optional[Grid] = None
        self.deferral = ObstacleDeferral()
        self.robot_pose: Optional[Tuple[float, float, float]] = None   # (x, y, yaw) of /odom, map frame
        self.create_subscription(Odometry, ODOM, self.on_odom, QOS[ODOM])
        self._apply(*load_board(values['map'], values['resolution'], values['frame_id'], values['scenario']))
        if not self.repeatable:
            self.create_timer(0.05, self.on_scenario_tick)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)

    def _apply(self, path: Path, grid: Grid, scenario: Scenario) -> None:
        """Publish a newly loaded map; its scenario's times count from now."""
        self._change(grid)
        self.events = list(scenario.events)
        self.started = self.get_clock().now()
        self.started_s = self.started.nanoseconds * 1e-9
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
        """Publish the map: the board with its obstacles, but for those waiting for the robot to leave."""
        grid = self.grid.with_occupied(self.deferral.pending, False) if self.deferral.pending else self.grid
        stamp = seconds_to_stamp(self.handled) if self.repeatable else self.get_clock().now().to_msg()
        self.publisher.publish(grid_to_msg(grid, stamp))

    def _robot_cells(self, grid: Grid):
        if self.robot_pose is None:
            return frozenset()
        return footprint_cells(*self.robot_pose, grid.resolution, grid.origin, grid.occupied.shape)

    def _change(self, grid: Grid) -> None:
        """Make ``grid`` the board; obstacles it adds on the robot's cells wait (ObstacleDeferral)."""
        before = self.grid
        same = (before is not None and before.occupied.shape == grid.occupied.shape
                and before.resolution == grid.resolution and before.origin == grid.origin)
        added = grid.occupied & ~before.occupied if same else grid.occupied
        if not same:
            self.deferral.clear()                  # other cells: what waited was on another board
        self.grid = grid
        self.deferral.removed([c for c in self.deferral.pending if grid.is_free(c)])
        self.deferral.moved(self._robot_cells(grid))
        for cell in self.deferral.added((int(x), int(y)) for y, x in zip(*added.nonzero())):
            self.get_logger().warning(f'cell {list(cell)} is under the robot: the box appears once it has left')

    def on_odom(self, msg: Odometry) -> None:
        """Follow the robot; publish the obstacles it has left (repeatable: answer the state too)."""
        self.follow(msg)
        if self.repeatable:
            self.on_state(stamp_seconds(msg.header.stamp))
        else:
            self.release()

    def follow(self, msg: Odometry) -> None:
        """Take the robot's pose of an /odom in the map's frame."""
        pose = msg.pose.pose
        if msg.header.frame_id not in ('', self.grid.frame_id):
            self.get_logger().warning(f'ignoring /odom in frame {msg.header.frame_id!r}, expected '
                                      f'{self.grid.frame_id!r}: obstacles are not kept off the robot', once=True)
            return
        yaw = quaternion_to_yaw(pose.orientation)
        if yaw is None or not (math.isfinite(pose.position.x) and math.isfinite(pose.position.y)):
            return
        self.robot_pose = (pose.position.x, pose.position.y, yaw)

    def release(self) -> bool:
        """Publish the obstacles the robot has left; whether there were any."""
        if not self.deferral.pending:
            return False
        released = self.deferral.moved(self._robot_cells(self.grid))
        if released:
            self.get_logger().info(f'the robot has left {", ".join(str(list(c)) for c in released)}: '
                                   'now obstacles on /map')
            self.publish()
        return bool(released)

    def on_state(self, t: float) -> None:
        """Repeatable: at the state stamped ``t``, apply what is due, publish its /map, answer it if it was awaited."""
        if t < self.until - Pacer.EPS:
            return
        self.handled = t
        self.release()
        self.apply_events(t - self.started_s)
        if self.deferral.pending:
            until = t + Pacer.EPS * 2          # the next state: an obstacle waits for the robot to leave
        elif self.events:
            until = self.started_s + self.events[0].time_s
        else:
            until = FOREVER
        self.until = until
        self.ack_pub.publish(barrier_msg(t, until, 'grid_publisher'))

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
        self._change(self.grid.toggled(cell))
        state = 'obstacle' if not self.grid.is_free(cell) else 'free'
        waiting = ' (waiting for the robot to leave it)' if cell in self.deferral.pending else ''
        self.get_logger().info(f'cell {list(cell)} is now {state}{waiting}')
        self.publish()

    def on_scenario_tick(self) -> None:
        self.apply_events((self.get_clock().now() - self.started).nanoseconds * 1e-9)

    def apply_events(self, elapsed: float) -> None:
        """Apply every scenario event due ``elapsed`` s after the map was loaded; publish /map once if any."""
        changed = False
        while self.events and self.events[0].time_s <= elapsed + Pacer.EPS:
            event = self.events.pop(0)
            self._change(event.apply(self.grid))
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
