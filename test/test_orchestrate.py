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


def test_a_client_keeps_every_message_of_a_stream_that_came_while_it_did_not_spin(client):
    from nav_msgs.msg import Odometry
    from aco_crawl.orchestrate import RosClient
    from aco_crawl.topics import ODOM
    with RosClient('test_orchestrate_publisher', domain_id=int(os.environ['ROS_DOMAIN_ID'])) as other:
        got = client.subscribe(Odometry, ODOM)
        pub = other.publisher(Odometry, ODOM)
        assert other.wait_for_subscribers(pub, 10.0)
        for k in range(300):                      # a burst of states while the client is busy elsewhere
            msg = Odometry()
            msg.header.stamp.sec = k
            pub.publish(msg)
        time.sleep(0.5)
        client.spin_until(lambda: len(got) >= 300, 10.0)
    assert [m.header.stamp.sec for m in got] == list(range(300))
