"""Start aco_crawl nodes as separate processes, each with a log file, and stop them cleanly.

Every node writes stdout and stderr to ``<run_dir>/<name>.log`` (a fresh
temporary folder by default): a pipe nobody reads would fill up on a long run
and freeze the node. The error of a node that died is the last line of its log. A node can be
started again with the same command line (``NodeProcess.restart``: the same
parameters, params file and remaps); its log goes on in the same file, after a
line that says so.
"""
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Union

from aco_crawl.environment import PARENT_PID_ENV, ros_env

#: Bytes read from the end of a log for the error line of a dead node.
LOG_TAIL = 4096


def new_run_dir(prefix: str = 'aco_crawl_run_') -> Path:
    """Return a fresh temporary folder for one run's logs."""
    return Path(tempfile.mkdtemp(prefix=prefix))


def _ros_args(params: Mapping[str, object], params_file: Optional[str],
              remap: Mapping[str, str]) -> List[str]:
    args: List[str] = []
    if params_file:
        args += ['--params-file', str(params_file)]
    for name, value in params.items():
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            text = '[' + ','.join(repr(v) if isinstance(v, str) else str(v) for v in value) + ']'
        else:
            text = str(value)
        args += ['-p', f'{name}:={text}']
    for src, dst in remap.items():
        args += ['-r', f'{src}:={dst}']
    return ['--ros-args', *args] if args else []


class NodeProcess:
    """One node (``aco_crawl.nodes.<name>``) in its own process group, logging to ``<run_dir>/<name>.log``."""

    def __init__(self, name: str, params: Optional[Mapping[str, object]] = None, *,
                 params_file: Optional[str] = None, remap: Optional[Mapping[str, str]] = None,
                 env: Optional[Mapping[str, str]] = None, run_dir: Union[str, Path, None] = None):
        self.name = name
        self.cmd = [sys.executable, '-m', f'aco_crawl.nodes.{name}',
                    *_ros_args(params or {}, params_file, remap or {})]
        self.env = dict(env) if env is not None else ros_env()
        self.run_dir = Path(run_dir) if run_dir is not None else new_run_dir()
        self.log_path = self.run_dir / f'{name}.log'
        self.proc: Optional[subprocess.Popen] = None
        #: Times the node was started again (:meth:`restart`).
        self.restarts = 0

    def start(self) -> 'NodeProcess':
        self.run_dir.mkdir(parents=True, exist_ok=True)
        with open(self.log_path, 'ab') as log:          # the child keeps its own copy of the descriptor
            # The node ends with this process, however it ends (PARENT_PID_ENV): no orphans.
            env = {**self.env, PARENT_PID_ENV: str(os.getpid())}
            self.proc = subprocess.Popen(self.cmd, env=env, stdin=subprocess.DEVNULL, stdout=log,
                                         stderr=subprocess.STDOUT, start_new_session=True)
        return self

    def restart(self) -> 'NodeProcess':
        """Start the node again with the same command line once it has ended (RuntimeError while it runs).

        The log goes on in the same file after a line ``--- restarted (exit status N) ---``.
        """
        if self.proc is None or self.alive:
            raise RuntimeError(f'{self.name} is {"running" if self.alive else "not started"}: nothing to restart')
        with open(self.log_path, 'ab') as log:
            log.write(f'--- restarted (exit status {self.proc.returncode}) ---\n'.encode())
        self.restarts += 1
        return self.start()

    def send_signal(self, signum: int) -> None:
        """Send ``signum`` to the node's process group (nothing if it has ended)."""
        if self.alive:
            try:
                os.killpg(self.proc.pid, signum)
            except ProcessLookupError:
                pass

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    @property
    def returncode(self) -> Optional[int]:
        return None if self.proc is None else self.proc.poll()

    def wait(self, timeout: float) -> Optional[int]:
        """Wait up to ``timeout`` s for the process to end; its exit code, or None if it still runs."""
        if self.proc is None:
            return None
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout: float = 10.0) -> Optional[int]:
        """SIGINT the process group, wait up to ``timeout`` s, then SIGKILL; return the exit code."""
        stop_together([self], timeout)
        return self.returncode

    def exit_text(self) -> str:
        """Return how the process ended: ``exited (2)``, ``killed by SIGKILL (-9)``, or ``running``."""
        code = self.returncode
        if code is None:
            return 'running'
        if code < 0:
            try:
                return f'killed by {signal.Signals(-code).name} ({code})'
            except ValueError:
                pass
        return f'exited ({code})'

    def log_text(self) -> str:
        """Everything the node wrote so far (stdout and stderr)."""
        try:
            return self.log_path.read_text(errors='replace')
        except FileNotFoundError:
            return ''

    def error_line(self) -> str:
        """Return the last non-empty line of the log (read from its tail): a dead node's reason."""
        try:
            with open(self.log_path, 'rb') as log:
                log.seek(max(0, log.seek(0, os.SEEK_END) - LOG_TAIL))
                tail = log.read().decode(errors='replace')
        except FileNotFoundError:
            return ''
        lines = [line for line in tail.splitlines() if line.strip()]
        return lines[-1].strip() if lines else ''


class NodeGroup:
    """The node processes of one run, sharing an environment and a run folder.

    Nodes are added first and started when wanted (the order can matter), and
    stopped all at once but the first started, which stops last (:meth:`stop`); as a
    context manager it stops them all.
    """

    def __init__(self, env: Optional[Mapping[str, str]] = None, run_dir: Union[str, Path, None] = None,
                 params_file: Optional[str] = None):
        self.env = dict(env) if env is not None else ros_env()
        self.run_dir = Path(run_dir) if run_dir is not None else new_run_dir()
        self.params_file = params_file
        self.nodes: Dict[str, NodeProcess] = {}
        self._started: List[NodeProcess] = []

    def add(self, name: str, params: Optional[Mapping[str, object]] = None,
            remap: Optional[Mapping[str, str]] = None) -> NodeProcess:
        node = NodeProcess(name, params, params_file=self.params_file, remap=remap, env=self.env,
                           run_dir=self.run_dir)
        self.nodes[name] = node
        return node

    def start(self, *names: str) -> None:
        """Start the named nodes (all not yet started when none is named)."""
        for name in names or [n for n, node in self.nodes.items() if node.proc is None]:
            self.nodes[name].start()
            self._started.append(self.nodes[name])

    def restart(self, name: str) -> NodeProcess:
        """Start the ended node ``name`` again (NodeProcess.restart); it keeps its place in the stop order."""
        return self.nodes[name].restart()

    def __enter__(self) -> 'NodeGroup':
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def stop(self, timeout: float = 10.0) -> Dict[str, Optional[int]]:
        """Stop every started node; return {name: exit code}, the last started first.

        Two rounds, each in parallel (:func:`stop_together`): every node but the first
        started gets SIGINT at once, last started first, and they end together (SIGKILL
        after ``timeout`` s); then the first started. CrossingRun starts the recorder first,
        so it records every other node's last messages (steering's zero /cmd_vel) before
        it closes its bag.
        """
        order = list(dict.fromkeys(reversed(self._started)))
        stop_together(order[:-1], timeout)
        stop_together(order[-1:], timeout)
        return {node.name: node.returncode for node in order}

    def dead(self) -> List[NodeProcess]:
        """Return the started nodes that are no longer running."""
        return [node for node in self._started if not node.alive]

    def failure(self) -> Optional[str]:
        """One line on the first node that died (its exit code and last log line), or None."""
        for node in self.dead():
            line = node.error_line()
            return f'{node.name} {node.exit_text()}' + (f': {line}' if line else '')
        return None


def stop_together(nodes: List[NodeProcess], timeout: float = 10.0) -> None:
    """SIGINT every running node in ``nodes`` (in that order), then wait for all at once.

    A node still running ``timeout`` s after its SIGINT is SIGKILLed, so the nodes take
    at most ``timeout`` s together (and 5 s for a kill), not each.
    """
    running = [node for node in nodes if node.alive]
    for node in running:
        node.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout
    for node in running:
        if node.wait(max(deadline - time.monotonic(), 0.0)) is None:
            node.send_signal(signal.SIGKILL)
    for node in running:
        node.wait(5.0)


def wait_until(predicate, timeout: float, period: float = 0.05) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds pass; return its last value."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(period)
