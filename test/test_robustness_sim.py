"""Robustness of the simulator (issue 10): bad joint commands, use_sim_time, a huge /map, a bad GIF path."""
import math

import pytest
from nav_msgs.msg import OccupancyGrid, Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from aco_crawl.locomotion import icub
from aco_crawl.nodes.simulator import command_problem

pytestmark = pytest.mark.timeout(120)
JOINTS = list(icub.JOINTS)


# --- pure checks --------------------------------------------------------------------
def test_a_good_command_has_no_problem():
    assert command_problem(JOINTS, [0.0] * len(JOINTS)) is None
    assert command_problem(JOINTS[:2], [0.1, 0.2]) is None


@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf])
def test_a_non_finite_position_is_refused(value):
    positions = [0.0] * len(JOINTS)
    positions[3] = value
    kind, reason = command_problem(JOINTS, positions)
    assert kind == 'nonfinite' and JOINTS[3] in reason


def test_unknown_joint_names_are_named():
    kind, reason = command_problem(['l_elbow', 'nose', 'tail'], [0.0, 0.0, 0.0])
    assert (kind, reason) == ('unknown', "unknown joint names 'nose', 'tail'")


def test_names_and_positions_of_different_length_are_refused():
    assert command_problem(JOINTS[:2], [0.0])[0] == 'length'


# --- the node -----------------------------------------------------------------------
@pytest.fixture(scope='module')
def sim(tmp_path_factory):
    """One simulator under use_sim_time (the usual ROS habit), as fast as possible, empty floor."""
    from aco_crawl.orchestrate import RosClient
    from aco_crawl.environment import ros_env
    from aco_crawl.process import NodeProcess
    from aco_crawl.topics import CLOCK, JOINT_COMMANDS, MAP, ODOM
    node = NodeProcess('simulator', {'use_sim_time': True, 'real_time_factor': 0.0, 'default_board': 'none'},
                       env=ros_env(), run_dir=tmp_path_factory.mktemp('logs')).start()
    client = RosClient('robustness_sim_client')
    clocks = client.subscribe(Clock, CLOCK)
    odoms = client.subscribe(Odometry, ODOM)
    commands = client.publisher(JointState, JOINT_COMMANDS)
    maps = client.publisher(OccupancyGrid, MAP)
    try:
        assert client.spin_until(lambda: len(clocks) > 5, 60), 'no /clock from a simulator under use_sim_time'
        assert client.wait_for_subscribers(commands, 10)
        yield client, node, clocks, odoms, commands, maps
    finally:
        client.close()
        code = node.stop()
    assert code == 0, f'simulator did not exit cleanly: {code}'


def test_use_sim_time_does_not_freeze_the_simulator(sim):
    client, _, clocks, _, _, _ = sim
    t = clocks[-1].clock.sec + clocks[-1].clock.nanosec * 1e-9
    assert client.spin_until(lambda: clocks[-1].clock.sec + clocks[-1].clock.nanosec * 1e-9 > t + 1.0, 30)


def _command(names, positions):
    msg = JointState()
    msg.name, msg.position = list(names), [float(q) for q in positions]
    return msg


def test_non_finite_joint_commands_are_refused_never_integrated(sim):
    client, node, _, odoms, commands, _ = sim
    for _ in range(20):
        commands.publish(_command(JOINTS, [math.nan] * len(JOINTS)))
        client.spin_once(0.02)
    count = len(odoms)
    assert client.spin_until(lambda: len(odoms) > count + 40, 30)
    p = odoms[-1].pose.pose.position
    assert all(math.isfinite(v) for v in (p.x, p.y, p.z)) and node.alive
    log = node.log_text()
    assert log.count('ignoring a joint command: non-finite positions') == 1       # once, not per message


def test_unknown_joint_names_get_one_warning_naming_them(sim):
    client, node, _, _, commands, _ = sim
    for _ in range(20):
        commands.publish(_command(['nose'], [0.0]))
        client.spin_once(0.02)
    assert client.spin_until(lambda: "unknown joint names 'nose'" in node.log_text(), 10)
    client.spin_once(0.5)
    log = node.log_text()
    assert log.count("unknown joint names 'nose'") == 1 and 'tuple.index' not in log and node.alive


def test_a_map_over_max_map_cells_is_refused_with_the_reason(sim):
    client, node, clocks, _, _, maps = sim
    msg = OccupancyGrid()
    msg.header.frame_id = 'map'
    msg.info.width = msg.info.height = 2000
    msg.info.resolution = 0.05
    msg.info.origin.orientation.w = 1.0
    msg.data = [0] * (2000 * 2000)
    maps.publish(msg)
    assert client.spin_until(lambda: 'more than max_map_cells 40000' in node.log_text(), 30)
    count = len(clocks)
    assert client.spin_until(lambda: len(clocks) > count + 10, 10) and node.alive    # still simulating


def test_a_gif_path_in_a_missing_folder_is_refused_at_start(tmp_path):
    from aco_crawl.environment import ros_env
    from aco_crawl.process import NodeProcess
    node = NodeProcess('simulator', {'record_gif': '/nonexistent/dir/x.gif', 'default_board': 'none'},
                       env=ros_env(), run_dir=tmp_path).start()
    assert node.wait(60) == 2
    assert node.error_line() == ("simulator: error: record_gif: folder '/nonexistent/dir' does not exist "
                                 "or is not writable")


def test_a_parameter_read_at_start_up_is_refused_at_run_time_and_a_live_one_applied(sim):
    client = sim[0]
    start = client.set_parameters('simulator', {'start_x': 1.0})['start_x']
    assert not start.successful and 'read at start-up only' in start.reason and '/teleport' in start.reason
    assert client.set_parameters('simulator', {'push_duration': 0.5})['push_duration'].successful
