"""aco_planner: serves nav_msgs/srv/GetPlan on /plan with the ant colony planner (thesis ch. 2).

Plans on the latest /map (latched OccupancyGrid), answers with a nav_msgs/Path
through cell centres, and publishes it on /planned_path (latched). Every ACO
setting is a parameter (``ros2 param set`` works while the node runs). On
failure the answer is an empty path and the reason is logged in Nav2's planner
vocabulary: START_OUTSIDE_MAP, GOAL_OUTSIDE_MAP, START_OCCUPIED, GOAL_OCCUPIED,
NO_VALID_PATH, TIMEOUT (and NO_MAP before the first /map). Every request that
reaches the colony also publishes its convergence on /planner_convergence
(latched std_msgs/Float64MultiArray: the generation-best objective per
generation, NaN where no ant arrived), found or not, and the colony's pheromone
τ at its end on /pheromone (latched nav_msgs/OccupancyGrid with the map's
geometry: 0-100 proportional to τ, -1 on obstacles; aco_crawl.scene.pheromone_values).

The start pose's yaw limits the first move (``use_start_heading``) and a turn
on the spot before it is weighed (``spin_cost``, ``spin_turn_rate_deg_s``,
``crawl_speed_m_s``): the answer is the cheaper of the best path whose first
move obeys the heading limit and the best path with any first move plus the
turn on the spot that faces it, priced at the crawl's speed over the time the
turn takes (planning.aco.plan_from_heading). The answer's first pose faces its
first move, and a turn on the spot chosen is logged.
"""
import math
from dataclasses import fields, replace
from typing import Optional

from nav_msgs.msg import OccupancyGrid, Path
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from aco_crawl.msgs.conversions import msg_to_grid, path_to_msg, quaternion_to_yaw, stamp_seconds
from aco_crawl.msgs.scene import pheromone_to_msg
from aco_crawl.planning.aco import THESIS_OVERRIDES, AcoParams, SpinCost, plan_from_heading, warm_up
from aco_crawl.planning.endpoints import PlanError, check_request, nonfinite_pose
from aco_crawl.planning.grid import CORNER_RULES, LETHAL_THRESHOLD, Grid, MapError, MoveRules
from aco_crawl.ros_common import ConfigError, declare, declare_fields, run_node
from aco_crawl.topics import MAP, PHEROMONE, PLAN, PLANNED_PATH, PLANNER_CONVERGENCE, QOS, SERVICE_QOS, publisher_qos

# A service must answer: unlike the CLI, the node bounds planning time by default.
NODE_DEFAULTS = {'time_limit_s': 5.0}
RULE_PARAMS = ('corner_rule', 'max_turn_deg')


class AcoPlanner(Node):
    def __init__(self):
        super().__init__('aco_planner')
        self.params = self._declare_aco_params()
        corner = declare(self, 'corner_rule', 'strict',
                         f'diagonal moves past obstacles: {" or ".join(CORNER_RULES)} (strict: neither side cell may '
                         'be an obstacle, seed: not both; thesis Fig. 4.3)')
        max_turn = declare(self, 'max_turn_deg', 90.0,
                           'largest turn per step in degrees; 90 excludes the 3 squares behind (thesis Fig. 4.2)',
                           lo=0.0, hi=180.0)
        self.seed = declare(self, 'seed', 0, 'random seed of the colony (same seed, same path)', lo=0)
        self.use_start_heading = declare(self, 'use_start_heading', True,
                                         "limit the first move by the start pose's yaw")
        try:
            self.spin = replace(SpinCost(), **declare_fields(self, SpinCost))
            self.spin.validate()
        except (TypeError, ValueError) as error:
            raise ConfigError(str(error)) from None
        self.lethal = declare(self, 'lethal_threshold', LETHAL_THRESHOLD,
                              'OccupancyGrid value from which a cell is an obstacle', lo=1, hi=100)
        self.unknown_is_obstacle = declare(self, 'unknown_is_obstacle', True, 'treat unknown cells (-1) as obstacles')
        try:
            self.rules = MoveRules(corner, max_turn)
        except ValueError as error:
            raise ConfigError(str(error)) from None
        self.add_on_set_parameters_callback(self.on_set_parameters)

        self.grid: Optional[Grid] = None
        self.map_stamp = 0.0               # the newest /map's stamp (s): a request stamped later waits for it
        self.path_pub = self.create_publisher(Path, PLANNED_PATH, publisher_qos(PLANNED_PATH))
        self.convergence_pub = self.create_publisher(Float64MultiArray, PLANNER_CONVERGENCE,
                                                     publisher_qos(PLANNER_CONVERGENCE))
        self.pheromone_pub = self.create_publisher(OccupancyGrid, PHEROMONE, publisher_qos(PHEROMONE))
        self.create_subscription(OccupancyGrid, MAP, self.on_map, QOS[MAP])
        warm_up()
        self.create_service(GetPlan, PLAN, self.on_plan, qos_profile=SERVICE_QOS)     # every request queued
        switches = ', '.join(f'{name} {getattr(self.params, name)}' for name in THESIS_OVERRIDES)
        self.get_logger().info(f'serving /plan (preset {self.params.preset}, {self.params.ants} ants x '
                               f'{self.params.generations} generations, corner rule {self.rules.corner_rule}, '
                               f'max turn {self.rules.max_turn_deg:g} deg; {switches})')

    # -- parameters ---------------------------------------------------------
    def _declare_aco_params(self) -> AcoParams:
        """One parameter per AcoParams field, described by its metadata; preset first.

        Precedence at start-up: ``preset: thesis`` wins over every switch it sets
        (aco.THESIS_OVERRIDES: the improvements and the path optimisation), whatever
        a params file or ``-p`` says for them; a value it overrules is named in one
        warning, and the parameters then hold the effective values. Other parameters
        come from the overrides as usual. After start-up, ``ros2 param set`` of a
        switch is applied (an explicit change of the running planner).
        """
        preset = declare(self, 'preset', 'default', AcoParams.__dataclass_fields__['preset'].metadata['help'])
        try:
            base = AcoParams.from_preset(preset, **NODE_DEFAULTS)
        except ValueError as error:
            raise ConfigError(str(error)) from None
        values = declare_fields(self, AcoParams, base, skip=('preset',))
        if preset == 'thesis':
            overruled = sorted(name for name, value in THESIS_OVERRIDES.items() if values[name] != value)
            if overruled:
                self.get_logger().warning(f'preset thesis overrules {", ".join(f"{n}={values[n]}" for n in overruled)}'
                                          ' (the preset wins over its switches)')
                values.update({name: THESIS_OVERRIDES[name] for name in overruled})
                self.set_parameters([Parameter(name, value=THESIS_OVERRIDES[name]) for name in overruled])
        try:
            params = replace(base, **values)
            params.validate()
        except (TypeError, ValueError) as error:
            raise ConfigError(str(error)) from None
        return params

    def on_set_parameters(self, changes) -> SetParametersResult:
        aco_names = {f.name for f in fields(AcoParams)}
        aco = {p.name: p.value for p in changes if p.name in aco_names}
        spin = {p.name: p.value for p in changes if p.name in {f.name for f in fields(SpinCost)}}
        rules = {p.name: p.value for p in changes if p.name in RULE_PARAMS}
        try:
            if 'preset' in aco:
                raise ValueError('preset is applied at start-up only; set the individual parameters')
            params = replace(self.params, **aco)
            params.validate()
            new_spin = replace(self.spin, **spin)
            new_spin.validate()
            new_rules = MoveRules(rules.get('corner_rule', self.rules.corner_rule),
                                  float(rules.get('max_turn_deg', self.rules.max_turn_deg)))
        except (TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self.params, self.rules, self.spin = params, new_rules, new_spin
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
        self.grid, self.map_stamp = grid, stamp_seconds(msg.header.stamp)

    def on_plan(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        """Answer every request: a path, or an empty one with the reason logged (never an exception)."""
        try:
            return self._plan(request, response)
        except Exception as error:          # a bug must not take the service down: log it, answer empty
            self.get_logger().error(f'planning failed: {error.__class__.__name__}: {error}')
            return GetPlan.Response()

    def _plan(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        # The executor runs one callback at a time (ros_common.make_executor): nothing changes under a request.
        grid = self.grid
        stamp = self.get_clock().now().to_msg()
        response.plan.header.stamp = stamp
        if grid is None:
            self.get_logger().error(f'planning failed: {PlanError.NO_MAP}: no /map received yet')
            response.plan.header.frame_id = 'map'
            return response
        response.plan.header.frame_id = grid.frame_id
        start, goal = request.start, request.goal
        wanted = stamp_seconds(start.header.stamp)
        if wanted > self.map_stamp + 1e-6:
            # A request stamped with the /map it was made against (repeatable steering): one newer than
            # ours is answered empty, so the asker asks again once we have that map too.
            self.get_logger().warning(f'planning failed: {PlanError.NO_MAP}: the request is for the /map of '
                                      f't={wanted:.3f} s, the newest here is of t={self.map_stamp:.3f} s')
            return response
        for name, pose in (('start', start.pose), ('goal', goal.pose)):
            p, q = pose.position, pose.orientation
            bad = nonfinite_pose(name, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
            if bad is not None:
                self.get_logger().error(f'planning failed: {bad.code}: {bad.message}')
                return response
        ends = check_request(grid, (start.pose.position.x, start.pose.position.y),
                             (goal.pose.position.x, goal.pose.position.y), request.tolerance,
                             start.header.frame_id, goal.header.frame_id)
        if ends.code:
            self.get_logger().error(f'planning failed: {ends.code}: {ends.message}')
            return response
        yaw = quaternion_to_yaw(start.pose.orientation) if self.use_start_heading else None
        heading = None if yaw is None else math.degrees(yaw - grid.origin[2])
        result = plan_from_heading(grid, ends.start, ends.goal, self.params, self.rules, heading, self.seed,
                                   self.spin)
        self.publish_convergence(result.history_best)
        if result.pheromone is not None:
            self.pheromone_pub.publish(pheromone_to_msg(grid, result.pheromone, stamp))
        if not result.found:
            self.get_logger().error(f'planning failed: {result.reason}: {result.message}')
            return response
        response.plan = path_to_msg(grid, result.path, stamp)
        self.path_pub.publish(response.plan)
        self.get_logger().info(f'{list(ends.start)} -> {list(ends.goal)}: {result.message}, '
                               f'{result.elapsed_s * 1e3:.1f} ms')
        return response

    def publish_convergence(self, history_best) -> None:
        """Publish the colony's generation-best objective per generation of one request (NaN: no ant arrived)."""
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label='generation', size=len(history_best), stride=len(history_best))]
        msg.data = [float(value) for value in history_best]
        self.convergence_pub.publish(msg)


def main(args=None):
    run_node(AcoPlanner, args, 'aco_planner', events_executor=False, interrupt_callbacks=True)   # ends a long search


if __name__ == '__main__':
    main()
