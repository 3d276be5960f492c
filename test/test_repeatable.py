"""Repeatable crossings: one seed, one crossing; the same summary and the same /odom in the bag, stamp for stamp.

Two pairs of crossings of config/boards/corner4x3.txt in CrossingRun's repeatable
mode (every node on simulated time, the simulator held by steering, the scenario
and the orchestrator): the board from S to G (about 33 simulated s), and the
scenario that walls the goal in at 2 s (TRAPPED about 5 simulated s later).
"""
import pytest

from aco_crawl import cli
from aco_crawl.paths import board_path
from aco_crawl.testing.repeat import crossing as repeat_crossing, differences

pytestmark = pytest.mark.timeout(600)
BOARD = str(board_path('corner4x3'))


def crossing(run_dir, scenario=None, seed=0):
    """Cross the corner board in repeatable mode; return (summary dict, the bag's /odom track)."""
    return repeat_crossing(run_dir, BOARD, scenario=scenario, seed=seed, timeout=240.0)


def assert_same_crossing(first, second):
    assert differences(first, second) == []
    # the bag ends where the crossing ended: the simulation holds at that state
    summary, track = first
    last = track[-1][0]
    assert last[0] + last[1] * 1e-9 == pytest.approx(summary['sim_s'], abs=0.15)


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
