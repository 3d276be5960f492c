"""Scenario files: timed obstacle events."""
import pytest

from aco_crawl.paths import board_path
from aco_crawl.planning.grid import MapError, load_map
from aco_crawl.planning.scenario import load_scenario, parse_scenario


def test_events_are_sorted_by_time_and_apply_add_remove_toggle():
    grid = load_map(board_path('board8'))
    scenario = parse_scenario({'events': [{'time': 2, 'remove': [[0, 1]], 'toggle': [[5, 5]]},
                                          {'time': 1, 'add': [[0, 1]]}]})
    assert [e.time_s for e in scenario.events] == [1.0, 2.0]
    after_first = scenario.events[0].apply(grid)
    assert not after_first.is_free((0, 1))
    after_second = scenario.events[1].apply(after_first)
    assert after_second.is_free((0, 1)) and after_second.is_free((5, 5)) != grid.is_free((5, 5))


def test_shipped_scenarios_load_and_fit_their_board():
    for path in board_path('board8').parent.parent.joinpath('scenarios').glob('*.yaml'):
        scenario = load_scenario(path)
        scenario.check(load_map(board_path(scenario.map or 'board8')), str(path))


@pytest.mark.parametrize('data, message', [
    ({'events': [{'time': -1, 'add': [[1, 1]]}]}, 'time must be'),
    ({'events': [{'time': 'soon', 'add': [[1, 1]]}]}, 'time must be'),
    ({'events': [{'time': 1, 'add': [[1]]}]}, 'is not a cell'),
    ({'events': [{'time': 1, 'paint': [[1, 1]]}]}, "unknown key 'paint'"),
    ({'obstacles': []}, "unknown key 'obstacles'"),
    ([1, 2], 'a scenario is a mapping'),
])
def test_malformed_scenarios_raise_one_line_map_errors(data, message):
    with pytest.raises(MapError, match=message) as error:
        parse_scenario(data)
    assert '\n' not in str(error.value)


def test_events_outside_the_map_are_refused():
    scenario = parse_scenario({'events': [{'time': 1, 'add': [[8, 0]]}]})
    with pytest.raises(MapError, match='outside the 8x8 map'):
        scenario.check(load_map(board_path('board8')))


def test_a_missing_scenario_file_is_a_map_error(tmp_path):
    with pytest.raises(MapError, match='scenario file not found'):
        load_scenario(tmp_path / 'nope.yaml')
