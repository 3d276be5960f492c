"""The `simulator` node: the iCub crawling in PyBullet on the board of /map (a thin layer over sim.world).

Subscribes to /map (the board: walls and obstacle boxes) and /joint_commands
(position targets); publishes /odom, /joint_states, /load/*, /clock (unless
``publish_clock`` is false), /collisions and /collision_count at ``state_rate``,
and the ground truth measured every physics step (``World.truth``: support, slip,
floor load, torque caps, clipping, stride, power; since the start of the run,
the settle excluded; and ``physics_real_time_factor``, the real-time factor of
pybullet.stepSimulation alone, the yardstick of the machine's speed at the
moment; and ``state_budget_ms``, this node's thread in ms per state by part:
physics, ground_truth, world_other, commands, publishing and the rest, from
sim.budget) on /diagnostics every ``diagnostics_period`` simulated seconds, one
DiagnosticStatus 'simulator: crawl ground truth' (WARN when the robot has fallen
or joint targets were clipped). ``rough_floor_m`` > 0 replaces the ground plane
with a heightfield of random bumps (``floor_seed``). The parameters are
:class:`aco_crawl.sim.params.SimulatorParams`.

Contacts: every new contact of a robot link with a wall or a box is one
geometry_msgs/PointStamped on /collisions (all of a state's, in order), and
/collision_count (latched) is their number since the start after each state
that had any, so the two always agree.

A box is never built inside the robot: an obstacle cell of a /map under the
robot's footprint (sim.footprint, the rule grid_publisher applies before it
publishes) waits, with a warning, until the robot has left it; the rest of that
/map is built at once.

Clocks and several robots: each simulator is a world of its own with its own
simulated time, which it publishes on /clock (an absolute name, where rclpy's
use_sim_time listens). Two simulators must never share one /clock (it would go
backwards and every sim-time timer would run at the sum of their rates): start
each robot's node set in its namespace and with its own clock, e.g. for every
node of robot r1 ``--ros-args -r __ns:=/r1 -r /clock:=/r1/clock``. The
simulator then publishes on /r1/clock through the same remap, and that set's
nodes, use_sim_time included, read their time from it. ``publish_clock:=false``
leaves /clock to another source.

Repeatable crossings: with ``lockstep_barriers`` (e.g. ``steering_ack,grid_ack``)
other nodes hold the simulation too, each with sensor_msgs/TimeReference answers
on its topic (msgs.barrier): the state whose time reaches a node's ``time_ref``
is not stepped from until that node answers it (sim.pacer). Steering answers its
control times once it has published their /cmd_vel (and not while a plan is in
flight), grid_publisher a scenario event's time once it has published its /map.
The simulator subscribes to the barrier topics after every other topic: a /map
published before grid_publisher's answer is taken first (the nodes spin in
rclpy's EventsExecutor, which takes messages in their order of arrival, and DDS
on loopback brings one node's messages to another in the order it sent them).
Every new contact is published before the state's /odom, so a node that judges
each /odom has had the contacts of its state.

Requests on /push and /teleport, and their default messages:
- /push (geometry_msgs/WrenchStamped, map frame; '' counts as map): the force
  acts on the trunk for ``push_duration`` s. A zero force (the default message)
  is ignored with a warning, as is a torque (only the force is applied).
- /teleport (geometry_msgs/PoseStamped, map frame; '' counts as map): the robot
  is moved rigidly there. An orientation left at the default (the identity
  quaternion, or all zeros) keeps the heading; to ask for heading 0 explicitly
  send (x, y, z, w) = (0, 0, 0, -1) (msgs.conversions.requested_heading).

In lockstep a joint command is kept until the step it answers: the step from
each state (``pipeline``: from the next state) takes the newest command stamped at
or before that state, and a command stamped before it is stale and ignored (the
initial state goes out twice: a late answer to its first copy must not overwrite
the answer to the next state).

Refused with one line, the node staying up: joint commands that are empty, name
unknown joints or hold non-finite positions (never integrated; a warning on the
first, then one per WARN_EVERY of each kind), a /map of more than
``max_map_cells`` cells, a malformed /map, /push or /teleport. At start (exit 2):
a parameter out of its range or in conflict with another, a ``record_gif`` whose
folder does not exist, ``gui`` without a display. The pacing timer runs on
steady time, so ``use_sim_time:=true`` works: the node makes the simulated time.
Parameters that are neither read-only nor applied at run time (``LIVE``) are
refused by ``ros2 param set`` with the reason.
"""
import math
import os
import sys
import time
from dataclasses import replace
from typing import Optional

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import UInt32

from aco_crawl.locomotion import icub
from aco_crawl.locomotion.joint_commands import command_problem
from aco_crawl.msgs.barrier import barrier_times
from aco_crawl.msgs.conversions import msg_to_grid, requested_heading, seconds_to_stamp, stamp_seconds
from aco_crawl.msgs.diagnostics import ground_truth_array
from aco_crawl.msgs.sim_state import StateMessages, collision_count, collision_points
from aco_crawl.ros_common import ConfigError, declare_fields, parameter_fields, publishing_guard, run_node, \
    stop_requested
from aco_crawl.sim.budget import StateBudget
from aco_crawl.sim.params import SimulatorParams
from aco_crawl.sim.pacer import Decision, Pacer
from aco_crawl.topics import (CLOCK, COLLISION_COUNT, COLLISIONS, DIAGNOSTICS, JOINT_COMMANDS, JOINT_STATES, MAP,
                              ODOM, PUSH, QOS, TELEPORT, load_topic, publisher_qos)

__all__ = ['Simulator', 'command_problem', 'main']

#: The largest push accepted on /push (N): about twice the robot's weight.
MAX_PUSH_N = 700.0

#: Warnings about refused joint commands: the first of each kind, then one per this many.
WARN_EVERY = 200
#: Cells from which building a /map's world is logged before it starts (a tile and a box per cell:
#: 200x200 cells of obstacles, max_map_cells' default, took 12 s).
BIG_BUILD_CELLS = 10000
#: Parameters that ``ros2 param set`` changes while the node runs (the others are read at start-up).
LIVE = ('lockstep_timeout', 'push_duration', 'lethal_threshold', 'max_map_cells')
#: Contacts named in the log line of a state with several new ones.
NAMED_CONTACTS = 3


class Simulator(Node):
    """The PyBullet world of the crawling iCub behind ROS topics: messages translated to and from a sim.world.World."""

    def __init__(self):
        super().__init__('simulator')
        built_in = set(self.get_parameters_by_prefix(''))     # use_sim_time, ...: rclpy's own
        params = SimulatorParams(**declare_fields(self, SimulatorParams))
        try:
            params.validate()
        except ValueError as error:
            raise ConfigError(str(error)) from None
        if params.gui and not (os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')):
            raise ConfigError('gui needs a display (DISPLAY is not set); run headless with gui:=false')
        self.params = params
        self.start = (params.start_x, params.start_y, params.start_heading)
        from aco_crawl.sim.world import World
        try:
            self.world = World(gui=params.gui, **params.world_kwargs())
        except Exception as error:   # pybullet.error or a missing model: one line, exit 2
            raise ConfigError(f'cannot build the world: {error}') from error
        self._load_default_board()
        self.world.reset_robot(*self.start)
        self.world.settle(0.5)
        self.sim_offset = self.world.sim_time      # /clock starts at 0 after the settle
        self.frames = []
        self._next_frame = 0.0
        self.messages = StateMessages(icub.JOINTS, icub.LOAD_LINKS)
        self.budget = StateBudget()       # where this thread's time goes, per state (on /diagnostics)

        self.pub_odom = self.create_publisher(Odometry, ODOM, publisher_qos(ODOM))
        self.pub_joints = self.create_publisher(JointState, JOINT_STATES, publisher_qos(JOINT_STATES))
        self.pub_clock = self.create_publisher(Clock, CLOCK, publisher_qos(CLOCK)) if params.publish_clock else None
        self.pub_loads = {name: self.create_publisher(WrenchStamped, load_topic(name), publisher_qos(load_topic(name)))
                          for name in icub.LOAD_LINKS}
        self.pub_collision = self.create_publisher(PointStamped, COLLISIONS, publisher_qos(COLLISIONS))
        self.pub_collision_count = self.create_publisher(UInt32, COLLISION_COUNT, publisher_qos(COLLISION_COUNT))
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS, publisher_qos(DIAGNOSTICS))
        reporting = self.world.truth is not None and params.diagnostics_period > 0.0
        self._next_report = params.diagnostics_period if reporting else math.inf
        self.create_subscription(JointState, JOINT_COMMANDS, self.on_command, QOS[JOINT_COMMANDS])
        self.create_subscription(OccupancyGrid, MAP, self.on_map, QOS[MAP])
        self.create_subscription(WrenchStamped, PUSH, self.on_push, QOS[PUSH])
        self.create_subscription(PoseStamped, TELEPORT, self.on_teleport, QOS[TELEPORT])
        self.push = None                  # a sim.terrain.Push on the trunk, while one acts
        self.commands = []                # lockstep: (stamp s, positions, names) not yet stepped with
        self._refused = {}
        self.pub_collision_count.publish(collision_count(self.world.collision_count))
        self.publish_state()
        self.pacer = Pacer(time.monotonic(), lockstep=params.lockstep, lockstep_timeout=params.lockstep_timeout,
                           real_time_factor=params.real_time_factor,
                           wait_for_subscribers=params.wait_for_subscribers, barriers=params.barrier_topics,
                           resend_after_start=not params.barrier_topics, pipeline=params.pipeline)
        for topic in params.barrier_topics:       # last: a node's /map and /cmd_vel come before its answer
            self.create_subscription(TimeReference, topic, lambda msg, topic=topic: self.on_barrier(topic, msg),
                                     QOS.get(topic, QOS[ODOM]))
        # Lockstep at full speed steps from on_command (no polling); the timer only re-sends the
        # state nobody answered. Otherwise the timer paces the simulation.
        if params.real_time_factor == 0.0:
            period = 0.02 if params.lockstep else 0.0005
        else:
            period = min(0.01, params.steps_per_state * params.time_step / params.real_time_factor / 2)
        # The pacer runs on wall (steady) time: this node makes the simulated time, so a timer on the
        # node's clock under use_sim_time would wait for a /clock that only it publishes.
        self.create_timer(period, self.tick, clock=RosClock(clock_type=ClockType.STEADY_TIME))
        #: This node's parameters read once at start-up: a change would be silently ignored, so it is refused.
        self.fixed = {name for name, _ in parameter_fields(SimulatorParams)} - set(LIVE) - built_in
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.get_logger().info(f'simulating the iCub ({self.world.mass:.1f} kg) on {params.floor}, '
                               f'step {params.time_step:.5f} s, '
                               f'real-time factor {params.real_time_factor or "max"}, lockstep {params.lockstep}'
                               + (f' with {params.lockstep_barriers}' if params.barrier_topics else '') + ', '
                               'ground truth '
                               + (f'on /diagnostics every {params.diagnostics_period:g} s' if reporting else 'off')
                               + ('' if params.publish_clock else ', /clock not published'))

    @property
    def sim_time(self) -> float:
        return self.world.sim_time - self.sim_offset

    def _load_default_board(self) -> None:
        board = self.params.default_board
        if board in ('', 'none'):
            return
        from aco_crawl.paths import board_path
        from aco_crawl.planning.grid import MapError, load_map
        path = board_path(board)
        if not path.is_file():
            self.get_logger().info(f'no board {board!r} in config/boards: an empty floor until /map')
            return
        try:
            grid = load_map(path)
        except MapError as error:
            raise ConfigError(str(error)) from error
        self.world.set_map(grid)
        if self.params.start_at_map_start and grid.start is not None:
            x, y = grid.cell_center(grid.start)
            self.start = (x, y, self.start[2])

    def on_set_parameters(self, parameters) -> SetParametersResult:
        """Apply the LIVE parameters (checked against the others); refuse those read at start-up only."""
        changes = {}
        for parameter in parameters:
            if parameter.name in self.fixed:
                hint = ': move the robot on /teleport' if parameter.name.startswith('start_') else ''
                return SetParametersResult(successful=False, reason=f'{parameter.name} is read at start-up '
                                           f'only: restart the simulator to change it{hint}')
            if parameter.name in LIVE:
                changes[parameter.name] = parameter.value
        if changes:
            try:
                params = replace(self.params, **changes)
                params.validate()
            except (TypeError, ValueError) as error:
                return SetParametersResult(successful=False, reason=str(error))
            self.params = params
            self.pacer.lockstep_timeout = params.lockstep_timeout
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------- callbacks
    def on_map(self, msg: OccupancyGrid) -> None:
        from aco_crawl.planning.grid import MapError
        cells = msg.info.width * msg.info.height
        if cells > self.params.max_map_cells:
            self.get_logger().error(f'ignoring /map: {msg.info.width}x{msg.info.height} = {cells} cells, more '
                                    f'than max_map_cells {self.params.max_map_cells}')
            return
        try:
            grid = msg_to_grid(msg, lethal_threshold=self.params.lethal_threshold)
        except MapError as error:
            self.get_logger().error(f'ignoring /map: {error}')
            return
        if cells > BIG_BUILD_CELLS:
            self.get_logger().info(f'building the world of /map: {grid.width}x{grid.height} cells, '
                                   f'{int(grid.occupied.sum())} obstacle boxes (SIGINT/SIGTERM end the build)')
        from aco_crawl.sim.world import BuildCancelled
        try:
            deferred = self.world.set_map(grid, cancelled=stop_requested, spare_robot=True)
        except BuildCancelled:              # SIGINT/SIGTERM: the node is stopping
            return
        for cell in deferred:
            self.get_logger().warning(f'/map: cell {list(cell)} is under the robot: its box is built once the '
                                      'robot has left it')
        self.get_logger().info(f'/map: {grid.width}x{grid.height} cells of {grid.resolution:g} m, '
                               f'{len(self.world.boxes)} boxes')

    def on_push(self, msg: WrenchStamped) -> None:
        """Push the trunk with ``wrench.force`` (N, map frame) for ``push_duration`` simulated s."""
        from aco_crawl.sim.terrain import Push
        f, torque = msg.wrench.force, msg.wrench.torque
        force = (f.x, f.y, f.z)
        if msg.header.frame_id not in ('', 'map'):
            self.get_logger().warning(f'ignoring a push in frame {msg.header.frame_id!r}: pushes are in the map frame')
            return
        if not all(math.isfinite(v) for v in force) or math.hypot(*force) > MAX_PUSH_N:
            self.get_logger().warning(f'ignoring a push that is not finite or over {MAX_PUSH_N:g} N')
            return
        if force == (0.0, 0.0, 0.0):
            self.get_logger().warning('ignoring a push of zero force (wrench.force is unset)')
            return
        if (torque.x, torque.y, torque.z) != (0.0, 0.0, 0.0):
            self.get_logger().warning('a push acts by its force only: its torque is ignored')
        duration = self.params.push_duration
        self.push = Push(self.world.client, self.world.robot, force, self.world.sim_time, duration)
        self.get_logger().info(f'push of ({f.x:.3g}, {f.y:.3g}, {f.z:.3g}) N for {duration:g} s')

    def on_teleport(self, msg: PoseStamped) -> None:
        """Move the robot rigidly to the pose (map frame), posture kept: a kidnapped-robot test.

        An orientation left at the ROS default keeps the heading; (0, 0, 0, -1)
        asks for heading 0 (msgs.conversions.requested_heading). A push that
        shoves the crawling robot off its route rolls it over first (the support
        is 0.37 m wide under a trunk 0.3 m up: 60-80 N for 1 s move it < 5 cm, 120
        N for 1 s or 60 N for 3 s roll it), so a displacement off the route is
        made here, kinematically.
        """
        where = msg.pose.position
        if msg.header.frame_id not in ('', 'map'):
            self.get_logger().warning(f'ignoring a teleport in frame {msg.header.frame_id!r}: poses are in the map '
                                      'frame')
            return
        try:
            yaw = requested_heading(msg.pose.orientation)
        except ValueError:
            self.get_logger().warning('ignoring a teleport whose orientation is not finite')
            return
        try:
            self.world.place_trunk(where.x, where.y, yaw)
        except ValueError as error:
            self.get_logger().warning(f'ignoring a teleport to ({where.x:.3g}, {where.y:.3g}): {error}')
            return
        heading = math.degrees(self.world.trunk().heading)
        self.get_logger().info(f'teleported to ({where.x:.3g}, {where.y:.3g}), heading {heading:.1f} deg')

    def on_command(self, msg: JointState) -> None:
        entered = time.thread_time() if self.budget.timing else None
        problem = ('empty', 'no joints named') if not msg.name else command_problem(msg.name, msg.position)
        if problem is not None:
            kind, reason = problem
            count = self._refused[kind] = self._refused.get(kind, 0) + 1
            if count % WARN_EVERY == 1:
                self.get_logger().warning(f'ignoring a joint command: {reason} ({count} such so far)')
            return
        stamp = stamp_seconds(msg.header.stamp)
        if not self.params.lockstep:
            self.apply_command(msg.position, msg.name)
            self._spent('commands', entered)
            return
        if stamp <= self.pacer.newest:
            return          # an answer to an older state (the initial state is sent twice) is stale
        self.commands.append((stamp, msg.position, msg.name))
        answered = self.pacer.answer(stamp, self.sim_time)
        self._spent('commands', entered)
        if answered:
            self.tick()

    def apply_command(self, positions, names) -> None:
        try:
            self.world.set_targets(positions, names)
        except ValueError as error:
            self.get_logger().warning(f'ignoring a joint command: {error}')

    def take_commands(self) -> None:
        """Lockstep: set the targets of the newest command the coming step answers; later ones wait."""
        until = self.pacer.command_until() + Pacer.EPS
        due = [command for command in self.commands if command[0] <= until]
        if due:
            self.commands = self.commands[len(due):]
            _, positions, names = due[-1]
            self.apply_command(positions, names)

    def on_barrier(self, topic: str, msg: TimeReference) -> None:
        """Take a barrier node's answer to a state: step at once if it was the last one holding it."""
        _, until = barrier_times(msg)
        if self.pacer.barrier(topic, until, self.sim_time):
            self.tick()

    def tick(self) -> None:
        started = self.pacer.started
        decision = self.pacer.decide(time.monotonic(), self.sim_time,
                                     0 if started else self.pub_odom.get_subscription_count())
        if decision in (Decision.RESEND, Decision.START):
            self.publish_state()
        if decision not in (Decision.STEP, Decision.STEP_UNANSWERED):
            return
        if decision is Decision.STEP_UNANSWERED:
            self.get_logger().warning('lockstep: no joint command in time, stepping on', once=True)
        self.budget.begin_state(self.world)
        if self.params.lockstep:
            entered = time.thread_time() if self.budget.timing else None
            self.take_commands()
            self._spent('commands', entered)
        for _ in range(self.params.steps_per_state):
            if self.push is not None and not self.push.apply(self.world.sim_time):
                self.push = None                 # its window (from its arrival) has passed
            self.world.step()
        with publishing_guard(self):    # SIGINT/SIGTERM may shut the context down mid-tick
            self.build_deferred()
            entered = time.thread_time() if self.budget.timing else None
            self.publish_state()
            self.publish_diagnostics()
            self._spent('publishing', entered)
            self.record_frame()
        if self.pacer.pipeline and self.pacer.answered:
            self.tick()     # the answer this step needs came with the last one's (only at the start)

    def _spent(self, part: str, entered: Optional[float]) -> None:
        """Add the thread's CPU time since ``entered`` to the state budget's ``part`` (None: not a timed state)."""
        if entered is not None:
            self.budget.add(part, time.thread_time() - entered)

    def build_deferred(self) -> None:
        """Build the boxes a /map put under the robot, once it has left their cells."""
        if not self.world.deferral.pending:
            return
        for cell in self.world.build_deferred():
            self.get_logger().info(f'cell {list(cell)}: the robot has left it, its box is built')

    # ------------------------------------------------------------- outputs
    def publish_state(self) -> None:
        """Publish the state: its new contacts, the gait's inputs (it answers once it has them all), /clock last."""
        stamp = seconds_to_stamp(self.sim_time)
        self.publish_collisions(stamp)
        m = self.messages
        m.fill(stamp, self.world.trunk(), self.world.joint_states(), self.world.loads)
        for name, pub in self.pub_loads.items():
            pub.publish(m.loads[name].data)
        self.pub_odom.publish(m.odom.data)
        self.pub_joints.publish(m.joints.data)
        if self.pub_clock is not None:
            self.pub_clock.publish(m.clock.data)

    def publish_collisions(self, stamp) -> None:
        """Publish every new contact on /collisions, then /collision_count, and log them in one line."""
        hits = self.world.take_collisions()
        if not hits:
            return
        for point in collision_points(stamp, (hit.point for hit in hits)):
            self.pub_collision.publish(point)
        self.pub_collision_count.publish(collision_count(self.world.collision_count))
        if len(hits) == 1:
            self.get_logger().info(f'collision {hits[0].count}: {hits[0].link} with the {hits[0].obstacle}')
        else:
            named = ', '.join(f'{hit.link} with the {hit.obstacle}' for hit in hits[:NAMED_CONTACTS])
            more = f' and {len(hits) - NAMED_CONTACTS} more' if len(hits) > NAMED_CONTACTS else ''
            self.get_logger().info(f'collisions {hits[0].count}-{hits[-1].count}: {named}{more}')

    def publish_diagnostics(self) -> None:
        """Publish the ground truth since the start on /diagnostics when a report is due (simulated time)."""
        now = self.sim_time
        if now + 1e-9 < self._next_report:
            return
        while self._next_report <= now + 1e-9:
            self._next_report += self.params.diagnostics_period
        summary = {**self.world.truth.summary(),
                   'physics_real_time_factor': round(self.world.physics_real_time_factor, 3),
                   'state_budget_ms': self.budget.summary(self.world)}
        msg = ground_truth_array(summary, self.world.fallen(), seconds_to_stamp(now))
        self.pub_diagnostics.publish(msg)

    def record_frame(self) -> None:
        params = self.params
        if not params.record_gif or self.sim_time < self._next_frame:
            return
        self._next_frame += 1.0 / params.record_fps
        from aco_crawl.sim.world import gif_frame
        render = self.world.render_board if params.record_view == 'board' else self.world.render
        self.frames.append(gif_frame(render(params.record_width, params.record_height)))  # 1 byte a pixel

    def destroy_node(self) -> None:
        params = getattr(self, 'params', None)
        if params is not None and params.record_gif and getattr(self, 'frames', None):
            from aco_crawl.sim.world import save_gif
            save_gif(self.frames, params.record_gif, fps=params.record_fps * params.record_speed)
            message = f'wrote {len(self.frames)} frames to {params.record_gif}'
            if self.context.ok():
                self.get_logger().info(message)
            else:                           # stopping on a signal: /rosout is gone
                print(f'[simulator] {message}', file=sys.stderr)
            self.frames = []
        if getattr(self, 'world', None) is not None:
            self.world.close()
        super().destroy_node()


def main(args=None) -> None:
    # Building a world is long C-bound work in the constructor: SIGTERM interrupts it as SIGINT does,
    # instead of waiting for it to end. A build in on_map ends early on a stop request (stop_requested).
    run_node(Simulator, args, 'simulator', interrupt_on_sigterm=True)


if __name__ == '__main__':
    main()
