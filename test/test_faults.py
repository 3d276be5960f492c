"""Faults during a crossing: a killed node is named, a bad /odom is never a success.

The rest stop cleanly and the bag stays readable; a restarted planner comes back with its
parameters and serves steering again.

The integration tests cross config/boards/corner4x3.txt (1 m cells, S (0, 1) to G (2, 2), about 26
simulated s) with every node a real process and SIGKILL one of them (bench/bench_faults.py kills
each node once); the explosion rule (``crossing.judge_odom``) is tested on plain numbers in
test_crossing.py.
"""
import os
import signal
import time

import pytest

from aco_crawl.bag import FLUSH_PERIOD_S, bag_info, read_bag
from aco_crawl.crossing import Outcome
from aco_crawl.locomotion.steering import State
from aco_crawl.orchestrate import CrossingRun
from aco_crawl.paths import board_path

pytestmark = pytest.mark.timeout(150)
BOARD = board_path('corner4x3')


# --- real processes -----------------------------------------------------------------------------
def test_a_node_past_its_restarts_ends_the_crossing_named(tmp_path):
    import sys
    with crossing(tmp_path, restart={'aco_planner': 1}) as run:
        planner = run.add_node('aco_planner')
        planner.cmd = [sys.executable, '-c', 'print("the planner fails"); raise SystemExit(3)']
        run.start_node('aco_planner')
        assert planner.wait(20) == 3
        assert run.poll() is None and run.outcome is None              # restarted once: the crossing goes on
        assert [(r['node'], r['exit'], r['error']) for r in run.restarts] == [
            ('aco_planner', 'exited (3)', 'the planner fails')]
        assert planner.wait(20) == 3
        assert run.poll() is Outcome.NODE_DIED and run.dead_node == 'aco_planner'
        assert run.reason == 'aco_planner exited (3): the planner fails'
        assert len(run.restarts) == 1


def odom_stamps(bag) -> list:
    return [m.message.header.stamp.sec + m.message.header.stamp.nanosec * 1e-9 for m in read_bag(bag, ['odom'])]


def assert_contiguous(stamps, period: float = 1 / 40) -> None:
    """Every /odom from the first simulated step on, none missing (the simulator publishes at 40 Hz).

    A state may come twice: in lockstep the simulator sends it again when no joint command answers it.
    """
    assert stamps and stamps[0] < period
    gaps = [b - a for a, b in zip(stamps, stamps[1:]) if b != a and not 0.5 * period < b - a < 1.5 * period]
    assert not gaps, gaps[:5]


def crossing(tmp_path, **kwargs) -> CrossingRun:
    return CrossingRun(domain_id=int(os.environ['ROS_DOMAIN_ID']), run_dir=tmp_path / 'run', **kwargs)


def crawl_then_kill(run: CrossingRun, name: str, sim_s: float = 2.0, wall_s: float = 0.0) -> float:
    """Start the crossing, crawl ``sim_s`` simulated s and ``wall_s`` wall s, SIGKILL node ``name``; the sim s then."""
    run.start(BOARD, timeout=90.0)
    started = time.monotonic()
    assert run.client.spin_until(lambda: run.sim_s >= sim_s and time.monotonic() - started >= wall_s, 30.0)
    killed_at = run.sim_s
    run.nodes.nodes[name].send_signal(signal.SIGKILL)
    return killed_at


def test_a_killed_simulator_is_named_the_others_stop_cleanly_and_the_bag_is_complete_to_its_end(tmp_path):
    with crossing(tmp_path) as run:
        killed_at = crawl_then_kill(run, 'simulator')
        assert run.wait_for_outcome(30.0) is Outcome.NODE_DIED
        codes = run.shutdown()
        summary = run.summary()
    assert run.dead_node == 'simulator' and summary.dead_node == 'simulator'
    assert summary.error.startswith('killed by SIGKILL') and not summary.reached_goal
    assert codes.pop('simulator') == -signal.SIGKILL
    assert codes == {name: 0 for name in CrossingRun.NODE_ORDER if name != 'simulator'}
    assert summary.bag_repaired is None                            # the recorder closed it
    stamps = odom_stamps(run.bag_path)
    assert_contiguous(stamps)
    # all the simulator published but the state it was sending when killed (SIGKILL can cut a
    # delivery: the orchestrator got the /odom of that instant, the recorder not always)
    assert stamps[-1] >= killed_at - 2 / 40
    assert bag_info(run.bag_path)['topics']['/odom']['count'] == len(stamps)


def test_a_killed_recorder_ends_the_run_and_its_bag_is_repaired_readable_up_to_the_kill(tmp_path):
    with crossing(tmp_path) as run:
        # Some flushes with /odom in them before the kill: at 4-5x real time, 4 simulated s are 1 flush period.
        killed_at = crawl_then_kill(run, 'recorder', sim_s=4.0, wall_s=3 * FLUSH_PERIOD_S)
        assert run.wait_for_outcome(30.0) is Outcome.NODE_DIED
        codes = run.shutdown()
        summary = run.summary()
    assert summary.dead_node == 'recorder' and codes.pop('recorder') == -signal.SIGKILL
    assert all(code == 0 for code in codes.values()), codes
    assert summary.bag_repaired > 0
    stamps = odom_stamps(run.bag_path)                             # readable: no reader error
    assert_contiguous(stamps)
    # flushed every bag.FLUSH_PERIOD_S (1 wall s, a few simulated s at this speed) before the kill
    assert killed_at - 6.0 < stamps[-1] <= killed_at + 1.0


def planned(client, request) -> bool:
    """Whether /plan answers ``request`` with a path (a request lost with a dead planner is not)."""
    from nav_msgs.srv import GetPlan
    try:
        return bool(client.call(GetPlan, 'plan', request, 5.0).plan.poses)
    except TimeoutError:
        return False


def test_a_planner_killed_under_the_restart_policy_comes_back_with_its_parameters_and_serves_steering(tmp_path):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.srv import GetPlan
    # steering gives up on an answer lost with the killed planner after 3 s, not the 10 s of params.yaml
    with crossing(tmp_path, restart={'aco_planner': 1}, node_params={'steering': {'plan_timeout_s': 3.0}}) as run:
        run.start(BOARD, seed=7, timeout=90.0)
        client = run.client
        names = ['seed', 'ants', 'generations', 'preset', 'time_limit_s']
        before = client.get_parameters('aco_planner', names)
        # killed once steering follows its path (killed as it answers, the answer may be lost: steering
        # would wait plan_timeout_s for it, the case of CrossingRun.TRAPPED_GRACE_S)
        assert client.spin_until(lambda: run.state in (State.FOLLOWING, State.TURNING), 30.0)
        run.nodes.nodes['aco_planner'].send_signal(signal.SIGKILL)
        assert client.spin_until(lambda: run.poll() or run.restarts, 10.0) and run.outcome is None
        # The restarted planner has the latched /map again: it answers a request with a path.
        request = GetPlan.Request()
        request.start.header.frame_id = request.goal.header.frame_id = 'map'
        request.start.pose.position.x, request.start.pose.position.y = run.crossing.start_xy
        request.goal.pose.position.x, request.goal.pose.position.y = run.crossing.goal_xy
        assert client.spin_until(lambda: planned(client, request), 30.0)
        assert client.get_parameters('aco_planner', names) == before and before['seed'] == 7
        # steering asks the restarted planner: the goal once more, a new /plan, a new path followed
        plans = len(run.monitor.plans)
        goal = PoseStamped()
        goal.header.frame_id = 'map'
        goal.pose.position.x, goal.pose.position.y = run.crossing.goal_xy
        goal_pub = client.publisher(PoseStamped, 'goal_pose')
        assert client.spin_until(lambda: (goal_pub.publish(goal), len(run.monitor.plans) > plans)[1], 20.0)
        assert client.spin_until(lambda: run.poll() is not None or run.state in (State.FOLLOWING, State.TURNING)
                                 and len(run.monitor.plans) > plans, 20.0)
        assert run.outcome is None, run.reason
        codes = run.shutdown()
        summary = run.summary()
    assert [r['node'] for r in summary.restarts] == ['aco_planner']
    assert summary.restarts[0]['exit'].startswith('killed by SIGKILL')
    assert all(code == 0 for code in codes.values()), codes      # the restarted planner stopped cleanly too
    assert '--- restarted (exit status -9) ---' in (run.run_dir / 'aco_planner.log').read_text()
