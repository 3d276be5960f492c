"""steering: follows the aco_planner's path on /odom and drives the crawl on /cmd_vel, replanning (thesis ch. 4).

A goal comes from the ``goal_x``/``goal_y`` parameters (both or neither) or on
``goal_pose`` (geometry_msgs/PoseStamped, RViz's "2D Goal Pose"; the map's frame
only). A goal on an obstacle cell is refused with the cell named, or moved to the
nearest free cell within ``goal_tolerance`` m. The node asks ``plan``
(nav_msgs/srv/GetPlan, asynchronously, with a timeout, carrying the tolerance)
from the robot's cell and its real heading (the start pose's yaw), follows the
path at ``control_rate`` Hz of its clock (simulated time under ``use_sim_time``)
with ``locomotion.steering.PathFollower``, publishes geometry_msgs/Twist on
/cmd_vel and its state, latched, on ``steering_state`` (std_msgs/String).

When to plan again and what to do with an answer is ``locomotion.replan.ReplanPolicy``
(its docstring has the rules): a new /map that blocks the rest of the path stops
the robot and plans again from its cell (REPLANNING, thesis §4.2); leaving the
route (thesis Fig. 4.9) does the same; every ``replan_every_cells`` cells it plans
again and keeps its path unless the new one is shorter (thesis §4.3, stable
replanning). No path: TRAPPED, stopped, until the next /map (thesis Fig. 4.8).
The policy's time is this node's monotonic wall clock (simulated time in repeatable mode). /cmd_vel is zero on
REACHED, TRAPPED and when the node stops.

Repeatable mode (``repeatable:=true``, with ``use_sim_time`` and a simulator
whose ``lockstep_barriers`` include ``steering_ack``): no timer and no wall clock.
The control step runs on each /odom whose stamp reaches the next control time (every
1/``control_rate`` simulated s, on the grid n/control_rate), with that odom's pose,
and the replan policy's time is that stamp. After the step's /cmd_vel steering
answers the state on ``steering_ack`` (sensor_msgs/TimeReference: the stamp handled
and the next control time), and the simulator does not step from a control time
before that answer. While a plan request is in flight the answer waits, so the
simulation waits for the plan: the path lands at the control time that asked for
it, whatever the planner's speed; and a step that wants the first plan waits until
the /plan service is discovered, however long that takes. A /map is applied at the first control step
stamped after the map (grid_publisher stamps each /map with the state it handled);
the first /map at once, and no control step is answered before there is one. A
goal on ``goal_pose`` waits for the next control step: it comes from a user at a
time of its own, so a crossing with one is not repeatable (neither is a click on
/clicked_point). With ``map_barrier`` (what CrossingRun sets) the control step at
t also waits for grid_publisher's answer on grid_ack saying every /map stamped
before t is out: the /map comes from grid_publisher and the /odom of the step from
the simulator, and on a loaded machine the /odom can arrive first: the /map would
be applied a control step late. Steering publishes its states (``steering_state``)
before the answer, so a listener that orders by the answers (CrossingRun, which
takes the states waiting before each answer) dates them exactly.
Why the simulator waits for steering's answer (not for a stamped command): /cmd_vel
stays the plain Twist every teleop sends; cpg_gait (repeatable) pairs each answer
with the /cmd_vel received just before it and takes it at the next state, and a plan
that takes seconds of wall time holds the simulation at the control time that asked.

Run-time parameters: the follower's gains and limits (``SteeringParams``) and the
replan policy's (``ReplanParams``) take effect at once (``ros2 param set /steering
max_turn 0.2``: a steering limit); the rest is read at start-up and refused with
the reason (the goal changes on ``goal_pose``).
"""
import math
import time
from dataclasses import replace
from typing import List, Optional, Tuple

from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import TimeReference
from std_msgs.msg import String

from aco_crawl.locomotion.replan import EMPTY_RETRY_S, Action, Do, ReplanParams, ReplanPolicy, start_goal
from aco_crawl.locomotion.steering import PathFollower, State, SteeringParams
from aco_crawl.msgs.barrier import barrier_msg, barrier_times
from aco_crawl.msgs.conversions import (msg_to_grid, quaternion_to_yaw, seconds_to_stamp, stamp_seconds,
                                        yaw_to_quaternion)
from aco_crawl.planning.grid import CORNER_RULES, LETHAL_THRESHOLD, MapError, MoveRules
from aco_crawl.ros_common import ConfigError, declare, declare_fields, parameter_fields, publishing_guard, run_node
from aco_crawl.sim.pacer import ControlSchedule
from aco_crawl.topics import (CMD_VEL, GOAL_POSE, GRID_ACK, MAP, ODOM, PLAN, QOS, STEERING_ACK, STEERING_STATE,
                              publisher_qos)

#: Repeatable: wall seconds between looks for the planner's service while a held control step waits for it.
SERVICE_POLL_S = 0.02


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
            self.replan_params = replace(ReplanParams(), **declare_fields(self, ReplanParams))
            self.goal_xy = start_goal(declare(self, 'goal_x', math.nan, 'start-up goal x (m, map frame), with '
                                              'goal_y; NaN = none (goal_pose sets one)'),
                                      declare(self, 'goal_y', math.nan, 'start-up goal y (m, map frame), with '
                                              'goal_x; NaN = none'))
        except ValueError as error:
            raise ConfigError(str(error)) from None
        self.params, self.rules = params, rules
        rate = declare(self, 'control_rate', 10.0, 'path-following rate (Hz of the node clock)', lo=0.5, hi=200.0)
        self.lethal = declare(self, 'lethal_threshold', LETHAL_THRESHOLD,
                              'OccupancyGrid value from which a cell is an obstacle', lo=1, hi=100)
        self.repeatable = declare(self, 'repeatable', False, 'control on each /odom at the control times of '
                                  'simulated time and answer it on steering_ack, waiting for a plan in flight '
                                  '(with use_sim_time and a simulator whose lockstep_barriers has steering_ack: '
                                  'repeatable crossings)', read_only=True)
        self.map_barrier = declare(self, 'map_barrier', False, 'repeatable: run the control step at t only once '
                                   'grid_publisher has answered on grid_ack that every /map stamped before t is '
                                   'out (its repeatable mode), so a /map that is slow to arrive is not applied a '
                                   'control step late', read_only=True)
        if self.repeatable and not self.get_parameter('use_sim_time').value:
            raise ConfigError('repeatable:=true needs use_sim_time:=true (the control times are simulated time)')
        if self.map_barrier and not self.repeatable:
            raise ConfigError('map_barrier:=true needs repeatable:=true')
        self.schedule = ControlSchedule(rate)
        self.control_at = None            # repeatable: the stamp (s) of the control step not yet answered
        self.maps: List[Tuple[float, object]] = []     # repeatable: (stamp, grid) of /map not yet applied
        self.map_stamp = 0.0                           # repeatable: the stamp of the /map applied last
        self.retry_timer = None                        # repeatable: the wall-clock wait of a doubted answer
        self.service_timer = None                      # repeatable: the wall-clock wait for /plan's discovery
        self.planner_seen = False                      # repeatable: /plan's service has been discovered
        self.goals: List[Tuple[float, float]] = []     # repeatable: goal_pose points not yet applied
        #: map_barrier: grid_publisher's next event time (every /map stamped before it is out); a step waiting
        self.maps_until = -math.inf if self.map_barrier else math.inf
        self.waiting_for_maps = False

        self.follower: Optional[PathFollower] = None
        self.policy: Optional[ReplanPolicy] = None      # from the first /map on
        self.pose = None                  # (x, y, yaw) from /odom
        self.pending = None               # (ticket, future) of the plan request in flight
        self.published_state = None
        self.cmd_pub = self.create_publisher(Twist, CMD_VEL, publisher_qos(CMD_VEL))
        self.state_pub = self.create_publisher(String, STEERING_STATE, publisher_qos(STEERING_STATE))
        self.plan_client = self.create_client(GetPlan, PLAN)
        self.create_subscription(OccupancyGrid, MAP, self.on_map, QOS[MAP])
        self.create_subscription(Odometry, ODOM, self.on_odom, QOS[ODOM])
        self.create_subscription(PoseStamped, GOAL_POSE, self.on_goal_pose, QOS[GOAL_POSE])
        if self.repeatable:
            self.ack_pub = self.create_publisher(TimeReference, STEERING_ACK, publisher_qos(STEERING_ACK))
            if self.map_barrier:            # after /map: grid_publisher sends its /map before its answer
                self.create_subscription(TimeReference, GRID_ACK, self.on_grid_ack, QOS[GRID_ACK])
        else:
            self.create_timer(1.0 / rate, self.on_control)
        #: ROS name -> (dataclass field, which dataclass), for the parameters applied at run time.
        self.live = {name: (f.name, 'follower') for name, f in parameter_fields(SteeringParams)}
        self.live.update({name: (f.name, 'replan') for name, f in parameter_fields(ReplanParams)})
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.publish_state(State.IDLE)
        goal = self.goal_xy
        self.get_logger().info('steering: goal ' + (f'({goal[0]:g}, {goal[1]:g})' if goal else 'from goal_pose')
                               + f', replan every {self.replan_params.replan_every_cells} cells')

    # -- run-time parameters ------------------------------------------------------------
    def on_set_parameters(self, parameters) -> SetParametersResult:
        """Apply the follower's gains and limits and the replan policy's parameters; refuse the rest."""
        changes = {'follower': {}, 'replan': {}}
        for parameter in parameters:
            if parameter.name in self.live:
                name, which = self.live[parameter.name]
                changes[which][name] = parameter.value
            elif parameter.name in ('goal_x', 'goal_y'):
                return SetParametersResult(successful=False, reason=f'{parameter.name} is the start-up goal: '
                                           'publish a geometry_msgs/PoseStamped on goal_pose to change the goal')
            elif parameter.name != 'use_sim_time':
                return SetParametersResult(successful=False, reason=f'{parameter.name} is read at start-up '
                                           'only: restart steering to change it')
        try:
            params = replace(self.params, **changes['follower'])
            params.validate()
            replan_params = replace(self.replan_params, **changes['replan'])
        except (TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self.params, self.replan_params = params, replan_params
        if self.follower is not None:
            self.follower.params = params
            self.policy.set_params(replan_params)
        if changes['follower'] or changes['replan']:
            self.get_logger().info('parameters set: ' + ', '.join(f'{p.name} {p.value}' for p in parameters))
        return SetParametersResult(successful=True)

    # -- inputs -------------------------------------------------------------------------
    def on_map(self, msg: OccupancyGrid) -> None:
        try:
            grid = msg_to_grid(msg, self.lethal)
        except MapError as error:
            self.get_logger().error(f'ignoring a malformed /map: {error}')
            return
        if self.repeatable and self.policy is not None:
            self.maps.append((stamp_seconds(msg.header.stamp), grid))   # applied at a control step
            return
        self.map_stamp = stamp_seconds(msg.header.stamp)
        with publishing_guard(self):
            if self.policy is None:
                self.follower = PathFollower(grid, self.rules, self.params)
                self.policy = ReplanPolicy(self.follower, self.rules, self.replan_params)
                if self.goal_xy is not None:
                    self.act(self.policy.set_goal(*self.goal_xy))
            else:
                self.act(self.policy.map_changed(grid))
            self.publish_state(self.follower.state)
        if self.control_at is not None:          # repeatable: the held step waited for this first map
            self.control_step()

    def on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose
        self.pose = (p.position.x, p.position.y, quaternion_to_yaw(p.orientation) or 0.0)
        if self.repeatable and self.control_at is None and self.schedule.due(stamp_seconds(msg.header.stamp)):
            self.control_at = self.schedule.last
            self.control_step()

    def on_grid_ack(self, msg: TimeReference) -> None:
        """map_barrier: grid_publisher has sent every /map stamped before ``until``; run a step that waited."""
        _, until = barrier_times(msg)
        self.maps_until = max(self.maps_until, until)
        if self.waiting_for_maps and self.control_at is not None:
            self.control_step()

    def control_step(self) -> None:
        """Repeatable: the control step at the held stamp, once there is a map; answered unless a plan is asked."""
        if self.policy is None or self.control_at is None:
            return                           # no map yet (on_map runs it), or no step held
        t = self.control_at
        # map_barrier: a /map stamped before t may still be on its way (it comes from grid_publisher, the
        # /odom that made this step from the simulator): wait for grid_publisher's answer that it is out.
        self.waiting_for_maps = self.maps_until < t - ControlSchedule.EPS
        if self.waiting_for_maps or not self.planner_ready():
            return
        with publishing_guard(self):
            while self.maps and self.maps[0][0] < t - ControlSchedule.EPS:
                self.map_stamp, grid = self.maps.pop(0)
                self.act(self.policy.map_changed(grid))
            for x, y in self.goals:
                self.act(self.policy.set_goal(x, y))
            self.goals = []
            self.on_control(t)
            self.answer_if_done()

    def planner_ready(self) -> bool:
        """Repeatable: say whether the held step may run, holding it while a wanted first plan has no service.

        The policy asks for a wanted plan only once the client has discovered /plan,
        and that discovery takes wall time: on a loaded machine the first plan was
        asked a few control steps later in one run than in the other (corner4x3
        REACHED at 34.4 and 34.1 simulated s). Held until the service is there, the
        first plan is asked at the first control step in every run. Once seen, the
        service is not waited for again (a planner that dies is the policy's plan
        timeout, as without repeatable).
        """
        if self.planner_seen or self.policy.wanted is None:
            return True
        self.planner_seen = self.plan_client.service_is_ready()
        if self.planner_seen and self.service_timer is not None:
            self.destroy_timer(self.service_timer)
            self.service_timer = None
        elif not self.planner_seen and self.service_timer is None:
            self.service_timer = self.create_timer(SERVICE_POLL_S, self.control_step,
                                                   clock=RosClock(clock_type=ClockType.STEADY_TIME))
        return self.planner_seen

    def answer_if_done(self) -> None:
        """Repeatable: answer the held control step on steering_ack once no plan request is in flight."""
        if self.control_at is None or self.pending is not None:
            return
        self.ack_pub.publish(barrier_msg(self.control_at, self.schedule.next, 'steering'))
        self.control_at = None

    def on_goal_pose(self, msg: PoseStamped) -> None:
        frame = self.follower.grid.frame_id if self.follower is not None else 'map'
        if msg.header.frame_id not in ('', frame):
            self.get_logger().warning(f'refusing a goal in frame {msg.header.frame_id!r}: goals are in {frame!r}')
            return
        x, y = msg.pose.position.x, msg.pose.position.y
        if not (math.isfinite(x) and math.isfinite(y)):
            self.get_logger().warning('refusing a goal that is not finite')
            return
        if self.policy is None:
            self.goal_xy = (x, y)             # taken when the first /map comes
            return
        if self.repeatable:
            self.goals.append((x, y))         # applied at the next control step
            return
        with publishing_guard(self):
            self.act(self.policy.set_goal(x, y))
            self.publish_state(self.follower.state)

    # -- planning -----------------------------------------------------------------------
    def act(self, action: Action) -> None:
        """Log the policy's lines; send the request it asks for; drop a request it no longer waits for."""
        for level, line in action.log:
            if level == 'warning':      # one call site per severity: rclpy refuses to mix them at one
                self.get_logger().warning(line)
            else:
                self.get_logger().info(line)
        if action.do is Do.ASK:
            self.request_plan(action)
        if self.pending is not None and self.pending[0] != self.policy.in_flight:
            self.plan_client.remove_pending_request(self.pending[1])       # superseded or timed out
            self.pending = None

    def request_plan(self, ask: Action) -> None:
        grid = self.follower.grid
        req = GetPlan.Request()
        req.start.header.frame_id = req.goal.header.frame_id = grid.frame_id
        x, y, yaw = self.pose
        req.start.pose.position.x, req.start.pose.position.y = float(x), float(y)
        if ask.with_heading:
            req.start.pose.orientation = yaw_to_quaternion(yaw)
        else:
            req.start.pose.orientation.w = 0.0           # all-zero: any first move
        req.goal.pose.position.x, req.goal.pose.position.y = grid.cell_center(self.follower.goal)
        req.goal.pose.orientation.w = 1.0
        req.tolerance = float(self.replan_params.goal_tolerance)
        if self.repeatable:
            # The map this request is planned against: a planner whose /map is older answers empty
            # (a doubt, asked again) instead of planning on a map steering has left behind.
            req.start.header.stamp = req.goal.header.stamp = seconds_to_stamp(self.map_stamp)
        if self.pending is not None:
            self.plan_client.remove_pending_request(self.pending[1])
        future = self.plan_client.call_async(req)
        self.pending = (ask.ticket, future)
        future.add_done_callback(lambda f, ticket=ask.ticket: self.on_plan(ticket, f))

    def on_plan(self, ticket: int, future) -> None:
        response = future.result()
        points = [(p.pose.position.x, p.pose.position.y) for p in response.plan.poses] if response else []
        now = self.control_at if self.repeatable and self.control_at is not None else time.monotonic()
        with publishing_guard(self):
            action = self.policy.answer(ticket, points, now)
            self.act(action)
            self.publish_state(self.follower.state)
            if self.repeatable and action.do is Do.WAIT and self.control_at is not None:
                # A doubted answer (the planner had no map yet, or an older one): ask again after
                # EMPTY_RETRY_S of wall time with the simulation held, at the same simulated time.
                self.retry_timer = self.create_timer(EMPTY_RETRY_S, self.ask_again,
                                                     clock=RosClock(clock_type=ClockType.STEADY_TIME))
            elif self.repeatable:
                self.answer_if_done()

    def ask_again(self) -> None:
        """Repeatable: the held control step asks again for the plan a WAIT put off (once per WAIT)."""
        self.destroy_timer(self.retry_timer)
        self.retry_timer = None
        with publishing_guard(self):
            for action in self.policy.ask_again(self.control_at):
                self.act(action)
            self.publish_state(self.follower.state)
            self.answer_if_done()

    # -- control ------------------------------------------------------------------------
    def on_control(self, now: Optional[float] = None) -> None:
        """One control period at ``now`` (s; the monotonic wall clock unless repeatable)."""
        with publishing_guard(self):
            if self.policy is None or self.pose is None:
                return
            now = time.monotonic() if now is None else now
            tick = self.policy.tick(now, self.pose, self.plan_client.service_is_ready())
            for action in tick.actions:
                self.act(action)
            self.publish_cmd(tick.command.forward, tick.command.turn)
            self.publish_state(self.follower.state)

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

        run_node then waits until every subscriber has acknowledged it
        (ros_common.flush_publishers): a writer destroyed at once may take its last
        samples with it.
        """
        for _ in range(3):
            self.publish_cmd(0.0, 0.0)


def main(args=None):
    run_node(Steering, args, 'steering')


if __name__ == '__main__':
    main()
