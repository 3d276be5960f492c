"""A node started alone in a test to see it refuse its start-up (bad parameters): its status and its words."""
from pathlib import Path
from typing import Mapping, Optional, Tuple, Union

from aco_crawl.process import NodeProcess


def refused_at_start(name: str, params: Mapping[str, object], run_dir: Union[str, Path],
                     timeout: float = 60.0, env: Optional[Mapping[str, str]] = None) -> Tuple[Optional[int], str]:
    """Start node ``name`` with ``params``; once it has ended (or been stopped after ``timeout`` s), its status and log.

    The log is stripped: a node that refuses its parameters says one line and exits 2. ``env``: the
    node's environment (default :func:`aco_crawl.environment.ros_env`).
    """
    node = NodeProcess(name, params, env=env, run_dir=run_dir).start()
    try:
        node.wait(timeout)
    finally:
        code = node.stop()
    return code, node.log_text().strip()
