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
  grid_publisher, aco_planner, simulator, cpg_gait, steering and the recorder;
  ``start`` (a board, cells), ``poll`` (non-blocking: an ``Outcome`` once it has
  ended), ``progress``, ``wait_for_outcome``, ``shutdown`` (the recorder last; a
  killed recorder's bag is repaired) and ``summary`` (a ``crossing.Summary``:
  what ``aco-crawl demo`` writes to summary.json)::

    with CrossingRun(run_dir='out/board8', restart={'aco_planner': 3}) as run:
        run.start('board8', goal=(7, 7))           # from the board's S, 1.2 m cells
        outcome = run.wait_for_outcome(300.0, on_progress=print)
        run.shutdown()
        summary = run.summary()

What a crossing is and how it ends, without rclpy, is aco_crawl.crossing: the
outcomes, the board and its ends, the judge of every /odom, the monitor. Here
are the processes and DDS: a node that ends during a crossing ends it NODE_DIED,
named with its exit and the last line of its log, unless the restart policy
(``restart``: node name -> most restarts) starts it again with the same command line.
"""
import math
import os
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Union

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile

from aco_crawl.crossing import (CROSSING_CELL_M, TRAPPED_S, BoardError, Crossing, CrossingMonitor, Outcome, Progress,
                                Summary, odom_values, resolve_crossing, restart_policy_of)
from aco_crawl.environment import LOCALHOST_ENV, default_domain_id, ros_env, with_fastdds_profile
from aco_crawl.locomotion.steering import State
from aco_crawl.paths import config_dir
from aco_crawl.planning.endpoints import check_cells
from aco_crawl.planning.grid import Cell
from aco_crawl.process import NodeGroup, NodeProcess
from aco_crawl.ros_common import Polled, take_waiting
from aco_crawl.topics import QOS, STREAM_QOS, with_depth


class RunFailed(Exception):
    """A node died or a run did not finish in time; the message is one line."""


#: Messages a client's subscription to a stream holds while the script is busy: a client keeps every
#: message (a crawl's figures, a crossing's monitor). With a node's 5, two lockstep crawls under load
#: differed only in their largest roll (4.0 and 3.2 deg): one client had most likely missed states.
CLIENT_STREAM_DEPTH = 1000


def _qos_of(topic: str) -> QoSProfile:
    """Return the QoS of ``topic`` for a client: the topic's own (topics.QOS), a stream's with CLIENT_STREAM_DEPTH."""
    qos = QOS.get(topic, QOS.get(topic.lstrip('/'), STREAM_QOS))
    return with_depth(qos, CLIENT_STREAM_DEPTH) if qos is STREAM_QOS else qos


#: Wall s after which RosClient.call sends an unanswered request again.
RESEND_S = 2.0


class RosClient:
    """A client node with its own rclpy Context on ``domain_id`` (None: ROS_DOMAIN_ID's)."""

    def __init__(self, name: str = 'aco_crawl_client', domain_id: Optional[int] = None,
                 namespace: Optional[str] = None):
        # rclpy has no discovery option: rcl reads the range from the environment at init.
        # Without one, keep it on loopback like the node processes (process.ros_env), with their DDS profile.
        for key, value in LOCALHOST_ENV.items():
            os.environ.setdefault(key, value)
        with_fastdds_profile(os.environ)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context, namespace=namespace)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received = {}
        self._polled: List[Callable[[], int]] = []       # subscribe_polled's takes, after every spin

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

    def subscribe_polled(self, msg_type, topic: str, callback: Callable, qos: Optional[QoSProfile] = None) \
            -> Callable[[], int]:
        """Subscribe to ``topic`` outside the executor: its messages go to ``callback`` in bulk after each spin.

        The executor never wakes for the topic (ros_common.Polled); after every
        :meth:`spin_once` (and so :meth:`spin_until`) ``callback`` gets every message
        waiting, oldest first. Returns that ``take()`` (it returns how many it took),
        to call where the messages are needed before the next spin. A client taking
        /odom so instead of a spin per message used half the CPU (the
        SingleThreadedExecutor rebuilds its wait set for every message), which the
        nodes of a crossing on two cores need.
        """
        subscription = self.node.create_subscription(msg_type, topic, callback, qos or _qos_of(topic),
                                                     callback_group=Polled())

        def take() -> int:
            waiting = take_waiting(subscription)
            for msg, _ in waiting:
                callback(msg)
            return len(waiting)
        self._polled.append(take)
        return take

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
        """Handle one ready callback (waiting ``timeout`` s at most), then the polled subscriptions' messages."""
        self.executor.spin_once(timeout_sec=timeout)
        for take in self._polled:
            take()

    def spin_until(self, predicate: Callable[[], object], timeout: float) -> bool:
        """Spin until ``predicate()`` is true; False if it still is not after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.spin_once(0.05)
        return bool(predicate())

    def call(self, srv_type, name: str, request, timeout: float = 20.0, resend_s: Optional[float] = RESEND_S):
        """Call a service and return its response; TimeoutError if it is not there or does not answer.

        A request still unanswered after ``resend_s`` s is sent again (None: never), the first
        answer to any copy wins: a service that gets the request before it has discovered the
        client's response reader drops its answer ("failed to send response (timeout)" in its
        log), and discovery took up to 2.4 s here. For idempotent services (parameters, /plan).
        """
        client = self.node.create_client(srv_type, name)
        try:
            if not self.spin_until(client.service_is_ready, timeout):
                raise TimeoutError(f'service {name} not available within {timeout:g} s')
            deadline = time.monotonic() + timeout
            futures, sent = [client.call_async(request)], time.monotonic()
            while not any(future.done() for future in futures):
                now = time.monotonic()
                if now > deadline:
                    raise TimeoutError(f'no answer from {name} within {timeout:g} s')
                if resend_s is not None and now - sent > resend_s:
                    futures.append(client.call_async(request))
                    sent = now
                self.spin_once(0.05)
            return next(future for future in futures if future.done()).result()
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


def package_params_file() -> Optional[str]:
    """Return the package's config/params.yaml (a source tree or an install), or None when it has none."""
    path = config_dir() / 'params.yaml'
    return str(path) if path.is_file() else None


#: Every node's parameters as the package ships them: the params file a Session uses unless told otherwise.
PACKAGE_PARAMS = package_params_file()


class Session:
    """Node processes and a client node on one private domain: ``with Session() as s: ...``.

    ``run_dir`` holds one log per node (default: a fresh temporary folder).
    Nodes are added with ``add_node`` and started with ``start_node`` in the
    order the run needs; leaving the block stops them, last started first.
    """

    client_name = 'aco_crawl_orchestrator'

    def __init__(self, domain_id: Optional[int] = None, run_dir: Union[str, Path, None] = None,
                 params_file: Optional[str] = PACKAGE_PARAMS):
        if domain_id is None:
            domain_id = int(os.environ.get('ROS_DOMAIN_ID') or default_domain_id())
        self.domain_id = domain_id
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


def watch_odom_and_states(client: RosClient, monitor: CrossingMonitor) -> Callable[[], int]:
    """Feed ``monitor`` steering's states as ``client`` spins and /odom in bulk (a crossing in the default mode).

    /odom is polled (:meth:`RosClient.subscribe_polled`: taken in bulk after each
    spin; the returned ``take()`` takes it at once). Steering publishes a state after the /odom that led to
    it (REACHED once the trunk is in the goal cell), so a state first takes the /odom
    waiting: with the executor taking one message of each ready subscription in
    turn, the REACHED came first and the summary's final cell was the one before the
    goal's (seen on a loaded machine: REACHED in cell [1, 1], goal [1, 0]).
    """
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String

    from aco_crawl.msgs.conversions import stamp_seconds
    from aco_crawl.topics import ODOM, STEERING_STATE

    def on_odom(msg):
        monitor.on_odom(odom_values(msg), stamp_seconds(msg.header.stamp))

    take_odom = client.subscribe_polled(Odometry, ODOM, on_odom)

    def on_state(msg):
        take_odom()
        monitor.on_state(msg.data)
    client.node.create_subscription(String, STEERING_STATE, on_state, _qos_of(STEERING_STATE))
    return take_odom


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
        sim = {'gui': gui, 'lockstep': lockstep, 'pipeline': lockstep, 'real_time_factor': float(rtf),
               'lockstep_timeout': 0.0,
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

        #: Samples taken in the last bulk past the end of the last advance(): the next one starts with them.
        self._later: List[dict] = []

        def on_odom(msg):
            sample = odom_sample(msg)
            newest = self._later or self.samples
            if not newest or sample['t'] > newest[-1]['t']:     # the first state may come twice
                newest.append(sample)

        def on_diagnostics(msg):
            from aco_crawl.msgs.conversions import stamp_seconds
            for status in msg.status:
                if status.name == GROUND_TRUTH_NAME:
                    self.ground_truth_status = status
                    self.ground_truth_t = stamp_seconds(msg.header.stamp)
        client.subscribe_polled(Odometry, ODOM, on_odom)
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
        samples.extend(self._later)
        self._later = []
        deadline = time.monotonic() + timeout
        last_cmd = 0.0
        while not samples or samples[-1]['t'] - samples[0]['t'] < seconds:
            self.check_alive('a node stopped')
            if time.monotonic() > deadline:
                raise self.failed(f'the run did not reach {seconds} simulated s in {timeout:.0f} s')
            self.client.spin_once(0.02)
            if self._wall0 is None and samples:
                self._wall0 = time.monotonic()
            if time.monotonic() - last_cmd > 0.5:
                self._cmd_pub.publish(self._cmd)
                last_cmd = time.monotonic()
        self._wall_s = time.monotonic() - self._wall0
        # /odom comes in bulk: the run ends at its first state ``seconds`` after the first, whatever came with it
        end = next(i for i, sample in enumerate(samples) if sample['t'] - samples[0]['t'] >= seconds)
        self._later = samples[end + 1:]
        del samples[end + 1:]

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
#: Wall s for every node of a crossing to come up.
STARTUP_TIMEOUT_S = 90.0


class CrossingRun(Session):
    """The iCub crosses a board (thesis ch. 4): the six nodes, the outcome, a summary.

    ::

        with CrossingRun(run_dir='out/board8') as run:
            run.start('board8', seed=0)                 # S to G; the bag in out/board8/bag
            while run.poll() is None:                   # an Outcome once the crossing has ended
                print(run.progress())
            run.shutdown()                              # the recorder last: the bag is complete
            print(run.summary().to_dict())              # what summary.json holds

    ``start`` runs grid_publisher (the board, the scenario), aco_planner (the seed),
    the simulator (lockstep, as fast as it can unless ``gui``, on the same board,
    starting on the start cell), cpg_gait, steering (the goal) and the recorder
    (``<run_dir>/bag`` unless ``record`` is False), each a process with the params
    file and a log ``<run_dir>/<node>.log``, all at once, and waits until each one is
    up. The simulator holds its first step until the gait, steering, the recorder and
    this client all listen to /odom, so the bag has the whole crossing; the client
    listens only once every other node is up (aco_planner subscribed to /map:
    steering's first /plan comes with the first simulated steps). What the crossing is
    and how it ends is decided by a ``crossing.CrossingMonitor`` (``monitor``) fed from
    the topics.

    ``restart`` is the restart policy: {node: most restarts} (or node names, each
    DEFAULT_MAX_RESTARTS times), only nodes of crossing.RESTARTABLE. A node of the
    policy that ends during the crossing is started again with the same command line
    (the same parameters) and the crossing goes on; ``restarts`` lists each restart.
    Any other node that ends, or one past its restarts, ends the crossing NODE_DIED.
    ``node_params`` adds or overrides parameters of a node ({'simulator': {...}}).
    ``live_port``: also start foxglove_server on that port (127.0.0.1; 0: any free one), so
    a Foxglove client watches the crossing live; scene_publisher always runs (the scene
    for viewers and the bag).

    ``repeatable``: the same seed gives the same crossing, summary and bag /odom stamp
    for stamp. Every node runs on the simulator's clock; the planner has no wall-clock
    time limit (its answer depends only on the request, the map and the seed); the
    simulator steps only once the gait has answered each state, steering each of its
    control times (after a plan in flight has landed), grid_publisher each scenario
    event (its /map out) and this client each control time (``lockstep_barriers``:
    steering_ack, grid_ack, crossing_ack). The monitor is fed in the order of
    simulated time: each /odom, steering state and contact once steering has answered
    the control time it belongs to, so the crossing ends at the same state in every
    run, and the simulation holds there (the bag ends with it). The simulation
    advances only while the script polls. A goal sent with :meth:`set_goal` and a
    click on /clicked_point come at wall times of their own: not repeatable.
    """

    client_name = 'crossing_orchestrator'
    #: Start order; shutdown goes the other way round, so the recorder stops last.
    NODE_ORDER = ('recorder', 'grid_publisher', 'aco_planner', 'cpg_gait', 'steering', 'scene_publisher',
                  'simulator')

    def __init__(self, domain_id: Optional[int] = None, run_dir: Union[str, Path, None] = None,
                 params_file: Optional[str] = PACKAGE_PARAMS, *, gui: bool = False, record: bool = True,
                 trapped_s: float = TRAPPED_S, stop_on_collision: bool = False,
                 restart: Union[Mapping[str, int], Sequence[str]] = (),
                 node_params: Optional[Mapping[str, Mapping[str, object]]] = None, repeatable: bool = False,
                 live_port: Optional[int] = None):
        self.live_port = live_port
        self.restart_policy = restart_policy_of(restart)
        super().__init__(domain_id, run_dir, params_file)
        self.gui, self.record, self.repeatable = bool(gui), bool(record), bool(repeatable)
        self.node_params = {name: dict(values) for name, values in (node_params or {}).items()}
        #: The crossing's events and the rule of its end (pure: crossing.CrossingMonitor).
        self.monitor = CrossingMonitor(None, trapped_s, stop_on_collision)
        self.crossing: Optional[Crossing] = None
        self.seed: Optional[int] = None
        self.outcome: Optional[Outcome] = None
        #: Why the crossing failed, one line (a dead node's exit and log line, the monitor's reason).
        self.reason: Optional[str] = None
        self.dead_node: Optional[str] = None
        self.error: Optional[str] = None
        #: Every restart: node, exit (how it ended), its last log line, simulated and wall s.
        self.restarts: List[Dict[str, Any]] = []
        #: Messages recovered by repairing the bag of a recorder that was killed (None: not needed).
        self.bag_repaired: Optional[int] = None
        self.bag_error: Optional[str] = None
        self.exit_codes: Dict[str, Optional[int]] = {}
        #: Wall s from start() until every node was up (None before that).
        self.startup_s: Optional[float] = None
        self._wall0: Optional[float] = None
        self._wall_end: Optional[float] = None
        self._plan_client = None
        self._watching = False          # the client subscribed (_watch: once all but the simulator are up)
        self._goal_pub = None
        self._take_odom: Optional[Callable[[], int]] = None      # repeatable: /odom polled (_watch_in_order)

    @property
    def bag_path(self) -> Path:
        return self.run_dir / 'bag'

    @property
    def wall_s(self) -> float:
        """Wall s since start() (until the end, once the crossing has ended); 0 before start()."""
        if self._wall0 is None:
            return 0.0
        return (self._wall_end if self._wall_end is not None else time.monotonic()) - self._wall0

    # -- start ----------------------------------------------------------------------------
    def start(self, board: Union[str, Path, Crossing], start: Optional[Cell] = None, goal: Optional[Cell] = None,
              *, scenario: Optional[str] = None, seed: int = 0, cell: float = CROSSING_CELL_M,
              start_heading: float = 0.0, timeout: float = STARTUP_TIMEOUT_S) -> Crossing:
        """Start every node of the crossing and wait (``timeout`` wall s at most) until each is up.

        ``board`` is a board file or a name in config/boards (or a ``crossing.Crossing``
        from ``resolve_crossing``); ``start`` and ``goal`` are cells (x, y), by default the
        board's S and G; ``cell`` is the cell size (m) of a text board; ``start_heading``
        the robot's yaw at the start (rad, map frame). Returns the crossing.

        BoardError for a board, cell or end that does not fit (nothing started);
        FileExistsError if the run folder holds a bag already (a bag is never
        overwritten); RunFailed naming the node that died or did not come up in time.
        """
        if self.crossing is not None:
            raise RuntimeError('a CrossingRun runs one crossing: make a new one for the next')
        crossing = board if isinstance(board, Crossing) else resolve_crossing(board, start, goal, scenario, cell)
        if self.record and self.bag_path.exists():
            raise FileExistsError(f'{self.bag_path} exists already (a bag is never overwritten)')
        self.crossing, self.seed = crossing, int(seed)
        self.monitor.grid = crossing.grid
        self._wall0 = time.monotonic()
        from nav_msgs.srv import GetPlan
        self._plan_client = self.client.node.create_client(GetPlan, 'plan')      # how the planner is seen up
        names = [name for name in self.NODE_ORDER if self.record or name != 'recorder']
        if self.live_port is not None:                    # the live Foxglove server, before the simulator
            names.insert(names.index('simulator'), 'foxglove_server')
        params = self._node_params(crossing, start_heading)
        for name in names:
            self.add_node(name, {**params[name], **self.node_params.get(name, {})})
        # Every node at once. The simulator holds its first step until all its /odom subscribers
        # listen, this client among them, and the client subscribes only once the others are up:
        # steering asks for its first path at the first simulated steps, and an aco_planner without
        # the map would answer NO_MAP. (Started last instead, the simulator added its own start-up
        # and discovery, 1-3 s, to every crossing's.)
        deadline = self._wall0 + timeout
        try:
            for name in names:
                self.start_node(name)
        except OSError as error:              # a run folder that cannot hold the node logs
            self._end(Outcome.NODE_DIED, reason=f'cannot start the nodes in {self.run_dir}: {error.strerror}')
            raise RunFailed(self.reason) from None
        self._wait_until_up(names[:-1], deadline)
        self._watch()
        self._wait_until_up(names, deadline)
        self.startup_s = time.monotonic() - self._wall0
        return crossing

    def _node_params(self, crossing: Crossing, start_heading: float) -> Dict[str, Dict[str, object]]:
        """Each node's parameters for ``crossing`` (before ``node_params``)."""
        board_file = str(crossing.path)
        # /odom's subscribers: cpg_gait, steering, grid_publisher (it keeps boxes off the robot), this
        # client (+ the recorder): the first state reaches every one of them.
        subscribers = 4 + int(self.record)
        (sx, sy), (gx, gy) = crossing.start_xy, crossing.goal_xy
        params = {
            # The simulator's first step waits until the recorder subscribes to /odom: look for it 4 times a second.
            'recorder': {'output': str(self.bag_path), 'use_sim_time': True, 'discovery_period': 0.25},
            # Under simulated time the scenario's event times count from the crossing's t = 0.
            'grid_publisher': {'map': board_file, 'resolution': float(crossing.grid.resolution),
                               'use_sim_time': True, **({'scenario': crossing.scenario} if crossing.scenario else {})},
            'aco_planner': {'seed': self.seed},
            'cpg_gait': {},
            'steering': {'goal_x': gx, 'goal_y': gy, 'use_sim_time': True},
            # The scene for viewers and the bag; it never counts among /odom's subscribers at the start. Its
            # messages carry the stamps of the states they show and its timer is on wall time: no /clock needed
            # (use_sim_time cost it 1.6 of 2.7 CPU s of a corner crossing, an executor wake-up every /clock).
            'scene_publisher': {},
            'foxglove_server': {'port': int(self.live_port or 0)},
            # The simulator's default board is read at 1 m cells: another cell size waits for /map.
            'simulator': {'lockstep': True, 'pipeline': True, 'real_time_factor': 1.0 if self.gui else 0.0,
                          'lockstep_timeout': 0.0,
                          'gui': self.gui, 'wait_for_subscribers': subscribers,
                          'default_board': board_file if crossing.text_board and crossing.grid.resolution == 1.0
                          else 'none',
                          'start_at_map_start': False, 'start_x': sx, 'start_y': sy,
                          'start_heading': float(start_heading)},
        }
        if self.repeatable:
            from aco_crawl.topics import CROSSING_ACK, GRID_ACK, STEERING_ACK
            params['grid_publisher']['repeatable'] = True
            params['steering'].update({'repeatable': True, 'map_barrier': True})
            # No wall-clock bound on a search (0 = none): its answer depends on the request and the seed only.
            params['aco_planner'].update({'time_limit_s': 0.0, 'use_sim_time': True})
            params['cpg_gait'].update({'repeatable': True, 'use_sim_time': True})
            params['simulator']['lockstep_barriers'] = ','.join((STEERING_ACK, GRID_ACK, CROSSING_ACK))
        return params

    def _watch(self) -> None:
        """Subscribe the client to what decides and describes the outcome, feeding the monitor."""
        from nav_msgs.msg import Path as PathMsg
        from std_msgs.msg import UInt32

        from aco_crawl.topics import COLLISION_COUNT, PLANNED_PATH
        self._watching = True
        monitor, client = self.monitor, self.client
        if self.repeatable:
            self._watch_in_order()
        else:
            watch_odom_and_states(client, monitor)
        client.subscribe(PathMsg, PLANNED_PATH, callback=lambda msg: monitor.on_plan(len(msg.poses)))
        if not self.repeatable:
            client.subscribe(UInt32, COLLISION_COUNT, callback=lambda msg: monitor.on_collisions(msg.data))
        else:
            from sensor_msgs.msg import TimeReference

            from aco_crawl.topics import STEERING_ACK
            # Last: steering's states and the contacts and /odom of a control time come before its answer.
            client.subscribe(TimeReference, STEERING_ACK, callback=self._on_steering_ack)

    def _watch_in_order(self) -> None:
        """Repeatable: hold /odom, steering's states and the contacts until steering answers their control time."""
        from geometry_msgs.msg import PointStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import TimeReference
        from std_msgs.msg import String

        from aco_crawl.msgs.conversions import stamp_seconds
        from aco_crawl.topics import COLLISIONS, CROSSING_ACK, ODOM, STEERING_STATE
        self._odoms: List = []               # (stamp, values) not yet given to the monitor
        self._states: List[str] = []         # steering states since its last answer
        self._contacts: List[float] = []     # stamps of contacts not yet counted
        self._answers: List = []             # steering's answers (handled, until) waiting for their /odom
        self._newest_odom = -math.inf
        self._collisions = 0
        self._ack_pub = self.client.publisher(TimeReference, CROSSING_ACK)

        def on_odom(msg):
            t = stamp_seconds(msg.header.stamp)
            if t > self._newest_odom:           # a state re-sent at the start comes once
                self._newest_odom = t
                self._odoms.append((t, odom_values(msg)))
                self._release()

        def on_state(msg):
            if self._answered or self._answers:
                self._states.append(msg.data)       # dated by steering's next answer
            else:
                self.monitor.on_state(msg.data)     # before steering's first answer: at t = 0 all the same
        self._answered = False
        # Polled (taken in bulk after each spin, and at each answer): a spin per /odom cost the client about as
        # much CPU as the rest of its work.
        self._take_odom = self.client.subscribe_polled(Odometry, ODOM, on_odom)
        self._state_sub = self.client.node.create_subscription(String, STEERING_STATE, on_state,
                                                               _qos_of(STEERING_STATE))
        self.client.subscribe(PointStamped, COLLISIONS,
                              callback=lambda msg: self._contacts.append(stamp_seconds(msg.header.stamp)))

    def _on_steering_ack(self, msg) -> None:
        from aco_crawl.msgs.barrier import barrier_times
        # Steering publishes a control step's states before its answer, and they arrive in that order,
        # but this client's SingleThreadedExecutor takes ready topics in its own order: on a loaded
        # machine the answer could be taken first and its states dated a control step late (a crossing
        # walled in was TRAPPED at 7.1 or 7.2 simulated s). Take the states already here first.
        for state, _ in take_waiting(self._state_sub):
            self._state_sub.callback(state)
        self._answers.append(barrier_times(msg))
        self._take_odom()            # the /odom of the answered control time came before the answer
        self._release()

    def _release(self) -> None:
        """Give the monitor what steering has answered (in stamp order); answer it unless the crossing ended."""
        from aco_crawl.msgs.barrier import barrier_msg
        monitor = self.monitor
        while self._answers and self._answers[0][0] <= self._newest_odom + 1e-9 and self.outcome is None:
            handled, until = self._answers.pop(0)
            if not self._answered:
                # Which of steering's states before the start the client saw depends on when it matched
                # the latched topic: the crossing's states begin with steering's state at its first answer.
                self._answered = True
                first = (self._states or [monitor.state.value if monitor.state else None])[-1]
                monitor.states.clear()
                self._states = [first] if first is not None else []
            while self._odoms and self._odoms[0][0] <= handled + 1e-9:
                t, values = self._odoms.pop(0)
                monitor.on_odom(values, t)
            for state in self._states:
                monitor.on_state(state)
            self._states = []
            counted = [t for t in self._contacts if t <= handled + 1e-9]
            if counted:
                self._contacts = [t for t in self._contacts if t > handled + 1e-9]
                self._collisions += len(counted)
                monitor.on_collisions(self._collisions)
            if monitor.decide(time.monotonic()) is not None:
                return                   # the crossing ends here: the simulation holds at this state
            self._ack_pub.publish(barrier_msg(handled, until, self.client_name))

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
        if name == 'steering':                     # its latched state reached the client, once it listens
            return publishes('steering_state') and (not self._watching or self.monitor.state is not None)
        if name == 'scene_publisher':
            return publishes('robot_description') and subscribes('map')
        if name == 'foxglove_server':
            return subscribes('map')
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
                self._end(Outcome.TIMED_OUT, reason=f'not up within {self.wall_s:.0f} s: {", ".join(waiting)}')
                raise RunFailed(self.reason)
            self.client.spin_once(0.05)

    # -- while it runs ----------------------------------------------------------------------
    @property
    def state(self) -> Optional[State]:
        """Return steering's newest state; None before the first."""
        return self.monitor.state

    @property
    def replans(self) -> int:
        return self.monitor.replans

    @property
    def sim_s(self) -> float:
        return self.monitor.sim_s

    def progress(self) -> Progress:
        """Return the crossing's feedback now: simulated s, the trunk's cell, steering's state, replans, collisions."""
        return self.monitor.progress(self.wall_s)

    def poll(self, timeout: float = 0.05) -> Optional[Outcome]:
        """Handle what arrived (waiting ``timeout`` s at most) and return the outcome once the crossing has ended.

        None while it goes on. A node that died is restarted under the restart
        policy, or ends the crossing NODE_DIED.
        """
        if self.outcome is None:
            self.client.spin_once(timeout)
            self._decide()
        return self.outcome

    def set_goal(self, goal: Cell) -> None:
        """Send steering a new goal cell (a PoseStamped on goal_pose, as RViz's "2D Goal Pose"); the crossing goes on.

        BoardError for a cell that is not a free cell of the board (as loaded; steering
        refuses one that a scenario or a click has made an obstacle since, and says so in
        its log). The summary's goal_cell is the newest goal.
        """
        from dataclasses import replace

        from geometry_msgs.msg import PoseStamped

        from aco_crawl.topics import GOAL_POSE
        if self.crossing is None:
            raise RuntimeError('set_goal() before start(): give the goal to start()')
        goal = tuple(int(v) for v in goal)
        problem = check_cells(self.crossing.grid, self.crossing.start_cell, goal)
        if problem.code is not None:
            raise BoardError(problem.message)
        if self._goal_pub is None:
            self._goal_pub = self.client.publisher(PoseStamped, GOAL_POSE)
            self.client.wait_for_subscribers(self._goal_pub, 5.0)
        msg = PoseStamped()
        msg.header.frame_id = self.crossing.grid.frame_id
        msg.pose.position.x, msg.pose.position.y = self.crossing.grid.cell_center(goal)
        msg.pose.orientation.w = 1.0
        self._goal_pub.publish(msg)
        self.crossing = replace(self.crossing, goal_cell=goal)

    def is_done(self) -> bool:
        """Whether the crossing has ended (:attr:`outcome` is set)."""
        return self.outcome is not None

    def wait_for_outcome(self, timeout: float, on_progress: Optional[Callable[[Progress], None]] = None,
                         progress_period: float = 1.0) -> Outcome:
        """Poll until the crossing ends (an :class:`Outcome`) or ``timeout`` wall s pass (TIMED_OUT).

        ``on_progress`` gets a :class:`Progress` every ``progress_period`` wall s and on
        every steering state change, and once more at the end.
        """
        deadline = time.monotonic() + timeout
        told, told_state = -math.inf, None
        outcome = self.outcome
        while outcome is None:
            outcome = self.poll()
            if outcome is None and time.monotonic() > deadline:
                outcome = self._end(Outcome.TIMED_OUT, reason=f'not ended within {timeout:g} wall s')
            if on_progress is not None and (outcome is not None or self.state is not told_state
                                            or time.monotonic() - told >= progress_period):
                told, told_state = time.monotonic(), self.state
                on_progress(self.progress())
        return outcome

    def _decide(self) -> Optional[Outcome]:
        for node in self.nodes.dead():
            if not self._restart(node):
                return self._end(Outcome.NODE_DIED, node.name)
        decision = self.monitor.decide(time.monotonic())
        if decision is None:
            return None
        outcome, reason = decision             # (outcome, reason): not a dead node's name
        return self._end(outcome, reason=reason)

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
                              'sim_s': round(self.sim_s, 3), 'wall_s': round(self.wall_s, 2)})
        self.monitor.restarted(time.monotonic())
        self.nodes.restart(node.name)
        return True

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

    def summary(self) -> Summary:
        """Return what the crossing holds now as a crossing.Summary (its to_dict() is summary.json); at any time."""
        monitor, crossing = self.monitor, self.crossing
        summary = Summary(
            outcome=self.outcome, reached_goal=monitor.reached, collisions=monitor.collisions,
            replans=monitor.replans, sim_s=round(monitor.sim_s, 3), wall_s=round(self.wall_s, 2),
            startup_s=round(self.startup_s, 2) if self.startup_s is not None else None,
            planned_cells=monitor.plans[0] if monitor.plans else 0, plans=len(monitor.plans),
            trajectory_length_m=round(monitor.way.length, 3),
            bag=str(self.bag_path) if self.record else None, states=[state for state, _ in monitor.states],
            seed=self.seed, domain_id=self.domain_id, reason=self.reason, dead_node=self.dead_node,
            error=self.error, restarts=list(self.restarts) if self.restart_policy else None,
            bag_repaired=self.bag_repaired, bag_error=self.bag_error, exit_codes=dict(self.exit_codes))
        if crossing is not None:
            summary.board, summary.cell_m = str(crossing.path), crossing.grid.resolution
            summary.start_cell, summary.goal_cell = list(crossing.start_cell), list(crossing.goal_cell)
            summary.final_cell = list(monitor.cell) if monitor.cell is not None else None
            summary.scenario = crossing.scenario or None
        return summary
