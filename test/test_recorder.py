"""The recorder as a real process on a private domain: what a client publishes is in the bag after a signal."""
import os
import signal
import time

import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import OccupancyGrid

from aco_crawl.bag import BagError, bag_info, read_bag, receive_times, repair
from aco_crawl.orchestrate import RosClient
from aco_crawl.environment import ros_env
from aco_crawl.process import NodeProcess
from aco_crawl.topics import LATCHED_QOS, STREAM_QOS

pytestmark = pytest.mark.timeout(60)
STREAM = 30


def domain() -> int:
    return int(os.environ['ROS_DOMAIN_ID'])


def recorder(tmp_path, **params) -> NodeProcess:
    return NodeProcess('recorder', {'discovery_period': 0.2, **params}, env=ros_env(domain()),
                       run_dir=tmp_path).start()


def latched_map() -> OccupancyGrid:
    grid = OccupancyGrid()
    grid.header.frame_id = 'map'
    grid.info.width, grid.info.height, grid.info.resolution = 3, 2, 0.5
    grid.data = [0, 100, 0, -1, 0, 100]
    return grid


def record(tmp_path, sig, **params):
    """Publish /map (latched, before the recorder starts) and STREAM /twist_stream once the recorder matched it.

    Return (exit code, log, bag path).
    """
    bag = tmp_path / 'run1'
    with RosClient('recorder_test_client', domain()) as client:
        map_pub = client.publisher(OccupancyGrid, '/map', LATCHED_QOS)
        map_pub.publish(latched_map())
        stream = client.publisher(Twist, '/twist_stream', STREAM_QOS)
        node = recorder(tmp_path, output=str(bag), **params)
        assert client.wait_for_subscribers(stream, 20.0), node.log_text()
        for i in range(STREAM):
            msg = Twist()
            msg.linear.x = float(i)
            stream.publish(msg)
            client.spin_once(0.01)
        client.spin_until(lambda: False, 0.5)            # delivered before the signal
        os.killpg(node.proc.pid, sig)
        code = node.wait(10.0)
    return code, node.log_text(), bag


def test_sigint_closes_a_bag_with_every_message_and_the_latched_map(tmp_path):
    code, log, bag = record(tmp_path, signal.SIGINT, exclude=['/rosout'])
    assert code == 0, log
    assert 'Traceback' not in log
    info = bag_info(bag)
    assert info['storage'] == 'mcap'
    assert info['topics']['/twist_stream'] == {**info['topics']['/twist_stream'], 'type': 'geometry_msgs/msg/Twist',
                                               'count': STREAM}
    assert info['topics']['/map']['count'] == 1
    assert info['topics']['/map']['qos'][0]['durability'] == 'transient_local'
    assert '/rosout' not in info['topics']
    twists = [m.message.linear.x for m in read_bag(bag, ['/twist_stream'])]
    assert twists == [float(i) for i in range(STREAM)]
    (grid,) = [m.message for m in read_bag(bag, ['map'])]
    assert list(grid.data) == list(latched_map().data) and grid.info.width == 3
    times = receive_times(bag, '/twist_stream')
    assert len(times) == STREAM and all(abs(t - r) < 5e9 for t, r in times)    # node clock = system clock here
    assert f'/twist_stream {STREAM}' in log                                      # counts logged on shutdown


def test_sigterm_closes_the_bag_and_topics_limits_what_is_recorded(tmp_path):
    code, log, bag = record(tmp_path, signal.SIGTERM, topics=['twist_stream'])
    assert code == 0, log
    info = bag_info(bag)
    assert set(info['topics']) == {'/twist_stream'}
    assert info['topics']['/twist_stream']['count'] == STREAM


def test_a_killed_recorder_leaves_what_it_flushed_and_repair_makes_it_readable(tmp_path):
    bag = tmp_path / 'killed'
    with RosClient('recorder_test_client', domain()) as client:
        stream = client.publisher(Twist, '/twist_stream', STREAM_QOS)
        node = recorder(tmp_path, output=str(bag), topics=['/twist_stream'])
        assert client.wait_for_subscribers(stream, 20.0), node.log_text()
        for _ in range(STREAM):
            stream.publish(Twist())
            client.spin_once(0.01)
        client.spin_until(lambda: False, 2.0)            # more than bag.FLUSH_PERIOD_S: flushed
        os.killpg(node.proc.pid, signal.SIGKILL)
        assert node.wait(10.0) == -signal.SIGKILL
    with pytest.raises(BagError, match='repair'):
        bag_info(bag)
    assert repair(bag) == STREAM
    assert bag_info(bag)['topics']['/twist_stream']['count'] == STREAM


def test_an_existing_output_is_one_line_and_exit_2(tmp_path):
    (tmp_path / 'taken').mkdir()
    node = recorder(tmp_path, output=str(tmp_path / 'taken'))
    assert node.wait(30.0) == 2
    lines = [line for line in node.log_text().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith('recorder: error: output') and 'exists' in lines[0], lines


ORCHESTRATOR = '''
import sys
import time
from aco_crawl.environment import ros_env
from aco_crawl.process import NodeProcess
node = NodeProcess('recorder', {'discovery_period': 0.2, 'output': sys.argv[1]}, env=ros_env(),
                   run_dir=sys.argv[2]).start()
print(node.proc.pid, flush=True)
time.sleep(120)
'''


def _gone(pid: int) -> bool:
    """Say whether the process has ended (a zombie nobody reaps counts as ended)."""
    try:
        with open(f'/proc/{pid}/stat') as stat:
            return stat.read().rsplit(')', 1)[1].split()[0] == 'Z'
    except FileNotFoundError:
        return True


def test_an_orchestrator_killed_by_sigkill_leaves_no_orphan_and_the_bag_is_closed(tmp_path):
    """A node started by NodeProcess follows the process that started it (PR_SET_PDEATHSIG): SIGTERM when it dies."""
    import subprocess
    import sys
    import time
    bag = tmp_path / 'orphan'
    parent = subprocess.Popen([sys.executable, '-c', ORCHESTRATOR, str(bag), str(tmp_path)], env=ros_env(domain()),
                              stdout=subprocess.PIPE, text=True)
    try:
        pid = int(parent.stdout.readline())
        log = tmp_path / 'recorder.log'
        with RosClient('orphan_test_client', domain()) as client:
            stream = client.publisher(Twist, '/twist_stream', STREAM_QOS)
            assert client.wait_for_subscribers(stream, 20.0), log.read_text()
            for i in range(STREAM):
                stream.publish(Twist())
                client.spin_once(0.01)
            client.spin_until(lambda: False, 0.5)
        parent.kill()                                   # SIGKILL: no chance to stop its nodes
        parent.wait(5.0)
        deadline = time.monotonic() + 15.0
        while not _gone(pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _gone(pid), 'the recorder outlived its orchestrator'
    finally:
        parent.kill()
        parent.wait(5.0)
    assert 'closed' in log.read_text(), log.read_text()[-1500:]
    assert bag_info(bag)['topics']['/twist_stream']['count'] == STREAM


def test_a_recorder_stopped_for_a_moment_loses_no_message_of_a_stream(tmp_path):
    """Stop the recorder (SIGSTOP) for 0.2 s twice while 8 kB messages come at 400 a second: none is lost.

    A stall holds 700 kB, more than Fast DDS's shared-memory segment of a publisher holds, and fewer
    messages than the real streams' publishers keep: the stalled ones come again by reliability.
    """
    from sensor_msgs.msg import JointState
    from aco_crawl.topics import JOINT_STATES, publisher_qos
    bag, sent = tmp_path / 'run1', 1200
    names = [f'joint_{k:03d}' for k in range(200)]
    with RosClient('recorder_test_client', domain()) as client:
        stream = client.publisher(JointState, '/stall_stream', publisher_qos(JOINT_STATES))
        node = recorder(tmp_path, output=str(bag))
        assert client.wait_for_subscribers(stream, 20.0), node.log_text()
        client.spin_until(lambda: False, 0.3)
        for i in range(sent):
            if i in (300, 700):
                os.killpg(node.proc.pid, signal.SIGSTOP)
            if i in (380, 780):
                os.killpg(node.proc.pid, signal.SIGCONT)
            msg = JointState(name=names, position=[0.1] * 200, velocity=[0.2] * 200, effort=[0.3] * 200)
            msg.header.stamp.sec = i
            stream.publish(msg)
            client.spin_once(0.0025)
        client.spin_until(lambda: False, 1.0)
        os.killpg(node.proc.pid, signal.SIGINT)
        assert node.wait(10.0) == 0, node.log_text()
    got = sorted(m.message.header.stamp.sec for m in read_bag(bag, ['/stall_stream']))
    assert got == list(range(sent)), f'{sent - len(set(got))} of {sent} lost'


#: A node that sends STREAMED 16 kB messages once the recorder listens, then says so (run_node: a stop flushes).
STREAMER = '''
from rclpy.node import Node
from sensor_msgs.msg import JointState

from aco_crawl.ros_common import run_node
from aco_crawl.topics import JOINT_STATES, publisher_qos

STREAMED = %d


class Streamer(Node):
    def __init__(self):
        super().__init__('streamer')
        self.pub = self.create_publisher(JointState, '/last_stream', publisher_qos(JOINT_STATES))
        self.sent = 0
        self.create_timer(0.005, self.on_tick)

    def on_tick(self):
        if self.sent == STREAMED or self.pub.get_subscription_count() == 0:
            return
        if self.sent == 0:
            print('listened to', flush=True)
            input()                      # the recorder is stopped now
        names = [f'joint_{k:03d}' for k in range(400)]
        msg = JointState(name=names, position=[0.1] * 400, velocity=[0.2] * 400, effort=[0.3] * 400)
        msg.header.stamp.sec = self.sent
        self.pub.publish(msg)
        self.sent += 1
        if self.sent == STREAMED:
            print('sent', flush=True)


run_node(Streamer)
'''


def test_a_node_that_stops_waits_until_a_stalled_recorder_has_its_last_messages(tmp_path):
    """The last messages of a stopping node reach a recorder stalled meanwhile (ros_common.flush_publishers).

    Two repeatable crossings at once gave one bag without the last 9 states of every simulator
    and gait stream: the recorder, stalled on the loaded machine, had not taken them when their
    writers went. Here the recorder is stopped (SIGSTOP) while 1.4 MB come, more than Fast DDS's
    shared memory holds for it, and the sender is stopped before the recorder goes on.
    """
    import subprocess
    import sys
    bag, streamed = tmp_path / 'run1', 90
    node = recorder(tmp_path, output=str(bag))
    sender = subprocess.Popen([sys.executable, '-u', '-c', STREAMER % streamed], env=ros_env(domain()),
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert sender.stdout.readline().strip() == 'listened to', sender.stderr.read()[-2000:]
        os.killpg(node.proc.pid, signal.SIGSTOP)
        sender.stdin.write('go\n')
        sender.stdin.flush()
        assert sender.stdout.readline().strip() == 'sent'
        sender.send_signal(signal.SIGINT)
        time.sleep(0.5)
        os.killpg(node.proc.pid, signal.SIGCONT)
        assert sender.wait(10.0) == 0, sender.stderr.read()[-2000:]
    finally:
        os.killpg(node.proc.pid, signal.SIGCONT)
        sender.kill()
        sender.wait()
    time.sleep(0.5)
    os.killpg(node.proc.pid, signal.SIGINT)
    assert node.wait(10.0) == 0, node.log_text()
    got = sorted(m.message.header.stamp.sec for m in read_bag(bag, ['/last_stream']))
    assert got == list(range(streamed)), f'{streamed - len(set(got))} of {streamed} lost'
