"""foxglove_server: every topic of the run, live over the Foxglove WebSocket protocol (foxglove-sdk), no ROS needed.

A browser or the Foxglove app connects to ws://127.0.0.1:8765 (``host``,
``port``) and sees every topic as a channel, as with foxglove_bridge on a ROS
install: its schema the message definition in the ros2msg encoding, its
messages the CDR bytes this node receives on a raw subscription (never
deserialized; aco_crawl.live). Topics are discovered every
``discovery_period`` s and advertised at once; like foxglove_bridge, the node
subscribes to a topic (with its publishers' offered QoS) only while a client
is subscribed to its channel, so a server nobody watches costs the run almost
nothing. Latched topics (/map, /robot_description, the board markers, the
pheromone, ...) are always subscribed, and their last message is sent again to
a client that subscribes later, as a late ROS subscriber would get it. The
meshes of /robot_description and /robot_markers come through the protocol's
assets capability: a ``package://iCub/...`` URI is resolved within icub-models
(aco_crawl.scene.resolve_package_uri), anything else is refused.

The server binds to 127.0.0.1 by default; another ``host`` (e.g. 0.0.0.0)
serves other machines. A port in use ends the node with one line at start-up.
What a client does (a wrong subprotocol, a malformed request, a disconnect
in the middle of a message, an asset outside the package) is the server's
business: the run never waits for a client, and a slow one loses the oldest
messages (``message_backlog``).

A stream (a topic the stack publishes every state: /odom, /joint_states, the
loads, /tf, the link markers, /clock ...) goes out at most ``stream_rate_hz``
times a wall second, its newest message each time: the simulation runs several
times faster than real time, and a viewer draws at screen rates. The node then
takes nothing else of it: a stream's subscription keeps only its newest message
(depth 1) and is never waited on by the executor (ros_common.Polled); a timer takes it.
Each message taken from rclpy costs the server about 0.45 ms of CPU, so this is
what bounds its cost. ``stream_rate_hz:=0.0`` sends every message as it comes.
Other topics (latched, steering's states, contacts, diagnostics) go out whole.

With ``follow_start`` the odometry is
subscribed only once a /joint_states stamp has moved on (the simulation runs;
/joint_states is watched until then), so the server never counts among the
/odom subscribers a simulator's ``wait_for_subscribers`` holds its start for.
"""
import threading
from collections import Counter
from dataclasses import dataclass
from time import time_ns
from typing import Dict, List, Optional

import foxglove
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile

from aco_crawl import live
from aco_crawl.nodes.recorder import get_message, new_topics, subscription_qos
from aco_crawl.ros_common import ConfigError, Polled, declare, declare_topic_names, run_node, take_newest
from aco_crawl.scene import StartWatch
from aco_crawl.topics import JOINT_STATES, NEWEST_ONLY, ODOM, QOS, STREAM_QOS, with_depth


class ClientSubscriptions(foxglove.websocket.ServerListener):
    """How many clients are subscribed to each topic, and which topics were subscribed to since the last look."""

    def __init__(self):
        self.lock = threading.Lock()
        self.count: Counter = Counter()
        self.new: List[str] = []

    def on_subscribe(self, client, channel) -> None:
        with self.lock:
            self.count[channel.topic] += 1
            self.new.append(channel.topic)

    def on_unsubscribe(self, client, channel) -> None:
        with self.lock:
            self.count[channel.topic] = max(0, self.count[channel.topic] - 1)

    def take(self):
        """Return (topics with a client now, topics subscribed to since the last call)."""
        with self.lock:
            new, self.new = self.new, []
            return {topic for topic, n in self.count.items() if n > 0}, new


@dataclass
class Served:
    """A topic served: its channel, its ROS type and QoS, its subscription while there is one."""

    channel: foxglove.Channel
    msgtype: str
    qos: QoSProfile
    subscription: Optional[object] = None

    @property
    def latched(self) -> bool:
        return self.qos.durability == DurabilityPolicy.TRANSIENT_LOCAL


def is_stream(topic: str) -> bool:
    """Whether ``topic`` is one the stack publishes every state (its QoS is topics.STREAM_QOS), any namespace."""
    parts = topic.strip('/').split('/')
    return any(QOS.get('/'.join(parts[i:])) is STREAM_QOS for i in range(len(parts)))


def relative(topic: str) -> str:
    """Return a topic's last name (/icub/odom -> odom, /load/l_hand -> l_hand)."""
    return topic.rsplit('/', 1)[-1]


class FoxgloveServer(Node):
    def __init__(self):
        super().__init__('foxglove_server')
        host = declare(self, 'host', live.DEFAULT_HOST, 'address the WebSocket server binds to (127.0.0.1: this '
                       'machine only; 0.0.0.0 serves every interface)', read_only=True)
        port = declare(self, 'port', live.DEFAULT_PORT, 'TCP port of the WebSocket server (0: any free port, '
                       'logged)', lo=0, hi=65535, read_only=True)
        self.wanted = declare_topic_names(self, 'topics', 'topics to serve ([] = every topic, also those that '
                                          'appear later)')
        self.excluded = declare_topic_names(self, 'exclude', 'topics never served')
        period = declare(self, 'discovery_period', 1.0, 'seconds between looks for new topics', lo=0.05, hi=3600.0)
        backlog = declare(self, 'message_backlog', 1024, 'messages queued per client; a slower client loses the '
                          'oldest', lo=16, hi=1000000, read_only=True)
        self.follow_start = declare(self, 'follow_start', True, 'serve the odometry only once the simulation runs '
                                    '(a /joint_states stamp has moved on): a viewer never holds or releases a '
                                    'simulator\'s start', read_only=True)
        rate = declare(self, 'stream_rate_hz', 20.0, 'most messages a wall second sent of each stream (a topic '
                       'published every state: /odom, /joint_states, the loads, /tf ...), its newest each time; '
                       '0 = every message as it comes', lo=0.0, hi=1000.0, read_only=True)
        self.polled = Polled() if rate > 0.0 else None
        self.watchers = ClientSubscriptions()
        self.latched: Dict[str, bytes] = {}    # topic -> its last message, for a client that subscribes later
        try:
            self.server = foxglove.start_server(name='aco_crawl', host=host, port=port, asset_handler=live.asset,
                                                server_listener=self.watchers, message_backlog_size=backlog)
        except Exception as error:          # the SDK's own error type: a port in use, an address not here
            raise ConfigError(f'cannot serve on {host}:{port}: {error}') from None
        self.served: Dict[str, Served] = {}
        self.skipped = set()
        self.start = StartWatch()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(period, self.discover, clock=steady)
        self.create_timer(0.1, self.follow_clients, clock=steady)
        if self.polled is not None:
            self.create_timer(1.0 / rate, self.take_streams, clock=steady)
        self.get_logger().info(f'serving every topic on ws://{host}:{self.server.port} (Foxglove WebSocket '
                               f'protocol, ros2msg schemas, CDR messages, package://iCub assets)')

    def discover(self) -> None:
        """Advertise a channel for every new topic with one known type."""
        for topic, msgtype, publishers in new_topics(self, self.served, self.skipped, self.wanted, self.excluded,
                                                     'serving'):
            schema = foxglove.Schema(name=msgtype, encoding=live.SCHEMA_ENCODING, data=live.ros2msg_schema(msgtype))
            self.served[topic] = Served(foxglove.Channel(topic, schema=schema, message_encoding=live.MESSAGE_ENCODING),
                                        msgtype, subscription_qos([p.qos_profile for p in publishers]))
            self.get_logger().info(f'serving {topic} ({msgtype})')
        self.follow_clients()

    def follow_clients(self) -> None:
        """Subscribe to what clients watch (and to latched topics), unsubscribe from the rest; replay latched."""
        watched, new = self.watchers.take()
        for topic, served in self.served.items():
            held = self.follow_start and relative(topic) == ODOM and not self.start.running
            watching = self.follow_start and relative(topic) == relative(JOINT_STATES) and not self.start.running
            want = not held and (served.latched or watching or topic in watched)
            if want and served.subscription is None:
                qos, group = served.qos, None
                if self.polled is not None and not served.latched and is_stream(topic):
                    qos, group = with_depth(qos, NEWEST_ONLY), self.polled
                served.subscription = self.create_subscription(get_message(served.msgtype), topic,
                                                               self.forward(topic, served), qos, raw=True,
                                                               callback_group=group)
            elif not want and served.subscription is not None:
                self.destroy_subscription(served.subscription)
                served.subscription = None
        for topic in dict.fromkeys(new):
            if topic in self.latched:
                self.served[topic].channel.log(self.latched[topic], log_time=time_ns())

    def take_streams(self) -> None:
        """Send each polled stream's newest message, if a new one came."""
        for served in list(self.served.values()):
            subscription = served.subscription
            if subscription is not None and subscription.callback_group is self.polled:
                taken = take_newest(subscription)
                if taken is not None:
                    subscription.callback(*taken)

    def forward(self, topic: str, served: Served):
        """Return the raw callback of ``topic``: the CDR bytes to the channel (and kept, if latched)."""
        log, latched = served.channel.log, served.latched
        watch = self.follow_start and relative(topic) == relative(JOINT_STATES)

        def on_message(data: bytes, info: dict) -> None:
            log(data, log_time=info.get('received_timestamp') or time_ns())
            if latched:
                self.latched[topic] = data
            if watch and self.start.seen(live.cdr_stamp(data)):
                self.follow_clients()        # the simulation runs: the odometry now
        return on_message

    def destroy_node(self) -> None:
        server, self.server = getattr(self, 'server', None), None
        if server is not None:
            server.stop()
        super().destroy_node()


def main(args=None):
    run_node(FoxgloveServer, args, 'foxglove_server', events_executor=False)    # raw subscriptions


if __name__ == '__main__':
    main()
