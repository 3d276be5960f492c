"""The grid model every part shares: cells, map IO (text, map_server YAML+PGM, OccupancyGrid) and move rules.

Conventions (every module, node and file of the package follows them):

* A cell is ``(x, y)``: x is the column, y the row counted from the bottom, as in
  nav_msgs/OccupancyGrid (row-major from the origin, the lower-left corner).
  ``Grid.occupied[y, x]`` is True on an obstacle.
* Text maps: the first line is the top row; ``.`` free, ``#`` obstacle, ``S`` start
  and ``G`` goal (both free). Blank lines at either end and trailing white space are
  ignored; ``;`` starts a comment line.
* Moves are 8-connected. Direction ``k`` (0..7) points at ``45·k`` degrees,
  counter-clockwise from +x. A diagonal move passes two orthogonal neighbours;
  corner rule ``strict`` refuses it when either is an obstacle (the robot's body
  would clip the corner), ``seed`` only when both are (thesis Fig. 4.3).
* Heading limit (thesis Fig. 4.2): a move may turn at most ``max_turn_deg`` from the
  previous move's direction (or from the start heading). 90 degrees excludes the
  three squares behind the robot, positions 1, 7 and 8 of the figure.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, List, Optional, Sequence, Tuple

import numpy as np

Cell = Tuple[int, int]

# Direction k -> (dx, dy), counter-clockwise from +x in 45 degree steps.
DIRECTIONS: Tuple[Cell, ...] = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
DIRECTION_INDEX = {d: k for k, d in enumerate(DIRECTIONS)}
CORNER_RULES = ('strict', 'seed')
DEFAULT_MAX_TURN_DEG = 90.0   # thesis Fig. 4.2: all but the 3 squares behind
OCCUPIED, FREE = 100, 0      # OccupancyGrid values this package writes
# OccupancyGrid value from which a cell is an obstacle (0..100; -1 is unknown): the
# nav2/map_server convention, map_server's default occupied_thresh 0.65 times 100.
LETHAL_THRESHOLD = 65
TEXT_FREE, TEXT_OBSTACLE, TEXT_START, TEXT_GOAL = '.', '#', 'S', 'G'
#: Cell index of a point so far away that its index overflows a float (1e308 m at 0.05 m cells):
#: outside any map.
FAR_CELL = 2 ** 62


class MapError(ValueError):
    """A map that cannot be read or is not well formed; the message is one line (line breaks in it escaped)."""

    def __init__(self, message: str = ''):
        super().__init__(str(message).replace('\r', '\\r').replace('\n', '\\n'))


@dataclass(frozen=True)
class Grid:
    """An occupancy grid: obstacle mask, cell size and placement, optional start and goal."""

    occupied: np.ndarray                  # bool [height, width], occupied[y, x]
    resolution: float = 1.0               # cell size in metres
    origin: Tuple[float, float, float] = (0.0, 0.0, 0.0)   # lower-left corner (x, y, yaw)
    start: Optional[Cell] = None
    goal: Optional[Cell] = None
    frame_id: str = field(default='map', compare=False)

    def __post_init__(self):
        occ = np.array(self.occupied, dtype=bool, order='C')   # own copy: the caller's array stays writable
        if occ.ndim != 2 or occ.size == 0:
            raise MapError('a grid needs at least one row and one column')
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise MapError(f'resolution must be a positive number, not {self.resolution}')
        occ.setflags(write=False)
        object.__setattr__(self, 'occupied', occ)

    # -- shape and cells -------------------------------------------------
    @property
    def width(self) -> int:
        return self.occupied.shape[1]

    @property
    def height(self) -> int:
        return self.occupied.shape[0]

    def in_bounds(self, cell: Cell) -> bool:
        x, y = cell
        return 0 <= x < self.width and 0 <= y < self.height

    def is_free(self, cell: Cell) -> bool:
        return self.in_bounds(cell) and not self.occupied[cell[1], cell[0]]

    def obstacles(self) -> List[Cell]:
        ys, xs = np.nonzero(self.occupied)
        return [(int(x), int(y)) for x, y in zip(xs, ys)]

    def toggled(self, cell: Cell) -> 'Grid':
        """Return a copy with the obstacle state of ``cell`` flipped."""
        if not self.in_bounds(cell):
            raise MapError(f'cell {cell} is outside the {self.width}x{self.height} map')
        occ = self.occupied.copy()
        occ[cell[1], cell[0]] = not occ[cell[1], cell[0]]
        return replace(self, occupied=occ)

    def with_occupied(self, cells: Iterable[Cell], value: bool = True) -> 'Grid':
        """Return a copy with every cell of ``cells`` set to obstacle (or free with ``value=False``)."""
        occ = self.occupied.copy()
        for x, y in cells:
            if not self.in_bounds((x, y)):
                raise MapError(f'cell {(x, y)} is outside the {self.width}x{self.height} map')
            occ[y, x] = value
        return replace(self, occupied=occ)

    # -- world coordinates -----------------------------------------------
    def cell_center(self, cell: Cell) -> Tuple[float, float]:
        """World (map-frame) coordinates of a cell's centre."""
        ox, oy, yaw = self.origin
        lx, ly = (cell[0] + 0.5) * self.resolution, (cell[1] + 0.5) * self.resolution
        c, s = math.cos(yaw), math.sin(yaw)
        return ox + c * lx - s * ly, oy + s * lx + c * ly

    def cell_at(self, x: float, y: float) -> Cell:
        """Return the cell index under a map-frame point, also for points outside the map."""
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = x - ox, y - oy
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        return _index(lx / self.resolution), _index(ly / self.resolution)

    def world_to_cell(self, x: float, y: float) -> Optional[Cell]:
        """Return the cell under a map-frame point, or None outside the map."""
        cell = self.cell_at(x, y)
        return cell if self.in_bounds(cell) else None

    # -- text ----------------------------------------------------------------
    def to_text(self, path: Sequence[Cell] = ()) -> str:
        """Return the map as text (top row first); ``path`` cells drawn as ``*``."""
        rows = [[TEXT_OBSTACLE if o else TEXT_FREE for o in row] for row in self.occupied]
        for x, y in path:
            rows[y][x] = '*'
        for cell, mark in ((self.start, TEXT_START), (self.goal, TEXT_GOAL)):
            if cell is not None:
                rows[cell[1]][cell[0]] = mark
        return '\n'.join(''.join(row) for row in reversed(rows)) + '\n'


def _index(v: float) -> int:
    """Return the cell index of a coordinate in cells; FAR_CELL (signed) when it overflowed to infinity."""
    if math.isfinite(v):
        return math.floor(v)
    return -FAR_CELL if v < 0 else FAR_CELL


# ---------------------------------------------------------------------------
# Map IO
# ---------------------------------------------------------------------------
def parse_text_map(text: str, source: str = '<text>') -> Grid:
    """Parse a text map (first line = top row) into a Grid; raise MapError if malformed."""
    lines = [line.rstrip() for line in text.splitlines() if not line.lstrip().startswith(';')]
    while lines and not lines[0]:
        lines.pop(0)
    while lines and not lines[-1]:
        lines.pop()
    if not lines:
        raise MapError(f'{source}: the map is empty')
    width = len(lines[0])
    start = goal = None
    height = len(lines)
    occ = np.zeros((height, width), dtype=bool)
    for row, line in enumerate(lines):
        if len(line) != width:
            raise MapError(f'{source}: line {row + 1} has {len(line)} cells, line 1 has {width} '
                           '(the map must be rectangular)')
        y = height - 1 - row
        for x, ch in enumerate(line):
            if ch == TEXT_OBSTACLE:
                occ[y, x] = True
            elif ch == TEXT_START or ch == TEXT_GOAL:
                if (start if ch == TEXT_START else goal) is not None:
                    raise MapError(f'{source}: more than one {ch!r} marker')
                if ch == TEXT_START:
                    start = (x, y)
                else:
                    goal = (x, y)
            elif ch != TEXT_FREE:
                raise MapError(f'{source}: line {row + 1}, column {x + 1}: unknown cell '
                               f'character {ch!r} (use . # S G)')
    return Grid(occ, start=start, goal=goal)


def _read_pgm(path: Path) -> np.ndarray:
    """Return a binary (P5) or plain (P2) PGM as a uint8/uint16 array, top row first."""
    data = path.read_bytes()
    tokens: List[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b'#':
            while pos < len(data) and data[pos:pos + 1] not in (b'\n', b'\r'):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace():
            pos += 1
        if start == pos:
            raise MapError(f'{path}: truncated PGM header')
        tokens.append(data[start:pos])
    magic = tokens[0]
    try:
        width, height, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise MapError(f'{path}: malformed PGM header') from None
    if magic not in (b'P5', b'P2') or width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise MapError(f'{path}: not a PGM image (P2/P5) of positive size')
    if magic == b'P2':
        try:
            values = np.array(data[pos:].split(), dtype=np.int64)
        except (ValueError, OverflowError):
            raise MapError(f'{path}: a plain PGM pixel is not an integer') from None
    else:
        dtype = np.dtype('>u2') if maxval > 255 else np.dtype(np.uint8)
        body = data[pos + 1:]
        values = np.frombuffer(body, dtype=dtype, count=min(width * height, len(body) // dtype.itemsize))
    if values.size != width * height:
        raise MapError(f'{path}: PGM has {values.size} pixels, header says {width}x{height}')
    return values.reshape(height, width).astype(np.float64) / maxval


def _read_image(path: Path) -> np.ndarray:
    """Return an image as grey levels in [0, 1], top row first (PGM natively, others with Pillow)."""
    try:
        found = path.is_file()
    except OSError as error:            # a name too long, say
        raise MapError(f'{str(path)[:200]}: cannot read the image ({error.strerror})') from None
    if not found:
        raise MapError(f'{str(path)[:200]}: image file not found')
    if path.suffix.lower() in ('.pgm', '.pnm'):
        return _read_pgm(path)
    try:
        from PIL import Image
    except ImportError:
        raise MapError(f'{path}: only PGM images can be read without Pillow') from None
    try:
        with Image.open(path) as image:
            return np.asarray(image.convert('L'), dtype=np.float64) / 255.0
    except Exception as error:          # Pillow on a damaged file: OSError, ValueError, SyntaxError, ...
        first = (str(error).splitlines() or [''])[0]
        raise MapError(f'{path}: cannot read image: {first}') from None


def read_yaml(path: Path, what: str):
    """Return a YAML file's data; MapError with one line if it cannot be read or is not YAML.

    ``what`` names the file in the error ('the map', 'the scenario').
    """
    import yaml
    try:
        return yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError) as error:
        raise MapError(f'{path}: cannot read {what} ({error.__class__.__name__})') from None
    except yaml.YAMLError as error:
        raise MapError(f'{path}: not valid YAML ({str(error).splitlines()[0]})') from None


def load_map_server_yaml(path: Path, unknown_is_obstacle: bool = True) -> Grid:
    """Return a map_server map (YAML beside an image), trinary mode, as a Grid."""
    meta = read_yaml(path, 'the map')
    if not isinstance(meta, dict) or 'image' not in meta or 'resolution' not in meta:
        raise MapError(f'{path}: a map YAML needs at least "image" and "resolution"')
    if not isinstance(meta['image'], (str, int, float)) or isinstance(meta['image'], bool):
        raise MapError(f'{path}: image must be a file name')
    try:
        resolution = float(meta['resolution'])
        origin = [float(v) for v in meta.get('origin', [0.0, 0.0, 0.0])]
        negate = bool(int(meta.get('negate', 0)))
        occupied_thresh = float(meta.get('occupied_thresh', 0.65))
        free_thresh = float(meta.get('free_thresh', 0.196))
    except (TypeError, ValueError, OverflowError):
        raise MapError(f'{path}: resolution, origin, negate and thresholds must be numbers') from None
    if len(origin) != 3 or not all(math.isfinite(v) for v in origin):
        raise MapError(f'{path}: origin must be [x, y, yaw]')
    grey = _read_image(path.parent / str(meta['image']))
    # map_server: occupancy probability p = (255 - v) / 255, or v / 255 when negated.
    p = grey if negate else 1.0 - grey
    unknown = (p > free_thresh) & (p < occupied_thresh)
    occ = (p >= occupied_thresh) | (unknown & unknown_is_obstacle)
    try:
        grid = Grid(occ[::-1], resolution=resolution, origin=tuple(origin))
    except MapError as error:
        raise MapError(f'{path}: {error}') from None
    start, goal = (_cell_entry(meta.get(key), path, key) for key in ('start', 'goal'))
    for key, cell in (('start', start), ('goal', goal)):
        if cell is not None and not grid.in_bounds(cell):
            raise MapError(f'{path}: {key} {list(cell)} is outside the {grid.width}x{grid.height} map')
    return replace(grid, start=start, goal=goal)


def _cell_entry(value, path: Path, key: str) -> Optional[Cell]:
    if value is None:
        return None
    try:
        x, y = (int(v) for v in value)
    except (TypeError, ValueError, OverflowError):
        raise MapError(f'{path}: {key} must be a cell [x, y]') from None
    return (x, y)


def load_map(path, unknown_is_obstacle: bool = True) -> Grid:
    """Load a text map or a map_server YAML (by suffix) into a Grid; raise MapError on bad input."""
    path = Path(path)
    if not path.is_file():
        raise MapError(f'{path}: map file not found')
    if path.suffix.lower() in ('.yaml', '.yml'):
        return load_map_server_yaml(path, unknown_is_obstacle)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise MapError(f'{path}: cannot read the map ({error.__class__.__name__})') from None
    return parse_text_map(text, str(path))


def from_occupancy_values(values: Sequence[int], width: int, height: int, resolution: float = 1.0,
                          origin: Tuple[float, float, float] = (0.0, 0.0, 0.0),
                          lethal_threshold: int = LETHAL_THRESHOLD, unknown_is_obstacle: bool = True,
                          frame_id: str = 'map') -> Grid:
    """Return a Grid from OccupancyGrid data (row-major from the origin; 0..100, -1 unknown)."""
    data = np.asarray(values, dtype=np.int16)
    if width <= 0 or height <= 0 or data.size != width * height:
        raise MapError(f'occupancy data has {data.size} cells, expected {width}x{height}')
    data = data.reshape(height, width)
    occ = (data >= lethal_threshold) | ((data < 0) & unknown_is_obstacle)
    return Grid(occ, resolution=resolution, origin=tuple(origin), frame_id=frame_id)


def to_occupancy_values(grid: Grid) -> np.ndarray:
    """Return the OccupancyGrid data of a Grid: int8, row-major from the origin, 100 obstacle and 0 free."""
    return np.where(grid.occupied, OCCUPIED, FREE).astype(np.int8).ravel()


# ---------------------------------------------------------------------------
# Move rules
# ---------------------------------------------------------------------------
def turn_deg(heading_deg: float, direction: int) -> float:
    """Absolute turn in degrees from a heading to move direction ``direction``."""
    diff = (45.0 * direction - heading_deg) % 360.0
    return min(diff, 360.0 - diff)


def direction_of(a: Cell, b: Cell) -> int:
    """Return the direction index of the single move a -> b (raises KeyError if not adjacent)."""
    return DIRECTION_INDEX[(b[0] - a[0], b[1] - a[1])]


@dataclass(frozen=True)
class MoveRules:
    """Which moves a robot may make: corner rule and heading limit."""

    corner_rule: str = 'strict'
    max_turn_deg: float = DEFAULT_MAX_TURN_DEG

    def __post_init__(self):
        if self.corner_rule not in CORNER_RULES:
            raise ValueError(f'corner rule must be one of {", ".join(CORNER_RULES)}, '
                             f'not {self.corner_rule!r}')
        if not (0.0 <= self.max_turn_deg <= 180.0):
            raise ValueError(f'max turn must be between 0 and 180 degrees, not {self.max_turn_deg}')

    def step_allowed(self, grid: Grid, cell: Cell, direction: int) -> bool:
        """Whether the move from ``cell`` in ``direction`` lands on a free cell past free corners."""
        dx, dy = DIRECTIONS[direction]
        x, y = cell
        if not grid.is_free((x + dx, y + dy)):
            return False
        if dx and dy:
            side_a = grid.is_free((x + dx, y))
            side_b = grid.is_free((x, y + dy))
            if self.corner_rule == 'strict':
                return side_a and side_b
            return side_a or side_b
        return True

    def turn_allowed(self, heading_deg: Optional[float], direction: int) -> bool:
        return heading_deg is None or turn_deg(heading_deg, direction) <= self.max_turn_deg + 1e-9

    def moves(self, grid: Grid, cell: Cell, heading_deg: Optional[float] = None) -> List[int]:
        """Return the directions allowed from ``cell`` when the robot faces ``heading_deg`` (None: any)."""
        return [k for k in range(8)
                if self.turn_allowed(heading_deg, k) and self.step_allowed(grid, cell, k)]

    def path_problem(self, grid: Grid, path: Sequence[Cell],
                     start_heading_deg: Optional[float] = None) -> Optional[str]:
        """Why ``path`` breaks these rules on ``grid`` (None when it is legal)."""
        if not path:
            return 'the path is empty'
        if not grid.is_free(path[0]):
            return f'start {path[0]} is not a free cell'
        if len(set(path)) != len(path):
            return 'the path visits a cell twice'
        heading = start_heading_deg
        for a, b in zip(path, path[1:]):
            try:
                k = direction_of(a, b)
            except KeyError:
                return f'{a} -> {b} is not a single move'
            if not self.step_allowed(grid, a, k):
                return f'{a} -> {b} enters an obstacle or clips a corner'
            if not self.turn_allowed(heading, k):
                return f'{a} -> {b} turns more than {self.max_turn_deg:g} degrees'
            heading = 45.0 * k
        return None


def path_steps(path: Sequence[Cell]) -> int:
    """Count the moves of a path (its squares minus one)."""
    return max(len(path) - 1, 0)


def path_length(path: Sequence[Cell]) -> float:
    """Euclidean length of a path in cells (a diagonal move counts sqrt 2)."""
    return float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:])))
