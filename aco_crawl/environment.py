"""The environment every aco_crawl process shares: discovery on loopback, a private domain, the parent's pid.

No rclpy here: the orchestrator side (``process``) and the node side (``ros_common``) both read it.
"""
import os
from typing import Dict, Mapping, MutableMapping, Optional

from aco_crawl.paths import config_dir

#: Set in a node's environment by NodeProcess: the pid of the process that started it, which the node
#: follows (ros_common.run_node: SIGTERM when it dies, even by SIGKILL).
PARENT_PID_ENV = 'ACO_CRAWL_PARENT_PID'

LOCALHOST_ENV = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}

#: The variables through which Fast DDS finds its XML profile (2.x reads the first, 3.x the second).
FASTDDS_PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def fastdds_profile() -> str:
    """Return config/fastdds.xml: heartbeat, NACK suppression and announcement periods (the file says why)."""
    return str(config_dir() / 'fastdds.xml')


def with_fastdds_profile(env: MutableMapping[str, str]) -> MutableMapping[str, str]:
    """Give Fast DDS the package's profile in ``env`` (e.g. os.environ) unless one is set; return ``env``."""
    if not any(env.get(var) for var in FASTDDS_PROFILE_VARS):
        for var in FASTDDS_PROFILE_VARS:
            env[var] = fastdds_profile()
    return env


def default_domain_id(pid: Optional[int] = None) -> int:
    """Return the ROS domain of a run started without one: 30..89 from the process id (parallel runs differ)."""
    return 30 + (os.getpid() if pid is None else pid) % 60


def ros_env(domain_id: Optional[int] = None, base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """Return the environment for a node process: discovery on loopback, the Fast DDS profile, a private domain."""
    env = dict(os.environ if base is None else base)
    env.update(LOCALHOST_ENV)
    with_fastdds_profile(env)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_DOMAIN_ID', str(default_domain_id()))
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env
