"""process: node processes log to files in a run folder, the last log line names a dead node's error."""
import os
import signal
import sys
import time

import pytest

from aco_crawl.environment import FASTDDS_PROFILE_VARS, default_domain_id, fastdds_profile, ros_env

from aco_crawl.process import NodeGroup, NodeProcess, stop_together, wait_until

pytestmark = pytest.mark.timeout(60)


def test_the_default_domain_is_one_rule_for_every_run():
    assert default_domain_id(0) == 30 and default_domain_id(59) == 89 and default_domain_id(60) == 30
    env = ros_env(base={})
    assert env['ROS_DOMAIN_ID'] == str(default_domain_id(os.getpid()))
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


def test_node_processes_get_the_fast_dds_profile_with_a_quick_heartbeat_unless_the_user_has_one():
    import xml.etree.ElementTree as ElementTree
    env = ros_env(base={})
    profile = env['FASTRTPS_DEFAULT_PROFILES_FILE']
    assert env['FASTDDS_DEFAULT_PROFILES_FILE'] == profile == fastdds_profile()
    ns = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    writer = ElementTree.parse(profile).getroot().find('f:data_writer', ns)
    assert writer.get('is_default_profile') == 'true'

    def seconds(element) -> float:
        return int(element.find('f:sec', ns).text) + int(element.find('f:nanosec', ns).text) * 1e-9
    assert seconds(writer.find('f:times/f:heartbeatPeriod', ns)) == 0.5
    assert seconds(writer.find('f:times/f:nackSupressionDuration', ns)) == 0.02
    participant = ElementTree.parse(profile).getroot().find('f:participant', ns)
    assert participant.get('is_default_profile') == 'true'
    announce = participant.find('f:rtps/f:builtin/f:discovery_config/f:leaseAnnouncement', ns)
    assert seconds(announce) == 0.5
    for var in FASTDDS_PROFILE_VARS:               # a profile of the user's own is kept, whichever variable
        assert ros_env(base={var: '/etc/mine.xml'})[var] == '/etc/mine.xml'
        assert all(k not in ros_env(base={var: '/etc/mine.xml'}) for k in FASTDDS_PROFILE_VARS if k != var)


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


#: A stand-in node: on SIGINT it logs the time, takes ``argv[1]`` s to stop and logs the time it ends
#: (``ignore`` as argv[1]: it ignores SIGINT).
STAND_IN = """
import signal, sys, time
def on_sigint(*_):
    print(f'sigint {time.time():.4f}', flush=True)
    time.sleep(float(sys.argv[1]))
    print(f'exit {time.time():.4f}', flush=True)
    sys.exit(0)
signal.signal(signal.SIGINT, signal.SIG_IGN if sys.argv[1] == 'ignore' else on_sigint)
print('ready', flush=True)
while True:
    time.sleep(1)
"""


def started_stand_ins(group: NodeGroup, names, stop_s: str):
    for name in names:
        group.add(name).cmd = [sys.executable, '-c', STAND_IN, stop_s]
        group.start(name)
    for name in names:
        assert wait_until(lambda: 'ready' in group.nodes[name].log_text(), 30), name


def logged_time(node: NodeProcess, what: str) -> float:
    return float(next(line.split()[1] for line in node.log_text().splitlines() if line.startswith(what)))


def test_a_group_stops_its_nodes_together_and_the_first_started_after_all_the_others(tmp_path):
    names = ['recorder', 'grid_publisher', 'aco_planner', 'steering']        # CrossingRun's order: recorder first
    group = NodeGroup(run_dir=tmp_path)
    started_stand_ins(group, names, '1.0')
    codes = group.stop(timeout=20)
    assert list(codes) == names[::-1] and set(codes.values()) == {0}
    others = [group.nodes[name] for name in names[1:]]
    # every other node had its SIGINT before any of them ended: they stopped together, not one by one
    assert max(logged_time(n, 'sigint') for n in others) < min(logged_time(n, 'exit') for n in others)
    # the recorder had its SIGINT once all the others had ended: it saw their last messages
    assert logged_time(group.nodes['recorder'], 'sigint') >= max(logged_time(n, 'exit') for n in others)


def test_nodes_that_ignore_sigint_are_killed_after_one_timeout_together(tmp_path):
    group = NodeGroup(run_dir=tmp_path)
    started_stand_ins(group, ['a', 'b', 'c'], 'ignore')
    t0 = time.monotonic()
    stop_together(list(group.nodes.values()), timeout=1.0)
    assert time.monotonic() - t0 < 2.0                     # one after the other it would be 3 s
    assert [node.returncode for node in group.nodes.values()] == [-signal.SIGKILL] * 3
