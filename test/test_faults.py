"""Faults during a crossing: a killed node is named, a bad /odom is never a success.

The rest stop cleanly and the bag stays readable; a restarted planner comes back with its
parameters and serves steering again.

The integration tests cross config/boards/corner4x3.txt (1 m cells, S (0, 1) to G (2, 2), about 26
simulated s) with every node a real process and SIGKILL one of them (bench/bench_faults.py kills
each node once); the explosion rule (``orchestrate.judge_odom``) is tested on plain numbers.
"""
import math
import os
import signal
import time

import pytest

from aco_crawl.bag import FLUSH_PERIOD_S, bag_info, read_bag
from aco_crawl.orchestrate import (MAX_TRUNK_HEIGHT_M, MAX_TRUNK_SPEED_M_S, OFF_BOARD_MARGIN_M, SUCCESS,
                                   CrossingRun, Outcome, judge_odom)
from aco_crawl.paths import board_path
from aco_crawl.planning.grid import load_map

pytestmark = pytest.mark.timeout(150)
BOARD = board_path('corner4x3')
GRID = load_map(BOARD)
#: An /odom of the crawling iCub on the board: trunk 0.3 m high, level, crawling 0.1 m/s.
CRAWLING = {'x': 0.5, 'y': 1.5, 'z': 0.3, 'qx': 0.0, 'qy': 0.0, 'qz': 0.0, 'qw': 1.0,
            'vx': 0.1, 'vy': 0.0, 'vz': 0.0, 'wx': 0.0, 'wy': 0.0, 'wz': 0.1}


def odom(**changes) -> dict:
    return {**CRAWLING, **changes}


# --- the explosion rule, without processes ---------------------------------------------------------
def test_a_crawling_trunk_on_the_board_is_sound():
    assert judge_odom(CRAWLING, GRID) is None
    assert judge_odom(odom(x=-OFF_BOARD_MARGIN_M + 0.01, y=GRID.height + 0.2), GRID) is None    # near the edge


@pytest.mark.parametrize('field', ['x', 'z', 'qw', 'qx', 'vy', 'wz'])
@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf])
def test_any_non_finite_number_in_odom_is_an_explosion(field, value):
    outcome, reason = judge_odom(odom(**{field: value}), GRID)
    assert outcome is Outcome.EXPLODED and outcome not in SUCCESS
    assert f'/odom {field} not finite' in reason


def test_a_trunk_faster_than_any_crawl_or_push_is_an_explosion():
    assert judge_odom(odom(vx=4.5, vz=1.0), GRID) is None                # the largest /push: about 4 m/s
    outcome, reason = judge_odom(odom(vz=MAX_TRUNK_SPEED_M_S + 1.0), GRID)
    assert outcome is Outcome.EXPLODED and 'm/s' in reason


def test_a_zero_quaternion_is_an_explosion_not_a_level_trunk():
    assert judge_odom(odom(qw=0.0), GRID)[0] is Outcome.EXPLODED


@pytest.mark.parametrize('x, y', [(-1.0, 1.5), (GRID.width + 0.6, 1.5), (2.0, -0.7), (2.0, GRID.height + 3.0)])
def test_a_trunk_past_the_margin_beyond_the_board_is_off_the_board(x, y):
    outcome, reason = judge_odom(odom(x=x, y=y), GRID)
    assert outcome is Outcome.OFF_BOARD and 'off the board' in reason


def test_a_trunk_thrown_high_is_off_the_board_even_above_it():
    outcome, reason = judge_odom(odom(z=MAX_TRUNK_HEIGHT_M + 0.5), GRID)
    assert outcome is Outcome.OFF_BOARD and 'thrown' in reason
    assert judge_odom(odom(x=50.0), None) is None                        # no board given: no edge to leave


def test_a_rolled_over_or_collapsed_trunk_has_fallen():
    roll = 1.2                                                           # past fall.FALL_ROLL, 1 rad
    assert judge_odom(odom(qx=math.sin(roll / 2), qw=math.cos(roll / 2)), GRID)[0] is Outcome.FELL
    assert judge_odom(odom(z=0.08), GRID)[0] is Outcome.FELL
    # an unnormalised quaternion of the same rotation is judged as that rotation
    assert judge_odom(odom(qx=2 * math.sin(roll / 2), qw=2 * math.cos(roll / 2)), GRID)[0] is Outcome.FELL


def test_a_restart_policy_names_only_nodes_that_can_be_restarted():
    assert CrossingRun.restart_policy_of(['aco_planner']) == {'aco_planner': CrossingRun.DEFAULT_MAX_RESTARTS}
    assert CrossingRun.restart_policy_of({'aco_planner': 1}) == {'aco_planner': 1}
    with pytest.raises(ValueError, match="cannot restart 'simulator': only aco_planner"):
        CrossingRun.restart_policy_of(['simulator'])
    with pytest.raises(ValueError, match='whole number'):
        CrossingRun.restart_policy_of({'aco_planner': -1})


def test_demo_offers_restarts_for_the_nodes_the_orchestrator_restarts(capsys):
    from aco_crawl import cli
    from aco_crawl.commands import demo
    assert demo.RESTARTABLE == CrossingRun.RESTARTABLE
    with pytest.raises(SystemExit) as stop:                            # argparse's own exit
        cli.main(['demo', '--restart', 'simulator'])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "invalid choice: 'simulator'" in err[-1] and 'Traceback' not in '\n'.join(err)


# --- real processes -----------------------------------------------------------------------------
def test_a_node_past_its_restarts_ends_the_crossing_named(tmp_path):
    import sys
    import time
    with crossing(tmp_path, restart={'aco_planner': 1}) as run:
        run._watch()                                   # what start() subscribes to, without the crossing
        run._wall0 = time.monotonic()
        planner = run.add_node('aco_planner')
        planner.cmd = [sys.executable, '-c', 'print("the planner fails"); raise SystemExit(3)']
        run.start_node('aco_planner')
        assert planner.wait(20) == 3
        assert run._decide() is None and run.outcome is None           # restarted once: the crossing goes on
        assert [(r['node'], r['exit'], r['error']) for r in run.restarts] == [
            ('aco_planner', 'exited (3)', 'the planner fails')]
        assert planner.wait(20) == 3
        assert run._decide() is Outcome.NODE_DIED and run.dead_node == 'aco_planner'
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
    run.start(BOARD, timeout_s=90.0)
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
    assert run.dead_node == 'simulator' and summary['dead_node'] == 'simulator'
    assert summary['error'].startswith('killed by SIGKILL') and not summary['reached_goal']
    assert codes.pop('simulator') == -signal.SIGKILL
    assert codes == {name: 0 for name in CrossingRun.NODE_ORDER if name != 'simulator'}
    assert 'bag_repaired' not in summary                           # the recorder closed it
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
    assert summary['dead_node'] == 'recorder' and codes.pop('recorder') == -signal.SIGKILL
    assert all(code == 0 for code in codes.values()), codes
    assert summary['bag_repaired'] > 0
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
    with crossing(tmp_path, restart={'aco_planner': 1}) as run:
        run.start(BOARD, seed=7, timeout_s=90.0)
        client = run.client
        names = ['seed', 'ants', 'generations', 'preset', 'time_limit_s']
        before = client.get_parameters('aco_planner', names)
        # killed once steering follows its path (killed as it answers, the answer may be lost: steering
        # would wait plan_timeout_s for it, the case of CrossingRun.TRAPPED_GRACE_S)
        assert client.spin_until(lambda: run.state in ('FOLLOWING', 'TURNING'), 30.0)
        run.nodes.nodes['aco_planner'].send_signal(signal.SIGKILL)
        assert client.spin_until(lambda: run._decide() or run.restarts, 10.0) and run.outcome is None
        # The restarted planner has the latched /map again: it answers a request with a path.
        request = GetPlan.Request()
        request.start.header.frame_id = request.goal.header.frame_id = 'map'
        request.start.pose.position.x, request.start.pose.position.y = run.crossing.start_xy
        request.goal.pose.position.x, request.goal.pose.position.y = run.crossing.goal_xy
        assert client.spin_until(lambda: planned(client, request), 30.0)
        assert client.get_parameters('aco_planner', names) == before and before['seed'] == 7
        # steering asks the restarted planner: the goal once more, a new /plan, a path followed
        steering_log = run.nodes.nodes['steering'].log_text
        assert steering_log().count('moves (goal)') == 1
        goal = PoseStamped()
        goal.header.frame_id = 'map'
        goal.pose.position.x, goal.pose.position.y = run.crossing.goal_xy
        goal_pub = client.publisher(PoseStamped, 'goal_pose')
        assert client.spin_until(lambda: (goal_pub.publish(goal), steering_log().count('moves (goal)') >= 2)[1],
                                 20.0)
        outcome = run.wait_for_outcome(60.0)
        codes = run.shutdown()
        summary = run.summary()
    assert outcome is Outcome.REACHED, summary
    assert [r['node'] for r in summary['restarts']] == ['aco_planner']
    assert summary['restarts'][0]['exit'].startswith('killed by SIGKILL')
    assert all(code == 0 for code in codes.values()), codes      # the restarted planner stopped cleanly too
    assert '--- restarted (exit status -9) ---' in (run.run_dir / 'aco_planner.log').read_text()
