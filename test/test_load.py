"""Load (issue 10), at a size for the suite: concurrent /plan requests from client processes, a toggle storm.

The same runs as bench/bench_load.py (aco_crawl.testing.load's; 100 requests,
1,000 toggles/s for 3 s), smaller: 2 client processes x 10 requests in flight at
once, every one answered with a legal path and the planner still up; 200 /clicked_point toggles at
1,000/s, grid_publisher still up and its final /map the initial board with the
cells clicked an odd number of times toggled.
"""
import pytest

from aco_crawl.testing import load

pytestmark = pytest.mark.timeout(120)


def test_concurrent_plan_requests_from_client_processes_are_all_answered(tmp_path):
    result = load.plan_load(clients=2, requests=10, run_dir=tmp_path, timeout=40.0)
    assert not result['client_errors'], result
    assert result['answered'] == 20 and result['lost'] == 0, result
    assert result['bad_paths'] == 0 and result['planner_alive'], result
    assert result['exit_codes'] == {'aco_planner': 0, 'grid_publisher': 0}, result


def test_grid_publisher_survives_a_toggle_storm_and_ends_on_the_right_map(tmp_path):
    result = load.toggle_load(rate=1000.0, seconds=0.2, run_dir=tmp_path)
    assert result['toggles'] == 200 and result['alive'] and result['exit_code'] == 0, result
    assert result['consistent'], result
    assert result['processed'] == 200, result
