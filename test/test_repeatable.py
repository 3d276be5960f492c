"""Repeatable crossings: one seed, one crossing; the same summary and the same /odom in the bag, stamp for stamp.

Two pairs of crossings of config/boards/corner4x3.txt in CrossingRun's repeatable
mode (every node on simulated time, the simulator held by steering, the scenario
and the orchestrator): the board from S to G (about 33 simulated s), and the
scenario that walls the goal in at 2 s (TRAPPED about 5 simulated s later).
"""
import pytest

from aco_crawl import cli
from aco_crawl.bag import read_bag
from aco_crawl.orchestrate import CrossingRun
from aco_crawl.paths import board_path

pytestmark = pytest.mark.timeout(600)
BOARD = str(board_path('corner4x3'))
#: The figures of a summary that a repeatable crossing repeats.
REPEATED = ('outcome', 'sim_s', 'trajectory_length_m', 'planned_cells', 'replans', 'collisions', 'states',
            'final_cell')


def crossing(run_dir, scenario=None, seed=0):
    """Cross the corner board in repeatable mode; return (summary dict, the bag's /odom track)."""
    with CrossingRun(run_dir=run_dir, repeatable=True) as run:
        run.start(BOARD, scenario=scenario, seed=seed)
        run.wait_for_outcome(240.0)
        run.shutdown()
        summary = run.summary().to_dict()
    track = {}
    for message in read_bag(run_dir / 'bag', ['/odom']):
        stamp, p = message.message.header.stamp, message.message.pose.pose
        pose = ((p.position.x, p.position.y, p.position.z),
                (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))
        # The initial state goes out at start-up and once more when everyone listens: the same state.
        assert track.setdefault((stamp.sec, stamp.nanosec), pose) == pose
    return summary, sorted(track.items())


def assert_same_crossing(first, second):
    (a, track_a), (b, track_b) = first, second
    assert {key: a.get(key) for key in REPEATED} == {key: b.get(key) for key in REPEATED}
    assert len(track_a) == len(track_b) and track_a == track_b
    # the bag ends where the crossing ended: the simulation holds at that state
    last = track_a[-1][0]
    assert last[0] + last[1] * 1e-9 == pytest.approx(a['sim_s'], abs=0.15)


def test_two_repeatable_crossings_of_the_corner_board_with_one_seed_are_the_same(tmp_path):
    first = crossing(tmp_path / 'a')
    second = crossing(tmp_path / 'b')
    assert first[0]['outcome'] == 'REACHED' and first[0]['final_cell'] == [2, 2], first[0]
    assert_same_crossing(first, second)


def test_two_repeatable_crossings_with_the_goal_walled_in_at_two_seconds_are_the_same(tmp_path):
    first = crossing(tmp_path / 'a', scenario='corner4x3_goal_walled')
    second = crossing(tmp_path / 'b', scenario='corner4x3_goal_walled')
    assert first[0]['outcome'] == 'TRAPPED', first[0]
    assert_same_crossing(first, second)


def test_demo_takes_repeatable_and_refuses_bad_input_before_starting_a_node(tmp_path, capsys):
    status = cli.main(['demo', '--board', BOARD, '--repeatable', '--start', '1,2', '--out', str(tmp_path)])
    assert status == 2
    assert capsys.readouterr().err == 'aco-crawl demo: error: the start cell [1, 2] is an obstacle\n'
