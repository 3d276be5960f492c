"""Shared rclpy plumbing for the nodes: declared parameters, a clean main(), a clean stop mid-callback.

Topic names and QoS profiles live in aco_crawl.topics.
"""
import os
import re
import signal
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import fields
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.callback_groups import CallbackGroup
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from aco_crawl.environment import PARENT_PID_ENV

#: What rcl raises when an interface is used after the context shut down (rclpy's own modules
#: reach it the same way; rclpy.exceptions does not re-export it).
RCLError = _rclpy.RCLError

#: Longest time (s) the executor waits before it checks the context again. rclpy's
#: SIGINT/SIGTERM handler thread wakes the executors first and shuts the contexts
#: down after that (rcl_shutdown, with no on_shutdown callbacks, so no second
#: wake-up): an executor that woke in between, saw the context still valid and went
#: back to an unbounded wait would never see the shutdown. Found as nodes that
#: ignored SIGTERM now and then (SIGINT is spared: its KeyboardInterrupt is raised
#: when the executor wakes).
SHUTDOWN_POLL_S = 0.2

#: Wall seconds a stopping node waits, in all, for every subscriber to acknowledge what its publishers
#: sent (:func:`flush_publishers`). A reader that is slow to take its messages (the recorder, stalled on
#: a loaded machine) gets the last of them only while their writer lives: two repeatable crossings run
#: at once gave bags of 1377 and 1368 states of every simulator and gait stream, the second without the
#: last 9, although both crossings were the same.
FLUSH_S = 2.0


class ConfigError(Exception):
    """A bad parameter or input file: the node logs one line and exits with status 2."""


def declare(node: Node, name: str, default: Any, description: str, *,
            lo: Optional[float] = None, hi: Optional[float] = None,
            read_only: bool = False) -> Any:
    """Declare a parameter with a description (and a range for numbers); return its value."""
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if lo is not None or hi is not None:
        if isinstance(default, bool):
            raise TypeError('a range makes no sense for a bool parameter')
        if isinstance(default, int):
            descriptor.integer_range = [IntegerRange(
                from_value=int(lo if lo is not None else -2**31),
                to_value=int(hi if hi is not None else 2**31 - 1), step=0)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(lo if lo is not None else -1e300),
                to_value=float(hi if hi is not None else 1e300), step=0.0)]
    return node.declare_parameter(name, default, descriptor).value


def declare_topic_names(node: Node, name: str, description: str) -> List[str]:
    """Declare a string-array parameter of topic names; return them as absolute names (ConfigError if not strings)."""
    # A [] default would make it a byte array: dynamic typing takes strings from the command line.
    value = node.declare_parameter(name, [], ParameterDescriptor(description=description,
                                                                 dynamic_typing=True)).value
    value = list(value or [])
    if not all(isinstance(v, str) for v in value):
        raise ConfigError(f'{name} must be a list of topic names, not {value!r}')
    return [node.resolve_topic_name(v) for v in value]


def parameter_fields(cls) -> Iterator[Tuple[str, Any]]:
    """(parameter name, field) of every dataclass field that is a node parameter: one with a 'help'.

    A field's metadata says how it is declared: 'help' (the description), 'min' and 'max'
    (the range), 'param' (the parameter name when it is not the field's), 'read_only',
    'choices' (the values allowed).
    """
    for f in fields(cls):
        if 'help' in f.metadata:
            yield f.metadata.get('param', f.name), f


def declare_fields(node: Node, cls, base: Any = None, skip: Tuple[str, ...] = ()) -> Dict[str, Any]:
    """Declare a parameter for every parameter field of the dataclass ``cls``; return {field: value}.

    Defaults come from ``base`` (an instance; ``cls()`` if None). A value outside
    the field's 'choices' is a ConfigError.
    """
    base = cls() if base is None else base
    values = {}
    for name, f in parameter_fields(cls):
        if f.name in skip:
            continue
        meta = f.metadata
        value = declare(node, name, getattr(base, f.name), meta['help'], lo=meta.get('min'),
                        hi=meta.get('max'), read_only=meta.get('read_only', False))
        choices = meta.get('choices')
        if choices is not None and value not in choices:
            raise ConfigError(f'{name} must be one of {", ".join(map(str, choices))}, not {value!r}')
        values[f.name] = value
    return values


@contextmanager
def publishing_guard(node: Node):
    """Publish inside this from a callback.

    A SIGINT/SIGTERM that shut the context down meanwhile ends the block quietly (a
    requested stop); any other RCLError is raised.
    """
    try:
        yield
    except RCLError:
        if node.context.ok():
            raise


class Polled(CallbackGroup):
    """A callback group that rclpy's SingleThreadedExecutor never waits on or runs: its node takes them itself.

    A subscription in it costs nothing per message (DDS keeps what its depth
    allows) until :func:`take_waiting` takes them, e.g. from a timer: a viewer
    that needs a 40 Hz stream only at 10 or 20 Hz of wall time takes the newest
    then. The EventsExecutor does not know callback groups: a node with polled
    subscriptions spins in the SingleThreadedExecutor (``events_executor=False``).
    """

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def take_waiting(subscription) -> List[Tuple[Any, Any]]:
    """Take the (message, info) pairs waiting in ``subscription``'s queue now, oldest first, before any executor."""
    taken = []
    with subscription.handle:
        while (pair := subscription.handle.take_message(subscription.msg_type, subscription.raw)) is not None:
            taken.append(pair)
    return taken


def take_newest(subscription) -> Optional[Tuple[Any, Any]]:
    """Take every message waiting in ``subscription``; return the newest (message, info), or None if none came."""
    taken = take_waiting(subscription)
    return taken[-1] if taken else None


def make_executor(context, events: bool = True):
    """Return the executor a node spins in: rclpy's EventsExecutor, or the SingleThreadedExecutor.

    The EventsExecutor (rclpy.experimental in Jazzy: callbacks queued in C++ as
    events arrive) is what the lockstep exchange of the simulator and the gait
    needs: with the SingleThreadedExecutor, which rebuilds its wait set in Python
    for every message, the board8 crossing took 56.3 s wall instead of 41.9 s.
    A KeyboardInterrupt must never be raised inside one of its callbacks (it comes
    out as ``RuntimeError: Unable to convert call argument '0' to Python object``
    from pybind11), so a node that spins in it takes SIGINT/SIGTERM as a request
    (:class:`StopRequest`). It refuses raw subscriptions (``SystemError: null
    argument to internal routine``): the recorder asks for ``events=False``, and so
    does the planner, whose long searches a KeyboardInterrupt ends at once.
    ``ACO_CRAWL_EXECUTOR=single`` puts every node on the SingleThreadedExecutor.
    """
    if events and os.environ.get('ACO_CRAWL_EXECUTOR', 'events') != 'single':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:              # an rclpy before Jazzy
            pass
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


class StopRequest:
    """SIGINT/SIGTERM while a node spins: remembered, and raised as KeyboardInterrupt only where that is safe.

    rclpy's own handler shuts the context down at once, after which a node cannot
    publish its last words (steering's zero /cmd_vel); and a KeyboardInterrupt
    inside an EventsExecutor callback breaks pybind11's argument conversion. Once
    the node is built, :func:`spin_until_shutdown` replaces rclpy's handler with
    this one: the first signal sets :attr:`requested` (the spin ends within
    SHUTDOWN_POLL_S; long work checks :func:`stop_requested`). A node that asks
    for it (``raising``: the planner, whose searches are long) and spins in the
    SingleThreadedExecutor also gets a KeyboardInterrupt, which ends a long
    callback at once. Only there: a KeyboardInterrupt that lands inside a pybind11
    call (a subscription's take, a publish) comes out as ``RuntimeError: Unable to
    convert call argument``, which ended scene_publisher with a traceback and
    status 1 when it was stopped inside a take, 1 stop in about 25 under load.
    Later signals are ignored, so a stop in progress is not cut short
    (NodeProcess.stop ends with SIGKILL if it hangs).
    """

    def __init__(self):
        self.requested = False
        self.raising = False

    def install(self, raising: bool) -> None:
        self.raising = raising
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)

    def _on_signal(self, signum, frame) -> None:
        if self.requested:
            return
        self.requested = True
        if self.raising:
            raise KeyboardInterrupt


#: The process's stop request (one node per process).
STOP = StopRequest()


def stop_requested() -> bool:
    """Say whether SIGINT/SIGTERM asked the spinning node to stop: long work in a callback checks it, ends early."""
    return STOP.requested


def spin_until_shutdown(node: Node, poll_s: float = SHUTDOWN_POLL_S, events: bool = True,
                        interrupt: bool = False) -> None:
    """Run the node's callbacks until SIGINT/SIGTERM (:class:`StopRequest`) or a shutdown of its context.

    Like rclpy.spin, but no wait lasts longer than ``poll_s``: a stop request, or a
    shutdown that came without a wake-up (see SHUTDOWN_POLL_S), ends the spin within
    that time. ``events``: may use rclpy's EventsExecutor (see :func:`make_executor`).
    ``interrupt``: the stop also raises KeyboardInterrupt in a running callback, in
    the SingleThreadedExecutor; the RuntimeError it becomes inside a pybind11 call
    is taken as the stop too.
    """
    executor = make_executor(node.context, events)
    executor.add_node(node)
    STOP.install(raising=interrupt and isinstance(executor, SingleThreadedExecutor))
    try:
        while node.context.ok() and not STOP.requested:
            try:
                executor.spin_once(timeout_sec=poll_s)
            except RuntimeError:
                if STOP.raising and STOP.requested:     # the KeyboardInterrupt, come out of a pybind11 call
                    break
                raise
    finally:
        # Take the node out of the executor before it goes: an EventsExecutor shut down with the node
        # still in it keeps its entities' event callbacks, and destroying the node then segfaulted once
        # (grid_publisher, in rclpy's destroy_when_not_in_use, a fresh-clone make test, after the
        # simulator was killed: DDS match events racing the destruction, as in ros2/rclpy#1644).
        node.executor = None
        executor.shutdown()


def params_files(args: Sequence[str]) -> List[str]:
    """Return the ``--params-file`` paths of a command line's ``--ros-args`` sections (rcl's syntax)."""
    files, in_ros_args = [], False
    args = list(args)
    for i, arg in enumerate(args):
        if arg == '--ros-args':
            in_ros_args = True
        elif arg == '--':
            in_ros_args = False
        elif in_ros_args and arg == '--params-file' and i + 1 < len(args):
            files.append(args[i + 1])
    return files


def params_file_problem(path: str) -> Optional[str]:
    """Return why rcl cannot read the params file ``path`` (one line; relative paths name the cwd), else None."""
    where = '' if os.path.isabs(path) else f' (relative to {os.getcwd()})'
    if not os.path.exists(path):
        return f'params file {path!r} not found{where}'
    if not os.path.isfile(path):
        return f'params file {path!r} is not a file{where}'
    try:
        with open(path, 'rb'):
            pass
    except OSError as error:
        return f'params file {path!r} cannot be read: {error.strerror}'
    return None


def _rcl_reason(error: Exception) -> str:
    """Return rcl's reason of a failed init on one line, without its source locations."""
    text = ' '.join(str(error).split())
    text = re.sub(r',? at /\S+:\d+', '', text)
    return text.replace('failed to initialize rcl: ', '')


@contextmanager
def _stderr_held():
    """Hold what C code writes to stderr (file descriptor 2) inside the block; yield a function returning it.

    rcl logs its own "[ERROR] [rcl]: Failed to parse global arguments" before
    rclpy raises: held, it is dropped when the error is reported in one line.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        try:
            os.dup2(held.fileno(), 2)       # inside the try: fd 2 comes back whatever interrupts the block

            def text() -> str:
                held.seek(0)
                return held.read().decode(errors='replace')
            yield text
        finally:
            os.dup2(saved, 2)
            os.close(saved)


@contextmanager
def _signals_blocked():
    """Hold SIGINT and SIGTERM for the block (this thread); one that came meanwhile is delivered at its end."""
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _init(args) -> None:
    """rclpy.init, with a bad command line (a params file rcl cannot read or parse, a bad -p) as a ConfigError."""
    argv = sys.argv if args is None else args
    for path in params_files(argv):
        problem = params_file_problem(path)
        if problem:
            raise ConfigError(problem)
    with _stderr_held() as held:
        try:
            rclpy.init(args=args)
            error = None
        except RCLError as failure:
            error = failure
        logged = held()
    if error is not None:
        raise ConfigError(_rcl_reason(error))
    if logged:                                  # anything rcl said on a good start is passed on
        sys.stderr.write(logged)
        sys.stderr.flush()


_PR_SET_PDEATHSIG = 1          # linux/prctl.h


def _follow_parent() -> None:
    """SIGTERM this node when the orchestrator that started it dies, even by SIGKILL (Linux prctl).

    Only for a node started by NodeProcess (:data:`PARENT_PID_ENV`); a node run by hand
    keeps running. The signal ends it as any SIGTERM does: cleanly, the recorder's bag
    closed. A parent that died before the prctl is seen by its pid.
    """
    parent = os.environ.get(PARENT_PID_ENV, '')
    if not parent.isdigit() or not sys.platform.startswith('linux'):
        return
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != int(parent):
        os.kill(os.getpid(), signal.SIGTERM)


def _interrupt(signum, frame):
    """SIGTERM handled as SIGINT: KeyboardInterrupt in the main thread, whatever it is doing."""
    raise KeyboardInterrupt


def flush_publishers(node: Node, budget_s: float = FLUSH_S) -> bool:
    """Wait until every subscriber has acknowledged every sample of the node's reliable publishers.

    At most ``budget_s`` wall seconds in all; say whether everything was acknowledged.
    A best-effort publisher has nothing to wait for.
    """
    deadline = time.monotonic() + budget_s
    for publisher in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0.0 or not publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
            return False
    return True


def _last_words(node: Node) -> None:
    """After a stop request, while the context still lets it publish: ``on_stop()``, then flush the publishers."""
    if not STOP.requested or not node.context.ok():
        return
    try:
        on_stop = getattr(node, 'on_stop', None)
        if on_stop is not None:
            on_stop()
        if not flush_publishers(node):
            node.get_logger().warning(f'stopping: a subscriber had not acknowledged every last message within '
                                      f'{FLUSH_S:g} s')
    except (RCLError, KeyboardInterrupt):      # the context went meanwhile: nothing left to say
        pass


def run_node(factory: Callable[[], Node], args=None, name: Optional[str] = None,
             interrupt_on_sigterm: bool = False, events_executor: bool = True,
             interrupt_callbacks: bool = False) -> None:
    """Init rclpy, build the node, spin until SIGINT/SIGTERM, shut down cleanly.

    A ConfigError, a rejected parameter or a command line rcl refuses (a params
    file that is missing, unreadable or malformed, a bad ``-p``) ends the process
    with one line on stderr and exit status 2, never a traceback. A signal that
    arrives while the node is still starting up also ends it cleanly.

    While the node is being built, SIGTERM shuts the context down (rclpy's handler),
    which does not end a constructor busy in C code; with ``interrupt_on_sigterm`` it
    also raises KeyboardInterrupt in the main thread, as SIGINT does, so a long build
    ends at once. Once it spins, SIGINT and SIGTERM are a :class:`StopRequest`.
    ``events_executor``: may spin in rclpy's EventsExecutor (:func:`make_executor`);
    ``interrupt_callbacks``: a stop raises KeyboardInterrupt in a running callback
    (:class:`StopRequest`; with ``events_executor=False`` only).

    A node with an ``on_stop()`` method has it called once the spin ended on a
    signal, while it can still publish (see :class:`StopRequest`); then every
    subscriber gets what the node published before it goes (:func:`flush_publishers`). A node started by
    NodeProcess gets SIGTERM when its orchestrator dies (:func:`_follow_parent`).
    """
    label = name or getattr(factory, '__name__', 'node')
    if interrupt_on_sigterm:
        signal.signal(signal.SIGTERM, _interrupt)     # rclpy's handler, installed at init, calls it too
    try:
        _follow_parent()
        # A signal during rclpy.init waits until it is done (and stderr is back): once, in a fresh-clone
        # run, the simulator SIGTERMed half a second after its start died of SIGINT (-2) with no word,
        # a KeyboardInterrupt let loose while stderr was held in a file (CPython then kills itself with
        # SIGINT). Delivered as the block ends, it is the KeyboardInterrupt below.
        with _signals_blocked():
            _init(args)
    except ConfigError as error:
        print(f'{label}: error: {error}', file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        rclpy.try_shutdown()
        return
    node = None
    status = 0
    try:
        node = factory()
        spin_until_shutdown(node, events=events_executor, interrupt=interrupt_callbacks)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ConfigError, rclpy.exceptions.ParameterException) as error:
        label = node.get_name() if node is not None else label
        print(f'{label}: error: {error}', file=sys.stderr)
        status = 2
    except Exception:
        # SIGINT/SIGTERM shut the context down while the node was being built or was
        # using an interface: that is a requested stop, not an error.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            _last_words(node)
            node.destroy_node()
        rclpy.try_shutdown()
    if status:
        sys.exit(status)
