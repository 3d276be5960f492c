"""Hypothesis strategies of arbitrary outside input and the properties every interface keeps on it (issue 10).

Shared by test/test_fuzz.py (a few hundred cases per interface) and bench/bench_fuzz.py
(10,000): each ``check_*`` function runs one interface on one drawn case and asserts its
property (the result, or the documented refusal, never another exception); it returns
what the case ended as ('Grid', 'MapError', a Nav2 code...), which the bench counts.

    * text maps and map files of any bytes: a Grid or MapError;
    * map_server YAML beside a PGM or PNG: a Grid or MapError;
    * scenarios of any YAML data: a Scenario or MapError, and a checked one applies;
    * nav_msgs/srv/GetPlan requests: the pure checks, and aco_planner's ``_plan`` on a
      stub node (no ROS): a legal path or one ``planning failed: <CODE>`` line;
    * /joint_commands: refused with its kind, or applied within the joint limits.

Needs hypothesis (requirements.txt's test dependencies); no node imports it.
"""
import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import yaml
from hypothesis import strategies as st

from aco_crawl.locomotion import icub
from aco_crawl.locomotion.joint_commands import KINDS, command_problem
from aco_crawl.paths import board_path
from aco_crawl.planning.endpoints import (GOAL_OCCUPIED, GOAL_OUTSIDE_MAP, START_OCCUPIED, START_OUTSIDE_MAP,
                                          check_request, nonfinite_pose)
from aco_crawl.planning.grid import Grid, MapError, MoveRules, load_map, parse_text_map
from aco_crawl.planning.scenario import Scenario, load_scenario, parse_scenario

#: Longest time one generated case may take (a hang is a case over it).
CASE_BOUND_S = 2.0
CODES = {None, START_OUTSIDE_MAP, GOAL_OUTSIDE_MAP, START_OCCUPIED, GOAL_OCCUPIED}

# --- what arbitrary input is made of ----------------------------------------------------
WEIRD_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300, 1.7e308, -1.7e308, 5e-324, 1e-300)
WEIRD_INTS = (0, -1, 2**31, 2**63, 2**64 + 1, 10**400, -10**400)
#: Any float: the whole range with NaN and the infinities, the special values often.
any_float = st.floats() | st.sampled_from(WEIRD_FLOATS)
#: Any scalar YAML can load.
scalar = (st.none() | st.booleans() | st.integers() | st.sampled_from(WEIRD_INTS) | any_float
          | st.text(max_size=12))
#: Any YAML document's data: scalars, lists and mappings (keys of mixed types, as YAML allows), nested.
yamlish = st.recursive(scalar, lambda inner: st.lists(inner, max_size=4)
                       | st.dictionaries(st.text(max_size=8) | st.integers() | st.booleans() | st.none(), inner,
                                         max_size=4), max_leaves=12)
number = st.integers(-3, 30) | st.floats(-3, 30) | any_float | scalar


def mostly(good, bad, odds: int = 3):
    """Draw from ``good`` ``odds`` times in ``odds + 1``, else from ``bad``: most cases get past the first check."""
    return st.integers(0, odds).flatmap(lambda i: bad if i == odds else good)


def _cells(width: int = 12):
    cell = st.lists(st.integers(-1, width), min_size=2, max_size=2)
    odd = st.lists(cell | st.lists(st.integers(-2, width), max_size=3) | yamlish, max_size=4) | yamlish
    return mostly(st.lists(st.lists(st.integers(0, 7), min_size=2, max_size=2), max_size=4), odd)


@st.composite
def alias_bombs(draw, placements) -> str:
    """YAML text of a few hundred bytes whose aliases nest into up to 9**7 items (a "billion laughs").

    The anchors are defined inside a ``description`` list (a key both loaders allow);
    the nested value is put where one of ``placements`` says (``TOP`` stands for it).
    """
    fan, levels = draw(st.integers(2, 9)), draw(st.integers(1, 7))
    anchors = [f"&l0 [{', '.join(['x'] * fan)}]"]
    anchors += [f"&l{k} [{', '.join([f'*l{k - 1}'] * fan)}]" for k in range(1, levels + 1)]
    body = draw(st.sampled_from(placements)).replace('TOP', f'*l{levels}')
    return f"description: [{', '.join(anchors)}]\n{body}\n"


SCENARIO_BOMBS = ('events: TOP', 'events: [TOP]', 'events: [{time: TOP}]', 'events: [{time: 1, add: TOP}]',
                  'events: [{time: 1, toggle: [TOP]}]', 'map: TOP\nevents: []', 'events: [{time: 1, TOP: 1}]')
MAP_BOMBS = tuple(f'image: map.pgm\nresolution: 1.0\n{key}: TOP' for key in
                  ('origin', 'negate', 'start', 'goal', 'occupied_thresh', 'free_thresh')) + (
    'image: TOP\nresolution: 1.0', 'image: map.pgm\nresolution: TOP', 'image: [TOP]\nresolution: 1.0')


# --- 1. text maps -----------------------------------------------------------------------
@st.composite
def text_maps(draw) -> str:
    """Draw a text map: mostly a board of . and # with an S and a G, then maybe damaged; else any text."""
    if draw(st.integers(0, 5)) == 5:
        return draw(st.text(max_size=300))
    width, height = draw(st.integers(1, 12)), draw(st.integers(1, 12))
    rows = [list(draw(st.text(alphabet='...#', min_size=width, max_size=width))) for _ in range(height)]
    for mark in 'SG':
        if draw(st.integers(0, 3)) < 3:
            rows[draw(st.integers(0, height - 1))][draw(st.integers(0, width - 1))] = mark
    rows = [''.join(row) for row in rows]
    for _ in range(draw(st.integers(0, 2))):       # damage: none, once or twice
        i = draw(st.integers(0, len(rows)))
        damage = draw(st.sampled_from(['comment', 'blank', 'trailing', 'odd row', 'odd char', 'marker']))
        if damage == 'comment':
            rows.insert(i, draw(st.sampled_from(['; a comment', ';', '  ; indented'])))
        elif damage == 'blank':
            rows.insert(i, draw(st.sampled_from(['', '   ', '\t'])))
        elif damage == 'trailing':
            rows[i % len(rows)] += draw(st.sampled_from([' ', '\t', '  ']))
        elif damage == 'odd row':
            rows.insert(i, draw(st.text(alphabet='.#SGx ;\t', max_size=14)))
        else:
            row = rows[i % len(rows)]
            j = draw(st.integers(0, len(row)))
            rows[i % len(rows)] = row[:j] + draw(st.sampled_from('SG') if damage == 'marker' else st.characters()) \
                + row[j + 1:]
    end = draw(st.sampled_from(['\n', '\r\n', '', '\n\n']))
    return draw(st.sampled_from(['\n', '\n', '\r\n'])).join(rows) + end


def _same_grid(a: Grid, b: Grid) -> bool:
    return (np.array_equal(a.occupied, b.occupied) and a.start == b.start and a.goal == b.goal
            and a.resolution == b.resolution and a.origin == b.origin)


def check_grid(grid: Grid) -> None:
    """Check a loaded Grid is well formed: a non-empty mask, a positive finite cell size, markers on the map."""
    assert grid.occupied.ndim == 2 and grid.occupied.size > 0
    assert math.isfinite(grid.resolution) and grid.resolution > 0
    assert len(grid.origin) == 3 and all(math.isfinite(v) for v in grid.origin)
    for cell in (grid.start, grid.goal):
        assert cell is None or grid.in_bounds(cell), f'marker {cell} outside the {grid.width}x{grid.height} map'


def check_text_map(text: str) -> str:
    """parse_text_map: a well-formed Grid that its own text parses back to, or MapError with one line."""
    try:
        grid = parse_text_map(text)
    except MapError as error:
        assert '\n' not in str(error)
        return 'MapError'
    check_grid(grid)
    for cell in (grid.start, grid.goal):
        assert cell is None or grid.is_free(cell)
    assert _same_grid(parse_text_map(grid.to_text()), grid)
    return 'Grid'


def check_map_file(data: bytes, suffix: str, folder: Path) -> str:
    """load_map on a file of arbitrary bytes: a Grid or MapError."""
    path = folder / f'map{suffix}'
    path.write_bytes(data)
    try:
        check_grid(load_map(path))
    except MapError as error:
        assert '\n' not in str(error)
        return 'MapError'
    return 'Grid'


# --- 2. map_server YAML + image ---------------------------------------------------------
@st.composite
def pgm_images(draw) -> bytes:
    """Draw a PGM image: a header of mostly plausible tokens and a body of about the right size; or any bytes."""
    if draw(st.integers(0, 9)) == 9:
        return draw(st.binary(max_size=200))
    damaged = draw(st.integers(0, 2)) == 2
    magic = draw(st.sampled_from([b'P6', b'P', b'', b'P5x']) if damaged and draw(st.booleans())
                 else st.sampled_from([b'P5', b'P2']))
    width, height = (draw(st.integers(-2, 12) if damaged else st.integers(1, 12)) for _ in range(2))
    maxval = draw(mostly(st.sampled_from([255, 255, 1, 65535]),
                         st.sampled_from([0, 256, 65536, -1]) | st.integers(-5, 70000)))
    sep = mostly(st.sampled_from([b' ', b'\n']), st.sampled_from([b'\t', b'\n# a comment\n', b'#', b'\r\n']))
    tokens = [magic, str(width).encode(), str(height).encode(), str(maxval).encode()]
    if damaged and draw(st.integers(0, 3)) == 3:
        tokens[draw(st.integers(0, 3))] = draw(st.binary(max_size=4))
    header = b''.join(t + draw(sep) for t in tokens)
    if damaged and draw(st.integers(0, 3)) == 3:
        header = header[:draw(st.integers(0, len(header)))]
    pixels = max(width, 0) * max(height, 0)
    slack = 2 if damaged else 0
    if magic == b'P2':
        level = st.integers(0, maxval) if maxval > 0 else st.just(0)
        values = draw(st.lists(st.integers(-5, 70000) if damaged else level, min_size=max(pixels - slack, 0),
                               max_size=pixels + slack))
        body = b' '.join(str(v).encode() for v in values)
        if damaged and draw(st.integers(0, 3)) == 3:
            body += b' ' + draw(st.sampled_from([b'abc', b'1e400', b'9' * 30, b'-', b'0x10', b'\xff']))
    else:
        size = pixels * (2 if maxval > 255 else 1)
        body = draw(st.binary(min_size=max(size - slack, 0), max_size=size + slack))
    return header + body


cell_entry = mostly(st.lists(st.integers(0, 1), min_size=2, max_size=2),
                    st.lists(st.integers(-2, 12), min_size=2, max_size=2) | _cells())
map_metadata = st.fixed_dictionaries(
    {'image': mostly(st.just('map.pgm'), st.sampled_from(['map.png', 'missing.pgm', '', '.', 'x' * 300]) | scalar),
     'resolution': mostly(st.sampled_from([0.05, 1.0]) | st.floats(1e-3, 10), number)},
    optional={'origin': mostly(st.lists(st.floats(-10, 10), min_size=3, max_size=3),
                               st.lists(number, max_size=4) | yamlish),
              'negate': mostly(st.sampled_from([0, 1]), scalar),
              'occupied_thresh': mostly(st.floats(0.5, 1), number), 'free_thresh': mostly(st.floats(0, 0.5), number),
              'mode': st.sampled_from(['trinary', 'scale']), 'start': cell_entry, 'goal': cell_entry})


@st.composite
def map_server_files(draw):
    """(YAML text, image bytes): mostly metadata YAML dumps, sometimes any data or any text."""
    pick = draw(st.integers(0, 9))
    if pick == 9:
        text = draw(st.text(max_size=200))
    elif pick == 7:
        text = draw(alias_bombs(MAP_BOMBS))
    elif pick == 8:
        text = yaml.safe_dump(draw(yamlish))
    else:
        text = yaml.safe_dump(draw(map_metadata))
    return text, draw(pgm_images())


def check_map_server(text: str, image: bytes, folder: Path) -> str:
    """load_map on a map_server YAML (any text) beside an image (any bytes, map.pgm and map.png): Grid or MapError."""
    (folder / 'map.yaml').write_text(text)
    (folder / 'map.pgm').write_bytes(image)
    (folder / 'map.png').write_bytes(image)
    try:
        check_grid(load_map(folder / 'map.yaml'))
    except MapError as error:
        assert '\n' not in str(error)
        return 'MapError'
    return 'Grid'


# --- 3. scenarios -----------------------------------------------------------------------
event = mostly(st.fixed_dictionaries({'time': st.integers(0, 30) | st.floats(0, 30)},
                                     optional={'add': _cells(), 'remove': _cells(), 'toggle': _cells()}),
               st.fixed_dictionaries({'time': number}, optional={'add': _cells(), 'remove': _cells(),
                                                                 'toggle': _cells(), 'at': scalar}) | yamlish)
scenario_data = mostly(
    st.fixed_dictionaries({'events': st.lists(event, max_size=5)},
                          optional={'map': st.sampled_from(['board8']), 'description': st.text(max_size=20)}),
    st.fixed_dictionaries({'events': st.lists(event, max_size=5) | yamlish},
                          optional={'map': scalar, 'description': scalar, 'extra': scalar}) | yamlish)
BOARD = load_map(board_path('board8'))          # 8x8, 1 m cells


def check_scenario(data) -> str:
    """parse_scenario: a Scenario of ordered events at finite times >= 0, or MapError; checked ones apply."""
    try:
        scenario = parse_scenario(data)
    except MapError as error:
        assert '\n' not in str(error)
        return 'MapError'
    assert isinstance(scenario, Scenario)
    times = [e.time_s for e in scenario.events]
    assert times == sorted(times) and all(math.isfinite(t) and t >= 0 for t in times)
    for e in scenario.events:
        assert all(isinstance(v, int) for cell in e.cells() for v in cell)
    try:
        scenario.check(BOARD)
    except MapError:
        return 'Scenario (not for board8)'
    grid = BOARD
    for e in scenario.events:
        grid = e.apply(grid)
    return 'Scenario'


def check_scenario_file(text: str, folder: Path) -> str:
    path = folder / 'scenario.yaml'
    path.write_text(text)
    try:
        load_scenario(path)
    except MapError as error:
        assert '\n' not in str(error)
        return 'MapError'
    return 'Scenario'


# --- 4. GetPlan requests ------------------------------------------------------------------
#: Maps the requests are checked on: the board, the board with small cells turned and moved, one cell, all walls.
PLAN_GRIDS = (BOARD, replace(BOARD, resolution=0.05, origin=(-3.0, 2.0, 0.7)),
              Grid(np.zeros((1, 1), bool)), Grid(np.ones((3, 3), bool), frame_id='world'))
frames = mostly(st.sampled_from(['map', 'map', 'map', 'world', '']),
                st.sampled_from(['odom', 'Map', 'map ', '/map']) | st.text(max_size=10), odds=5)
tolerances = mostly(st.sampled_from([0.0, 0.0, 0.5, 1.0]) | st.floats(0, 3),
                    st.sampled_from([1e9, math.inf, math.nan, -1.0, 1e300]) | any_float)


@st.composite
def points(draw, grid: Grid):
    """Draw a map-frame point: mostly on the map (any cell, any place in it), else any pair of floats."""
    if draw(st.integers(0, 3)) == 3:
        return draw(any_float | st.floats(-2, 10)), draw(any_float | st.floats(-2, 10))
    lx = draw(mostly(st.floats(0, 1), st.floats(-0.2, 1.2))) * grid.width * grid.resolution
    ly = draw(mostly(st.floats(0, 1), st.floats(-0.2, 1.2))) * grid.height * grid.resolution
    ox, oy, yaw = grid.origin
    return ox + math.cos(yaw) * lx - math.sin(yaw) * ly, oy + math.sin(yaw) * lx + math.cos(yaw) * ly


@st.composite
def plan_requests(draw):
    """(grid, start, goal, tolerance, start frame, goal frame, start quaternion)."""
    grid = draw(st.sampled_from(PLAN_GRIDS))
    quaternion = draw(mostly(st.tuples(*[st.floats(-1, 1)] * 4) | st.just((0.0, 0.0, 0.0, 0.0)),
                             st.tuples(*[any_float | st.floats(-1, 1)] * 4)))
    frame = mostly(st.sampled_from([grid.frame_id, grid.frame_id, '']), frames)
    return (grid, draw(points(grid)), draw(points(grid)), draw(tolerances), draw(frame), draw(frame), quaternion)


def check_plan_request(grid: Grid, start, goal, tolerance: float, start_frame: str, goal_frame: str) -> str:
    """check_request: both free cells (the goal within the tolerance), or a Nav2 code with a short message."""
    ends = check_request(grid, start, goal, tolerance, start_frame, goal_frame)
    assert ends.code in CODES
    if ends.code is not None:
        assert '\n' not in ends.message and len(ends.message) < 200, ends.message
        return ends.code
    assert start_frame in ('', grid.frame_id) and goal_frame in ('', grid.frame_id)
    assert grid.is_free(ends.start) and grid.is_free(ends.goal)
    assert ends.start == grid.cell_at(*start)
    if ends.goal != grid.cell_at(*goal):
        assert math.dist(grid.cell_center(ends.goal), goal) <= tolerance
        return 'cells (goal moved within the tolerance)'
    return 'cells'


def check_pose(name: str, position, orientation) -> str:
    refusal = nonfinite_pose(name, position, orientation)
    finite = all(math.isfinite(v) for v in (*position, *orientation))
    assert (refusal is None) == finite
    if refusal is not None:
        assert refusal.code == f'{name.upper()}_OUTSIDE_MAP' and len(refusal.message) < 100
        return refusal.code
    return 'finite'


class _Log:
    """A stand-in for the node's logger: keeps what it was told."""

    def __init__(self):
        self.lines = []

    def error(self, text):
        self.lines.append(('error', text))

    def info(self, text):
        self.lines.append(('info', text))

    warning = info


class PlannerStub:
    """What AcoPlanner._plan uses of its node, without ROS: the map and its stamp, ACO settings, a clock, a log.

    Any other attribute is the node's own method bound to the stub, and any ``*_pub``
    a publisher that drops its messages, so the stub follows the node as it grows.
    """

    def __init__(self, grid: Grid):
        from rclpy.clock import Clock

        from aco_crawl.planning.aco import AcoParams, SpinCost
        self.grid, self.rules, self.use_start_heading, self.seed = grid, MoveRules(), True, 0
        self.map_stamp = 0.0
        self.params = AcoParams(ants=8, generations=4, time_limit_s=1.0)
        self.spin = SpinCost()
        self.log = _Log()
        self._clock = Clock()

    def get_clock(self):
        return self._clock

    def get_logger(self):
        return self.log

    def __getattr__(self, name):
        if name.endswith('_pub'):
            return SimpleNamespace(publish=lambda msg: None)
        from aco_crawl.nodes.aco_planner import AcoPlanner
        return getattr(AcoPlanner, name).__get__(self)


def plan_request_msg(start, goal, tolerance, start_frame, goal_frame, quaternion, z=0.0):
    from nav_msgs.srv import GetPlan
    request = GetPlan.Request()
    request.start.header.frame_id, request.goal.header.frame_id = start_frame, goal_frame
    request.start.pose.position.x, request.start.pose.position.y = start
    request.goal.pose.position.x, request.goal.pose.position.y = goal
    request.start.pose.position.z = request.goal.pose.position.z = z
    q = request.start.pose.orientation
    q.x, q.y, q.z, q.w = quaternion
    request.tolerance = tolerance
    return request


def check_node_plan(grid: Grid, start, goal, tolerance, start_frame, goal_frame, quaternion) -> str:
    """AcoPlanner._plan (what the /plan service runs) on a stub node: no exception; a legal path or one refusal."""
    from nav_msgs.srv import GetPlan

    from aco_crawl.nodes.aco_planner import AcoPlanner
    node = PlannerStub(grid)
    log = node.log
    response = AcoPlanner._plan(node, plan_request_msg(start, goal, tolerance, start_frame, goal_frame, quaternion),
                                GetPlan.Response())
    errors = [text for level, text in log.lines if level == 'error']
    if response.plan.poses:
        assert not errors
        cells = [grid.cell_at(p.pose.position.x, p.pose.position.y) for p in response.plan.poses]
        assert MoveRules().path_problem(grid, cells) is None
        return 'path'
    assert len(errors) == 1 and errors[0].startswith('planning failed: '), log.lines
    code = errors[0].split()[2].rstrip(':')
    assert code in CODES - {None} | {'NO_VALID_PATH', 'TIMEOUT'}, errors[0]
    return code


def check_quaternion(quaternion) -> str:
    from geometry_msgs.msg import Quaternion

    from aco_crawl.msgs.conversions import quaternion_to_yaw
    yaw = quaternion_to_yaw(Quaternion(x=quaternion[0], y=quaternion[1], z=quaternion[2], w=quaternion[3]))
    assert yaw is None or (math.isfinite(yaw) and -math.pi <= yaw <= math.pi)
    return 'no heading' if yaw is None else 'yaw'


# --- 5. joint commands -------------------------------------------------------------------
JOINTS = list(icub.JOINTS)


@st.composite
def joint_commands(draw):
    """(names, positions) of a JointState: known and unknown names, duplicates, any floats, lengths that differ."""
    if draw(st.integers(0, 2)) < 2:      # a well-formed command: known names, finite positions (beyond the limits)
        names = draw(st.lists(st.sampled_from(JOINTS), max_size=len(JOINTS) + 3) | st.just(JOINTS))
        return names, draw(st.lists(st.floats(-1e6, 1e6) | st.floats(-3.5, 3.5), min_size=len(names),
                                    max_size=len(names)))
    names = draw(st.lists(st.sampled_from(JOINTS) | st.text(max_size=12), max_size=len(JOINTS) + 3)
                 | st.just(JOINTS))
    values = any_float | st.floats(-3.5, 3.5)
    size = len(names) if draw(st.integers(0, 5)) < 5 else draw(st.integers(0, len(names) + 3))
    return names, draw(st.lists(values, min_size=size, max_size=size))


def check_joint_command(names, positions, world=None) -> str:
    """command_problem refuses with its kind, or the command is one World.set_targets applies to finite targets."""
    problem = command_problem(names, positions)
    if problem is not None:
        kind, reason = problem
        assert kind in KINDS and '\n' not in reason and len(reason) < 400
        return f'refused ({kind})'
    assert len(names) == len(positions) and set(names) <= set(JOINTS)
    assert all(math.isfinite(q) for q in positions)
    if world is not None:
        world.set_targets(positions, names)
        limits = world.limits
        assert np.all(np.isfinite(world.targets))
        assert np.all(world.targets >= limits[:, 0]) and np.all(world.targets <= limits[:, 1])
    return 'applied'
