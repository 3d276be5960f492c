"""A push on the trunk through the simulator's /push and a teleport on /teleport; bad ones are refused."""
import math
import os
from contextlib import contextmanager

import pytest

from aco_crawl.environment import ros_env

from aco_crawl.process import NodeProcess

pytestmark = pytest.mark.timeout(120)


@contextmanager
def simulator_and_publisher(tmp_path, params, msg_type, topic):
    """Run the simulator in real time; yield (its process, the client, its /odom list, a publisher on ``topic``).

    The block starts once /odom streams and the simulator listens on ``topic``.
    """
    from nav_msgs.msg import Odometry

    from aco_crawl.orchestrate import RosClient
    domain = int(os.environ['ROS_DOMAIN_ID'])
    sim = NodeProcess('simulator', {'real_time_factor': 1.0, **params}, env=ros_env(domain),
                      run_dir=tmp_path).start()
    try:
        with RosClient(f'test_{topic}', domain_id=domain) as client:
            odom = client.subscribe(Odometry, 'odom')
            pub = client.publisher(msg_type, topic)
            assert client.spin_until(lambda: len(odom) > 20 and pub.get_subscription_count() > 0, 60.0), \
                sim.log_text()
            yield sim, client, odom, pub
    finally:
        sim.stop()


def test_a_lateral_push_shoves_the_robot_and_a_bad_one_is_refused(tmp_path):
    from geometry_msgs.msg import WrenchStamped
    with simulator_and_publisher(tmp_path, {'default_board': 'none'}, WrenchStamped, 'push') as (sim, client, odom,
                                                                                                 pub):
        y0 = odom[-1].pose.pose.position.y
        bad = WrenchStamped()
        bad.header.frame_id = 'map'
        bad.wrench.force.y = float('nan')
        pub.publish(bad)                                     # refused: never integrated
        pub.publish(WrenchStamped())                         # the default message: no force, nothing to do
        push = WrenchStamped()
        push.header.frame_id = 'map'
        push.wrench.force.y = 400.0                          # 400 N for 0.2 s to the left
        pub.publish(push)
        n = len(odom)
        assert client.spin_until(lambda: len(odom) > n + 40, 30.0)   # 1 simulated s at 40 Hz
        moved = odom[-1].pose.pose.position.y - y0
        assert moved > 0.03, moved
        assert sim.alive, sim.log_text()
        assert 'ignoring a push that is not finite' in sim.log_text()
        assert 'ignoring a push of zero force' in sim.log_text()


def test_a_teleport_moves_the_robot_rigidly_and_a_bad_one_is_refused(tmp_path):
    from geometry_msgs.msg import PoseStamped, Quaternion

    from aco_crawl.msgs.conversions import quaternion_to_yaw, yaw_to_quaternion
    from aco_crawl.paths import board_path
    from aco_crawl.planning.grid import load_map
    board = load_map(board_path('board8'))                       # the simulator's default board, 1 m cells
    box = next((x, y) for y in range(board.height) for x in range(board.width) if board.occupied[y, x])

    def pose(x, y, frame='map', orientation=None):
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.pose.position.x, msg.pose.position.y = x, y
        if orientation is not None:
            msg.pose.orientation = orientation
        return msg                                               # orientation left at its default: heading kept

    def heading():
        return math.degrees(quaternion_to_yaw(odom[-1].pose.pose.orientation))

    with simulator_and_publisher(tmp_path, {}, PoseStamped, 'teleport') as (sim, client, odom, pub):
        start = odom[-1].pose.pose.position
        for bad in (pose(float('nan'), 1.0), pose(1.5, 1.5, 'odom'), pose(*board.cell_center(box)),
                    pose(-3.0, 0.5)):
            pub.publish(bad)                                     # refused: nothing moves
        target = (start.x, start.y + 1.0)                        # one cell north: free on board8
        pub.publish(pose(*target))
        assert client.spin_until(lambda: abs(odom[-1].pose.pose.position.y - target[1]) < 0.05, 20.0), \
            sim.log_text()
        assert abs(odom[-1].pose.pose.position.x - target[0]) < 0.05
        # Issue 16 #8: facing north, a pose whose orientation is the ROS default keeps the heading;
        # the identity negated, (0, 0, 0, -1), asks for heading 0 explicitly.
        pub.publish(pose(*target, orientation=yaw_to_quaternion(math.pi / 2)))
        assert client.spin_until(lambda: abs(heading() - 90.0) < 10.0, 20.0), sim.log_text()
        pub.publish(pose(start.x, start.y))
        assert client.spin_until(lambda: abs(odom[-1].pose.pose.position.y - start.y) < 0.05, 20.0)
        client.spin_once(0.5)
        assert abs(heading() - 90.0) < 10.0, heading()
        pub.publish(pose(start.x, start.y, orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=-1.0)))
        assert client.spin_until(lambda: abs(heading()) < 10.0, 20.0), sim.log_text()
        log = sim.log_text()
        assert sim.alive, log
        for reason in ('not a finite place', "in frame 'odom'", 'would touch a box or the wall', 'off the board'):
            assert reason in log, log
        assert 'teleported to' in log
