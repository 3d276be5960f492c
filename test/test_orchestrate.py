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


def test_a_request_whose_answer_is_lost_is_sent_again(client):
    # A service that got a request before it discovered the client's response reader drops its answer
    # (Fast DDS: "failed to send response (timeout)"): a call waited its whole timeout for it.
    import threading

    from std_srvs.srv import Trigger
    from aco_crawl.orchestrate import RosClient
    requests = []

    def answer(request, response):
        requests.append(time.monotonic())
        if len(requests) == 1:
            raise LookupError('this answer is lost')          # no response sent
        response.success, response.message = True, f'request {len(requests)}'
        return response
    with RosClient('test_orchestrate_service', domain_id=int(os.environ['ROS_DOMAIN_ID'])) as server:
        server.node.create_service(Trigger, 'test_orchestrate_trigger', answer)
        stop = threading.Event()

        def serve():
            while not stop.is_set():
                try:
                    server.spin_once(0.05)
                except LookupError:
                    pass
        thread = threading.Thread(target=serve, daemon=True)
        thread.start()
        try:
            start = time.monotonic()
            response = client.call(Trigger, 'test_orchestrate_trigger', Trigger.Request(), timeout=20.0,
                                   resend_s=1.0)
            took = time.monotonic() - start
        finally:
            stop.set()
            thread.join(5.0)
    assert response.success and response.message == 'request 2'
    assert len(requests) == 2 and 0.5 < requests[1] - requests[0] < 5.0 and took < 10.0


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


def test_a_state_is_taken_after_the_odometry_that_came_before_it(client):
    # The executor takes one message of each ready subscription in turn: a REACHED taken before the
    # /odom waiting ahead of it gave a summary whose final cell was the one before the goal's.
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String
    from aco_crawl.crossing import CrossingMonitor, resolve_crossing
    from aco_crawl.orchestrate import RosClient, watch_odom_and_states
    from aco_crawl.topics import ODOM, STEERING_STATE
    grid = resolve_crossing('corner4x3').grid
    monitor = CrossingMonitor(grid)
    with RosClient('test_orchestrate_watched', domain_id=int(os.environ['ROS_DOMAIN_ID'])) as watcher, \
            RosClient('test_orchestrate_nodes', domain_id=int(os.environ['ROS_DOMAIN_ID'])) as nodes:
        take_odom = watch_odom_and_states(watcher, monitor)
        odom, state = nodes.publisher(Odometry, ODOM), nodes.publisher(String, STEERING_STATE)
        assert nodes.wait_for_subscribers(odom, 10.0) and nodes.wait_for_subscribers(state, 10.0)

        def crawl(ks):                            # the trunk crawls from cell (0, 1) into (1, 1)
            for k in ks:
                msg = Odometry()
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(25_000_000 * k, 1_000_000_000)
                msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = \
                    0.6 + 0.03 * k, 1.8, 0.3
                msg.pose.pose.orientation.w = 1.0
                odom.publish(msg)
        crawl(range(40))
        state.publish(String(data='REACHED'))
        time.sleep(0.5)                           # all of it waiting in the watcher's queues
        watcher.spin_until(lambda: monitor.states, 10.0)     # the state takes the /odom before it
        assert [s.value for s, _ in monitor.states] == ['REACHED']
        assert monitor.sim_s == pytest.approx(0.975) and monitor.cell == (1, 1)
        # /odom is polled: taken in bulk and in order, by take() or after a spin
        crawl(range(40, 50))
        time.sleep(0.5)
        assert monitor.sim_s == pytest.approx(0.975)
        assert take_odom() == 10 and monitor.sim_s == pytest.approx(1.225) and take_odom() == 0
        crawl(range(50, 55))
        time.sleep(0.5)
        watcher.spin_once(0.05)
        assert monitor.sim_s == pytest.approx(1.35) and take_odom() == 0
