"""Start aco_crawl nodes as separate processes and stop them cleanly (CLI, orchestration, tests)."""
import os
import signal
import subprocess
import sys
import time
from typing import Dict, IO, List, Mapping, Optional

LOCALHOST_ENV = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


def ros_env(domain_id: Optional[int] = None, base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """The environment for a node process: discovery kept on loopback, a private domain."""
    env = dict(os.environ if base is None else base)
    env.update(LOCALHOST_ENV)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_DOMAIN_ID', str(30 + os.getpid() % 60))
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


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
    """One node (``aco_crawl.nodes.<name>``) in its own process group."""

    def __init__(self, name: str, params: Optional[Mapping[str, object]] = None, *,
                 params_file: Optional[str] = None, remap: Optional[Mapping[str, str]] = None,
                 env: Optional[Mapping[str, str]] = None, log: Optional[IO] = None):
        self.name = name
        self.cmd = [sys.executable, '-m', f'aco_crawl.nodes.{name}',
                    *_ros_args(params or {}, params_file, remap or {})]
        self.env = dict(env) if env is not None else ros_env()
        self.log = log
        self.proc: Optional[subprocess.Popen] = None

    def start(self) -> 'NodeProcess':
        out = self.log if self.log is not None else subprocess.DEVNULL
        self.proc = subprocess.Popen(self.cmd, env=self.env, stdout=out, stderr=subprocess.STDOUT
                                     if self.log is not None else subprocess.PIPE,
                                     start_new_session=True)
        return self

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout: float = 10.0) -> Optional[int]:
        """SIGINT the process group, wait up to ``timeout`` s, then SIGKILL; return the exit code."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5.0)
        return self.proc.returncode

    def stderr_text(self) -> str:
        """What the process wrote on stderr (when it was not sent to a log); call after stop()."""
        if self.proc is None or self.proc.stderr is None:
            return ''
        try:
            return self.proc.stderr.read().decode(errors='replace')
        except ValueError:
            return ''


class NodeGroup:
    """Several node processes started together and stopped in reverse order (a context manager)."""

    def __init__(self, nodes: List[NodeProcess]):
        self.nodes = nodes

    def __enter__(self) -> 'NodeGroup':
        for node in self.nodes:
            node.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def stop(self, timeout: float = 10.0) -> Dict[str, Optional[int]]:
        return {node.name: node.stop(timeout) for node in reversed(self.nodes)}

    def dead(self) -> List[NodeProcess]:
        return [node for node in self.nodes if not node.alive]


def wait_until(predicate, timeout: float, period: float = 0.05) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds pass; return its last value."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(period)
