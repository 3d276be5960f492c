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
