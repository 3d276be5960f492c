"""Several robots (issue 16 #2): each simulator is its own world with its own clock, one publisher on each."""
import pytest
from rosgraph_msgs.msg import Clock

from aco_crawl.environment import ros_env
from aco_crawl.msgs.conversions import stamp_seconds
from aco_crawl.orchestrate import RosClient
from aco_crawl.process import NodeProcess

pytestmark = pytest.mark.timeout(180)
ROBOTS = ('r1', 'r2')


def robot_remap(robot: str) -> dict:
    """Return the remaps every node of robot ``robot``'s set gets (the simulator's docstring)."""
    return {'__ns': f'/{robot}', '/clock': f'/{robot}/clock'}


@pytest.fixture(scope='module')
def two_simulators(tmp_path_factory):
    env = ros_env()
    nodes = [NodeProcess('simulator', {'real_time_factor': 1.0, 'default_board': 'none'}, remap=robot_remap(robot),
                         env=env, run_dir=tmp_path_factory.mktemp(robot)).start() for robot in ROBOTS]
    client = RosClient('sim_clocks_client')
    try:
        clocks = {robot: client.subscribe(Clock, f'/{robot}/clock') for robot in ROBOTS}
        assert client.spin_until(lambda: all(len(c) > 40 for c in clocks.values()), 90), \
            [node.log_text()[-1000:] for node in nodes]
        yield client, clocks
    finally:
        client.close()
        codes = [node.stop() for node in nodes]
    assert codes == [0, 0]


def test_each_robots_clock_has_one_publisher_and_the_global_clock_none(two_simulators):
    client, _ = two_simulators
    for robot in ROBOTS:
        assert client.node.count_publishers(f'/{robot}/clock') == 1
    assert client.node.count_publishers('/clock') == 0


def test_each_robots_clock_never_goes_backwards(two_simulators):
    client, clocks = two_simulators
    n = {robot: len(c) for robot, c in clocks.items()}
    assert client.spin_until(lambda: all(len(clocks[r]) > n[r] + 40 for r in ROBOTS), 60)
    for robot in ROBOTS:
        times = [stamp_seconds(msg.clock) for msg in clocks[robot]]
        assert all(b > a for a, b in zip(times, times[1:])), robot


def test_a_node_under_use_sim_time_reads_its_robots_clock_through_the_remap(two_simulators):
    """The TimeSource of rclpy subscribes to /clock by name, so the remap /clock:=/r1/clock moves it too."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    client, clocks = two_simulators
    context = rclpy.Context()
    remaps = [arg for k, v in robot_remap('r1').items() for arg in ('-r', f'{k}:={v}')]
    args = ['--ros-args', '-p', 'use_sim_time:=true', *remaps]
    rclpy.init(context=context, args=args)
    try:
        node = rclpy.create_node('sim_time_reader', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            assert node.get_namespace() == '/r1'
            seen = 0.0
            for _ in range(200):
                executor.spin_once(timeout_sec=0.05)
                client.spin_once(0.0)
                seen = node.get_clock().now().nanoseconds * 1e-9
                if seen > 0.0:
                    break
            assert seen > 0.0, 'no time from /r1/clock'
            client.spin_once(0.1)
            latest = stamp_seconds(clocks['r1'][-1].clock)
            assert abs(seen - latest) < 2.0            # r1's time, not r2's nor the wall clock
            assert node.count_publishers('/r1/clock') == 1
        finally:
            executor.shutdown()
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_publish_clock_false_leaves_the_clock_to_another_source(tmp_path):
    from nav_msgs.msg import Odometry
    node = NodeProcess('simulator', {'real_time_factor': 1.0, 'default_board': 'none', 'publish_clock': False},
                       remap=robot_remap('r3'), env=ros_env(), run_dir=tmp_path).start()
    try:
        with RosClient('sim_no_clock_client') as client:
            odom = client.subscribe(Odometry, '/r3/odom')
            assert client.spin_until(lambda: len(odom) > 10, 60), node.log_text()[-1000:]
            assert client.node.count_publishers('/r3/clock') == 0
            assert '/clock not published' in node.log_text()
    finally:
        assert node.stop() == 0
