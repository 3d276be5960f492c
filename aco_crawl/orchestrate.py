"""Run aco_crawl from a script: node processes with log files, a client node, bounded waits.

In the spirit of nav2_simple_commander's BasicNavigator, a script reads like
the experiment it runs::

    with CrawlRun() as crawl:                 # cpg_gait and simulator, lockstep, on an empty floor
        figures = crawl.run(10.0, forward=0.5, turn=0.0)

- ``RosClient``: an rclpy node in a Context of its own, on a given domain
  (``rclpy.init(context=..., domain_id=...)``; the process environment is not
  rewritten): subscribe, publish, call a service, wait for a subscriber, spin
  until a condition — every wait bounded by a timeout.
- ``Session``: the node processes of one run (``process.NodeGroup``, each
  logging to ``<run_dir>/<node>.log``) and a ``RosClient`` on their domain;
  a node that dies turns into ``RunFailed`` with the last line of its log.
- ``CrawlRun``: a ``Session`` that crawls the iCub under a constant /cmd_vel
  and summarises the odometry (``analysis.crawl_metrics``).
"""
import os
import time
from pathlib import Path
from typing import Callable, List, Mapping, Optional, Union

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
    """cpg_gait and simulator crawling under a constant /cmd_vel: ``with CrawlRun() as c: c.run(10, 0.3, 0)``.

    Lockstep and as fast as possible on an empty floor by default (real time with
    ``gui``): the quick check measures the gait, not a board's walls.
    """

    client_name = 'crawl_driver'

    def __init__(self, gui: bool = False, lockstep: bool = True, real_time_factor: Optional[float] = None,
                 gait_params: Optional[dict] = None, sim_params: Optional[dict] = None,
                 domain_id: Optional[int] = None, run_dir: Union[str, Path, None] = None):
        super().__init__(domain_id, run_dir)
        rtf = real_time_factor if real_time_factor is not None else (1.0 if gui else 0.0)
        # The gait and this driver both see the first state: runs are repeatable.
        sim = {'gui': gui, 'lockstep': lockstep, 'real_time_factor': float(rtf), 'lockstep_timeout': 0.0,
               'default_board': 'none', 'wait_for_subscribers': 2}
        sim.update(sim_params or {})
        self.gait = self.add_node('cpg_gait', gait_params or {})
        self.sim = self.add_node('simulator', sim)

    def run(self, seconds: float, forward: float, turn: float, timeout: Optional[float] = None) -> dict:
        """Crawl ``seconds`` simulated seconds under a constant /cmd_vel; return the summary."""
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from std_msgs.msg import UInt32

        from aco_crawl.analysis.crawl_metrics import summarise
        from aco_crawl.topics import CMD_VEL, COLLISION_COUNT, ODOM
        client = self.client
        samples = []

        def on_odom(msg):
            sample = odom_sample(msg)
            if not samples or sample['t'] > samples[-1]['t']:     # the first state may come twice
                samples.append(sample)
        client.subscribe(Odometry, ODOM, callback=on_odom)
        collisions = client.subscribe(UInt32, COLLISION_COUNT)
        pub = client.publisher(Twist, CMD_VEL)
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = float(forward), float(turn)
        # The gait first, with the command in hand, then the simulator: the crawl starts at t = 0.
        self.start_node('cpg_gait')
        if not client.spin_until(lambda: pub.get_subscription_count() > 0 or not self.gait.alive, 30.0) \
                or not self.gait.alive:
            raise self.failed('cpg_gait did not subscribe to /cmd_vel')
        for _ in range(5):
            pub.publish(cmd)
            client.spin_once(0.05)
        self.start_node('simulator')
        timeout = timeout if timeout is not None else 60.0 + 3.0 * seconds
        deadline = time.monotonic() + timeout
        wall0 = None
        last_cmd = 0.0
        while not samples or samples[-1]['t'] - samples[0]['t'] < seconds:
            self.check_alive('a node stopped')
            if time.monotonic() > deadline:
                raise self.failed(f'the run did not reach {seconds} simulated s in {timeout:.0f} s')
            client.spin_once(0.05)
            if wall0 is None and samples:
                wall0 = time.monotonic()
            if time.monotonic() - last_cmd > 0.5:
                pub.publish(cmd)
                last_cmd = time.monotonic()
        wall = time.monotonic() - wall0
        return summarise(samples, wall, collisions[-1].data if collisions else 0)
