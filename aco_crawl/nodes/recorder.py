"""recorder: every topic (or the chosen ones) into a rosbag2 bag with MCAP storage (aco_crawl.bag).

Raw subscriptions: the serialized messages go to the bag as they come, never
deserialized. Topics are discovered every ``discovery_period`` s, so topics that
appear while it runs are recorded too; each is subscribed with its publishers'
offered QoS (a latched /map gets a transient-local subscription and so its last
message). Each message is stamped with the node clock at reception (simulated
time under ``use_sim_time``) and keeps its reception time on the system clock as
the MCAP publish time (``bag.receive_times``). SIGINT and SIGTERM close the bag.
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
from aco_crawl.ros_common import ConfigError, declare, declare_topic_names, run_node

#: Messages a subscription holds for the writer: a burst of this many is never dropped.
SUBSCRIPTION_DEPTH = 100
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
        self.path = Path(output or datetime.now().strftime('bag_%Y_%m_%d-%H_%M_%S'))
        if self.path.exists():
            raise ConfigError(f'output {str(self.path)!r} exists already (a bag is never overwritten)')
        self.bag = None             # opened by the first discovery: building the node writes nothing
        self.recorded = {}          # topic -> subscription
        self.skipped = set()        # topics that cannot be recorded (told once)
        # Discovery on the steady clock: a simulation's /clock that stops must not stop it.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(period, self.discover, clock=steady)
        self.first = self.create_timer(0.01, self.discover, clock=steady)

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
            self.recorded[topic] = self.create_subscription(get_message(msgtype), topic, self.writer_of(topic),
                                                            qos, raw=True)
            self.get_logger().info(f'recording {topic} ({msgtype}, {qos.reliability.name.lower()}, '
                                   f'{qos.durability.name.lower()})')

    @staticmethod
    def importable(msgtype: str) -> bool:
        try:
            get_message(msgtype)
            return True
        except (ImportError, AttributeError, ValueError):
            return False

    def writer_of(self, topic: str):
        """Return the raw callback of ``topic``: stamp the serialized message, queue it for the bag."""
        clock, write = self.get_clock(), self.bag.write

        def on_message(data: bytes, info: dict) -> None:
            write(topic, clock.now().nanoseconds, data, info.get('received_timestamp') or time_ns())
        return on_message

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
