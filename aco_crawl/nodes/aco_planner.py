"""aco_planner: serves nav_msgs/srv/GetPlan on /plan with the ant colony planner (thesis ch. 2).

Plans on the latest /map (latched OccupancyGrid), answers with a nav_msgs/Path
through cell centres, and publishes it on /planned_path (latched). Every ACO
setting is a parameter (``ros2 param set`` works while the node runs). On
failure the answer is an empty path and the reason is logged in Nav2's planner
vocabulary: START_OUTSIDE_MAP, GOAL_OUTSIDE_MAP, START_OCCUPIED, GOAL_OCCUPIED,
NO_VALID_PATH, TIMEOUT (and NO_MAP before the first /map).
"""
import math
import threading
from dataclasses import fields, replace
from typing import Optional, Tuple

from nav_msgs.msg import OccupancyGrid, Path
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from aco_crawl.nodes.conversions import msg_to_grid, path_to_msg, quaternion_to_yaw
from aco_crawl.planning.aco import AcoParams, plan, warm_up
from aco_crawl.planning.grid import CORNER_RULES, Cell, Grid, MapError, MoveRules
from aco_crawl.ros_common import LATCHED_QOS, ConfigError, declare, declare_fields, run_node

# A service must answer: unlike the CLI, the node bounds planning time by default.
NODE_DEFAULTS = {'time_limit_s': 5.0}
RULE_PARAMS = ('corner_rule', 'max_turn_deg')


def goal_within_tolerance(grid: Grid, x: float, y: float, tolerance: float) -> Optional[Cell]:
    """The free cell nearest to (x, y) whose centre lies within ``tolerance`` metres (Nav2 semantics)."""
    cx, cy = grid.cell_at(x, y)
    if grid.is_free((cx, cy)):
        return cx, cy
    if tolerance <= 0.0:
        return None
    reach = int(math.ceil(tolerance / grid.resolution)) + 1
    best, best_d = None, math.inf
    for gx in range(cx - reach, cx + reach + 1):
        for gy in range(cy - reach, cy + reach + 1):
            if grid.is_free((gx, gy)):
                px, py = grid.cell_center((gx, gy))
                d = math.hypot(px - x, py - y)
                if d <= tolerance and d < best_d:
                    best, best_d = (gx, gy), d
    return best


class AcoPlanner(Node):
    def __init__(self):
        super().__init__('aco_planner')
        self.params = self._declare_aco_params()
        corner = declare(self, 'corner_rule', 'strict',
                         f'diagonal moves past obstacles: {" or ".join(CORNER_RULES)} (DESIGN.md, thesis Fig. 4.3)')
        max_turn = declare(self, 'max_turn_deg', 90.0,
                           'largest turn per step in degrees; 90 excludes the 3 squares behind (thesis Fig. 4.2)',
                           lo=0.0, hi=180.0)
        self.seed = declare(self, 'seed', 0, 'random seed of the colony (same seed, same path)', lo=0)
        self.use_start_heading = declare(self, 'use_start_heading', True,
                                         "limit the first move by the start pose's yaw")
        self.lethal = declare(self, 'lethal_threshold', 65, 'OccupancyGrid value from which a cell is an obstacle',
                              lo=1, hi=100)
        self.unknown_is_obstacle = declare(self, 'unknown_is_obstacle', True, 'treat unknown cells (-1) as obstacles')
        try:
            self.rules = MoveRules(corner, max_turn)
        except ValueError as error:
            raise ConfigError(str(error)) from None
        self.add_on_set_parameters_callback(self.on_set_parameters)

        self.grid: Optional[Grid] = None
        self.lock = threading.Lock()
        self.path_pub = self.create_publisher(Path, '/planned_path', LATCHED_QOS)
        self.create_subscription(OccupancyGrid, '/map', self.on_map, LATCHED_QOS)
        warm_up()
        self.create_service(GetPlan, '/plan', self.on_plan)
        self.get_logger().info(f'serving /plan (preset {self.params.preset}, {self.params.ants} ants x '
                               f'{self.params.generations} generations, corner rule {self.rules.corner_rule}, '
                               f'max turn {self.rules.max_turn_deg:g} deg)')

    # -- parameters ---------------------------------------------------------
    def _declare_aco_params(self) -> AcoParams:
        """One parameter per AcoParams field, described by its metadata; preset first."""
        preset = declare(self, 'preset', 'default', AcoParams.__dataclass_fields__['preset'].metadata['help'])
        try:
            base = AcoParams.from_preset(preset, **NODE_DEFAULTS)
        except ValueError as error:
            raise ConfigError(str(error)) from None
        values = declare_fields(self, AcoParams, base, skip=('preset',))
        try:
            params = replace(base, **values)
            params.validate()
        except (TypeError, ValueError) as error:
            raise ConfigError(str(error)) from None
        return params

    def on_set_parameters(self, changes) -> SetParametersResult:
        aco_names = {f.name for f in fields(AcoParams)}
        aco = {p.name: p.value for p in changes if p.name in aco_names}
        rules = {p.name: p.value for p in changes if p.name in RULE_PARAMS}
        try:
            if 'preset' in aco:
                raise ValueError('preset is applied at start-up only; set the individual parameters')
            params = replace(self.params, **aco)
            params.validate()
            new_rules = MoveRules(rules.get('corner_rule', self.rules.corner_rule),
                                  float(rules.get('max_turn_deg', self.rules.max_turn_deg)))
        except (TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        with self.lock:
            self.params, self.rules = params, new_rules
            for p in changes:
                if p.name == 'seed':
                    self.seed = p.value
                elif p.name == 'use_start_heading':
                    self.use_start_heading = p.value
                elif p.name == 'lethal_threshold':      # from the next /map on
                    self.lethal = p.value
                elif p.name == 'unknown_is_obstacle':
                    self.unknown_is_obstacle = p.value
        return SetParametersResult(successful=True)

    # -- map and planning -----------------------------------------------------
    def on_map(self, msg: OccupancyGrid) -> None:
        try:
            grid = msg_to_grid(msg, self.lethal, self.unknown_is_obstacle)
        except MapError as error:
            self.get_logger().error(f'ignoring a malformed /map: {error}')
            return
        with self.lock:
            self.grid = grid

    def _endpoints(self, grid: Grid, request) -> Tuple[Optional[str], str, Optional[Cell], Optional[Cell]]:
        for pose, name in ((request.start, 'start'), (request.goal, 'goal')):
            frame = pose.header.frame_id
            if frame not in ('', grid.frame_id):
                return (f'{name.upper()}_OUTSIDE_MAP', f'{name} is in frame {frame!r}, plans are in '
                        f'{grid.frame_id!r} (no tf here)', None, None)
        sx, sy = request.start.pose.position.x, request.start.pose.position.y
        gx, gy = request.goal.pose.position.x, request.goal.pose.position.y
        start, goal_cell = grid.world_to_cell(sx, sy), grid.world_to_cell(gx, gy)
        goal = goal_within_tolerance(grid, gx, gy, max(float(request.tolerance), 0.0))
        if start is None:
            return 'START_OUTSIDE_MAP', f'start ({sx:.2f}, {sy:.2f}) is outside the map', None, None
        if not grid.is_free(start):
            return 'START_OCCUPIED', f'start cell {list(start)} is an obstacle', None, None
        if goal is None:
            if goal_cell is None:
                return 'GOAL_OUTSIDE_MAP', f'goal ({gx:.2f}, {gy:.2f}) is outside the map', None, None
            return ('GOAL_OCCUPIED', f'goal cell {list(goal_cell)} is an obstacle and no free cell lies '
                    f'within the tolerance of {request.tolerance:g} m', None, None)
        return None, '', start, goal

    def on_plan(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        with self.lock:
            grid, params, rules, seed = self.grid, self.params, self.rules, self.seed
            use_heading = self.use_start_heading
        stamp = self.get_clock().now().to_msg()
        response.plan.header.stamp = stamp
        if grid is None:
            self.get_logger().error('planning failed: NO_MAP: no /map received yet')
            response.plan.header.frame_id = 'map'
            return response
        response.plan.header.frame_id = grid.frame_id
        code, why, start, goal = self._endpoints(grid, request)
        if code:
            self.get_logger().error(f'planning failed: {code}: {why}')
            return response
        yaw = quaternion_to_yaw(request.start.pose.orientation) if use_heading else None
        heading = None if yaw is None else math.degrees(yaw - grid.origin[2])
        result = plan(grid, start, goal, params, rules, heading, seed)
        if not result.found:
            self.get_logger().error(f'planning failed: {result.reason.upper()}: {result.message}')
            return response
        response.plan = path_to_msg(grid, result.path, stamp)
        self.path_pub.publish(response.plan)
        self.get_logger().info(f'{list(start)} -> {list(goal)}: {result.message}, '
                               f'{result.elapsed_s * 1e3:.1f} ms')
        return response


def main(args=None):
    run_node(AcoPlanner, args, 'aco_planner')


if __name__ == '__main__':
    main()
