"""The crossing's rules without processes or DDS: the board and its ends, the judge of /odom, the monitor."""
import json
import math

import pytest

from aco_crawl import cli
from aco_crawl.crossing import (CROSSING_CELL_M, DEFAULT_MAX_RESTARTS, EXIT_STATUS, MAX_TRUNK_HEIGHT_M,
                                MAX_TRUNK_SPEED_M_S, OFF_BOARD_MARGIN_M, SUCCESS, BoardError, CrossingMonitor,
                                Outcome, Summary, judge_odom, resolve_crossing, restart_policy_of)
from aco_crawl.locomotion.steering import State
from aco_crawl.paths import board_path
from aco_crawl.planning.grid import load_map

GRID = load_map(board_path('corner4x3'))
#: An /odom of the crawling iCub on the board: trunk 0.3 m high, level, crawling 0.1 m/s.
CRAWLING = {'x': 0.5, 'y': 1.5, 'z': 0.3, 'qx': 0.0, 'qy': 0.0, 'qz': 0.0, 'qw': 1.0,
            'vx': 0.1, 'vy': 0.0, 'vz': 0.0, 'wx': 0.0, 'wy': 0.0, 'wz': 0.1}


def odom(**changes) -> dict:
    return {**CRAWLING, **changes}


# --- the board and its ends ---------------------------------------------------------------------
def test_a_board_name_gives_its_s_and_g_at_the_crossing_cell_size():
    crossing = resolve_crossing('board8')
    assert (crossing.start_cell, crossing.goal_cell) == ((0, 0), (7, 7))
    assert crossing.grid.resolution == CROSSING_CELL_M and crossing.grid.frame_id == 'map'
    assert crossing.start_xy == (0.6, 0.6) and crossing.text_board


def test_given_cells_replace_s_and_g():
    crossing = resolve_crossing('board8', start=(7, 1), goal=(7, 7), cell=1.5)
    assert (crossing.start_cell, crossing.goal_cell) == ((7, 1), (7, 7))
    assert crossing.goal_xy == (7.5 * 1.5, 7.5 * 1.5)


@pytest.mark.parametrize('cell', [0.05, 1.0, CROSSING_CELL_M - 0.01, 1000.0, math.nan, True, '1.2'])
def test_a_cell_size_the_robot_does_not_fit_or_that_is_no_number_is_refused_in_one_line(cell):
    with pytest.raises(BoardError) as error:
        resolve_crossing('board8', cell=cell)
    assert '\n' not in str(error.value)
    assert 'crossing needs cells of 1.2 to 100 m' in str(error.value) or 'a number of metres' in str(error.value)


@pytest.mark.parametrize('start, goal, message', [
    ((1, 2), None, 'the start cell [1, 2] is an obstacle'),
    ((8, 0), None, 'the start [8, 0] is outside the 8x8 map'),
    (None, (-1, 3), 'the goal [-1, 3] is outside the 8x8 map'),
    ((0, 0), (0, 0), 'start and goal are the same cell [0, 0]'),
])
def test_bad_ends_are_refused_with_the_reason(start, goal, message):
    with pytest.raises(BoardError, match=message.replace('[', r'\[').replace(']', r'\]')):
        resolve_crossing('board8', start=start, goal=goal)


def test_a_missing_board_is_named(tmp_path):
    with pytest.raises(BoardError, match="map 'no_such_board' not found"):
        resolve_crossing('no_such_board')
    plain = tmp_path / 'plain.txt'
    plain.write_text('...\n...\n')
    with pytest.raises(BoardError, match='plain.txt has no S: give a start cell'):
        resolve_crossing(str(plain))


def test_a_map_server_board_with_cells_too_small_for_the_robot_is_refused(tmp_path):
    (tmp_path / 'small.pgm').write_bytes(b'P5\n2 2\n255\n' + bytes([254] * 4))
    (tmp_path / 'small.yaml').write_text('image: small.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n'
                                         'occupied_thresh: 0.65\nfree_thresh: 0.196\nnegate: 0\n')
    with pytest.raises(BoardError, match='small.yaml: a crossing needs cells of 1.2'):
        resolve_crossing(str(tmp_path / 'small.yaml'), start=(0, 0), goal=(1, 1))


def test_every_outcome_has_its_own_exit_status_and_only_reached_is_a_success():
    assert set(EXIT_STATUS) == set(Outcome) and EXIT_STATUS[Outcome.REACHED] == 0
    assert len(set(EXIT_STATUS.values())) == len(Outcome) and 2 not in EXIT_STATUS.values()   # 2: bad input
    assert SUCCESS == {Outcome.REACHED}


def test_a_restart_policy_names_only_nodes_that_can_be_restarted():
    assert restart_policy_of(['aco_planner']) == {'aco_planner': DEFAULT_MAX_RESTARTS}
    assert restart_policy_of({'aco_planner': 1}) == {'aco_planner': 1}
    with pytest.raises(ValueError, match="cannot restart 'simulator': only aco_planner"):
        restart_policy_of(['simulator'])
    with pytest.raises(ValueError, match='whole number'):
        restart_policy_of({'aco_planner': -1})


def test_demo_offers_restarts_only_for_the_nodes_a_crossing_restarts(capsys):
    with pytest.raises(SystemExit) as stop:                            # argparse's own exit
        cli.main(['demo', '--restart', 'simulator'])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "invalid choice: 'simulator'" in err[-1] and 'Traceback' not in '\n'.join(err)


# --- the explosion rule ----------------------------------------------------------------------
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


# --- the monitor ----------------------------------------------------------------------------------
def monitor(**kwargs) -> CrossingMonitor:
    return CrossingMonitor(GRID, **kwargs)


def test_a_crossing_goes_on_until_steering_reaches_the_goal():
    m = monitor()
    m.on_odom(CRAWLING, 0.0)
    m.on_state('PLANNING')
    m.on_state('FOLLOWING')
    assert m.decide(now=0.0) is None
    m.on_state('REACHED')
    assert m.decide(now=0.0) == (Outcome.REACHED, None)
    assert m.reached and m.state is State.REACHED and m.cell == (0, 1)


def test_the_goal_reached_after_a_collision_is_collided_and_stop_on_collision_ends_at_the_first():
    m = monitor()
    m.on_collisions(2)
    m.on_collisions(1)                         # a count never goes down
    m.on_state('REACHED')
    assert m.decide(0.0)[0] is Outcome.COLLIDED and m.collisions == 2
    stopping = monitor(stop_on_collision=True)
    stopping.on_state('FOLLOWING')
    stopping.on_collisions(1)
    assert stopping.decide(0.0)[0] is Outcome.COLLIDED


def test_trapped_ends_the_crossing_after_trapped_s_simulated_s_not_at_once():
    m = monitor(trapped_s=5.0)
    m.on_odom(CRAWLING, 10.0)
    m.on_state('TRAPPED')
    m.on_odom(CRAWLING, 14.9)
    assert m.decide(0.0) is None
    m.on_odom(CRAWLING, 15.0)
    outcome, reason = m.decide(0.0)
    assert outcome is Outcome.TRAPPED and '5 simulated s' in reason


def test_trapped_waits_the_grace_after_a_restart():
    m = monitor(trapped_s=1.0, trapped_grace_s=20.0)
    m.restarted(now=100.0)
    m.on_state('TRAPPED')
    m.on_odom(CRAWLING, 2.0)
    assert m.decide(now=119.0) is None
    assert m.decide(now=120.0)[0] is Outcome.TRAPPED


def test_a_fallen_robot_ends_fell_never_as_a_success():
    m = monitor()
    m.on_odom(CRAWLING, 1.0)
    m.on_state('FOLLOWING')
    m.on_odom(odom(z=0.08), 3.0)               # collapsed on the floor
    m.on_state('REACHED')                      # whatever steering says after
    assert m.decide(0.0)[0] is Outcome.FELL and m.fell_at == 3.0


def test_a_nan_odom_ends_exploded_and_keeps_the_last_sound_cell_and_way():
    m = monitor()
    m.on_odom(odom(x=0.5), 1.0)
    m.on_odom(odom(x=1.5), 2.0)
    m.on_odom(odom(x=math.nan), 2.5)
    assert m.decide(0.0) == (Outcome.EXPLODED, 'the simulation diverged: /odom x not finite')
    assert m.trunk == (1.5, 1.5) and m.sim_s == 2.5 and m.way.length == pytest.approx(1.0)


def test_a_state_that_is_no_steering_state_is_counted_and_ignored():
    m = monitor()
    m.on_state('FOLLOWING')
    m.on_state('DANCING')
    assert m.state is State.FOLLOWING and m.ignored_states == 1


def test_replans_count_the_stops_to_replan():
    m = monitor()
    for state in ('PLANNING', 'FOLLOWING', 'REPLANNING', 'FOLLOWING', 'REPLANNING', 'TURNING'):
        m.on_state(state)
    assert m.replans == 2
    m.on_plan(9)
    m.on_plan(7)
    assert m.plans == [9, 7]


def test_progress_holds_the_state_as_the_enum_and_the_cell():
    m = monitor()
    assert m.progress(0.0).state is None and m.progress(0.0).cell is None
    m.on_odom(CRAWLING, 4.0)
    m.on_state('TURNING')
    p = m.progress(wall_s=2.0)
    assert (p.sim_s, p.cell, p.state, p.wall_s) == (4.0, (0, 1), State.TURNING, 2.0)


def test_a_summary_is_plain_json_with_its_optional_fields_only_when_set():
    summary = Summary(outcome=Outcome.REACHED, reached_goal=True, collisions=0, replans=1, sim_s=30.0, wall_s=9.5,
                      startup_s=None, planned_cells=4, plans=2, trajectory_length_m=3.2, bag=None,
                      states=[State.PLANNING, State.REACHED], board='b.txt', start_cell=[0, 1])
    values = summary.to_dict()
    assert json.loads(json.dumps(values)) == values
    assert values['outcome'] == 'REACHED' and values['states'] == ['PLANNING', 'REACHED']
    assert values['startup_s'] is None and values['bag'] is None          # always there
    assert 'reason' not in values and 'dead_node' not in values and values['board'] == 'b.txt'
    assert summary.success
