"""`colcon build` installs what `ros2 run aco_crawl <node>` needs on a real ROS 2 install."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from aco_crawl.environment import ros_env

REPO = Path(__file__).resolve().parent.parent
NODES = ('grid_publisher', 'aco_planner', 'cpg_gait', 'simulator', 'steering', 'recorder', 'scene_publisher',
         'foxglove_server', 'orchestrate')
COLCON = Path(sys.executable).parent / 'colcon'


@pytest.mark.timeout(180)
def test_colcon_build_installs_every_node_the_package_xml_config_and_the_ament_index_marker(tmp_path):
    assert COLCON.exists(), 'colcon is installed by make venv (requirements.txt)'
    build = subprocess.run([str(COLCON), 'build', '--base-paths', str(REPO), '--build-base', 'build',
                            '--install-base', 'install'], cwd=tmp_path, capture_output=True, text=True,
                           timeout=170)
    assert build.returncode == 0, build.stdout[-2000:] + build.stderr[-2000:]
    # interfaces/tf2_msgs is make venv's, for the pip venv (interfaces/COLCON_IGNORE): on a real install
    # tf2_msgs is ROS's own package, which colcon must not overlay.
    assert sorted(p.name for p in (tmp_path / 'build').iterdir() if p.is_dir()) == ['aco_crawl']
    assert not (tmp_path / 'install' / 'tf2_msgs').exists()
    prefix = tmp_path / 'install' / 'aco_crawl'
    for node in NODES:
        assert os.access(prefix / 'lib' / 'aco_crawl' / node, os.X_OK), f'{node} not installed'
    share = prefix / 'share' / 'aco_crawl'
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'params.yaml').is_file()
    assert (share / 'config' / 'fastdds.xml').is_file()
    assert (share / 'config' / 'boards' / 'board8.txt').is_file()
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'aco_crawl').is_file()

    # What `ros2 run aco_crawl grid_publisher` executes: it starts and reports bad input in one line.
    run = subprocess.run([str(prefix / 'lib' / 'aco_crawl' / 'grid_publisher'), '--ros-args', '-p',
                          'map:=no_such_board'], env=ros_env(), capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert run.stderr.strip() == "grid_publisher: error: map 'no_such_board' not found " \
                                 '(neither a file nor a board in config/boards)'
