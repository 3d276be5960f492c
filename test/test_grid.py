"""The grid model: text and map_server maps, OccupancyGrid data, coordinates and move rules."""
import math
from pathlib import Path

import numpy as np
import pytest

from aco_crawl.planning.grid import (DIRECTIONS, LETHAL_THRESHOLD, Grid, MapError, MoveRules,
                                     from_occupancy_values, load_map, parse_text_map, path_length, path_steps,
                                     to_occupancy_values, turn_deg)

BOARDS = Path(__file__).resolve().parents[1] / 'config' / 'boards'


# -- text maps ----------------------------------------------------------------------
def test_first_text_line_is_the_top_row():
    grid = parse_text_map('#..\n...\nS.G\n')
    assert (grid.width, grid.height) == (3, 3)
    assert grid.occupied[2, 0] and not grid.occupied[0, 0]     # '#' top-left is (0, 2)
    assert grid.start == (0, 0) and grid.goal == (2, 0)


def test_comments_blank_edges_and_trailing_space_are_ignored():
    grid = parse_text_map('\n; a comment\n\n.#.   \nS.G\n\n')
    assert (grid.width, grid.height) == (3, 2) and grid.obstacles() == [(1, 1)]


def test_to_text_round_trips_and_draws_the_path():
    text = '..#.\n.#..\nS..G\n'
    grid = parse_text_map(text)
    assert grid.to_text() == text
    assert grid.to_text([(0, 0), (1, 0), (2, 0), (3, 0)]) == '..#.\n.#..\nS**G\n'


@pytest.mark.parametrize('text, words', [
    ('', 'empty'), ('\n\n; only a comment\n', 'empty'),
    ('...\n..\n', 'rectangular'), ('..x\n...\n', "unknown cell character 'x'"),
    ('S.S\n...\n', "more than one 'S'"), ('G..\n..G\n', "more than one 'G'"),
    ('\t..\n...\n', 'unknown'),
])
def test_malformed_text_maps_raise_one_line_errors(text, words):
    with pytest.raises(MapError) as error:
        parse_text_map(text, 'm.txt')
    assert words in str(error.value) and '\n' not in str(error.value)


def test_load_map_reads_text_files_and_reports_missing_or_binary_ones(tmp_path):
    (tmp_path / 'm.txt').write_text('S.\n.G\n')
    assert load_map(tmp_path / 'm.txt').goal == (1, 0)
    with pytest.raises(MapError, match='not found'):
        load_map(tmp_path / 'none.txt')
    (tmp_path / 'b.txt').write_bytes(b'\xff\xfe\x00\x01')
    with pytest.raises(MapError):
        load_map(tmp_path / 'b.txt')


def test_the_shipped_boards_load_with_their_markers():
    board = load_map(BOARDS / 'board8.txt')
    assert (board.width, board.height) == (8, 8) and len(board.obstacles()) == 5
    assert board.start == (0, 0) and board.goal == (7, 7)
    for name in ('env1', 'env2', 'env3'):
        env = load_map(BOARDS / f'{name}.txt')
        assert (env.width, env.height) == (18, 18) and env.start == (0, 17) and env.goal == (17, 0)


# -- map_server YAML + PGM --------------------------------------------------------------
def _write_map(tmp_path, pixels, yaml_extra='', binary=True, maxval=255):
    height, width = len(pixels), len(pixels[0])
    if binary:
        if maxval > 255:
            body = b''.join(int(v).to_bytes(2, 'big') for row in pixels for v in row)
        else:
            body = bytes(v for row in pixels for v in row)
        data = f'P5\n# made by a test\n{width} {height}\n{maxval}\n'.encode() + body
    else:
        data = (f'P2\n{width} {height}\n{maxval}\n' + '\n'.join(' '.join(map(str, r)) for r in pixels)).encode()
    (tmp_path / 'm.pgm').write_bytes(data)
    (tmp_path / 'm.yaml').write_text('image: m.pgm\nresolution: 0.25\norigin: [1.0, -2.0, 0.0]\n'
                                     'occupied_thresh: 0.65\nfree_thresh: 0.196\n' + yaml_extra)
    return tmp_path / 'm.yaml'


PIXELS = [[254, 0, 254],       # top row: an obstacle in the middle
          [254, 254, 205],     # 205: unknown (p = 0.196..0.65)
          [254, 254, 254]]


@pytest.mark.parametrize('binary', [True, False])
def test_map_server_yaml_and_pgm_load_bottom_row_first(tmp_path, binary):
    grid = load_map(_write_map(tmp_path, PIXELS, 'negate: 0\n', binary=binary))
    assert (grid.width, grid.height) == (3, 3)
    assert grid.resolution == 0.25 and grid.origin == (1.0, -2.0, 0.0)
    assert grid.occupied[2, 1]                          # the top-row obstacle is y = 2
    assert grid.occupied[1, 2]                          # unknown counts as an obstacle by default
    assert grid.obstacles() == [(2, 1), (1, 2)]


def test_unknown_cells_can_be_free(tmp_path):
    grid = load_map(_write_map(tmp_path, PIXELS), unknown_is_obstacle=False)
    assert grid.obstacles() == [(1, 2)]


def test_negate_inverts_the_grey_levels(tmp_path):
    grid = load_map(_write_map(tmp_path, [[0, 254]], 'negate: 1\n'))
    assert grid.obstacles() == [(1, 0)]


def test_sixteen_bit_pgm(tmp_path):
    grid = load_map(_write_map(tmp_path, [[65535, 0]], maxval=65535))
    assert grid.obstacles() == [(1, 0)]


def test_yaml_start_and_goal_entries(tmp_path):
    grid = load_map(_write_map(tmp_path, PIXELS, 'start: [0, 0]\ngoal: [2, 0]\n'))
    assert grid.start == (0, 0) and grid.goal == (2, 0)


@pytest.mark.parametrize('yaml_text, words', [
    ('image: m.pgm\n', 'resolution'), ('resolution: 0.1\n', 'image'), ('image: [unclosed\n', 'YAML'),
    ('image: m.pgm\nresolution: abc\n', 'numbers'), ('image: m.pgm\nresolution: 0.1\norigin: [0, 0]\n', 'origin'),
    ('image: none.pgm\nresolution: 0.1\n', 'not found'), ('image: m.pgm\nresolution: -1\n', 'resolution'),
])
def test_bad_map_server_yaml_raises_one_line_errors(tmp_path, yaml_text, words):
    _write_map(tmp_path, PIXELS)
    (tmp_path / 'bad.yaml').write_text(yaml_text)
    with pytest.raises(MapError) as error:
        load_map(tmp_path / 'bad.yaml')
    assert words in str(error.value) and '\n' not in str(error.value)


def test_truncated_pgm_is_an_error(tmp_path):
    _write_map(tmp_path, PIXELS)
    data = (tmp_path / 'm.pgm').read_bytes()
    (tmp_path / 'm.pgm').write_bytes(data[:-2])
    with pytest.raises(MapError, match='pixels'):
        load_map(tmp_path / 'm.yaml')


# -- OccupancyGrid data and coordinates -------------------------------------------------
def test_occupancy_values_round_trip_row_major_from_the_origin():
    grid = parse_text_map('#..\n..#\n')
    values = to_occupancy_values(grid)
    assert values.tolist() == [0, 0, 100, 100, 0, 0]           # bottom row first
    back = from_occupancy_values(values, 3, 2)
    assert np.array_equal(back.occupied, grid.occupied)


def test_occupancy_threshold_and_unknown():
    assert LETHAL_THRESHOLD == 65                                # the nav2/map_server convention
    grid = from_occupancy_values([0, 64, 65, -1], 4, 1)          # the default threshold is LETHAL_THRESHOLD
    assert grid.obstacles() == [(2, 0), (3, 0)]
    lower = from_occupancy_values([0, 64, 65, -1], 4, 1, lethal_threshold=50)
    assert lower.obstacles() == [(1, 0), (2, 0), (3, 0)]
    assert from_occupancy_values([0, 64, 65, -1], 4, 1, unknown_is_obstacle=False).obstacles() == [(2, 0)]
    with pytest.raises(MapError):
        from_occupancy_values([0, 0, 0], 2, 2)


def test_cell_centres_and_world_points_agree():
    grid = Grid(np.zeros((3, 4), bool), resolution=0.5, origin=(1.0, 2.0, 0.0))
    assert grid.cell_center((0, 0)) == pytest.approx((1.25, 2.25))
    assert grid.cell_center((3, 2)) == pytest.approx((2.75, 3.25))
    assert grid.world_to_cell(1.01, 2.01) == (0, 0) and grid.world_to_cell(2.99, 3.49) == (3, 2)
    assert grid.world_to_cell(0.99, 2.5) is None and grid.world_to_cell(1.5, 3.5) is None


def test_rotated_origin():
    grid = Grid(np.zeros((2, 2), bool), resolution=1.0, origin=(0.0, 0.0, math.pi / 2))
    x, y = grid.cell_center((1, 0))                 # +x of the grid points along world +y
    assert (x, y) == pytest.approx((-0.5, 1.5))
    assert grid.world_to_cell(x, y) == (1, 0)


def test_toggling_copies_the_grid():
    grid = Grid(np.zeros((2, 2), bool))
    toggled = grid.toggled((1, 0))
    assert toggled.obstacles() == [(1, 0)] and grid.obstacles() == []
    assert toggled.toggled((1, 0)).obstacles() == []
    with pytest.raises(MapError):
        grid.toggled((2, 0))


def test_grid_keeps_its_own_read_only_copy():
    occ = np.zeros((2, 2), bool)
    grid = Grid(occ)
    occ[0, 0] = True
    assert not grid.occupied[0, 0]
    with pytest.raises(ValueError):
        grid.occupied[0, 0] = True


# -- move rules -----------------------------------------------------------------------
def test_directions_are_45_degree_steps_counter_clockwise_from_x():
    for k, (dx, dy) in enumerate(DIRECTIONS):
        assert math.degrees(math.atan2(dy, dx)) % 360 == pytest.approx(45 * k)


@pytest.mark.parametrize('corner_rule, one_side, both_sides', [('strict', False, False), ('seed', True, False)])
def test_corner_rule_for_a_diagonal_past_obstacles(corner_rule, one_side, both_sides):
    rules = MoveRules(corner_rule)
    one = Grid(np.zeros((2, 2), bool)).with_occupied([(1, 0)])
    both = one.with_occupied([(0, 1)])                 # thesis Fig. 4.3: obstacles on both sides
    assert rules.step_allowed(one, (0, 0), 1) is one_side
    assert rules.step_allowed(both, (0, 0), 1) is both_sides
    assert rules.step_allowed(Grid(np.zeros((2, 2), bool)), (0, 0), 1)


def test_steps_off_the_map_or_onto_obstacles_are_refused():
    grid = Grid(np.zeros((2, 2), bool)).with_occupied([(1, 1)])
    rules = MoveRules()
    assert not rules.step_allowed(grid, (0, 0), 4) and not rules.step_allowed(grid, (0, 1), 0)


def test_heading_limit_excludes_the_three_squares_behind():
    # thesis Fig. 4.2: facing +x, positions behind (directions 3, 4, 5) are out of reach
    rules = MoveRules(max_turn_deg=90.0)
    grid = Grid(np.zeros((3, 3), bool))
    assert rules.moves(grid, (1, 1), heading_deg=0.0) == [0, 1, 2, 6, 7]
    assert rules.moves(grid, (1, 1)) == list(range(8))
    assert MoveRules(max_turn_deg=45.0).moves(grid, (1, 1), heading_deg=90.0) == [1, 2, 3]
    assert turn_deg(350.0, 0) == pytest.approx(10.0) and turn_deg(0.0, 4) == 180.0


@pytest.mark.parametrize('kwargs', [{'corner_rule': 'loose'}, {'max_turn_deg': -1.0}, {'max_turn_deg': 181.0}])
def test_bad_move_rules_are_refused(kwargs):
    with pytest.raises(ValueError):
        MoveRules(**kwargs)


def test_path_problem_names_what_is_wrong():
    grid = Grid(np.zeros((3, 3), bool)).with_occupied([(1, 1)])
    rules = MoveRules()
    assert rules.path_problem(grid, [(0, 0), (1, 0), (2, 0), (2, 1)]) is None
    assert 'empty' in rules.path_problem(grid, [])
    assert 'twice' in rules.path_problem(grid, [(0, 0), (1, 0), (0, 0)])
    assert 'single move' in rules.path_problem(grid, [(0, 0), (2, 0)])
    assert 'obstacle' in rules.path_problem(grid, [(0, 0), (1, 1)])
    assert 'turns' in rules.path_problem(grid, [(2, 0), (2, 1), (2, 2), (1, 2)], start_heading_deg=270.0)
    assert 'not a free cell' in rules.path_problem(grid, [(1, 1)])


def test_path_steps_and_length():
    path = [(0, 0), (1, 1), (2, 1)]
    assert path_steps(path) == 2 and path_length(path) == pytest.approx(1 + math.sqrt(2))
    assert path_steps([(0, 0)]) == 0 and path_length([(0, 0)]) == 0.0
