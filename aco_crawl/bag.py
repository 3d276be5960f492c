"""Rosbag2 bags in MCAP storage, written from serialized (CDR) messages and read back — no rclpy here.

A bag is what ``ros2 bag record -s mcap`` makes on Jazzy: a directory with
``<name>.mcap`` and ``metadata.yaml`` (rosbag2 metadata version 9), so ``ros2 bag
info``/``ros2 bag play`` and Foxglove read it. Writing goes through the rosbags
library (``rosbags.rosbag2.Writer``, MCAP storage); the MCAP schemas are the
Jazzy message definitions of rosbags' typestore (``Stores.ROS2_JAZZY``).

Timestamps: every message has the two MCAP times. ``log_time`` is the time the
caller gives (the recorder's node clock at reception: simulated time under
``use_sim_time``), which rosbag2 plays back by and rosbags reads as *the*
timestamp; ``publish_time`` holds a second time of the caller's (the recorder:
the middleware's reception time on the system clock), read with
:func:`receive_times`. rosbags alone writes the log time twice.

A recorder that is killed (SIGKILL, a power cut) never closes its bag: the
``.mcap`` lacks its summary and footer and there is no ``metadata.yaml``, so no
reader opens it. rosbags' MCAP storage keeps messages in memory until a chunk
of 1 MiB is full; :class:`BagWriter` closes the chunk and flushes the file
every ``flush_period_s`` (:data:`FLUSH_PERIOD_S`), so everything up to the last
flush is on disk in complete chunks, and :func:`repair` rewrites such a bag
into a complete one with those messages (``python -m aco_crawl.bag repair DIR``).
"""
import io
import queue
import struct
import sys
import threading
import time
from functools import lru_cache
from pathlib import Path
from typing import Dict, Iterator, List, NamedTuple, Optional, Sequence, Tuple, Union

from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import McapWriter, write_record, write_uint16, write_uint32, write_uint64
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

#: Seconds between chunk flushes: what a killed recorder loses at most.
FLUSH_PERIOD_S = 1.0
#: rosbag2 metadata version of Jazzy.
BAG_VERSION = 9
#: The message definitions of the bags' MCAP schemas.
STORE = Stores.ROS2_JAZZY

#: A topic's offered QoS: rosbag2's ``offered_qos_profiles`` YAML text, or a list of its mappings
#: (history, depth, reliability, durability, deadline, lifespan, liveliness, ...), or None.
QosProfiles = Union[str, Sequence[dict], None]


class BagError(Exception):
    """A bag that cannot be written or read; the message is one line."""


class BagMessage(NamedTuple):
    """One message of a bag: ``for topic, msgtype, timestamp_ns, message in read_bag(path)``."""

    topic: str
    msgtype: str
    timestamp_ns: int
    message: object


@lru_cache(maxsize=1)
def typestore():
    """Return rosbags' typestore of the Jazzy message definitions."""
    return get_typestore(STORE)


def is_known_type(msgtype: str) -> bool:
    """Whether ``msgtype`` (``nav_msgs/msg/Odometry``) has a Jazzy definition for the bag's schema."""
    return msgtype in typestore().fielddefs


#: rosbag2's QoS fields and their 'system default' values, for a mapping that leaves some out.
_QOS_DEFAULTS = {'history': 0, 'depth': 0, 'reliability': 0, 'durability': 0,
                 'deadline': {'sec': 0, 'nsec': 0}, 'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 0,
                 'liveliness_lease_duration': {'sec': 0, 'nsec': 0}, 'avoid_ros_namespace_conventions': False}


def _parse_qos(qos: QosProfiles) -> list:
    if not qos:
        return []
    if not isinstance(qos, str):
        qos = [{**_QOS_DEFAULTS, **profile} for profile in qos]
    return parse_qos(qos)


class _McapStorage(McapWriter):
    """rosbags' MCAP storage, with the message's publish_time given apart from its log_time.

    A copy of ``McapWriter.write`` (rosbags 0.11.9) but for that one field, taken
    from ``publish_time`` (None: the log time, as rosbags writes it).
    """

    publish_time: Optional[int] = None

    def write(self, connection, timestamp: int, data) -> None:
        self.message_start_time = min(timestamp, self.message_start_time)
        self.message_end_time = max(timestamp, self.message_end_time)
        self.channel_stats[connection.id] += 1
        self.chunk.message_start_time = min(timestamp, self.chunk.message_start_time)
        self.chunk.message_end_time = max(timestamp, self.chunk.message_end_time)
        self.chunk.msgs[connection.id].append((timestamp, self.chunk.bio.tell()))
        rec = io.BytesIO()
        write_uint16(rec, connection.id)
        write_uint32(rec, 0)
        write_uint64(rec, timestamp)
        write_uint64(rec, timestamp if self.publish_time is None else self.publish_time)
        rec.write(data)
        write_record(self.chunk.bio, 0x05, rec)
        if self.chunk.bio.tell() > 2**20:
            self.close_chunk()

    def flush(self) -> None:
        """Close the pending chunk if it holds messages and push the file to the OS."""
        if self.chunk.msgs:
            self.close_chunk()
        self.bio.flush()

    def close(self, version: int, metadata: str) -> None:
        if not self.chunk.msgs:          # schemas or channels only: MCAP wants a 0 start time then
            self.chunk.message_start_time = 0
        super().close(version, metadata)


class _Writer(Writer):
    STORAGE_PLUGINS = {StoragePlugin.MCAP: _McapStorage}


class BagWriter:
    """Write a rosbag2 bag (MCAP) from serialized messages: ``add_topic``, ``write``, ``close``.

    ``path`` is the bag directory to create; an existing path is a BagError. The
    pending chunk is flushed to disk every ``flush_period_s`` (at the next write,
    or at :meth:`flush`). Also a context manager.
    """

    def __init__(self, path: Union[str, Path], flush_period_s: float = FLUSH_PERIOD_S):
        self.path = Path(path)
        self.flush_period_s = flush_period_s
        try:
            self._writer = _Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
        except (OSError, WriterError) as error:
            raise BagError(f'cannot create bag {str(self.path)!r}: {error}') from None
        self._connections = {}
        #: Messages written per topic.
        self.counts: Dict[str, int] = {}
        self._flushed = time.monotonic()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def add_topic(self, name: str, msgtype: str, qos: QosProfiles = None) -> None:
        """Add a topic of ``msgtype`` (``geometry_msgs/msg/Twist``) with its publishers' offered QoS.

        Adding a topic again with the same type does nothing; another type, or a
        type without a Jazzy definition, is a BagError.
        """
        if name in self._connections:
            if self._connections[name].msgtype != msgtype:
                raise BagError(f'topic {name} is {self._connections[name].msgtype}, not {msgtype}')
            return
        if not is_known_type(msgtype):
            raise BagError(f'no Jazzy definition of {msgtype} (topic {name})')
        self._connections[name] = self._writer.add_connection(
            name, msgtype, typestore=typestore(), offered_qos_profiles=_parse_qos(qos))
        self.counts[name] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes, publish_time_ns: Optional[int] = None) -> None:
        """Write one serialized message of an added topic, stamped ``timestamp_ns`` (the MCAP log time).

        ``publish_time_ns`` goes to the message's MCAP publish time (default: ``timestamp_ns``).
        """
        storage = self._writer.storage
        storage.publish_time = publish_time_ns
        self._writer.write(self._connections[topic], int(timestamp_ns), data)
        self.counts[topic] += 1
        if time.monotonic() - self._flushed >= self.flush_period_s:
            self.flush()

    def flush(self) -> None:
        """Put every message written so far on disk as complete chunks (what survives a kill)."""
        if self._writer.storage is not None:
            self._writer.storage.flush()
        self._flushed = time.monotonic()

    def close(self) -> None:
        """Write the MCAP summary and metadata.yaml; closing again does nothing."""
        if self._writer.storage is not None:
            self._writer.close()


class BackgroundBagWriter:
    """A BagWriter in a thread of its own; the caller only queues topics and messages.

    For a node: SIGINT raises KeyboardInterrupt in the main thread (where the
    executor runs the callbacks) between any two bytecodes, which inside a
    write would leave a half-written record in the chunk. Here the writing
    thread never sees it, and a ``queue.SimpleQueue.put`` is never half done.
    Flushes every ``flush_period_s`` even when no message comes.
    """

    def __init__(self, path: Union[str, Path], flush_period_s: float = FLUSH_PERIOD_S):
        self.writer = BagWriter(path, flush_period_s)
        self.path = self.writer.path
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        #: The first exception of the writing thread (the bag is still closed).
        self.error: Optional[BaseException] = None
        self._thread = threading.Thread(target=self._run, name='bag_writer', daemon=True)
        self._thread.start()

    @property
    def counts(self) -> Dict[str, int]:
        """Messages written per topic so far."""
        return dict(self.writer.counts)

    def add_topic(self, name: str, msgtype: str, qos: QosProfiles = None) -> None:
        """Queue a topic (BagWriter.add_topic); an unknown type is a BagError here, at once."""
        if not is_known_type(msgtype):
            raise BagError(f'no Jazzy definition of {msgtype} (topic {name})')
        self._queue.put(('add_topic', (name, msgtype, qos)))

    def write(self, topic: str, timestamp_ns: int, data: bytes, publish_time_ns: Optional[int] = None) -> None:
        """Queue one message (BagWriter.write)."""
        self._queue.put(('write', (topic, timestamp_ns, data, publish_time_ns)))

    def close(self, timeout: float = 10.0) -> bool:
        """Write what is queued, close the bag; False if that took longer than ``timeout`` s."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join(timeout)
        return not self._thread.is_alive()

    def _run(self) -> None:
        writer = self.writer
        try:
            while True:
                try:
                    item = self._queue.get(timeout=writer.flush_period_s)
                except queue.Empty:
                    writer.flush()
                    continue
                if item is None:
                    break
                method, args = item
                try:
                    getattr(writer, method)(*args)
                except (BagError, KeyError) as error:       # a bad topic: keep recording the others
                    self.error = self.error or error
        finally:
            writer.close()


# --- reading ------------------------------------------------------------------------
def _open_reader(path: Union[str, Path]) -> Reader:
    """Open a bag (its folder or its .mcap file); BagError saying what is wrong and, if it can, how to mend it."""
    path = Path(path)
    folder = path.parent if path.suffix == '.mcap' and path.is_file() else path
    repair_hint = f'`python -m aco_crawl.bag repair {folder}` recovers every message that was flushed'
    if folder.is_dir() and not (folder / 'metadata.yaml').exists():
        if not any(folder.glob('*.mcap')):
            raise BagError(f'{folder} is not a bag: it holds neither a metadata.yaml nor an .mcap file')
        raise BagError(f'{folder / "metadata.yaml"} is missing: the bag was not closed (its recorder killed?); '
                       + repair_hint)
    try:
        reader = Reader(folder)
        reader.open()
    except FileNotFoundError as error:
        raise BagError(f'cannot read bag {str(folder)!r}: {error}') from None
    except ReaderError as error:
        raise BagError(f'cannot read bag {str(folder)!r}: {error} (its .mcap is cut short or damaged); '
                       + repair_hint) from None
    return reader


def _normalised(topics: Optional[Sequence[str]]) -> Optional[set]:
    return None if topics is None else {t if t.startswith('/') else '/' + t for t in topics}


def deserialize(data: bytes, msgtype: str):
    """Return rosbags' dataclass of the CDR ``data`` of ``msgtype`` (a Jazzy type), as rclpy serialised it.

    rclpy's serialisation of a message that ends in empty float64 sequences (a
    JointState of positions only, as /joint_commands) is 8 bytes longer than what
    it wrote (seen with rclpy on Jazzy; the bytes past the message are not zeroed),
    and rosbags 0.11 refuses any message with more than 3 bytes
    after its end as a size mismatch: the message is then read again without 8, 7,
    ..., 4 of its last bytes (8 first: rclpy's case). A message cut short still fails.
    """
    store = typestore()
    try:
        return store.deserialize_cdr(data, msgtype)
    except SerdeError as exc:
        if 'size mismatch' not in str(exc):
            raise
        for cut in range(8, 3, -1):
            if len(data) - cut < 8:
                continue
            try:
                return store.deserialize_cdr(data[:-cut], msgtype)
            except SerdeError:
                continue
        raise


def read_bag(path: Union[str, Path], topics: Optional[Sequence[str]] = None,
             raw: bool = False) -> Iterator[BagMessage]:
    """Yield the bag's messages in timestamp order as BagMessage(topic, msgtype, timestamp_ns, message).

    ``topics`` keeps only those (``odom`` is ``/odom``). The message is rosbags'
    deserialized dataclass (fields as in the .msg), or the CDR bytes with ``raw``
    or for a type without a Jazzy definition: ``rclpy.serialization.deserialize_message``
    turns those into an rclpy message.
    """
    wanted = _normalised(topics)
    store = typestore()
    reader = _open_reader(path)
    try:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        for connection, timestamp, data in reader.messages(connections=connections):
            message = bytes(data)
            if not raw and connection.msgtype in store.fielddefs:
                message = deserialize(message, connection.msgtype)
            yield BagMessage(connection.topic, connection.msgtype, timestamp, message)
    finally:
        reader.close()


def bag_info(path: Union[str, Path]) -> dict:
    """Return what ``ros2 bag info`` tells: storage, message count, start, end and duration, every topic.

    ``{'storage': 'mcap', 'message_count': n, 'start_ns': ..., 'end_ns': ..., 'duration_s': ...,
    'topics': {name: {'type': ..., 'count': ..., 'qos': [profile mappings]}}}``.
    """
    from rosbags.rosbag2.metadata import dump_qos_v9
    reader = _open_reader(path)
    try:
        count = reader.message_count
        topics = {c.topic: {'type': c.msgtype, 'count': c.msgcount,
                            'qos': dump_qos_v9(list(c.ext.offered_qos_profiles))} for c in reader.connections}
        return {'storage': 'mcap', 'message_count': count,
                'start_ns': reader.start_time if count else None, 'end_ns': reader.end_time if count else None,
                'duration_s': reader.duration * 1e-9 if count else 0.0, 'topics': topics}
    finally:
        reader.close()


# --- MCAP records, for a bag that was never closed ---------------------------------------
class _Records:
    """MCAP records of a byte string: (opcode, body); stops at a record cut short."""

    def __init__(self, data: bytes, start: int = 0):
        self.data, self.pos = data, start

    def __iter__(self) -> Iterator[Tuple[int, bytes]]:
        data = self.data
        while self.pos + 9 <= len(data):
            op = data[self.pos]
            (size,) = struct.unpack_from('<Q', data, self.pos + 1)
            end = self.pos + 9 + size
            if end > len(data):
                return
            yield op, data[self.pos + 9:end]
            self.pos = end


def _string(body: bytes, pos: int) -> Tuple[str, int]:
    (size,) = struct.unpack_from('<I', body, pos)
    return body[pos + 4:pos + 4 + size].decode(), pos + 4 + size


class _Scan(NamedTuple):
    schemas: Dict[int, str]                        # schema id -> message type
    channels: Dict[int, Tuple[str, int, str]]     # channel id -> (topic, schema id, offered QoS YAML)
    messages: List[Tuple[int, int, int, bytes]]   # (channel id, log time, publish time, data)


def _scan_mcap(path: Path) -> _Scan:
    """Read schemas, channels and messages of every complete record of an MCAP file, closed or not."""
    data = path.read_bytes()
    if not data.startswith(b'\x89MCAP0\r\n'):
        raise BagError(f'{path} is not an MCAP file')
    scan = _Scan({}, {}, [])

    def take(records: _Records) -> None:
        for op, body in records:
            if op == 0x03:                                       # Schema
                (sid,) = struct.unpack_from('<H', body)
                scan.schemas[sid], _ = _string(body, 2)
            elif op == 0x04:                                     # Channel
                cid, sid = struct.unpack_from('<HH', body)
                topic, pos = _string(body, 4)
                _, pos = _string(body, pos)                      # message encoding: cdr
                (size,) = struct.unpack_from('<I', body, pos)
                meta, pos, end = {}, pos + 4, pos + 4 + size
                while pos < end:
                    key, pos = _string(body, pos)
                    meta[key], pos = _string(body, pos)
                scan.channels[cid] = (topic, sid, meta.get('offered_qos_profiles', ''))
            elif op == 0x05:                                     # Message
                cid, _, log_time, publish_time = struct.unpack_from('<HIQQ', body)
                scan.messages.append((cid, log_time, publish_time, body[22:]))
            elif op == 0x06:                                     # Chunk
                pos = 28
                compression, pos = _string(body, pos)
                (size,) = struct.unpack_from('<Q', body, pos)
                records = body[pos + 8:pos + 8 + size]
                if compression == 'zstd':
                    if sys.version_info >= (3, 14):
                        from compression import zstd
                    else:
                        from backports import zstd
                    records = zstd.decompress(records)
                elif compression:
                    raise BagError(f'{path}: chunk compression {compression!r} is not supported')
                take(_Records(records))
    take(_Records(data, 8))
    return scan


def _mcap_file(path: Path) -> Path:
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(f'{path} has {len(files)} .mcap files, expected one')
    return files[0]


def receive_times(path: Union[str, Path], topic: str) -> List[Tuple[int, int]]:
    """Return (timestamp_ns, publish_time_ns) of every message of ``topic``, in the file's order.

    The recorder's publish time is the reception on the system clock, so under
    ``use_sim_time`` this pairs the simulated and the wall time of each message.
    """
    scan = _scan_mcap(_mcap_file(Path(path)))
    topic = topic if topic.startswith('/') else '/' + topic
    ids = {cid for cid, (name, _, _) in scan.channels.items() if name == topic}
    return [(log, publish) for cid, log, publish, _ in scan.messages if cid in ids]


def repair(path: Union[str, Path]) -> Optional[int]:
    """Make a bag whose writer was killed readable again; return its message count (None: it was fine).

    Every message in a complete chunk (all that was flushed) is kept; the
    ``.mcap`` is rewritten with its summary and footer, and ``metadata.yaml``
    written. A bag that opens already is left alone.
    """
    path = Path(path)
    if (path / 'metadata.yaml').exists():
        try:
            _open_reader(path).close()
            return None
        except BagError:
            pass
    mcap = _mcap_file(path)
    scan = _scan_mcap(mcap)
    work = path / '.repair'
    fixed = work / mcap.stem
    with BagWriter(fixed) as writer:
        names = {}
        for cid, (topic, sid, qos) in sorted(scan.channels.items()):
            writer.add_topic(topic, scan.schemas[sid], qos or None)
            names[cid] = topic
        for cid, log_time, publish_time, data in sorted(scan.messages, key=lambda m: m[1]):
            writer.write(names[cid], log_time, data, publish_time)
    (fixed / mcap.name).replace(mcap)
    (fixed / 'metadata.yaml').replace(path / 'metadata.yaml')
    fixed.rmdir()
    work.rmdir()
    return len(scan.messages)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m aco_crawl.bag info|repair DIR``: a bag's topics and counts, or repair it."""
    import argparse
    parser = argparse.ArgumentParser(prog='python -m aco_crawl.bag', description=main.__doc__)
    parser.add_argument('command', choices=('info', 'repair'))
    parser.add_argument('bag')
    args = parser.parse_args(argv)
    try:
        if args.command == 'repair':
            count = repair(args.bag)
            print(f'{args.bag}: ' + ('nothing to repair' if count is None else f'{count} messages recovered'))
        info = bag_info(args.bag)
    except BagError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'{args.bag}: {info["message_count"]} messages, {info["duration_s"]:.3f} s')
    for name, topic in sorted(info['topics'].items()):
        print(f'  {name}  {topic["type"]}  {topic["count"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
