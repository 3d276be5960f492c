"""recorder: every topic (or the chosen ones) into a rosbag2 bag with MCAP storage (aco_crawl.bag).

Raw subscriptions: the serialized messages go to the bag, never deserialized.
Topics are discovered every ``discovery_period`` s, so topics that appear while
it runs are recorded too; each is subscribed with its publishers' offered QoS (a
latched /map gets a transient-local subscription and so its last message).

The messages wait in their subscriptions (up to SUBSCRIPTION_DEPTH each; no
executor waits on them: ros_common.Polled) and every ``take_period`` s of wall
time the node takes all that came, in the order DDS received them, and queues
them for the bag's writer thread. A message taken by the executor one at a time
cost about 0.58 ms of CPU (rclpy's SingleThreadedExecutor rebuilds its wait set
for each); taken in bulk, a fraction of that. Each message is stamped with its
reception time (``bag.receive_times``: the MCAP publish time, system clock) and,
as the MCAP log time, the node's clock at its reception: under ``use_sim_time``
the simulated time of the newest /clock received before it (0 before the
first; the node takes /clock itself, in bulk with the rest, and switches rclpy's
own /clock subscription off), else the system time. SIGINT and SIGTERM take what is
still waiting, then close the bag.
"""
import importlib
from datetime import datetime
from pathlib import Path
from time import time_ns
from typing import Iterator, List, Tuple

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from aco_crawl.bag import BackgroundBagWriter, BagError, is_known_type
from aco_crawl.live import cdr_stamp
from aco_crawl.ros_common import ConfigError, Polled, declare, declare_topic_names, run_node, take_waiting
from aco_crawl.topics import CLOCK, QOS, with_depth

#: Messages a subscription holds between two takes: a burst (or a stall of the node) of this many is never dropped.
SUBSCRIPTION_DEPTH = 200
#: Seconds the bag may take to write what is queued and close on shutdown.
CLOSE_TIMEOUT_S = 10.0


def get_message(msgtype: str):
    """Return the rclpy message class of ``pkg/msg/Name`` (rosidl_runtime_py's, which the PyPI wheels lack)."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def new_topics(node: Node, taken, skipped: set, wanted: List[str], excluded: List[str],
               doing: str) -> Iterator[Tuple[str, str, list]]:
    """Yield (topic, type, its publishers' infos) of each topic of the graph not yet ``taken`` that can be had.

    Left out: topics ``taken`` or ``skipped``, ``excluded``, not ``wanted`` (if any
    are), and those with no publisher yet (the offered QoS is not known). A topic
    of several types or of one without a Jazzy definition is added to ``skipped``,
    with one warning ('not <doing> /topic: ...').
    """
    for topic, types in node.get_topic_names_and_types():
        if topic in taken or topic in skipped or topic in excluded or (wanted and topic not in wanted):
            continue
        publishers = node.get_publishers_info_by_topic(topic)
        if not publishers:
            continue
        if len(types) != 1 or not is_known_type(types[0]) or not Recorder.importable(types[0]):
            skipped.add(topic)
            node.get_logger().warning(f'not {doing} {topic}: type {" or ".join(types)} '
                                      f'(one type with a Jazzy definition is needed)')
            continue
        yield topic, types[0], publishers


def subscription_qos(offered: List[QoSProfile]) -> QoSProfile:
    """Return the QoS that receives from every publisher: reliable and transient local only if all offer it."""
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def qos_mapping(qos: QoSProfile) -> dict:
    """Return a publisher's offered QoS as rosbag2's metadata has it (offered_qos_profiles)."""
    def duration(d) -> dict:
        sec, nsec = divmod(min(d.nanoseconds, 2**63 - 1), 10**9)
        return {'sec': int(sec), 'nsec': int(nsec)}
    return {'history': int(qos.history), 'depth': int(qos.depth), 'reliability': int(qos.reliability),
            'durability': int(qos.durability), 'deadline': duration(qos.deadline),
            'lifespan': duration(qos.lifespan), 'liveliness': int(qos.liveliness),
            'liveliness_lease_duration': duration(qos.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions)}


class Recorder(Node):
    def __init__(self):
        super().__init__('recorder')
        output = declare(self, 'output', '',
                         'bag directory to create ("" = bag_<date> in the current directory); '
                         'an existing one is refused')
        self.wanted = declare_topic_names(self, 'topics', 'topics to record ([] = every topic, also those that '
                                          'appear while recording)')
        self.excluded = declare_topic_names(self, 'exclude', 'topics never recorded')
        period = declare(self, 'discovery_period', 1.0, 'seconds between looks for new topics', lo=0.05, hi=3600.0)
        take_period = declare(self, 'take_period', 0.02, 'seconds (wall) between two takes of every message that '
                              'came, in the order of reception; each topic holds %d meanwhile' % SUBSCRIPTION_DEPTH,
                              lo=0.001, hi=1.0, read_only=True)
        self.path = Path(output or datetime.now().strftime('bag_%Y_%m_%d-%H_%M_%S'))
        if self.path.exists():
            raise ConfigError(f'output {str(self.path)!r} exists already (a bag is never overwritten)')
        self.bag = None             # opened by the first discovery: building the node writes nothing
        self.recorded = {}          # topic -> subscription
        self.skipped = set()        # topics that cannot be recorded (told once)
        self.polled = Polled()
        # Under simulated time, the log time of a message is the /clock newest at its reception: the
        # /clock messages, taken with the rest, say when each simulated time began (system ns, sim ns).
        self.clock_sub = None
        self.sim_ns = None
        if self.get_parameter('use_sim_time').value:
            from rosgraph_msgs.msg import Clock as ClockMsg
            self.clock_sub = self.create_subscription(ClockMsg, CLOCK, lambda *_: None,
                                                      with_depth(QOS[CLOCK], SUBSCRIPTION_DEPTH), raw=True,
                                                      callback_group=self.polled)
            # The node never reads its own clock: rclpy's /clock subscription for it (the TimeSource's) would
            # only wake the executor at every /clock, 40 times a simulated second (in scene_publisher, which
            # had one too, that cost 1.6 of its 2.7 CPU s of a corner crossing). Switched off.
            self._time_source.ros_time_is_active = False
            self.sim_ns = 0         # before the first /clock: time 0, as ROS time under use_sim_time
        # Discovery on the steady clock: a simulation's /clock that stops must not stop it.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(period, self.discover, clock=steady)
        self.first = self.create_timer(0.01, self.discover, clock=steady)
        self.create_timer(take_period, self.take, clock=steady)

    def open_bag(self) -> None:
        try:
            self.bag = BackgroundBagWriter(self.path)
        except BagError as error:
            raise ConfigError(str(error)) from None       # out of the spin: one line, exit 2
        self.get_logger().info(f'recording to {self.path} ({", ".join(self.wanted) or "every topic"}'
                               f'{", except " + ", ".join(self.excluded) if self.excluded else ""})')

    def discover(self) -> None:
        if self.first is not None:
            self.destroy_timer(self.first)
            self.first = None
        if self.bag is None:
            self.open_bag()
        for topic, msgtype, publishers in new_topics(self, self.recorded, self.skipped, self.wanted, self.excluded,
                                                     'recording'):
            offered = [p.qos_profile for p in publishers]
            qos = subscription_qos(offered)
            self.bag.add_topic(topic, msgtype, [qos_mapping(q) for q in offered])
            self.recorded[topic] = self.create_subscription(get_message(msgtype), topic, lambda *_: None, qos,
                                                            raw=True, callback_group=self.polled)
            self.get_logger().info(f'recording {topic} ({msgtype}, {qos.reliability.name.lower()}, '
                                   f'{qos.durability.name.lower()})')

    @staticmethod
    def importable(msgtype: str) -> bool:
        try:
            get_message(msgtype)
            return True
        except (ImportError, AttributeError, ValueError):
            return False

    def take(self) -> None:
        """Queue every message that came since the last take for the bag, in the order of reception."""
        if self.bag is None:
            return
        came = [(info.get('received_timestamp') or time_ns(), topic, data)
                for topic, subscription in self.recorded.items() for data, info in take_waiting(subscription)]
        came.sort(key=lambda message: message[0])
        ticks = []                  # (received, simulated ns) of each /clock, in the order of reception
        if self.clock_sub is not None:
            for data, info in take_waiting(self.clock_sub):
                stamp = cdr_stamp(data)
                if stamp is not None:
                    ticks.append((info.get('received_timestamp') or time_ns(), stamp[0] * 10**9 + stamp[1]))
            ticks.sort()
        write, k = self.bag.write, 0
        for received, topic, data in came:
            if self.clock_sub is None:
                write(topic, received, data, received)
                continue
            while k < len(ticks) and ticks[k][0] <= received:
                self.sim_ns = max(self.sim_ns, ticks[k][1])
                k += 1
            write(topic, self.sim_ns, data, received)
        for _, sim_ns in ticks[k:]:
            self.sim_ns = max(self.sim_ns, sim_ns)

    def on_stop(self) -> None:
        """Take what is still waiting once a signal ended the spin (the bag closes in destroy_node)."""
        self.take()

    def destroy_node(self) -> None:
        """Close the bag (also after a signal shut the context down), log the messages per topic."""
        bag, self.bag = getattr(self, 'bag', None), None
        if bag is not None:
            closed = bag.close(CLOSE_TIMEOUT_S)
            counts = ', '.join(f'{topic} {n}' for topic, n in sorted(bag.counts.items())) or 'no messages'
            logger = self.get_logger()
            if closed:
                logger.info(f'closed {bag.path}: {counts}')
            else:
                logger.error(f'{bag.path} not closed within {CLOSE_TIMEOUT_S:g} s: {counts}')
            if bag.error is not None:
                logger.warning(f'bag writer: {bag.error}')
        super().destroy_node()


def main(args=None):
    run_node(Recorder, args, 'recorder', events_executor=False)     # raw subscriptions: see make_executor


if __name__ == '__main__':
    main()
