"""The orchestration client's bounded waits: a missing service or topic is a TimeoutError, never a hang."""
import os
import time

import pytest

pytestmark = pytest.mark.timeout(60)


@pytest.fixture(scope='module')
def client():
    from aco_crawl.orchestrate import RosClient
    with RosClient('test_orchestrate', domain_id=int(os.environ['ROS_DOMAIN_ID'])) as c:
        yield c


def test_call_to_a_missing_service_raises_timeout_error_within_its_bound(client):
    from nav_msgs.srv import GetPlan
    start = time.monotonic()
    with pytest.raises(TimeoutError, match='not available'):
        client.call(GetPlan, 'no_such_plan_service', GetPlan.Request(), timeout=0.5)
    assert time.monotonic() - start < 5.0


def test_waiting_for_a_silent_topic_returns_none_within_its_bound(client):
    from std_msgs.msg import String
    client.subscribe(String, 'no_such_topic')
    start = time.monotonic()
    assert client.wait_for_message('no_such_topic', timeout=0.5) is None
    assert time.monotonic() - start < 5.0


def test_a_crossing_whose_robot_falls_ends_fell_never_as_a_success(tmp_path):
    from nav_msgs.msg import Odometry

    from aco_crawl.orchestrate import CrossingRun, Outcome
    with CrossingRun(domain_id=int(os.environ['ROS_DOMAIN_ID']), run_dir=tmp_path) as run:
        run._watch()                                   # what start() subscribes to, without the nodes
        pub = run.client.publisher(Odometry, 'odom')
        odom = Odometry()
        odom.pose.pose.orientation.w = 1.0
        odom.pose.pose.position.z = 0.30               # on hands and knees
        assert run.client.spin_until(lambda: (pub.publish(odom), run.sim_s >= 0.0 and run.trunk)[1], 5.0)
        assert run._decide() is None
        odom.header.stamp.sec = 3
        odom.pose.pose.position.z = 0.08               # collapsed on the floor
        assert run.client.spin_until(lambda: (pub.publish(odom), run.fell_at is not None)[1], 5.0)
        assert run._decide() is Outcome.FELL
        assert run.summary()['outcome'] == 'FELL' and not run.summary()['reached_goal']


def test_a_crossing_whose_odom_turns_nan_ends_exploded_and_keeps_its_last_sound_cell(tmp_path):
    from nav_msgs.msg import Odometry

    from aco_crawl.orchestrate import CrossingRun, Outcome
    with CrossingRun(domain_id=int(os.environ['ROS_DOMAIN_ID']), run_dir=tmp_path) as run:
        run._watch()
        pub = run.client.publisher(Odometry, 'odom')
        odom = Odometry()
        odom.pose.pose.orientation.w = 1.0
        odom.pose.pose.position.x, odom.pose.pose.position.z = 0.5, 0.30
        assert run.client.spin_until(lambda: (pub.publish(odom), run.trunk)[1], 5.0)
        odom.header.stamp.sec = 2
        odom.pose.pose.position.x = float('nan')          # the simulation diverged
        assert run.client.spin_until(lambda: (pub.publish(odom), run.verdict)[1], 5.0)
        assert run._decide() is Outcome.EXPLODED
        assert run.trunk == (0.5, 0.0) and run.sim_s == 2.0
        summary = run.summary()
        assert summary['outcome'] == 'EXPLODED' and not summary['reached_goal']
        assert summary['reason'] == 'the simulation diverged: /odom x not finite'
