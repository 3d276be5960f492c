"""Property-based fuzzing (hypothesis) of every interface that takes outside input (issue 10).

Each interface, fed arbitrary input, returns its result or raises its documented
refusal, never anything else, and each case ends within CASE_BOUND_S:

* the text-map parser and ``load_map`` on arbitrary text and bytes: a Grid or MapError;
* the map_server loader (YAML beside a PGM or PNG): a Grid or MapError;
* the scenario parser on arbitrary YAML data: a Scenario or MapError, and a scenario
  that passes ``check`` applies to its map without an error;
* a nav_msgs/srv/GetPlan request as aco_planner handles it, without ROS: the
  pure checks (``endpoints.nonfinite_pose``, ``check_request``, ``quaternion_to_yaw``)
  over any floats, frames and tolerance, and the node's own ``_plan`` on a stub
  node: a legal path, or an empty one with one ``planning failed: <CODE>`` line;
* a /joint_commands message as the simulator handles it: refused by
  ``joint_commands.command_problem`` with its kind, or applied by ``World.set_targets``
  with finite targets inside the joint limits.

A few hundred cases per interface here (FUZZ: derandomized, so CI sees the same
cases every run); ``bench/bench_fuzz.py`` runs the same checks over 10,000 each.
The strategies and the check functions (``check_*``), which hold the properties, are
``aco_crawl.testing.fuzz``'s; the tests only draw cases.
"""
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from aco_crawl.planning.endpoints import START_OUTSIDE_MAP, check_request
from aco_crawl.planning.grid import MapError, load_map
from aco_crawl.planning.scenario import load_scenario, parse_scenario
from aco_crawl.testing.fuzz import (BOARD, CASE_BOUND_S, SCENARIO_BOMBS, alias_bombs, any_float, check_joint_command,
                                    check_map_file, check_map_server, check_node_plan, check_plan_request,
                                    check_pose, check_quaternion, check_scenario, check_scenario_file,
                                    check_text_map, joint_commands, map_server_files, plan_requests, scenario_data,
                                    text_maps)

pytestmark = pytest.mark.timeout(300)

#: The suite's settings: a few hundred derandomized cases per interface, no example database; a case
#: over CASE_BOUND_S fails (the deadline).
FUZZ = settings(max_examples=200, deadline=CASE_BOUND_S * 1000, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])


# --- the tests ----------------------------------------------------------------------------
@pytest.fixture(scope='module')
def folder():
    path = Path(tempfile.mkdtemp(prefix='aco_crawl_fuzz_'))
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope='module')
def world():
    from aco_crawl.sim.world import World
    w = World()
    yield w
    w.close()


def _bounded(check, *args):
    t0 = time.monotonic()
    check(*args)
    assert time.monotonic() - t0 < CASE_BOUND_S


@FUZZ
@given(text_maps())
def test_the_text_map_parser_returns_a_grid_or_a_map_error(text):
    _bounded(check_text_map, text)


@FUZZ
@given(st.binary(max_size=300) | text_maps().map(lambda t: t.encode('utf-8', 'surrogatepass')),
       st.sampled_from(['.txt', '', '.map']))
def test_load_map_of_any_bytes_returns_a_grid_or_a_map_error(folder, data, suffix):
    _bounded(check_map_file, data, suffix, folder)


@FUZZ
@given(map_server_files())
def test_the_map_server_loader_returns_a_grid_or_a_map_error(folder, files):
    _bounded(check_map_server, *files, folder)


@FUZZ
@given(scenario_data)
def test_the_scenario_parser_returns_a_scenario_or_a_map_error(data):
    _bounded(check_scenario, data)


@FUZZ
@given(st.text(max_size=200) | scenario_data.map(yaml.safe_dump) | alias_bombs(SCENARIO_BOMBS))
def test_a_scenario_file_of_any_text_loads_or_is_a_map_error(folder, text):
    _bounded(check_scenario_file, text, folder)


@FUZZ
@given(plan_requests())
def test_any_plan_request_gets_its_cells_or_a_nav2_code(case):
    grid, start, goal, tolerance, start_frame, goal_frame, _ = case
    _bounded(check_plan_request, grid, start, goal, tolerance, start_frame, goal_frame)


@FUZZ
@given(st.sampled_from(['start', 'goal']), st.tuples(*[any_float] * 3), st.tuples(*[any_float] * 4))
def test_a_pose_with_any_floats_is_refused_exactly_when_not_finite(name, position, orientation):
    check_pose(name, position, orientation)
    check_quaternion(orientation)


@pytest.fixture(scope='module')
def warm_planner():
    """Numba's kernels compiled before the cases are timed (as the node does before it serves /plan)."""
    from aco_crawl.planning.aco import warm_up
    warm_up()


@FUZZ
@given(plan_requests())
def test_the_planner_node_answers_any_request_with_a_path_or_one_refusal(warm_planner, case):
    _bounded(check_node_plan, *case)


@FUZZ
@given(joint_commands())
def test_a_joint_command_is_refused_with_its_kind_or_applied_within_the_limits(world, command):
    _bounded(check_joint_command, *command, world)


# --- what the fuzzing found (kept as plain regression tests) -----------------------------
def test_a_point_whose_cell_index_overflows_is_outside_the_map():
    small = replace(BOARD, resolution=0.05)
    assert small.world_to_cell(1.7e308, 0.5) is None
    assert check_request(small, (1.7e308, 0.5), (1.0, 1.0)).code == START_OUTSIDE_MAP


@pytest.mark.parametrize('data', [{1: 'a', 'events': []}, {'events': [{'time': 1, 2: 'x'}]},
                                  {'events': [{'time': 10**400}]}])
def test_a_scenario_with_mixed_keys_or_a_huge_time_is_a_map_error(data):
    with pytest.raises(MapError):
        parse_scenario(data)


@pytest.mark.timeout(20)
@pytest.mark.parametrize('placement', SCENARIO_BOMBS)
def test_a_scenario_of_nested_aliases_is_refused_at_once(folder, placement):
    bomb = "description: [&a [x, x, x, x, x, x, x, x, x], " + ', '.join(
        f"&{b} [{', '.join([f'*{a}'] * 9)}]" for a, b in zip('abcdefg', 'bcdefgh')) + ']'
    (folder / 'bomb.yaml').write_text(bomb + '\n' + placement.replace('TOP', '*h') + '\n')   # 9**8 items
    t0 = time.monotonic()
    with pytest.raises(MapError) as refusal:
        load_scenario(folder / 'bomb.yaml')
    assert time.monotonic() - t0 < 1.0 and len(str(refusal.value)) < 300


@pytest.mark.parametrize('meta', ['negate: .inf', 'start: [.inf, 0]', 'start: [9, 9]'])
def test_map_server_metadata_that_cannot_be_a_cell_or_a_flag_is_a_map_error(folder, meta):
    (folder / 'map.pgm').write_bytes(b'P2 2 2 255\n0 255 255 0\n')
    (folder / 'map.yaml').write_text(f'image: map.pgm\nresolution: 1.0\n{meta}\n')
    with pytest.raises(MapError):
        load_map(folder / 'map.yaml')


@pytest.mark.parametrize('body', [b'0 255 abc 0', b'0 255 1e400 0', b'0 255 ' + b'9' * 30 + b' 0'])
def test_a_plain_pgm_with_a_token_that_is_not_a_pixel_is_a_map_error(folder, body):
    (folder / 'map.pgm').write_bytes(b'P2 2 2 255\n' + body + b'\n')
    (folder / 'map.yaml').write_text('image: map.pgm\nresolution: 1.0\n')
    with pytest.raises(MapError):
        load_map(folder / 'map.yaml')
