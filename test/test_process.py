"""process: node processes log to files in a run folder, the last log line names a dead node's error."""
import os
import sys

import pytest

from aco_crawl.environment import default_domain_id, ros_env

from aco_crawl.process import NodeGroup, NodeProcess

pytestmark = pytest.mark.timeout(60)


def test_the_default_domain_is_one_rule_for_every_run():
    assert default_domain_id(0) == 30 and default_domain_id(59) == 89 and default_domain_id(60) == 30
    env = ros_env(base={})
    assert env['ROS_DOMAIN_ID'] == str(default_domain_id(os.getpid()))
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


def test_a_node_logs_to_a_file_in_a_fresh_run_folder_by_default():
    node = NodeProcess('grid_publisher', {'map': 'no_such_board'}).start()
    assert node.wait(30) == 2
    assert node.log_path.parent.is_dir() and node.log_path.name == 'grid_publisher.log'
    assert node.error_line() == node.log_text().strip().splitlines()[-1]
    assert "map 'no_such_board' not found" in node.error_line()


def test_a_chatty_process_does_not_block_on_its_output(tmp_path):
    node = NodeProcess('grid_publisher', run_dir=tmp_path)
    # 1 MB of output, far more than a pipe holds: with a pipe nobody reads it would hang.
    node.cmd = [sys.executable, '-c', "import sys\nfor _ in range(20000): print('x' * 50)\nprint('the end')"]
    node.start()
    assert node.wait(20) == 0
    assert node.error_line() == 'the end'
    assert node.log_path.stat().st_size > 1_000_000


def test_a_group_reports_the_node_that_died_with_its_last_log_line(tmp_path):
    group = NodeGroup(run_dir=tmp_path)
    group.add('grid_publisher', {'map': 'no_such_board'})
    with group:
        group.start('grid_publisher')
        assert group.nodes['grid_publisher'].wait(30) == 2
        assert group.failure().startswith("grid_publisher exited (2): grid_publisher: error: map 'no_such_board'")
    assert (tmp_path / 'grid_publisher.log').is_file()


def test_a_node_restarts_with_the_same_command_line_and_its_log_goes_on(tmp_path):
    node = NodeProcess('grid_publisher', {'map': 'no_such_board'}, run_dir=tmp_path).start()
    with pytest.raises(RuntimeError, match='running'):
        node.restart()                                   # not while it runs
    assert node.wait(30) == 2 and node.exit_text() == 'exited (2)'
    cmd = list(node.cmd)
    node.restart()
    assert node.wait(30) == 2 and node.restarts == 1 and node.cmd == cmd
    log = node.log_text()
    assert log.count("map 'no_such_board' not found") == 2
    assert '--- restarted (exit status 2) ---' in log
    assert "map 'no_such_board' not found" in node.error_line()


def test_a_node_killed_by_a_signal_says_so(tmp_path):
    import signal
    node = NodeProcess('grid_publisher', run_dir=tmp_path)
    node.cmd = [sys.executable, '-c', 'import time; time.sleep(30)']
    node.start()
    assert node.exit_text() == 'running'
    node.send_signal(signal.SIGKILL)
    assert node.wait(10) == -9 and node.exit_text() == 'killed by SIGKILL (-9)'
    node.send_signal(signal.SIGKILL)                     # an ended node: nothing to signal, no error
