"""steering closes the loop over DDS: grid_publisher, aco_planner, simulator, cpg_gait and steering as processes.

The board is config/boards/corner4x3.txt (1 m cells: the crawling iCub is 0.92 m long
and 0.57 m wide, so 0.5 m cells would put its hands in the next cell's walls): S at
(0, 1), G at (2, 2), the obstacle at (1, 2) forces one 90 degree turn in the middle
row. The simulator runs in lockstep as fast as it can, starting on S. The whole
crossing to REACHED is test_demo's; the replan policy's rules are test_replan's
(no DDS): here, what only the processes show.
"""
import math
import os
import time

import pytest
from geometry_msgs.msg import PointStamped, Twist
from nav_msgs.msg import Odometry
from std_msgs.msg import String, UInt32

from aco_crawl.orchestrate import Session
from aco_crawl.planning.grid import load_map
from aco_crawl.paths import board_path
from aco_crawl.testing.nodes import refused_at_start
from aco_crawl.topics import CLICKED_POINT, CMD_VEL, COLLISION_COUNT, ODOM, STEERING_STATE

pytestmark = pytest.mark.timeout(120)
BOARD = 'corner4x3'
GRID = load_map(board_path(BOARD))
GOAL = GRID.cell_center(GRID.goal)
#: Wall seconds a run may take from the simulator's start to REACHED (about 40 simulated s at 4x).
REACH_TIMEOUT = 45.0


def moving(cmd: Twist) -> bool:
    return cmd.linear.x != 0.0 or cmd.angular.z != 0.0


class Stack:
    """The five nodes on the corner board, the client watching steering_state, /odom and /collision_count."""

    def __init__(self, session: Session):
        self.session = session
        client = session.client
        self.states = []
        self.odom = []
        client.subscribe(String, STEERING_STATE, callback=lambda m: self.states.append((m.data, self.sim_t())))
        client.subscribe(Odometry, ODOM, callback=self.odom.append)
        self.collisions = client.subscribe(UInt32, COLLISION_COUNT)
        self.clicks = client.publisher(PointStamped, CLICKED_POINT)
        session.add_node('grid_publisher', {'map': BOARD})
        session.add_node('aco_planner', {'seed': 1})
        session.add_node('steering', {'goal_x': GOAL[0], 'goal_y': GOAL[1], 'use_sim_time': True})
        session.add_node('cpg_gait', {})
        session.add_node('simulator', {'lockstep': True, 'real_time_factor': 0.0, 'lockstep_timeout': 0.0,
                                       'default_board': BOARD, 'wait_for_subscribers': 3,
                                       'diagnostics_period': 0.0})
        for name in ('grid_publisher', 'aco_planner', 'steering', 'cpg_gait', 'simulator'):
            session.start_node(name)
        self.wall0 = time.monotonic()

    def sim_t(self) -> float:
        if not self.odom:
            return 0.0
        stamp = self.odom[-1].header.stamp
        return stamp.sec + stamp.nanosec * 1e-9

    def names(self):
        return [state for state, _ in self.states]

    def wait_for_state(self, state: str, timeout: float, after: int = 0) -> bool:
        session = self.session
        return session.client.spin_until(lambda: state in self.names()[after:] or session.nodes.dead(), timeout) \
            and not session.nodes.dead()

    def click(self, xy) -> None:
        msg = PointStamped()
        msg.header.frame_id = 'map'
        msg.point.x, msg.point.y = xy
        assert self.session.client.wait_for_subscribers(self.clicks, 10.0)
        self.clicks.publish(msg)

    def trunk(self):
        p = self.odom[-1].pose.pose.position
        return p.x, p.y

    def collision_count(self) -> int:
        self.session.client.spin_until(lambda: self.collisions, 5.0)
        return self.collisions[-1].data if self.collisions else -1

    def logs(self) -> str:
        return '\n'.join(f'--- {n}: ' + node.log_text()[-1500:] for n, node in self.session.nodes.nodes.items())


@pytest.fixture
def stack(tmp_path):
    with Session(domain_id=int(os.environ['ROS_DOMAIN_ID']), run_dir=tmp_path) as session:
        yield Stack(session)
        codes = session.nodes.stop()
    assert all(code == 0 for code in codes.values()), codes


def test_a_goal_blocked_on_the_way_stops_the_robot_trapped_and_freeing_it_replans_to_the_goal(stack):
    assert stack.wait_for_state('FOLLOWING', 40.0), stack.logs()
    stack.session.client.spin_until(lambda: stack.sim_t() > 3.0, 20.0)
    stack.click(GOAL)                                     # G becomes an obstacle: the path is blocked
    mark = len(stack.states)
    assert stack.wait_for_state('REPLANNING', 15.0, mark), (stack.names(), stack.logs())
    assert stack.wait_for_state('TRAPPED', 20.0, mark), (stack.names(), stack.logs())
    # Trapped is stopped: the trunk stays put over 3 simulated s (the crawl dies out first).
    stack.session.client.spin_until(lambda: False, 2.0)
    x0, y0, t0 = *stack.trunk(), stack.sim_t()
    stack.session.client.spin_until(lambda: stack.sim_t() > t0 + 3.0, 20.0)
    assert math.dist((x0, y0), stack.trunk()) < 0.05
    mark = len(stack.states)
    stack.click(GOAL)                                     # free again: the next /map retries
    assert stack.wait_for_state('FOLLOWING', 20.0, mark), (stack.names(), stack.logs())
    assert stack.wait_for_state('REACHED', REACH_TIMEOUT, mark), (stack.names(), stack.logs())
    print(f'states {stack.names()}, REACHED at {stack.states[-1][1]:.1f} simulated s, '
          f'{time.monotonic() - stack.wall0:.1f} wall s')
    assert GRID.cell_at(*stack.trunk()) == GRID.goal
    assert stack.collision_count() == 0


def test_run_time_parameters_are_applied_or_refused_with_the_reason(tmp_path):
    with Session(domain_id=int(os.environ['ROS_DOMAIN_ID']), run_dir=tmp_path) as session:
        node = session.add_node('steering', {})
        session.start_node('steering')
        client = session.client
        assert client.spin_until(lambda: 'steering' in client.node.get_node_names(), 20.0)
        assert client.set_parameters('steering', {'max_turn': 0.2})['max_turn'].successful     # a steering limit
        results = client.set_parameters('steering', {'resume_deg': 60.0})            # above spin_deg 35
        assert not results['resume_deg'].successful
        assert results['resume_deg'].reason == 'resume_deg (60) must not exceed spin_deg (35)'
        goal = client.set_parameters('steering', {'goal_x': 1.0})['goal_x']
        assert not goal.successful and 'goal_pose' in goal.reason
        rate = client.set_parameters('steering', {'control_rate': 20.0})['control_rate']
        assert not rate.successful and 'start-up' in rate.reason
        assert client.spin_until(lambda: 'parameters set: max_turn 0.2' in node.log_text(), 5.0), node.log_text()
        assert session.nodes.stop()['steering'] == 0


def test_a_goal_pose_on_an_obstacle_is_refused_naming_the_cell(tmp_path):
    """No planner, no simulator: the refusal comes before any plan is asked for, and the state stays IDLE."""
    from geometry_msgs.msg import PoseStamped
    obstacle = GRID.obstacles()[0]
    with Session(domain_id=int(os.environ['ROS_DOMAIN_ID']), run_dir=tmp_path) as session:
        client = session.client
        states = client.subscribe(String, STEERING_STATE)
        goals = client.publisher(PoseStamped, 'goal_pose')
        session.add_node('grid_publisher', {'map': BOARD})
        steering = session.add_node('steering', {})
        for name in ('grid_publisher', 'steering'):
            session.start_node(name)
        goal = PoseStamped()
        goal.header.frame_id = 'map'
        goal.pose.position.x, goal.pose.position.y = GRID.cell_center(obstacle)
        refused = f'the goal cell {list(obstacle)} is an obstacle'
        assert client.spin_until(lambda: goals.publish(goal) or refused in steering.log_text(), 30.0), \
            steering.log_text()
        client.spin_until(lambda: False, 0.5)
        assert [m.data for m in states] == ['IDLE']
        assert all(code == 0 for code in session.nodes.stop().values())


def test_goal_x_without_goal_y_ends_the_node_with_one_line_naming_both(tmp_path):
    code, err = refused_at_start('steering', {'goal_x': 1.0}, tmp_path, timeout=30)
    assert code == 2 and len(err.splitlines()) == 1 and 'Traceback' not in err, err
    assert 'goal_x is set and goal_y is not' in err and 'goal_x and goal_y' in err


def test_a_planner_without_the_map_yet_is_asked_again_not_believed(tmp_path):
    """The planner listens to /map under another name: it answers NO_MAP (no path) until it gets one there.

    Then steering, stopped by SIGINT, publishes a zero /cmd_vel before it exits.
    """
    from nav_msgs.msg import OccupancyGrid
    from rclpy.time import Time

    from aco_crawl.msgs.conversions import grid_to_msg
    from aco_crawl.topics import QOS
    with Session(domain_id=int(os.environ['ROS_DOMAIN_ID']), run_dir=tmp_path) as session:
        client = session.client
        states = client.subscribe(String, STEERING_STATE)
        cmds = client.subscribe(Twist, CMD_VEL)
        late_map = client.publisher(OccupancyGrid, 'late_map', QOS['map'])
        session.add_node('grid_publisher', {'map': BOARD})
        session.nodes.add('aco_planner', {'seed': 1}, remap={'map': 'late_map'})
        steering = session.add_node('steering', {'goal_x': GOAL[0], 'goal_y': GOAL[1]})
        for name in ('grid_publisher', 'aco_planner', 'steering'):
            session.start_node(name)
        odom_pub = client.publisher(Odometry, ODOM)    # no simulator: the robot stays at S
        start = Odometry()
        start.header.frame_id = 'map'
        start.pose.pose.position.x, start.pose.pose.position.y = GRID.cell_center(GRID.start)
        start.pose.pose.orientation.w = 1.0
        asked = 'but the map has one (the planner may not have it yet)'
        assert client.spin_until(lambda: odom_pub.publish(start) or asked in steering.log_text(), 30.0), \
            steering.log_text()
        late_map.publish(grid_to_msg(GRID, Time().to_msg()))       # now the planner has it
        assert client.spin_until(lambda: odom_pub.publish(start) or 'FOLLOWING' in [m.data for m in states],
                                 20.0), steering.log_text()
        assert 'TRAPPED' not in [m.data for m in states], [m.data for m in states]
        # Following from S: steering asks the gait to move; stopped by SIGINT, its last words are a zero /cmd_vel.
        assert client.spin_until(lambda: odom_pub.publish(start) or any(moving(m) for m in cmds), 10.0), cmds[-3:]
        assert steering.stop() == 0, steering.log_text()[-1000:]
        client.spin_until(lambda: False, 0.5)
        assert cmds and not moving(cmds[-1]), cmds[-3:]
        codes = session.nodes.stop()
        logs = {name: node.log_text()[-600:] for name, node in session.nodes.nodes.items()}
        assert all(code == 0 for code in codes.values()), (codes, logs)


def test_repeatable_steering_holds_its_first_control_step_until_the_planner_is_there(tmp_path):
    """The first plan is asked at the first control time, however late the /plan service is discovered.

    Before, a step that found no service yet was answered at once and the plan asked a few
    control steps later: on a loaded machine two runs with one seed parted (REACHED at 34.1
    and 34.4 simulated s). Held, the simulation waits for the planner as for a plan in flight.
    """
    from sensor_msgs.msg import TimeReference

    from aco_crawl.msgs.barrier import barrier_times
    from aco_crawl.topics import STEERING_ACK
    with Session(domain_id=int(os.environ['ROS_DOMAIN_ID']), run_dir=tmp_path) as session:
        client = session.client
        acks = client.subscribe(TimeReference, STEERING_ACK)
        states = client.subscribe(String, STEERING_STATE)
        session.add_node('grid_publisher', {'map': BOARD})
        session.nodes.add('aco_planner', {'seed': 1})
        steering = session.add_node('steering', {'goal_x': GOAL[0], 'goal_y': GOAL[1], 'use_sim_time': True,
                                                 'repeatable': True})
        for name in ('grid_publisher', 'steering'):
            session.start_node(name)
        odom_pub = client.publisher(Odometry, ODOM)    # the state at t = 0, the first control time
        start = Odometry()
        start.header.frame_id = 'map'
        start.pose.pose.position.x, start.pose.pose.position.y = GRID.cell_center(GRID.start)
        start.pose.pose.orientation.w = 1.0
        assert client.spin_until(lambda: odom_pub.publish(start) or 'PLANNING' in [m.data for m in states], 30.0), \
            steering.log_text()
        assert not client.spin_until(lambda: odom_pub.publish(start) or acks, 3.0), \
            'steering answered its first control step with no planner to ask'
        session.start_node('aco_planner')
        assert client.spin_until(lambda: odom_pub.publish(start) or acks, 30.0), steering.log_text()
        assert barrier_times(acks[0]) == (0.0, 0.1)     # the step at 0 answered, with its plan: the next at 0.1
        assert client.spin_until(lambda: 'FOLLOWING' in [m.data for m in states], 5.0), [m.data for m in states]
        codes = session.nodes.stop()
        assert all(code == 0 for code in codes.values()), codes
