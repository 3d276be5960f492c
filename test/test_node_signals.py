"""SIGTERM after activity: the nodes exit with status 0 within a bound, every time.

rclpy's signal thread wakes the executors first and shuts the contexts down
after that, without a second wake-up: a spin that woke in between and went
back to an unbounded wait never ended (ros_common.SHUTDOWN_POLL_S). The first
test makes that lost wake-up happen on purpose; the others repeat the real
SIGTERM a few times, since the race is a matter of timing.
"""
import math
import signal
import subprocess
import sys
import time

import pytest
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import GetPlan

from aco_crawl.orchestrate import RosClient
from aco_crawl.paths import config_dir
from aco_crawl.environment import ros_env
from aco_crawl.process import NodeProcess, wait_until
from aco_crawl.topics import CLICKED_POINT, MAP, PLAN

pytestmark = pytest.mark.timeout(120)
PARAMS = str(config_dir() / 'params.yaml')
#: A node that got SIGTERM must be gone by then (they take about 0.5 s).
EXIT_BOUND_S = 5.0
#: SIGTERMs to the planner, the last request a failed one, then a good one. The lost wake-up behind
#: the hang it once had (one run in three) is test_run_node_ends_on_a_shutdown_that_came_without_a_wake_up's,
#: every time; here the planner's own exit after either request.
PLANNER_RUNS = 2

LOST_WAKE_UP = '''
import threading
from rclpy.node import Node
from aco_crawl.ros_common import run_node


def make():
    node = Node('lost_wake_up')
    # What rclpy's signal thread does once it has woken the executor: rcl_shutdown, no on_shutdown callbacks.
    threading.Timer(0.5, node.context.handle.shutdown).start()
    return node


run_node(make)
print('run_node returned', flush=True)
'''


#: A node that talks to itself at 1 kHz with callbacks busy in Python: a signal lands inside one of them.
BUSY_NODE = '''
import sys
import time

from rclpy.node import Node
from std_msgs.msg import String

from aco_crawl.ros_common import make_executor, run_node


class Busy(Node):
    def __init__(self):
        super().__init__('busy')
        print(type(make_executor(self.context)).__name__, flush=True)
        self.pub = self.create_publisher(String, 'chatter', 10)
        self.create_subscription(String, 'chatter', self.on_message, 10)
        self.create_timer(0.001, lambda: self.pub.publish(String(data='x' * 1000)))
        self.heard = 0

    def on_message(self, msg):
        self.heard += 1
        if self.heard == 50:
            print('busy', flush=True)
        t = time.monotonic()
        while time.monotonic() - t < 0.002:
            sum(range(100))

    def on_stop(self):
        print(f'stopping after {self.heard} messages', flush=True)


run_node(Busy)
print('run_node returned', flush=True)
'''


#: A node whose timer spends its time in pybind11 calls (publish, the take of a nested message), in the
#: SingleThreadedExecutor, as scene_publisher, foxglove_server and the recorder take their polled subscriptions.
#: Before the stop was raised in the planner's callbacks only, 5 stops in 6 ended it with status 1.
#: sys.argv[1]: run_node's interrupt_callbacks.
POLLED_NODE = '''
import sys
import time

from rclpy.node import Node
from nav_msgs.msg import Odometry

from aco_crawl.ros_common import Polled, run_node, take_waiting


class Taker(Node):
    def __init__(self):
        super().__init__('taker')
        self.pub = self.create_publisher(Odometry, 'chatter', 100)
        self.sub = self.create_subscription(Odometry, 'chatter', lambda msg: None, 100, callback_group=Polled())
        self.create_timer(0.001, self.on_tick)
        self.taken, self.busy = 0, False

    def on_tick(self):
        t = time.monotonic()
        while time.monotonic() - t < 0.005:
            self.pub.publish(Odometry())
            self.taken += len(take_waiting(self.sub))
        if not self.busy and self.taken >= 100:
            self.busy = True
            print('busy', flush=True)

    def on_stop(self):
        print(f'stopping after {self.taken} messages', flush=True)


run_node(Taker, events_executor=False, interrupt_callbacks=sys.argv[1] == 'True')
print('run_node returned', flush=True)
'''


def request(goal_x: float):
    req = GetPlan.Request()
    req.start.header.frame_id = req.goal.header.frame_id = 'map'
    req.start.pose.position.x = req.start.pose.position.y = 0.5
    req.goal.pose.position.x, req.goal.pose.position.y = goal_x, 7.5
    return req


def wait_for_log(node: NodeProcess, text: str, timeout: float = 30.0) -> None:
    """Wait until the node logged ``text`` (it is up: a SIGTERM before rclpy.init kills it outright)."""
    assert wait_until(lambda: text in node.log_text() or not node.alive, timeout) and node.alive, \
        f'{node.name} did not log {text!r}: {node.error_line()}'


def sigterm_and_wait(node: NodeProcess):
    """SIGTERM the node; return its exit code, or None if it still runs after EXIT_BOUND_S."""
    node.proc.send_signal(signal.SIGTERM)
    return node.wait(EXIT_BOUND_S)


def test_run_node_ends_on_a_shutdown_that_came_without_a_wake_up(tmp_path):
    proc = subprocess.run([sys.executable, '-c', LOST_WAKE_UP], env=ros_env(), capture_output=True, text=True,
                          timeout=30)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'run_node returned' in proc.stdout


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_a_node_in_the_events_executor_stops_cleanly_on_a_signal_inside_its_callbacks(signum):
    """A KeyboardInterrupt inside an EventsExecutor callback came out as a pybind11 RuntimeError (exit 1)."""
    for run in range(4):
        proc = subprocess.Popen([sys.executable, '-u', '-c', BUSY_NODE], env=ros_env(), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        try:
            assert proc.stdout.readline().strip() == 'EventsExecutor'
            assert proc.stdout.readline().strip() == 'busy'
            time.sleep(0.05 * run)
            proc.send_signal(signum)
            out, err = proc.communicate(timeout=EXIT_BOUND_S)
        finally:
            proc.kill()
            proc.wait()
        assert proc.returncode == 0 and 'Traceback' not in err and 'Exception' not in err, (run, err[-2000:])
        assert 'stopping after' in out and 'run_node returned' in out, (run, out)


def test_aco_planner_exits_on_sigterm_after_a_failed_and_a_good_request(tmp_path):
    env = ros_env()
    grid = NodeProcess('grid_publisher', {'map': 'board8'}, env=env, run_dir=tmp_path).start()
    client = RosClient('signals_client')
    try:
        for run in range(PLANNER_RUNS):
            planner = NodeProcess('aco_planner', params_file=PARAMS, env=env, run_dir=tmp_path / f'run{run}').start()
            try:
                wait_for_log(planner, 'serving /plan')
                # The service can be up before the planner's /map subscription has matched.
                deadline = time.monotonic() + 30
                while not client.call(GetPlan, PLAN, request(7.5), timeout=10).plan.poses:
                    assert time.monotonic() < deadline, f'run {run}: the planner got no /map'
                    time.sleep(0.1)
                # A NaN goal fails (GOAL_OUTSIDE_MAP), a good one succeeds; the last request alternates.
                order = (math.nan, 7.5) if run % 2 else (7.5, math.nan)
                for goal_x in order:
                    poses = client.call(GetPlan, PLAN, request(goal_x), timeout=10).plan.poses
                    assert bool(poses) == math.isfinite(goal_x)
                code = sigterm_and_wait(planner)
                assert code == 0, (f'run {run}: aco_planner ' + (f'exited {code}' if code is not None else
                                   f'still ran {EXIT_BOUND_S:g} s after SIGTERM') + f': {planner.error_line()}')
            finally:
                planner.stop(2.0)
        assert 'planning failed: GOAL_OUTSIDE_MAP' in planner.log_text()
    finally:
        client.close()
        grid.stop()


def test_grid_publisher_exits_on_sigterm_after_a_clicked_point(tmp_path):
    for run in range(3):
        grid = NodeProcess('grid_publisher', {'map': 'board8'}, run_dir=tmp_path / f'run{run}').start()
        client = RosClient('signals_grid_client')
        maps = client.subscribe(OccupancyGrid, MAP)
        try:
            wait_for_log(grid, 'publishing')
            assert client.spin_until(lambda: maps, 30), grid.error_line()
            publisher = client.publisher(PointStamped, CLICKED_POINT)
            assert client.wait_for_subscribers(publisher, 10)
            point = PointStamped()
            point.header.frame_id = 'map'
            point.point.x = point.point.y = 3.5
            publisher.publish(point)
            assert client.spin_until(lambda: len(maps) > 1, 10), 'no new /map after /clicked_point'
            code = sigterm_and_wait(grid)
            assert code == 0, f'run {run}: grid_publisher {code}: {grid.error_line()}'
        finally:
            client.close()
            grid.stop(2.0)


@pytest.mark.parametrize('interrupt', [False, True])
def test_a_polled_node_stops_cleanly_on_a_signal_inside_a_take(interrupt):
    """A KeyboardInterrupt inside a take came out as a pybind11 RuntimeError: scene_publisher's exit 1 in a demo."""
    for run in range(4):
        proc = subprocess.Popen([sys.executable, '-u', '-c', POLLED_NODE, str(interrupt)], env=ros_env(),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert proc.stdout.readline().strip() == 'busy'
            time.sleep(0.05 * run)
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=EXIT_BOUND_S)
        finally:
            proc.kill()
            proc.wait()
        assert proc.returncode == 0 and 'Traceback' not in err, (run, err[-2000:])
        assert 'run_node returned' in out, (run, out)
