"""Run aco_crawl from a script: node processes with log files, a client node, bounded waits.

In the spirit of nav2_simple_commander's BasicNavigator, a script reads like
the experiment it runs::

    with CrawlRun() as crawl:                 # cpg_gait and simulator, lockstep, on an empty floor
        figures = crawl.run(10.0, forward=0.1, turn=0.0)

    with CrawlRun() as crawl:                 # the same in steps: a gait switch after 3 s
        crawl.start(forward=0.1)
        crawl.advance(3.0)
        crawl.client.set_parameters('cpg_gait', {'gait': 'walk'})
        crawl.advance(6.0)
        figures = crawl.finish()

- ``RosClient``: an rclpy node in a Context of its own, on a given domain
  (``rclpy.init(context=..., domain_id=...)``; the process environment is not
  rewritten): subscribe, publish, call a service, set a node's parameters,
  wait for a subscriber, spin until a condition — every wait bounded by a timeout.
- ``Session``: the node processes of one run (``process.NodeGroup``, each
  logging to ``<run_dir>/<node>.log``) and a ``RosClient`` on their domain;
  a node that dies turns into ``RunFailed`` with the last line of its log.
- ``CrawlRun``: a ``Session`` that crawls the iCub under a constant /cmd_vel
  and summarises the odometry and the simulator's ground truth from
  /diagnostics (``analysis.crawl_metrics``).
- ``CrossingRun``: a ``Session`` that makes the iCub cross a board (thesis ch. 4):
  grid_publisher, aco_planner, simulator, cpg_gait, steering and the recorder,
  ``wait_for_outcome`` (an ``Outcome``: reached, trapped, collided, timed out,
  node died, fell, exploded, off the board) with progress callbacks, ``shutdown``
  (the recorder last; a killed recorder's bag is repaired) and ``summary`` (what
  ``aco-crawl demo`` writes to summary.json)::

    with CrossingRun(run_dir='out/board8', restart={'aco_planner': 3}) as run:
        run.start('board8')                      # S to G of the board, 1.2 m cells
        outcome = run.wait_for_outcome(300.0, on_progress=print)
        run.shutdown()
        summary = run.summary()

Faults: a node that ends during a crossing ends it NODE_DIED, named with its exit
and the last line of its log, unless the restart policy (``restart``: node name ->
most restarts) starts it again with the same command line; the trunk's /odom is
judged on every message (:func:`judge_odom`: non-finite or impossibly fast is
EXPLODED, beyond the board OFF_BOARD, fallen FELL), none of them a success.
"""
import math
import os
import time
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile

from aco_crawl.analysis.crawl_metrics import Way
from aco_crawl.locomotion.fall import has_fallen
from aco_crawl.msgs.conversions import quaternion_to_rpy
from aco_crawl.environment import LOCALHOST_ENV, default_domain_id, ros_env
from aco_crawl.process import NodeGroup, NodeProcess
from aco_crawl.topics import QOS, STREAM_QOS


class RunFailed(Exception):
    """A node died or a run did not finish in time; the message is one line."""


def _qos_of(topic: str) -> QoSProfile:
    return QOS.get(topic, QOS.get(topic.lstrip('/'), STREAM_QOS))


class RosClient:
    """A client node with its own rclpy Context on ``domain_id`` (None: ROS_DOMAIN_ID's)."""

    def __init__(self, name: str = 'aco_crawl_client', domain_id: Optional[int] = None,
                 namespace: Optional[str] = None):
        # rclpy has no discovery option: rcl reads the range from the environment at init.
        # Without one, keep it on loopback like the node processes (process.ros_env).
        for key, value in LOCALHOST_ENV.items():
            os.environ.setdefault(key, value)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context, namespace=namespace)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received = {}

    def __enter__(self) -> 'RosClient':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- topics -------------------------------------------------------------------
    def subscribe(self, msg_type, topic: str, qos: Optional[QoSProfile] = None,
                  callback: Optional[Callable] = None) -> List:
        """Keep every message of ``topic`` in the returned list (also ``received[topic]``).

        The QoS defaults to the topic's own (``topics.QOS``). ``callback`` replaces the
        list's append.
        """
        self.received[topic] = []
        self.node.create_subscription(msg_type, topic, callback or self.received[topic].append,
                                      qos or _qos_of(topic))
        return self.received[topic]

    def publisher(self, msg_type, topic: str, qos: Optional[QoSProfile] = None):
        return self.node.create_publisher(msg_type, topic, qos or _qos_of(topic))

    def wait_for_subscribers(self, publisher, timeout: float, count: int = 1) -> bool:
        """Spin until ``publisher`` has ``count`` subscribers; False after ``timeout`` s."""
        return self.spin_until(lambda: publisher.get_subscription_count() >= count, timeout)

    def wait_for_message(self, topic: str, timeout: float):
        """Return the first message kept on ``topic`` (subscribe first), or None after ``timeout`` s."""
        messages = self.received[topic]
        return messages[0] if self.spin_until(lambda: messages, timeout) else None

    # -- spinning and services --------------------------------------------------------
    def spin_once(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_until(self, predicate: Callable[[], object], timeout: float) -> bool:
        """Spin until ``predicate()`` is true; False if it still is not after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.spin_once(0.05)
        return bool(predicate())

    def call(self, srv_type, name: str, request, timeout: float = 20.0):
        """Call a service and return its response; TimeoutError if it is not there or does not answer."""
        client = self.node.create_client(srv_type, name)
        try:
            if not self.spin_until(client.service_is_ready, timeout):
                raise TimeoutError(f'service {name} not available within {timeout:g} s')
            future = client.call_async(request)
            if not self.spin_until(future.done, timeout):
                raise TimeoutError(f'no answer from {name} within {timeout:g} s')
            return future.result()
        finally:
            self.node.destroy_client(client)

    def get_parameters(self, node_name: str, names: List[str], timeout: float = 10.0) -> Dict[str, Any]:
        """Return {name: value} of parameters of a running node (its get_parameters service).

        A parameter the node does not have is None; TimeoutError as for :meth:`call`.
        """
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        response = self.call(GetParameters, f'{node_name.rstrip("/")}/get_parameters',
                             GetParameters.Request(names=list(names)), timeout)
        return {name: parameter_value_to_python(value) for name, value in zip(names, response.values)}

    def set_parameters(self, node_name: str, values: Mapping[str, Any], timeout: float = 10.0) -> Dict:
        """Set parameters of a running node (its set_parameters service); return {name: SetParametersResult}.

        A refused value is a result with ``successful`` False and the node's ``reason``;
        TimeoutError if the node's parameter service is not there or does not answer.
        """
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        request = SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg() for name, value in values.items()])
        response = self.call(SetParameters, f'{node_name.rstrip("/")}/set_parameters', request, timeout)
        return dict(zip(values, response.results))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def default_params_file() -> Optional[str]:
    """config/params.yaml when it is there (a source tree or an install)."""
    from aco_crawl.paths import config_dir
    path = config_dir() / 'params.yaml'
    return str(path) if path.is_file() else None


class Session:
    """Node processes and a client node on one private domain: ``with Session() as s: ...``.

    ``run_dir`` holds one log per node (default: a fresh temporary folder).
    Nodes are added with ``add_node`` and started with ``start_node`` in the
    order the run needs; leaving the block stops them, last started first.
    """

    client_name = 'aco_crawl_orchestrator'

    def __init__(self, domain_id: Optional[int] = None, run_dir: Union[str, Path, None] = None,
                 params_file: Optional[str] = 'default'):
        if domain_id is None:
            domain_id = int(os.environ.get('ROS_DOMAIN_ID') or default_domain_id())
        self.domain_id = domain_id
        params_file = default_params_file() if params_file == 'default' else params_file
        self.nodes = NodeGroup(ros_env(domain_id), run_dir, params_file)
        self.client: Optional[RosClient] = None

    @property
    def run_dir(self) -> Path:
        return self.nodes.run_dir

    def add_node(self, name: str, params: Optional[Mapping[str, object]] = None) -> NodeProcess:
        return self.nodes.add(name, params)

    def start_node(self, name: str) -> NodeProcess:
        self.nodes.start(name)
        return self.nodes.nodes[name]

    def __enter__(self) -> 'Session':
        self.client = RosClient(self.client_name, self.domain_id)
        return self

    def __exit__(self, *exc) -> None:
        self.nodes.stop()
        if self.client is not None:
            self.client.close()
            self.client = None

    def failed(self, what: str) -> RunFailed:
        """Return a RunFailed for ``what``, naming the node that died and the last line of its log."""
        dead = self.nodes.failure()
        return RunFailed(f'{what}: {dead}' if dead else what)

    def check_alive(self, what: str) -> None:
        if self.nodes.dead():
            raise self.failed(what)


def odom_sample(msg) -> dict:
    """Return a crawl_metrics sample (t, x, y, z, roll, pitch, yaw) of a nav_msgs/Odometry."""
    from aco_crawl.msgs.conversions import quaternion_to_rpy, stamp_seconds
    p = msg.pose.pose.position
    roll, pitch, yaw = quaternion_to_rpy(msg.pose.pose.orientation)
    return {'t': stamp_seconds(msg.header.stamp), 'x': p.x, 'y': p.y, 'z': p.z,
            'roll': roll, 'pitch': pitch, 'yaw': yaw}


class CrawlRun(Session):
    """cpg_gait and simulator crawling under a constant /cmd_vel: ``with CrawlRun() as c: c.run(10, 0.1, 0)``.

    Lockstep and as fast as possible on an empty floor by default (real time with
    ``gui``): the quick check measures the gait, not a board's walls. The simulator
    reports its ground truth on /diagnostics every 0.5 simulated s; the summary holds
    the report at the end of the run (``ground_truth_status`` keeps the message).
    """

    client_name = 'crawl_driver'

    def __init__(self, gui: bool = False, lockstep: bool = True, real_time_factor: Optional[float] = None,
                 gait_params: Optional[dict] = None, sim_params: Optional[dict] = None,
                 domain_id: Optional[int] = None, run_dir: Union[str, Path, None] = None):
        super().__init__(domain_id, run_dir)
        rtf = real_time_factor if real_time_factor is not None else (1.0 if gui else 0.0)
        # The gait and this driver both see the first state: runs are repeatable.
        # The ground truth twice per simulated second: the last report is at most 0.5 s after the end.
        sim = {'gui': gui, 'lockstep': lockstep, 'real_time_factor': float(rtf), 'lockstep_timeout': 0.0,
               'default_board': 'none', 'wait_for_subscribers': 2, 'diagnostics_period': 0.5}
        sim.update(sim_params or {})
        self.sim_params = sim
        self.gait = self.add_node('cpg_gait', gait_params or {})
        self.sim = self.add_node('simulator', sim)

    def run(self, seconds: float, forward: float, turn: float, timeout: Optional[float] = None) -> dict:
        """Crawl ``seconds`` simulated seconds under a constant /cmd_vel; return the summary (:meth:`finish`)."""
        timeout = timeout if timeout is not None else 60.0 + 3.0 * seconds
        deadline = time.monotonic() + timeout
        self.start(forward, turn, timeout)
        self.advance(seconds, deadline - time.monotonic())
        return self.finish(max(deadline - time.monotonic(), 5.0))

    def start(self, forward: float, turn: float = 0.0, timeout: float = 30.0) -> None:
        """Start the gait with the /cmd_vel in hand, then the simulator: the crawl begins at t = 0."""
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from std_msgs.msg import UInt32

        from aco_crawl.msgs.diagnostics import GROUND_TRUTH_NAME
        from aco_crawl.topics import CMD_VEL, COLLISION_COUNT, DIAGNOSTICS, ODOM
        client = self.client
        self.samples: List[dict] = []
        #: The newest ground-truth status from the simulator and its stamp (simulated s).
        self.ground_truth_status = None
        self.ground_truth_t: Optional[float] = None

        def on_odom(msg):
            sample = odom_sample(msg)
            if not self.samples or sample['t'] > self.samples[-1]['t']:     # the first state may come twice
                self.samples.append(sample)

        def on_diagnostics(msg):
            from aco_crawl.msgs.conversions import stamp_seconds
            for status in msg.status:
                if status.name == GROUND_TRUTH_NAME:
                    self.ground_truth_status = status
                    self.ground_truth_t = stamp_seconds(msg.header.stamp)
        client.subscribe(Odometry, ODOM, callback=on_odom)
        client.subscribe(DiagnosticArray, DIAGNOSTICS, callback=on_diagnostics)
        self._collisions = client.subscribe(UInt32, COLLISION_COUNT)
        self._cmd_pub = client.publisher(Twist, CMD_VEL)
        self._cmd = Twist()
        self._cmd.linear.x, self._cmd.angular.z = float(forward), float(turn)
        self.start_node('cpg_gait')
        pub = self._cmd_pub
        if not client.spin_until(lambda: pub.get_subscription_count() > 0 or not self.gait.alive, timeout) \
                or not self.gait.alive:
            raise self.failed('cpg_gait did not subscribe to /cmd_vel')
        for _ in range(5):
            pub.publish(self._cmd)
            client.spin_once(0.05)
        self.start_node('simulator')
        self._wall0: Optional[float] = None
        self._wall_s = 0.0

    def advance(self, seconds: float, timeout: float = 60.0) -> None:
        """Crawl until ``seconds`` simulated seconds after the first state, re-sending the /cmd_vel."""
        samples = self.samples
        deadline = time.monotonic() + timeout
        last_cmd = 0.0
        while not samples or samples[-1]['t'] - samples[0]['t'] < seconds:
            self.check_alive('a node stopped')
            if time.monotonic() > deadline:
                raise self.failed(f'the run did not reach {seconds} simulated s in {timeout:.0f} s')
            self.client.spin_once(0.05)
            if self._wall0 is None and samples:
                self._wall0 = time.monotonic()
            if time.monotonic() - last_cmd > 0.5:
                self._cmd_pub.publish(self._cmd)
                last_cmd = time.monotonic()
        self._wall_s = time.monotonic() - self._wall0

    def finish(self, timeout: float = 10.0) -> dict:
        """Return the summary: the odometry's figures and the ground truth up to the last odometry sample.

        The ground truth is the simulator's first /diagnostics report stamped at or
        after the last sample (with ``diagnostics_period`` 0 or ``ground_truth`` off
        there is none, and the summary has only the odometry's figures).
        """
        from aco_crawl.analysis.crawl_metrics import ground_truth_figures, summarise
        from aco_crawl.msgs.diagnostics import status_values
        samples = self.samples
        result = summarise(samples, self._wall_s, self._collisions[-1].data if self._collisions else 0)
        if not self.reports_ground_truth:
            return result
        end = samples[-1]['t'] - 1e-6
        if not self.client.spin_until(lambda: self.ground_truth_t is not None and self.ground_truth_t >= end
                                      or self.nodes.dead(), timeout):
            raise self.failed(f'no ground truth on /diagnostics for t = {samples[-1]["t"]:.2f} s '
                              f'within {timeout:.0f} s')
        self.check_alive('a node stopped')
        result.update(ground_truth_figures(status_values(self.ground_truth_status)))
        return result

    @property
    def reports_ground_truth(self) -> bool:
        """Whether the simulator was started to publish its ground truth on /diagnostics."""
        params = self.sim_params
        return bool(params.get('ground_truth', True)) and float(params.get('diagnostics_period', 1.0)) > 0.0


# --- the crossing of thesis ch. 4 ------------------------------------------------------
class Outcome(str, Enum):
    """How a crossing ended (:meth:`CrossingRun.wait_for_outcome`)."""

    REACHED = 'REACHED'          # steering reached the goal cell, no collision
    TRAPPED = 'TRAPPED'          # steering found no path and stayed TRAPPED for ``trapped_s`` simulated s
    COLLIDED = 'COLLIDED'        # the goal reached after a collision (or any collision with stop_on_collision)
    TIMED_OUT = 'TIMED_OUT'      # none of these within the wall-clock timeout
    NODE_DIED = 'NODE_DIED'      # a node process ended (CrossingRun.dead_node names it)
    FELL = 'FELL'                # the robot fell (locomotion.fall.has_fallen on /odom): never a success
    EXPLODED = 'EXPLODED'        # the simulation diverged: non-finite or impossibly fast /odom (judge_odom)
    OFF_BOARD = 'OFF_BOARD'      # the trunk thrown off the board: beyond its edge or high above it (judge_odom)


#: Outcomes that are a success of the crossing; every other one is a failure.
SUCCESS = frozenset({Outcome.REACHED})

# --- judging the trunk: a simulator explosion is never a success -----------------------------
#: The trunk beyond the board's edge by more than this (m) has left it: the wall around the board
#: keeps a crawling trunk (its centre) about 0.3 m inside the edge.
OFF_BOARD_MARGIN_M = 0.5
#: A trunk higher than this (m) has been thrown: it crawls at about 0.3 m, the standing iCub is 1.04 m tall.
MAX_TRUNK_HEIGHT_M = 2.0
#: A trunk faster than this (m/s) means the physics diverged: the crawl moves about 0.1 m/s, the largest
#: /push (700 N for the default 0.2 s on 33 kg) about 4 m/s.
MAX_TRUNK_SPEED_M_S = 10.0
#: The fields of an /odom sample judge_odom reads (:func:`odom_values`).
ODOM_FIELDS = ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw', 'vx', 'vy', 'vz', 'wx', 'wy', 'wz')


def odom_values(msg) -> Dict[str, float]:
    """Return the numbers of a nav_msgs/Odometry that judge_odom reads: position, orientation, twist."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    return dict(zip(ODOM_FIELDS, (p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z)))


def distance_off_board(grid, x: float, y: float) -> float:
    """Return how far (m) the point lies outside the board ``grid`` (0 on it), in the board's own axes."""
    ox, oy, yaw = grid.origin
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = c * (x - ox) + s * (y - oy), -s * (x - ox) + c * (y - oy)
    return max(0.0, -lx, lx - grid.width * grid.resolution, -ly, ly - grid.height * grid.resolution)


def judge_odom(values: Mapping[str, float], grid=None,
               margin: float = OFF_BOARD_MARGIN_M) -> Optional[Tuple[Outcome, str]]:
    """Judge one /odom sample (:func:`odom_values`): None while the crawl is sound, else (outcome, one line).

    In this order: any non-finite number is EXPLODED (the simulation diverged); a trunk
    faster than MAX_TRUNK_SPEED_M_S too; a trunk higher than MAX_TRUNK_HEIGHT_M or more
    than ``margin`` m outside the board ``grid`` (None: not checked) is OFF_BOARD; a trunk
    past locomotion.fall's limits is FELL.
    """
    bad = [name for name in ODOM_FIELDS if not math.isfinite(values[name])]
    if bad:
        return Outcome.EXPLODED, f'the simulation diverged: /odom {", ".join(bad)} not finite'
    speed = math.sqrt(values['vx'] ** 2 + values['vy'] ** 2 + values['vz'] ** 2)
    if speed > MAX_TRUNK_SPEED_M_S:
        return Outcome.EXPLODED, f'the simulation diverged: the trunk moves at {speed:.3g} m/s'
    x, y, z = values['x'], values['y'], values['z']
    if z > MAX_TRUNK_HEIGHT_M:
        return Outcome.OFF_BOARD, f'the trunk was thrown {z:.3g} m high'
    off = distance_off_board(grid, x, y) if grid is not None else 0.0
    if off > margin:
        return Outcome.OFF_BOARD, f'the trunk at ({x:.3g}, {y:.3g}) is {off:.3g} m off the board'
    norm = math.sqrt(sum(values[k] ** 2 for k in ('qx', 'qy', 'qz', 'qw')))
    if norm < 1e-6:
        return Outcome.EXPLODED, 'the simulation diverged: /odom orientation is not a rotation (zero quaternion)'
    q = SimpleNamespace(**{k[1]: values[k] / norm for k in ('qx', 'qy', 'qz', 'qw')})
    roll, pitch, _ = quaternion_to_rpy(q)
    if has_fallen(roll, pitch, z):
        return Outcome.FELL, f'the robot fell: roll {roll:.2f} rad, pitch {pitch:.2f} rad, trunk {z:.2f} m high'
    return None


@dataclass(frozen=True)
class Progress:
    """What a crossing's progress callback gets: once per ``progress_period_s`` and on every state change."""

    sim_s: float                 # simulated s of the newest /odom
    cell: Optional[Tuple[int, int]]   # the trunk's cell (None before the first /odom)
    state: str                   # the steering state ('' before the first)
    replans: int                 # stops to replan so far (REPLANNING entries)
    collisions: int              # the simulator's /collision_count
    wall_s: float                # wall s since start()


@dataclass(frozen=True)
class Crossing:
    """A board and its resolved endpoints: start and goal in metres (map frame) at cell centres."""

    path: Path
    grid: Any                    # planning.grid.Grid at the run's cell size
    start_xy: Tuple[float, float]
    goal_xy: Tuple[float, float]
    scenario: str = ''

    @property
    def start_cell(self) -> Tuple[int, int]:
        return self.grid.cell_at(*self.start_xy)

    @property
    def goal_cell(self) -> Tuple[int, int]:
        return self.grid.cell_at(*self.goal_xy)


#: The crossing's default cell size (m). The crawling iCub (0.92 m long, 0.57 m wide) reaches
#: 0.47 m from its trunk at most (hands ahead, knees behind), and a 90 degree turn on the spot
#: pivots about a point near the hips, so the trunk moves about 0.15 m: in 1.2 m cells that turn
#: keeps at least 0.08 m from the boxes ahead, behind and beside the robot (left and right turns,
#: measured); in 1 m cells it leaves 0.03 m at rest and touches the box ahead (random boards 6, 7
#: and 9 of bench/bench_crossing.py, whose start cell has a box beside it).
CROSSING_CELL_M = 1.2


class BoardError(ValueError):
    """A board, endpoint or scenario that cannot make a crossing; the message is one line."""


def resolve_crossing(board: Union[str, Path], start_xy: Optional[Tuple[float, float]] = None,
                     goal_xy: Optional[Tuple[float, float]] = None, scenario: Optional[str] = None,
                     cell: float = CROSSING_CELL_M) -> Crossing:
    """Load ``board`` as grid_publisher will (a path or a name in config/boards) and check the endpoints.

    S and G of a text board are the default start and goal; ``cell`` is the cell size
    (m) of a text board (a map_server YAML brings its own). Endpoints in metres, map
    frame; each must lie on a free cell and they must differ. BoardError otherwise.
    """
    from dataclasses import replace as replace_fields

    from aco_crawl.nodes.grid_publisher import load_board
    from aco_crawl.ros_common import ConfigError
    if not (isinstance(cell, (int, float)) and math.isfinite(cell) and 0.05 <= cell <= 100.0):
        raise BoardError(f'the cell size must be a number between 0.05 and 100 m, not {cell!r}')
    try:
        path, grid, _ = load_board(str(board), float(cell), 'map', scenario or '')
    except ConfigError as error:
        raise BoardError(str(error)) from None
    grid = replace_fields(grid, frame_id='map')
    ends = {}
    for name, xy, marker in (('start', start_xy, grid.start), ('goal', goal_xy, grid.goal)):
        if xy is None:
            if marker is None:
                raise BoardError(f'{path.name} has no {"S" if name == "start" else "G"}: give a {name}')
            xy = grid.cell_center(marker)
        x, y = (float(v) for v in xy)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise BoardError(f'the {name} ({x:g}, {y:g}) is not finite')
        at = grid.world_to_cell(x, y)
        if at is None:
            raise BoardError(f'the {name} ({x:g}, {y:g}) m is outside the {grid.width}x{grid.height} board '
                             f'of {grid.resolution:g} m cells')
        if not grid.is_free(at):
            raise BoardError(f'the {name} cell {list(at)} is an obstacle')
        ends[name] = grid.cell_center(at)
    if grid.cell_at(*ends['start']) == grid.cell_at(*ends['goal']):
        raise BoardError(f'start and goal are the same cell {list(grid.cell_at(*ends["start"]))}')
    return Crossing(path, grid, ends['start'], ends['goal'], scenario or '')


class CrossingRun(Session):
    """The iCub crosses a board (thesis ch. 4): the six nodes, the outcome, a summary.

    ::

        with CrossingRun(run_dir='out/board8') as run:
            run.start('board8', seed=0)                 # S to G; the bag in out/board8/bag
            outcome = run.wait_for_outcome(300.0, on_progress=print)
            run.shutdown()                              # the recorder last: the bag is complete
            summary = run.summary()

    ``start`` runs grid_publisher (the board, the scenario), aco_planner (the seed),
    the simulator (lockstep, as fast as it can unless ``gui``, on the same board,
    starting on the start cell), cpg_gait, steering (the goal) and the recorder
    (``<run_dir>/bag``), each a process with config/params.yaml and a log
    ``<run_dir>/<node>.log``, and waits until each one is up (the simulator is started
    last, once aco_planner subscribes to /map: steering's first /plan comes with the
    first simulated steps). The simulator holds
    its first step until the gait, steering, the recorder and this client all
    listen to /odom, so the bag has the whole crossing.

    ``restart`` is the restart policy: {node: most restarts} (or node names, each
    DEFAULT_MAX_RESTARTS times), only nodes of RESTARTABLE. A node of the policy
    that ends during the crossing is started again with the same command line (the
    same parameters) and the crossing goes on; ``restarts`` lists each restart. Any
    other node that ends, or one past its restarts, ends the crossing NODE_DIED.
    ``node_params`` adds or overrides parameters of a node ({'simulator': {...}}).
    """

    client_name = 'crossing_orchestrator'
    #: Start order; shutdown goes the other way round, so the recorder stops last.
    NODE_ORDER = ('recorder', 'grid_publisher', 'aco_planner', 'cpg_gait', 'steering', 'simulator')
    #: Nodes a restart policy may name. The planner holds nothing of the crossing (the latched /map
    #: comes back to it, steering asks again: TRAPPED_GRACE_S); a restarted simulator would lose the
    #: world, the recorder its bag, grid_publisher the clicked cells and the scenario's clock,
    #: steering its path and cpg_gait its oscillators' phase.
    RESTARTABLE = ('aco_planner',)
    DEFAULT_MAX_RESTARTS = 3
    #: Wall s after a restart in which TRAPPED does not end the crossing: steering waits plan_timeout_s
    #: (10 s in config/params.yaml) for the answer lost with the dead planner, is TRAPPED, and asks
    #: again within its 2 s TRAPPED retry, of the restarted planner.
    TRAPPED_GRACE_S = 20.0

    def __init__(self, domain_id: Optional[int] = None, run_dir: Union[str, Path, None] = None,
                 params_file: Optional[str] = 'default', trapped_s: float = 5.0, stop_on_collision: bool = False,
                 restart: Union[Mapping[str, int], Sequence[str]] = (),
                 node_params: Optional[Mapping[str, Mapping[str, object]]] = None):
        self.restart_policy = self.restart_policy_of(restart)
        super().__init__(domain_id, run_dir, params_file)
        #: Simulated s in TRAPPED (no new /map opening a path) before the run ends TRAPPED.
        self.trapped_s = trapped_s
        self.stop_on_collision = stop_on_collision
        self.node_params = {name: dict(values) for name, values in (node_params or {}).items()}
        self.crossing: Optional[Crossing] = None
        self.outcome: Optional[Outcome] = None
        self.dead_node: Optional[str] = None
        self.error: Optional[str] = None
        #: Why the crossing failed, one line (a dead node's exit and log line, judge_odom's verdict).
        self.reason: Optional[str] = None
        #: Every restart: node, exit (how it ended), its last log line, simulated and wall s.
        self.restarts: List[Dict[str, Any]] = []
        #: Messages recovered by repairing the bag of a recorder that was killed (None: not needed).
        self.bag_repaired: Optional[int] = None
        self.bag_error: Optional[str] = None
        self.exit_codes: Dict[str, Optional[int]] = {}
        self.record = False
        self._wall0 = self._wall_end = self._startup_s = None
        self._restarted_at = -math.inf

    @classmethod
    def restart_policy_of(cls, restart: Union[Mapping[str, int], Sequence[str]]) -> Dict[str, int]:
        """Return the policy {node: most restarts} of ``restart``; ValueError naming what is wrong."""
        policy = dict(restart) if isinstance(restart, Mapping) else \
            {name: cls.DEFAULT_MAX_RESTARTS for name in restart}
        for name, most in policy.items():
            if name not in cls.RESTARTABLE:
                raise ValueError(f'cannot restart {name!r}: only {", ".join(cls.RESTARTABLE)} can be restarted '
                                 'during a crossing')
            if isinstance(most, bool) or not isinstance(most, int) or most < 0:
                raise ValueError(f'the restarts of {name} must be a whole number >= 0, not {most!r}')
        return policy

    @property
    def bag_path(self) -> Path:
        return self.run_dir / 'bag'

    # -- start ----------------------------------------------------------------------------
    def start(self, board: Union[str, Path], start_xy: Optional[Tuple[float, float]] = None,
              goal_xy: Optional[Tuple[float, float]] = None, scenario: Optional[str] = None, seed: int = 0,
              gui: bool = False, record: bool = True, cell: float = CROSSING_CELL_M, start_heading: float = 0.0,
              timeout_s: float = 90.0) -> Crossing:
        """Start every node of the crossing and wait (``timeout_s`` wall s at most) until each is up.

        BoardError for a board or endpoint that does not fit (nothing started);
        RunFailed naming the node that died or did not come up in time.
        """
        crossing = resolve_crossing(board, start_xy, goal_xy, scenario, cell)
        if record and self.bag_path.exists():
            raise BoardError(f'{self.bag_path} exists already (a bag is never overwritten)')
        self.crossing, self.record = crossing, record
        self._wall0 = time.monotonic()
        self._watch()
        board_file = str(crossing.path)
        text_board = crossing.path.suffix.lower() not in ('.yaml', '.yml')
        subscribers = 3 + int(record)              # cpg_gait, steering, this client (+ the recorder)
        params = {
            'recorder': {'output': str(self.bag_path), 'use_sim_time': True},
            # Under simulated time the scenario's event times count from the crossing's t = 0.
            'grid_publisher': {'map': board_file, 'resolution': float(crossing.grid.resolution),
                               'use_sim_time': True, **({'scenario': crossing.scenario} if crossing.scenario else {})},
            'aco_planner': {'seed': int(seed)},
            'cpg_gait': {},
            'steering': {'goal_x': crossing.goal_xy[0], 'goal_y': crossing.goal_xy[1], 'use_sim_time': True},
            # The simulator's default board is read at 1 m cells: another cell size waits for /map.
            'simulator': {'lockstep': True, 'real_time_factor': 1.0 if gui else 0.0, 'lockstep_timeout': 0.0,
                          'gui': bool(gui), 'wait_for_subscribers': subscribers,
                          'default_board': board_file if text_board and crossing.grid.resolution == 1.0 else 'none',
                          'start_at_map_start': False, 'start_x': crossing.start_xy[0],
                          'start_y': crossing.start_xy[1], 'start_heading': float(start_heading)},
        }
        names = [name for name in self.NODE_ORDER if record or name != 'recorder']
        for name in names:
            self.add_node(name, {**params[name], **self.node_params.get(name, {})})
        # The simulator last, once the planner listens to /map: steering asks for its first path
        # at the first simulated steps, and an aco_planner without the map would answer NO_MAP.
        deadline = time.monotonic() + timeout_s
        for name in names[:-1]:
            self.start_node(name)
        self._wait_until_up(names[:-1], deadline)
        self.start_node(names[-1])
        self._wait_until_up(names, deadline)
        self._startup_s = time.monotonic() - self._wall0
        return crossing

    def _watch(self) -> None:
        """Subscribe the client to what decides and describes the outcome."""
        from nav_msgs.msg import Odometry, Path as PathMsg
        from nav_msgs.srv import GetPlan
        from std_msgs.msg import String, UInt32

        from aco_crawl.msgs.conversions import stamp_seconds
        from aco_crawl.topics import COLLISION_COUNT, ODOM, PLANNED_PATH, STEERING_STATE
        client = self.client
        self.states: List[Tuple[str, float]] = []       # (state, simulated s)
        self.plans: List[int] = []                       # cells of every /planned_path
        self.sim_s = 0.0
        self.trunk: Optional[Tuple[float, float]] = None
        self.way = Way()                 # the trunk's way (its sway left out)
        self.collisions = 0

        self.fell_at: Optional[float] = None             # simulated s of the first fallen /odom
        #: The first bad /odom: (outcome, one line, simulated s), from judge_odom.
        self.verdict: Optional[Tuple[Outcome, str, float]] = None
        grid = self.crossing.grid if self.crossing is not None else None

        def on_odom(msg):
            self.sim_s = stamp_seconds(msg.header.stamp)
            verdict = judge_odom(odom_values(msg), grid)
            if verdict is not None and self.verdict is None:
                self.verdict = (*verdict, self.sim_s)
                if verdict[0] is Outcome.FELL:
                    self.fell_at = self.sim_s
            if verdict is not None and verdict[0] is Outcome.EXPLODED:
                return                                   # no way nor cell of a diverged state
            p = msg.pose.pose.position
            self.trunk = (p.x, p.y)
            self.way.add(p.x, p.y)

        def on_state(msg):
            self.states.append((msg.data, self.sim_s))

        def on_path(msg):
            self.plans.append(len(msg.poses))

        def on_collisions(msg):
            self.collisions = max(self.collisions, int(msg.data))
        client.subscribe(Odometry, ODOM, callback=on_odom)
        client.subscribe(String, STEERING_STATE, callback=on_state)
        client.subscribe(PathMsg, PLANNED_PATH, callback=on_path)
        client.subscribe(UInt32, COLLISION_COUNT, callback=on_collisions)
        self._plan_client = client.node.create_client(GetPlan, 'plan')

    def _node_is_up(self, name: str) -> bool:
        """Whether node ``name`` offers what the crossing needs of it (seen in the ROS graph)."""
        node = self.client.node

        def publishes(topic):
            return any(i.node_name == name for i in node.get_publishers_info_by_topic('/' + topic))

        def subscribes(topic):
            return any(i.node_name == name for i in node.get_subscriptions_info_by_topic('/' + topic))
        if name == 'recorder':
            return name in node.get_node_names() and self.bag_path.is_dir()
        if name == 'grid_publisher':
            return publishes('map')
        if name == 'aco_planner':
            return self._plan_client.service_is_ready() and subscribes('map')
        if name == 'cpg_gait':
            return subscribes('cmd_vel')
        if name == 'steering':
            return publishes('steering_state') and bool(self.states)
        return publishes('odom')                          # the simulator: its world is built

    def _wait_until_up(self, names: List[str], deadline: float) -> None:
        waiting = list(names)
        while waiting:
            dead = [n for n in names if not self.nodes.nodes[n].alive]
            if dead:
                self._end(Outcome.NODE_DIED, dead[0])
                raise RunFailed(f'{dead[0]} died while starting: {self.error}')
            waiting = [n for n in waiting if not self._node_is_up(n)]
            if waiting and time.monotonic() > deadline:
                self._end(Outcome.TIMED_OUT)
                raise RunFailed(f'not up within {time.monotonic() - self._wall0:.0f} s: {", ".join(waiting)}')
            self.client.spin_once(0.05)

    # -- the outcome ----------------------------------------------------------------------
    @property
    def state(self) -> str:
        return self.states[-1][0] if self.states else ''

    @property
    def replans(self) -> int:
        """Return the stops to replan so far (REPLANNING entries: a blocked path, off route)."""
        return sum(1 for state, _ in self.states if state == 'REPLANNING')

    def progress(self) -> Progress:
        crossing = self.crossing
        cell = crossing.grid.cell_at(*self.trunk) if self.trunk is not None and crossing else None
        return Progress(self.sim_s, cell, self.state, self.replans, self.collisions,
                        time.monotonic() - self._wall0 if self._wall0 is not None else 0.0)

    def _end(self, outcome: Outcome, dead: Optional[str] = None, reason: Optional[str] = None) -> Outcome:
        self.outcome, self._wall_end = outcome, time.monotonic()
        if dead is not None:
            node = self.nodes.nodes[dead]
            line = node.error_line()
            self.dead_node = dead
            self.error = node.exit_text() + (f': {line}' if line else '')
            reason = f'{dead} {self.error}'
        self.reason = reason
        return outcome

    def _restart(self, node: NodeProcess) -> bool:
        """Start ``node`` again if the restart policy allows one more; whether it did."""
        if node.restarts >= self.restart_policy.get(node.name, 0):
            return False
        self.restarts.append({'node': node.name, 'exit': node.exit_text(), 'error': node.error_line(),
                              'sim_s': round(self.sim_s, 3), 'wall_s': round(time.monotonic() - self._wall0, 2)})
        self._restarted_at = time.monotonic()
        self.nodes.restart(node.name)
        return True

    def _decide(self) -> Optional[Outcome]:
        for node in self.nodes.dead():
            if not self._restart(node):
                return self._end(Outcome.NODE_DIED, node.name)
        if self.verdict is not None:
            return self._end(self.verdict[0], reason=self.verdict[1])
        if self.collisions and self.stop_on_collision:
            return self._end(Outcome.COLLIDED)
        state = self.state
        if state == 'REACHED':
            return self._end(Outcome.COLLIDED if self.collisions else Outcome.REACHED)
        if state == 'TRAPPED' and self.sim_s - self.states[-1][1] >= self.trapped_s \
                and time.monotonic() - self._restarted_at >= self.TRAPPED_GRACE_S:
            return self._end(Outcome.TRAPPED)
        return None

    def wait_for_outcome(self, timeout_s: float, on_progress: Optional[Callable[[Progress], None]] = None,
                         progress_period_s: float = 1.0) -> Outcome:
        """Spin until the crossing ends (an :class:`Outcome`) or ``timeout_s`` wall s pass (TIMED_OUT).

        ``on_progress`` gets a :class:`Progress` every ``progress_period_s`` wall s and on
        every steering state change, and once more at the end.
        """
        if self.outcome is not None:
            return self.outcome
        deadline = time.monotonic() + timeout_s
        told, told_state = -math.inf, None
        outcome = None
        while outcome is None:
            self.client.spin_once(0.05)
            outcome = self._decide()
            if outcome is None and time.monotonic() > deadline:
                outcome = self._end(Outcome.TIMED_OUT)
            if on_progress is not None and (outcome is not None or self.state != told_state
                                            or time.monotonic() - told >= progress_period_s):
                told, told_state = time.monotonic(), self.state
                on_progress(self.progress())
        return outcome

    # -- the end --------------------------------------------------------------------------
    def shutdown(self, timeout: float = 10.0) -> Dict[str, Optional[int]]:
        """Stop every node (SIGINT, SIGKILL after ``timeout`` s), the recorder last; return the exit codes.

        A bag the recorder did not close (it was killed) is repaired (``bag.repair``): it
        keeps every message flushed before the kill; ``bag_repaired`` says how many.
        """
        if self._wall_end is None and self._wall0 is not None:
            self._wall_end = time.monotonic()
        codes = self.nodes.stop(timeout)
        self.exit_codes.update({name: code for name, code in codes.items() if name not in self.exit_codes})
        if self.record and self.bag_path.is_dir() and self.bag_repaired is None and self.bag_error is None:
            from aco_crawl.bag import BagError, repair
            try:
                self.bag_repaired = repair(self.bag_path)
            except (BagError, OSError) as error:
                self.bag_error = str(error)
        return codes

    def __exit__(self, *exc) -> None:
        self.shutdown()
        super().__exit__(*exc)

    def summary(self) -> Dict[str, Any]:
        """Return what summary.json holds: outcome, collisions, replans, times, the path, the bag."""
        crossing = self.crossing
        end = self._wall_end if self._wall_end is not None else time.monotonic()
        outcome = self.outcome.value if self.outcome is not None else None
        result = {
            'reached_goal': any(state == 'REACHED' for state, _ in self.states),
            'outcome': outcome,
            'collisions': self.collisions,
            'replans': self.replans,
            'sim_s': round(self.sim_s, 3),
            'wall_s': round(end - self._wall0, 2) if self._wall0 is not None else 0.0,
            'startup_s': round(self._startup_s, 2) if self._startup_s is not None else None,
            'planned_cells': self.plans[0] if self.plans else 0,
            'plans': len(self.plans),
            'trajectory_length_m': round(self.way.length, 3),
            'bag': str(self.bag_path) if self.record else None,
        }
        if crossing is not None:
            result.update(board=str(crossing.path), cell_m=crossing.grid.resolution,
                          start_cell=list(crossing.start_cell), goal_cell=list(crossing.goal_cell),
                          final_cell=list(crossing.grid.cell_at(*self.trunk)) if self.trunk else None,
                          scenario=crossing.scenario or None)
        result['states'] = [state for state, _ in self.states]
        if self.reason is not None:
            result['reason'] = self.reason
        if self.dead_node is not None:
            result.update(dead_node=self.dead_node, error=self.error)
        if self.restart_policy:
            result['restarts'] = list(self.restarts)
        if self.bag_repaired is not None:
            result['bag_repaired'] = self.bag_repaired
        if self.bag_error is not None:
            result['bag_error'] = self.bag_error
        result['exit_codes'] = dict(self.exit_codes)
        return result
