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
"""
import os
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Union

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile

from aco_crawl.process import LOCALHOST_ENV, NodeGroup, NodeProcess, default_domain_id, ros_env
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
    from aco_crawl.nodes.conversions import quaternion_to_rpy, stamp_seconds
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

        from aco_crawl.nodes.diagnostics import GROUND_TRUTH_NAME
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
            from aco_crawl.nodes.conversions import stamp_seconds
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
        from aco_crawl.nodes.diagnostics import status_values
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
