"""Robustness at start-up and while building (issue 10): a params file rcl cannot read, SIGTERM mid-build.

The docs' ``--params-file config/params.yaml`` run from a workspace root (no
config/ there) was an RCLError traceback with exit 1: now one line and exit 2,
as every bad parameter. The simulator honours SIGTERM while it builds its world:
at start-up, and while it builds the boxes of a large /map (in stages).
"""
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from nav_msgs.msg import OccupancyGrid

from aco_crawl.environment import ros_env
from aco_crawl.process import NodeProcess, wait_until
from aco_crawl.ros_common import params_file_problem, params_files

pytestmark = pytest.mark.timeout(120)
#: A node that got SIGTERM must be gone by then.
EXIT_BOUND_S = 5.0


def run_node_process(node: str, args, cwd: Path, timeout: float = 40.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', f'aco_crawl.nodes.{node}', *args], cwd=cwd, env=ros_env(),
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout)


# --- pure checks --------------------------------------------------------------------
def test_params_files_are_read_from_the_ros_args_sections_only():
    argv = ['node', '--params-file', 'not_ros.yaml', '--ros-args', '-p', 'a:=1', '--params-file', 'a.yaml', '--',
            '--params-file', 'app.yaml', '--ros-args', '--params-file', 'b.yaml']
    assert params_files(argv) == ['a.yaml', 'b.yaml']


def test_a_missing_params_file_is_named_with_the_folder_it_was_looked_for_in(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert params_file_problem('config/params.yaml') == (f"params file 'config/params.yaml' not found "
                                                         f'(relative to {tmp_path})')
    assert 'is not a file' in params_file_problem(str(tmp_path))
    (tmp_path / 'p.yaml').write_text('{}\n')
    assert params_file_problem('p.yaml') is None


# --- node processes -----------------------------------------------------------------
def _one_line(proc: subprocess.CompletedProcess) -> str:
    err = proc.stderr.strip()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(err.splitlines()) == 1 and 'Traceback' not in err, err
    return err


def test_the_readmes_params_file_from_a_workspace_root_is_one_line_and_exit_2(tmp_path):
    err = _one_line(run_node_process('aco_planner', ['--ros-args', '--params-file', 'config/params.yaml'],
                                     tmp_path))
    assert err == f"aco_planner: error: params file 'config/params.yaml' not found (relative to {tmp_path})"


@pytest.mark.parametrize('content, reason', [
    ('aco_planner: 5\n', 'Cannot have a value before ros__parameters'),
    ('aco_planner:\n  ros__parameters:\n    ants: [1,\n', "Couldn't parse params file"),
])
def test_a_params_file_rcl_cannot_parse_is_one_line_and_exit_2(tmp_path, content, reason):
    (tmp_path / 'bad.yaml').write_text(content)
    err = _one_line(run_node_process('grid_publisher', ['--ros-args', '--params-file', 'bad.yaml'], tmp_path))
    assert err.startswith('grid_publisher: error: ') and reason in err and '/project/src' not in err


def test_a_folder_given_as_params_file_is_one_line_and_exit_2(tmp_path):
    err = _one_line(run_node_process('aco_planner', ['--ros-args', '--params-file', str(tmp_path)], tmp_path))
    assert 'is not a file' in err


def _pybullet_loaded(pid: int) -> bool:
    """Whether the process has mapped pybullet's library: the simulator is building its world."""
    try:
        return 'pybullet' in Path(f'/proc/{pid}/maps').read_text()
    except OSError:
        return False


def test_the_simulator_exits_0_on_a_sigterm_half_a_second_after_start(tmp_path):
    node = NodeProcess('simulator', {'default_board': 'board8'}, env=ros_env(), run_dir=tmp_path).start()
    try:
        time.sleep(0.5)
        # On a loaded machine the imports may not be done by then: a SIGTERM before rclpy.init is the
        # default action's (status -15); wait until the world is being built.
        assert wait_until(lambda: _pybullet_loaded(node.proc.pid) or not node.alive, 20), 'no world being built'
        assert 'simulating the iCub' not in node.log_text(), 'the world was already built'
        node.proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        code = node.wait(EXIT_BOUND_S)
        assert code == 0, f'exit {code} after {time.monotonic() - t0:.1f} s: {node.log_text()[-2000:]}'
    finally:
        node.stop()


@pytest.mark.timeout(90)
def test_the_simulator_exits_0_on_a_sigterm_while_building_a_large_map(tmp_path):
    """A 200x200 /map of obstacles (max_map_cells) takes about 12 s to build; SIGTERM interrupts the build."""
    from aco_crawl.orchestrate import RosClient
    from aco_crawl.topics import MAP
    client = RosClient('startup_map_client')
    maps = client.publisher(OccupancyGrid, MAP)
    msg = OccupancyGrid()
    msg.header.frame_id = 'map'
    msg.info.width = msg.info.height = 200
    msg.info.resolution = 0.05
    msg.info.origin.orientation.w = 1.0
    msg.data = np.full(200 * 200, 100, dtype=np.int8).tolist()
    maps.publish(msg)                   # latched: the simulator gets it as soon as it subscribes
    node = NodeProcess('simulator', {'default_board': 'none'}, env=ros_env(), run_dir=tmp_path).start()
    try:
        assert client.spin_until(lambda: 'building the world of /map' in node.log_text() or not node.alive, 60), \
            node.log_text()[-2000:]
        time.sleep(0.5)
        node.proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        code = node.wait(EXIT_BOUND_S)
        elapsed = time.monotonic() - t0
        assert code == 0, f'exit {code} after {elapsed:.1f} s: {node.log_text()[-2000:]}'
        # the build (about 12 s) was cut short
        assert elapsed < 6.0 and '] [simulator]: /map: 200x200' not in node.log_text()
    finally:
        client.close()
        node.stop()
