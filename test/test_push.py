"""A push on the trunk through the simulator's /push: the robot is shoved, bad pushes are refused."""
import os

import pytest

from aco_crawl.process import NodeProcess, ros_env

pytestmark = pytest.mark.timeout(120)


def test_a_lateral_push_shoves_the_robot_and_a_bad_one_is_refused(tmp_path):
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry

    from aco_crawl.orchestrate import RosClient
    domain = int(os.environ['ROS_DOMAIN_ID'])
    sim = NodeProcess('simulator', {'real_time_factor': 1.0, 'default_board': 'none'},
                      env=ros_env(domain), run_dir=tmp_path).start()
    try:
        with RosClient('test_push', domain_id=domain) as client:
            odom = client.subscribe(Odometry, 'odom')
            pub = client.publisher(WrenchStamped, 'push')
            assert client.spin_until(lambda: len(odom) > 20 and pub.get_subscription_count() > 0, 60.0), \
                sim.log_text()
            y0 = odom[-1].pose.pose.position.y
            bad = WrenchStamped()
            bad.header.frame_id = 'map'
            bad.wrench.force.y = float('nan')
            pub.publish(bad)                                     # refused: never integrated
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
    finally:
        sim.stop()
