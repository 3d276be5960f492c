"""steering: follows the aco_planner's path on /odom and drives the crawl on /cmd_vel, replanning (thesis ch. 4).

A goal comes from the ``goal_x``/``goal_y`` parameters or on ``goal_pose``
(geometry_msgs/PoseStamped, RViz's "2D Goal Pose"; the map's frame only). The
node asks ``plan`` (nav_msgs/srv/GetPlan, asynchronously, with a timeout) from
the robot's cell and its real heading (the start pose's yaw), follows the path
at ``control_rate`` Hz of its clock (simulated time under ``use_sim_time``) with
``locomotion.steering.PathFollower``, publishes geometry_msgs/Twist on /cmd_vel
and its state, latched, on ``steering_state`` (std_msgs/String).

Replanning: a new /map that blocks the rest of the path stops the robot and
plans again from its cell (REPLANNING, thesis §4.2); leaving the route (thesis
Fig. 4.9) does the same; every ``replan_every_cells`` cells it plans again and
keeps its path unless the new one is shorter (thesis §4.3, stable replanning).
No path: TRAPPED, stopped, until the next /map (thesis Fig. 4.8). /cmd_vel is
zero on REACHED, TRAPPED and when the node stops.

Run-time parameters: the follower's gains and limits (``SteeringParams``),
``replan_every_cells`` and ``plan_timeout_s`` take effect at once (``ros2 param
set /steering max_turn 0.2``: a steering limit); the rest is read at start-up and
refused with the reason (the goal changes on ``goal_pose``).
"""
import math
import time
from dataclasses import replace
from typing import Optional

from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import String

from aco_crawl.locomotion.steering import MOVING, PathFollower, State, SteeringParams
from aco_crawl.msgs.conversions import msg_to_grid, quaternion_to_yaw, yaw_to_quaternion
from aco_crawl.planning.grid import CORNER_RULES, LETHAL_THRESHOLD, MapError, MoveRules
from aco_crawl.ros_common import ConfigError, declare, declare_fields, parameter_fields, publishing_guard, run_node
from aco_crawl.topics import CMD_VEL, GOAL_POSE, MAP, ODOM, PLAN, QOS, STEERING_STATE

#: Paths in a row that cross an obstacle of the newest map before steering gives up (TRAPPED).
MAX_STALE_ANSWERS = 20
#: While TRAPPED, a new plan is asked this often (wall s), beside every /map change.
TRAPPED_RETRY_S = 2.0
#: Empty answers in a row while our own map has a path (the planner may not have this map yet,
#: NO_MAP, or have an older one) before steering believes it (TRAPPED), and the wait between asks.
MAX_EMPTY_ANSWERS = 5
EMPTY_RETRY_S = 1.0
#: Wall seconds the stopping node waits for its zero /cmd_vel to be acknowledged by every subscriber.
STOP_ACK_S = 1.0


class Steering(Node):
    def __init__(self):
        super().__init__('steering')
        try:
            params = replace(SteeringParams(), **declare_fields(self, SteeringParams))
            params.validate()
            rules = MoveRules(declare(self, 'corner_rule', 'strict', 'diagonal moves past obstacles: '
                                      f'{" or ".join(CORNER_RULES)} (as the planner\'s)'),
                              declare(self, 'max_turn_deg', 90.0, 'largest turn per step (deg, as the planner\'s)',
                                      lo=0.0, hi=180.0))
        except ValueError as error:
            raise ConfigError(str(error)) from None
        self.params, self.rules = params, rules
        self.replan_every = declare(self, 'replan_every_cells', 5, 'plan again every this many cells and keep '
                                    'the path unless the new one is shorter (thesis §4.3: 5; 0 = never)',
                                    lo=0, hi=10000)
        goal = (declare(self, 'goal_x', math.nan, 'goal x (m, map frame); NaN = none (goal_pose sets one)'),
                declare(self, 'goal_y', math.nan, 'goal y (m, map frame); NaN = none'))
        rate = declare(self, 'control_rate', 10.0, 'path-following rate (Hz of the node clock)', lo=0.5, hi=200.0)
        self.plan_timeout = declare(self, 'plan_timeout_s', 10.0, 'wall seconds to wait for a /plan answer',
                                    lo=0.1, hi=600.0)
        self.spin_fallback = declare(self, 'spin_fallback', True, 'when no path obeys the heading limit from '
                                     'the robot\'s yaw, plan again with any first move (the gait turns on the spot)')
        self.lethal = declare(self, 'lethal_threshold', LETHAL_THRESHOLD,
                              'OccupancyGrid value from which a cell is an obstacle', lo=1, hi=100)

        self.follower: Optional[PathFollower] = None
        self.goal_xy = goal if all(math.isfinite(v) for v in goal) else None
        self.pose = None                  # (x, y, yaw) from /odom
        self.want_plan: Optional[str] = None     # why a plan is to be asked for ('' when none is)
        self.in_flight = None             # (future, sent at wall s, with heading, why)
        self.stale_answers = 0            # paths in a row that crossed an obstacle of our map
        self.empty_answers = 0            # empty answers in a row while our map has a path
        self.ask_after = 0.0              # wall s before which the wanted plan is not asked for
        self.trapped_asked = time.monotonic()   # wall s of the last plan asked while TRAPPED
        self.published_state = None
        self.cmd_pub = self.create_publisher(Twist, CMD_VEL, QOS[CMD_VEL])
        self.state_pub = self.create_publisher(String, STEERING_STATE, QOS[STEERING_STATE])
        self.plan_client = self.create_client(GetPlan, PLAN)
        self.create_subscription(OccupancyGrid, MAP, self.on_map, QOS[MAP])
        self.create_subscription(Odometry, ODOM, self.on_odom, QOS[ODOM])
        self.create_subscription(PoseStamped, GOAL_POSE, self.on_goal_pose, QOS[GOAL_POSE])
        self.create_timer(1.0 / rate, self.on_control)
        #: ROS name -> SteeringParams field, for the parameters applied at run time.
        self.live = {name: f.name for name, f in parameter_fields(SteeringParams)}
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.publish_state(State.IDLE)
        self.get_logger().info('steering: goal ' + (f'({goal[0]:g}, {goal[1]:g})' if self.goal_xy else
                                                    'from goal_pose') + f', replan every {self.replan_every} cells')

    # -- run-time parameters ------------------------------------------------------------
    def on_set_parameters(self, parameters) -> SetParametersResult:
        """Apply the follower's gains and limits, replan_every_cells and plan_timeout_s; refuse the rest."""
        changes, other = {}, {}
        for parameter in parameters:
            if parameter.name in self.live:
                changes[self.live[parameter.name]] = parameter.value
            elif parameter.name in ('replan_every_cells', 'plan_timeout_s'):
                other[parameter.name] = parameter.value
            elif parameter.name in ('goal_x', 'goal_y'):
                return SetParametersResult(successful=False, reason=f'{parameter.name} is the start-up goal: '
                                           'publish a geometry_msgs/PoseStamped on goal_pose to change the goal')
            elif parameter.name != 'use_sim_time':
                return SetParametersResult(successful=False, reason=f'{parameter.name} is read at start-up '
                                           'only: restart steering to change it')
        try:
            params = replace(self.params, **changes)
            params.validate()
        except (TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self.params = params
        if self.follower is not None:
            self.follower.params = params
        if 'replan_every_cells' in other:
            self.replan_every = int(other['replan_every_cells'])
            if self.follower is not None:
                self.follower.replan_every_cells = self.replan_every
        if 'plan_timeout_s' in other:
            self.plan_timeout = float(other['plan_timeout_s'])
        if changes or other:
            self.get_logger().info('parameters set: ' + ', '.join(
                f'{p.name} {p.value}' for p in parameters))
        return SetParametersResult(successful=True)

    # -- inputs -------------------------------------------------------------------------
    def on_map(self, msg: OccupancyGrid) -> None:
        try:
            grid = msg_to_grid(msg, self.lethal)
        except MapError as error:
            self.get_logger().error(f'ignoring a malformed /map: {error}')
            return
        if self.follower is None:
            self.follower = PathFollower(grid, self.rules, self.params, self.replan_every)
            if self.goal_xy is not None:
                self.set_goal(*self.goal_xy)
            return
        follower = self.follower
        follower.set_grid(grid)
        if follower.state in MOVING and follower.needs_replan(grid):
            self.get_logger().info('the new /map blocks the path: stopping to replan')
            self.replan('blocked')
        elif follower.state is State.TRAPPED:
            self.get_logger().info('a new /map: trying again')
            self.replan('map changed')

    def on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose
        self.pose = (p.position.x, p.position.y, quaternion_to_yaw(p.orientation) or 0.0)

    def on_goal_pose(self, msg: PoseStamped) -> None:
        frame = self.follower.grid.frame_id if self.follower is not None else 'map'
        if msg.header.frame_id not in ('', frame):
            self.get_logger().warning(f'refusing a goal in frame {msg.header.frame_id!r}: goals are in {frame!r}')
            return
        x, y = msg.pose.position.x, msg.pose.position.y
        if not (math.isfinite(x) and math.isfinite(y)):
            self.get_logger().warning('refusing a goal that is not finite')
            return
        self.goal_xy = (x, y)
        if self.follower is not None:
            self.set_goal(x, y)

    def set_goal(self, x: float, y: float) -> None:
        grid = self.follower.grid
        cell = grid.world_to_cell(x, y)
        if cell is None:
            self.get_logger().warning(f'refusing goal ({x:g}, {y:g}): outside the map')
            return
        self.follower.set_goal(cell)
        self.get_logger().info(f'goal ({x:g}, {y:g}), cell {list(cell)}')
        self.want_plan = 'goal'
        self.in_flight = None             # an answer to an older goal is ignored

    def replan(self, why: str) -> None:
        self.follower.replanning()
        self.want_plan = why
        self.in_flight = None

    # -- planning -----------------------------------------------------------------------
    def request_plan(self, why: str, with_heading: bool = True) -> None:
        grid = self.follower.grid
        req = GetPlan.Request()
        req.start.header.frame_id = req.goal.header.frame_id = grid.frame_id
        x, y, yaw = self.pose
        req.start.pose.position.x, req.start.pose.position.y = float(x), float(y)
        if with_heading:
            req.start.pose.orientation = yaw_to_quaternion(yaw)
        else:
            req.start.pose.orientation.w = 0.0           # all-zero: any first move
        req.goal.pose.position.x, req.goal.pose.position.y = grid.cell_center(self.follower.goal)
        req.goal.pose.orientation.w = 1.0
        future = self.plan_client.call_async(req)
        self.in_flight = (future, time.monotonic(), with_heading, why)
        future.add_done_callback(lambda f, ticket=self.in_flight: self.on_plan(ticket))

    def on_plan(self, ticket) -> None:
        if ticket is not self.in_flight:          # superseded (a new goal or a new block)
            return
        future, _, with_heading, why = ticket
        self.in_flight = None
        response = future.result()
        points = [(p.pose.position.x, p.pose.position.y) for p in response.plan.poses] if response else []
        self.handle_plan(points, with_heading, why)

    def handle_plan(self, points, with_heading: bool, why: str) -> None:
        follower = self.follower
        if not points and with_heading and self.spin_fallback and why != 'periodic':
            self.get_logger().info('no path within the heading limit: planning with a turn on the spot')
            self.request_plan(why, with_heading=False)
            return
        if why == 'periodic':
            if follower.accept(points):
                self.get_logger().info(f'replanned every {self.replan_every} cells: a shorter path of '
                                       f'{len(points) - 1} moves')
            return
        if not points and self.map_has_path() and self.empty_answers < MAX_EMPTY_ANSWERS:
            # Not trapped on our map: the planner may not have it yet (NO_MAP at start-up) or
            # still plan on an older one. Stay stopped where we are and ask again shortly.
            self.empty_answers += 1
            self.get_logger().info('no path from /plan, but the map has one (the planner may not have it yet): '
                                   f'asking again in {EMPTY_RETRY_S:g} s')
            self.want_plan, self.ask_after = why, time.monotonic() + EMPTY_RETRY_S
            return
        self.empty_answers = 0
        if not points:
            if follower.state is not State.TRAPPED:
                self.get_logger().warning('no path to the goal: TRAPPED until a path opens')
                self.trapped_asked = time.monotonic()
            follower.no_path()
            return
        if follower.crosses_obstacles(points):
            # The planner answered from an older /map than ours (the two subscriptions see a new
            # map at slightly different times): ask again, never follow it into an obstacle.
            self.stale_answers += 1
            if self.stale_answers <= MAX_STALE_ANSWERS:
                self.get_logger().info('the path crosses an obstacle of the newest map: asking again')
                self.want_plan = why
                return
            self.get_logger().warning(f'{MAX_STALE_ANSWERS} paths in a row cross obstacles: TRAPPED')
            follower.no_path()
            return
        self.stale_answers = 0
        follower.set_path(points)
        self.get_logger().info(f'following a path of {len(points) - 1} moves ({why})')

    def map_has_path(self) -> bool:
        """Whether our own map joins the robot's cell to the goal under the move rules (any first move)."""
        from aco_crawl.planning.exact import reachable
        follower = self.follower
        cell = follower.robot_cell()
        if cell is None or follower.goal is None:
            return False
        return reachable(follower.grid, cell, follower.goal, self.rules)

    def check_plan_timeout(self) -> None:
        future, sent, with_heading, why = self.in_flight
        if time.monotonic() - sent > self.plan_timeout:
            self.plan_client.remove_pending_request(future)
            self.in_flight = None
            self.get_logger().warning(f'no answer from /plan within {self.plan_timeout:g} s')
            self.handle_plan([], False, why)

    # -- control ------------------------------------------------------------------------
    def on_control(self) -> None:
        follower = self.follower
        with publishing_guard(self):
            if follower is None or self.pose is None:
                return
            if self.in_flight is not None:
                self.check_plan_timeout()
            if (follower.state is State.TRAPPED and not self.want_plan and self.in_flight is None
                    and time.monotonic() - self.trapped_asked > TRAPPED_RETRY_S):
                # Trapped: ask again now and then (the planner may have answered before it had the
                # map, NO_MAP); an answer with a path ends it, an empty one keeps it.
                self.trapped_asked = time.monotonic()
                self.want_plan = 'trapped'
            if (self.want_plan and self.in_flight is None and time.monotonic() >= self.ask_after
                    and self.plan_client.service_is_ready()):
                why, self.want_plan = self.want_plan, None
                self.request_plan(why)
            cmd = follower.update(self.pose)
            if follower.state in MOVING:
                if follower.off_route():
                    self.get_logger().info(f'off route in cell {list(follower.robot_cell())}: replanning')
                    self.replan('off route')
                    cmd = follower.update(self.pose)
                elif follower.replan_due() and self.in_flight is None and not self.want_plan:
                    follower.cells_since_plan = 0
                    self.request_plan('periodic')
            self.publish_cmd(cmd.forward, cmd.turn)
            self.publish_state(follower.state)

    def publish_cmd(self, forward: float, turn: float) -> None:
        msg = Twist()
        msg.linear.x, msg.angular.z = float(forward), float(turn)
        self.cmd_pub.publish(msg)

    def publish_state(self, state: State) -> None:
        if state is self.published_state:
            return
        if state is State.REACHED:
            self.get_logger().info('goal reached')
        self.published_state = state
        self.state_pub.publish(String(data=state.value))

    def on_stop(self) -> None:
        """Publish a zero /cmd_vel, so the gait stops crawling (run_node calls it on SIGINT/SIGTERM).

        It waits (at most STOP_ACK_S) until every subscriber has acknowledged it: a
        writer destroyed at once may take its last samples with it.
        """
        for _ in range(3):
            self.publish_cmd(0.0, 0.0)
        self.cmd_pub.wait_for_all_acked(Duration(seconds=STOP_ACK_S))


def main(args=None):
    run_node(Steering, args, 'steering')


if __name__ == '__main__':
    main()
