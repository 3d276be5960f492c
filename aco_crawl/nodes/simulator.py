"""The `simulator` node: the iCub crawling in PyBullet on the board of /map (a thin layer over sim.world)."""
import math
import os
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt32

from aco_crawl.locomotion import icub
from aco_crawl.locomotion.joint_commands import command_problem
from aco_crawl.msgs.conversions import msg_to_grid, seconds_to_stamp, stamp_seconds
from aco_crawl.msgs.diagnostics import ground_truth_array
from aco_crawl.planning.grid import LETHAL_THRESHOLD
from aco_crawl.ros_common import ConfigError, declare, publishing_guard, run_node, stop_requested
from aco_crawl.sim.pacer import Decision, Pacer
from aco_crawl.topics import (CLOCK, COLLISION_COUNT, COLLISIONS, DIAGNOSTICS, JOINT_COMMANDS, JOINT_STATES, MAP,
                              ODOM, PUSH, QOS, TELEPORT, load_topic)

#: The largest push accepted on /push (N): about twice the robot's weight.
MAX_PUSH_N = 700.0

#: Warnings about refused joint commands: the first of each kind, then one per this many.
WARN_EVERY = 200
#: Cells from which building a /map's world is logged before it starts (a tile and a box per cell:
#: 200x200 cells of obstacles, max_map_cells' default, took 12 s).
BIG_BUILD_CELLS = 10000


class Simulator(Node):
    """The PyBullet world of the crawling iCub behind ROS topics.

    Subscribes to /map (the board: walls and obstacle boxes) and /joint_commands
    (position targets); publishes /odom, /joint_states, /load/*, /clock,
    /collisions and /collision_count at ``state_rate``, and the ground truth
    measured every physics step (``World.truth``: support, slip, floor load,
    torque caps, clipping, stride, power; since the start of the run, the settle
    excluded; and ``physics_real_time_factor``, the real-time factor of
    pybullet.stepSimulation alone, the yardstick of the machine's speed at the moment)
    on /diagnostics every ``diagnostics_period`` simulated seconds, one
    DiagnosticStatus 'simulator: crawl ground truth' (WARN when the robot has
    fallen or joint targets were clipped). ``rough_floor_m`` > 0 replaces the
    ground plane with a heightfield of random bumps (``floor_seed``).

    Refused with one line, the node staying up: joint commands with unknown names
    or non-finite positions (never integrated; a warning on the first, then one per
    WARN_EVERY of each kind) and a /map of more than ``max_map_cells`` cells. At start
    (exit 2): a ``record_gif`` whose folder does not exist. The pacing timer runs
    on steady time, so ``use_sim_time:=true`` works: the node publishes /clock itself.
    """

    def __init__(self):
        super().__init__('simulator')
        d = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        self.time_step = d('time_step', 1.0 / 240.0, 'physics step (s)', lo=1e-4, hi=0.02, read_only=True)
        self.state_rate = d('state_rate', 40.0, 'rate of /joint_states, /odom, loads and /clock (Hz of '
                            'simulated time); the gait answers each /joint_states', lo=1.0, hi=1000.0,
                            read_only=True)
        self.rtf = d('real_time_factor', 1.0, 'simulated s per wall s; 0 = as fast as possible', lo=0.0, hi=100.0)
        self.lockstep = d('lockstep', False, 'wait for the joint command answering each state before '
                          'stepping on (deterministic runs)', read_only=True)
        self.lockstep_timeout = d('lockstep_timeout', 2.0, 'in lockstep, step on anyway after this many '
                                  'wall seconds without a command (0 = wait for ever)', lo=0.0, hi=3600.0)
        self.wait_for_subscribers = d('wait_for_subscribers', 0, 'hold the first step until /odom has this '
                                      'many subscribers (the gait, a recorder, a monitor: nobody misses '
                                      'the start)', lo=0, hi=100)
        gui = d('gui', False, "open PyBullet's viewer", read_only=True)
        self.start = (d('start_x', 0.0, 'start position x (m, map frame)', lo=-1000.0, hi=1000.0),
                      d('start_y', 0.0, 'start position y (m, map frame)', lo=-1000.0, hi=1000.0),
                      d('start_heading', 0.0, 'start heading (rad, map frame)', lo=-7.0, hi=7.0))
        self.start_cell = d('start_at_map_start', True, "when the default board has a start cell S, "
                            "start there (overrides start_x/start_y)", read_only=True)
        self.board = d('default_board', 'board8', 'board of config/boards used until /map arrives '
                       "('none' = an empty floor)", read_only=True)
        self.lethal = d('lethal_threshold', LETHAL_THRESHOLD, 'OccupancyGrid value from which a cell holds a box',
                        lo=1, hi=100)
        self.gif_path = d('record_gif', '', 'write the run to this GIF when the node stops (\'\' = no; its '
                          'folder must exist)', read_only=True)
        if self.gif_path and not os.access(Path(self.gif_path).resolve().parent, os.W_OK):
            raise ConfigError(f'record_gif: folder {str(Path(self.gif_path).resolve().parent)!r} does not exist '
                              'or is not writable')
        self.max_map_cells = d('max_map_cells', 40000, 'largest /map (width x height cells) the world is built '
                               'for; a larger one is refused (building takes minutes and gigabytes)', lo=1,
                               hi=10**8)
        self.gif_fps = d('record_fps', 8.0, 'frames per simulated second in the GIF', lo=0.5, hi=30.0,
                         read_only=True)
        self.gif_size = (d('record_width', 320, 'GIF width (px)', lo=64, hi=1920, read_only=True),
                         d('record_height', 240, 'GIF height (px)', lo=48, hi=1080, read_only=True))
        self.gif_speed = d('record_speed', 1.0, 'playback speed of the GIF (1 = real time; 5 plays a 100 s run '
                           'in 20 s)', lo=0.1, hi=100.0, read_only=True)
        self.gif_view = d('record_view', 'follow', "GIF camera: 'follow' (beside the robot) or 'board' (the whole "
                          'board from above)', read_only=True)
        if self.gif_view not in ('follow', 'board'):
            raise ConfigError(f"record_view must be 'follow' or 'board', not {self.gif_view!r}")
        world_args = dict(
            friction=d('friction', 0.8, 'lateral friction of the robot and the floor', lo=0.05, hi=3.0,
                       read_only=True),
            load_filter_tau=d('load_filter_tau', 0.03, 'time constant of the load sensors\' low-pass '
                              'filter (s)', lo=0.0, hi=1.0, read_only=True),
            load_spike_cap=d('load_spike_cap', 400.0, 'raw contact force clipped to this before '
                             'filtering (N): single-step spikes exceed 1 kN', lo=1.0, hi=1e5, read_only=True),
            position_gain=d('position_gain', 0.1, 'position-control gain of the joint motors at a 1/240 s step '
                            '(rescaled to time_step)',
                            lo=0.01, hi=1.0, read_only=True),
            rough_floor_m=d('rough_floor_m', 0.0, 'bump height of a rough heightfield floor (m); 0 = flat',
                            lo=0.0, hi=0.1, read_only=True),
            floor_seed=d('floor_seed', 0, 'random seed of the rough floor\'s bumps', lo=0, hi=2**31 - 1,
                         read_only=True),
            ground_truth=d('ground_truth', True, 'measure the ground truth every physics step (support, '
                           'slip, floor load, torque caps, clipping, power) for /diagnostics', read_only=True))
        self.push_duration = d('push_duration', 0.2, 'simulated s a force received on /push acts on the trunk',
                               lo=0.001, hi=10.0)
        self.diagnostics_period = d('diagnostics_period', 1.0, 'publish the ground truth on /diagnostics every '
                                    'this many simulated seconds (0 = never)', lo=0.0, hi=3600.0,
                                    read_only=True)
        self.floor = (f'a rough floor (bumps ±{world_args["rough_floor_m"]:g} m, seed {world_args["floor_seed"]})'
                      if world_args['rough_floor_m'] > 0.0 else 'a flat floor')
        self.steps_per_state = max(1, int(round(1.0 / (self.state_rate * self.time_step))))
        from aco_crawl.sim.world import World
        if gui and not (os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')):
            raise ConfigError('gui needs a display (DISPLAY is not set); run headless with gui:=false')
        try:
            self.world = World(time_step=self.time_step, gui=gui, **world_args)
        except Exception as error:   # pybullet.error or a missing model: one line, exit 2
            raise ConfigError(f'cannot build the world: {error}') from error
        self._load_default_board()
        self.world.reset_robot(*self.start)
        self.world.settle(0.5)
        self.sim_offset = self.world.sim_time      # /clock starts at 0 after the settle
        self.frames = []
        self._next_frame = 0.0

        self.pub_odom = self.create_publisher(Odometry, ODOM, QOS[ODOM])
        self.pub_joints = self.create_publisher(JointState, JOINT_STATES, QOS[JOINT_STATES])
        self.pub_clock = self.create_publisher(Clock, CLOCK, QOS[CLOCK])
        self.pub_loads = {name: self.create_publisher(WrenchStamped, load_topic(name), QOS[load_topic(name)])
                          for name in icub.LOAD_LINKS}
        self.pub_collision = self.create_publisher(PointStamped, COLLISIONS, QOS[COLLISIONS])
        self.pub_collision_count = self.create_publisher(UInt32, COLLISION_COUNT, QOS[COLLISION_COUNT])
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS, QOS[DIAGNOSTICS])
        reporting = self.world.truth is not None and self.diagnostics_period > 0.0
        self._next_report = self.diagnostics_period if reporting else math.inf
        self.create_subscription(JointState, JOINT_COMMANDS, self.on_command, QOS[JOINT_COMMANDS])
        self.create_subscription(OccupancyGrid, MAP, self.on_map, QOS[MAP])
        self.create_subscription(WrenchStamped, PUSH, self.on_push, QOS[PUSH])
        self.create_subscription(PoseStamped, TELEPORT, self.on_teleport, QOS[TELEPORT])
        self.push = None                  # a sim.terrain.Push on the trunk, while one acts
        self._collisions_seen = 0
        self.publish_state()
        self.pacer = Pacer(time.monotonic(), lockstep=self.lockstep, lockstep_timeout=self.lockstep_timeout,
                           real_time_factor=self.rtf, wait_for_subscribers=self.wait_for_subscribers)
        self.pub_collision_count.publish(UInt32(data=0))
        # Lockstep at full speed steps from on_command (no polling); the timer only re-sends the
        # state nobody answered. Otherwise the timer paces the simulation.
        if self.rtf == 0.0:
            period = 0.02 if self.lockstep else 0.0005
        else:
            period = min(0.01, self.steps_per_state * self.time_step / self.rtf / 2)
        # The pacer runs on wall (steady) time: this node makes the simulated time, so a timer on the
        # node's clock under use_sim_time would wait for a /clock that only it publishes.
        self.create_timer(period, self.tick, clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self._refused = {}
        self.get_logger().info(f'simulating the iCub ({self.world.mass:.1f} kg) on {self.floor}, '
                               f'step {self.time_step:.5f} s, '
                               f'real-time factor {self.rtf or "max"}, lockstep {self.lockstep}, ground truth '
                               + (f'on /diagnostics every {self.diagnostics_period:g} s' if reporting else 'off'))

    @property
    def sim_time(self) -> float:
        return self.world.sim_time - self.sim_offset

    def _load_default_board(self) -> None:
        if self.board in ('', 'none'):
            return
        from aco_crawl.paths import board_path
        from aco_crawl.planning.grid import MapError, load_map
        path = board_path(self.board)
        if not path.is_file():
            self.get_logger().info(f'no board {self.board!r} in config/boards: an empty floor until /map')
            return
        try:
            grid = load_map(path)
        except MapError as error:
            raise ConfigError(str(error)) from error
        self.world.set_map(grid)
        if self.start_cell and grid.start is not None:
            x, y = grid.cell_center(grid.start)
            self.start = (x, y, self.start[2])

    # ----------------------------------------------------------- callbacks
    def on_map(self, msg: OccupancyGrid) -> None:
        from aco_crawl.planning.grid import MapError
        cells = msg.info.width * msg.info.height
        if cells > self.max_map_cells:
            self.get_logger().error(f'ignoring /map: {msg.info.width}x{msg.info.height} = {cells} cells, more '
                                    f'than max_map_cells {self.max_map_cells}')
            return
        try:
            grid = msg_to_grid(msg, lethal_threshold=self.lethal)
        except MapError as error:
            self.get_logger().error(f'ignoring /map: {error}')
            return
        if cells > BIG_BUILD_CELLS:
            self.get_logger().info(f'building the world of /map: {grid.width}x{grid.height} cells, '
                                   f'{int(grid.occupied.sum())} obstacle boxes (SIGINT/SIGTERM end the build)')
        from aco_crawl.sim.world import BuildCancelled
        try:
            self.world.set_map(grid, cancelled=stop_requested)
        except BuildCancelled:              # SIGINT/SIGTERM: the node is stopping
            return
        self.get_logger().info(f'/map: {grid.width}x{grid.height} cells of {grid.resolution:g} m, '
                               f'{len(self.world.boxes)} boxes')

    def on_push(self, msg: WrenchStamped) -> None:
        """Push the trunk with ``wrench.force`` (N, map frame) for ``push_duration`` simulated s."""
        from aco_crawl.sim.terrain import Push
        f = msg.wrench.force
        force = (f.x, f.y, f.z)
        if msg.header.frame_id not in ('', 'map'):
            self.get_logger().warning(f'ignoring a push in frame {msg.header.frame_id!r}: pushes are in the map frame')
            return
        if not all(math.isfinite(v) for v in force) or math.hypot(*force) > MAX_PUSH_N:
            self.get_logger().warning(f'ignoring a push that is not finite or over {MAX_PUSH_N:g} N')
            return
        self.push = Push(self.world.client, self.world.robot, force, self.world.sim_time, self.push_duration)
        self.get_logger().info(f'push of ({f.x:.3g}, {f.y:.3g}, {f.z:.3g}) N for {self.push_duration:g} s')

    def on_teleport(self, msg: PoseStamped) -> None:
        """Move the robot rigidly to the pose (map frame), posture kept: a kidnapped-robot test.

        A push that shoves the crawling robot off its route rolls it over first (the
        support is 0.37 m wide under a trunk 0.3 m up: 60-80 N for 1 s move it < 5 cm,
        120 N for 1 s or 60 N for 3 s roll it), so a displacement off the route is made
        here, kinematically.
        """
        from aco_crawl.msgs.conversions import quaternion_to_yaw
        where, q = msg.pose.position, msg.pose.orientation
        if msg.header.frame_id not in ('', 'map'):
            self.get_logger().warning(f'ignoring a teleport in frame {msg.header.frame_id!r}: poses are in the map '
                                      'frame')
            return
        unset = (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 0.0)          # no orientation: keep the heading
        yaw = None if unset else quaternion_to_yaw(q)
        if not unset and yaw is None:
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
        problem = command_problem(msg.name, msg.position)
        if problem is not None:
            kind, reason = problem
            count = self._refused[kind] = self._refused.get(kind, 0) + 1
            if count % WARN_EVERY == 1:
                self.get_logger().warning(f'ignoring a joint command: {reason} ({count} such so far)')
            return
        try:
            self.world.set_targets(msg.position, msg.name)
        except ValueError as error:
            self.get_logger().warning(f'ignoring a joint command: {error}')
            return
        if self.pacer.answer(stamp_seconds(msg.header.stamp), self.sim_time):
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
        for _ in range(self.steps_per_state):
            if self.push is not None and not self.push.apply(self.world.sim_time):
                self.push = None                 # its window (from its arrival) has passed
            self.world.step()
        with publishing_guard(self):    # SIGINT/SIGTERM may shut the context down mid-tick
            self.publish_state()
            self.publish_diagnostics()
            self.record_frame()

    # ------------------------------------------------------------- outputs
    def publish_state(self) -> None:
        """Publish the state: the gait's inputs first (it answers once it has them all), /clock last."""
        stamp = seconds_to_stamp(self.sim_time)
        for name, force in self.world.loads.items():
            msg = WrenchStamped()
            msg.header.stamp = stamp
            msg.header.frame_id = icub.LOAD_LINKS[name]
            msg.wrench.force.z = float(force)
            self.pub_loads[name].publish(msg)
        trunk = self.world.trunk()
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = 'map'
        odom.child_frame_id = 'base_link'
        pose = odom.pose.pose
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in trunk.position)
        q = pose.orientation
        q.x, q.y, q.z, q.w = (float(v) for v in trunk.orientation)
        # Twist in the child frame (base_link), as nav_msgs/Odometry specifies.
        rot = trunk.rotation
        lin, ang = rot.T @ trunk.linear, rot.T @ trunk.angular
        t = odom.twist.twist
        t.linear.x, t.linear.y, t.linear.z = (float(v) for v in lin)
        t.angular.x, t.angular.y, t.angular.z = (float(v) for v in ang)
        self.pub_odom.publish(odom)
        pos, vel, eff = self.world.joint_states()
        js = JointState()
        js.header.stamp = stamp
        js.name = list(icub.JOINTS)
        js.position, js.velocity, js.effort = pos.tolist(), vel.tolist(), eff.tolist()
        self.pub_joints.publish(js)
        self.pub_clock.publish(Clock(clock=stamp))
        if self.world.collision_count != self._collisions_seen:
            self._collisions_seen = self.world.collision_count
            hit = self.world.last_collision
            point = PointStamped()
            point.header.stamp = stamp
            point.header.frame_id = 'map'
            point.point.x, point.point.y, point.point.z = (float(v) for v in hit.point)
            self.pub_collision.publish(point)
            self.pub_collision_count.publish(UInt32(data=self.world.collision_count))
            self.get_logger().info(f'collision {hit.count}: {hit.link} with the {hit.obstacle}')

    def publish_diagnostics(self) -> None:
        """Publish the ground truth since the start on /diagnostics when a report is due (simulated time)."""
        now = self.sim_time
        if now + 1e-9 < self._next_report:
            return
        while self._next_report <= now + 1e-9:
            self._next_report += self.diagnostics_period
        summary = {**self.world.truth.summary(),
                   'physics_real_time_factor': round(self.world.physics_real_time_factor, 3)}
        msg = ground_truth_array(summary, self.world.fallen(), seconds_to_stamp(now))
        self.pub_diagnostics.publish(msg)

    def record_frame(self) -> None:
        if not self.gif_path or self.sim_time < self._next_frame:
            return
        self._next_frame += 1.0 / self.gif_fps
        from aco_crawl.sim.world import gif_frame
        render = self.world.render_board if self.gif_view == 'board' else self.world.render
        self.frames.append(gif_frame(render(*self.gif_size)))      # 1 byte a pixel while the run goes on

    def destroy_node(self) -> None:
        if self.gif_path and self.frames:
            from aco_crawl.sim.world import save_gif
            save_gif(self.frames, self.gif_path, fps=self.gif_fps * self.gif_speed)
            message = f'wrote {len(self.frames)} frames to {self.gif_path}'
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
