"""The scene as data: the robot's URDF, the board as boxes, the colony's pheromone as a grid — no rclpy, no pybullet.

What a viewer draws of a crossing, in the map frame (x east, y north, z up; the
board's cell (0, 0) has its lower-left corner at the grid's origin), as plain
values a node turns into messages (visualization_msgs/Marker CUBEs,
std_msgs/String, nav_msgs/OccupancyGrid) and ``aco-crawl view`` into Rerun
entities:

* :func:`robot_description`: the URDF the simulator loads
  (:func:`aco_crawl.sim.world.stripped_urdf`: the inertia-less leaf links
  removed, the palm boxes) with ``package://iCub/...`` mesh URIs instead of this
  install's absolute paths, for ``/robot_description``;
  :func:`resolve_package_uri` maps such a URI back to a file of icub-models,
  and nothing outside it (an asset server's check).
* :func:`board_boxes`: the obstacle boxes, the four walls and the floor's tiles
  of a :class:`aco_crawl.planning.grid.Grid`, with the simulator's sizes and
  colours (:data:`BOX_HEIGHT`, :data:`WALL_HEIGHT`, :data:`WALL_THICKNESS`).
* :func:`pheromone_values`: the colony's pheromone τ on every cell scaled to
  0–100 (OccupancyGrid values, row-major from the origin).
* :class:`Trail`: the trunk's trail, a point every ``spacing`` metres.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np

#: The iCub model the simulator loads, and the package name its URDF's mesh URIs use.
MODEL = 'iCubGazeboV2_5'
ICUB_PACKAGE = 'iCub'

# The board's geometry (m), as aco_crawl.sim.world builds it (test_scene checks they agree).
BOX_HEIGHT = 0.30
WALL_HEIGHT = 0.30
WALL_THICKNESS = 0.05
#: Thickness of a floor tile (m); the tiles' top is at z = 0.001, as the simulator's visual tiles.
TILE_THICKNESS = 0.001

RGBA = Tuple[float, float, float, float]
# The simulator's colours (sim.world: its boxes, walls and the chess-like tiles).
BOX_COLOUR: RGBA = (0.75, 0.3, 0.2, 1.0)
WALL_COLOUR: RGBA = (0.55, 0.55, 0.6, 1.0)
DARK_TILE_COLOUR: RGBA = (0.25, 0.25, 0.3, 1.0)
LIGHT_TILE_COLOUR: RGBA = (0.85, 0.85, 0.8, 1.0)

#: Marker namespaces of the board, one per kind of box.
OBSTACLES, WALLS, FLOOR = 'obstacles', 'walls', 'floor'


# --- the robot --------------------------------------------------------------------
def icub_share(model: str = MODEL) -> Path:
    """Return icub-models' share folder of the model's package (``<prefix>/share/iCub``)."""
    import icub_models
    src = Path(str(icub_models.get_model_file(model)))
    return src.parent.parent.parent          # <share>/robots/<model>/model.urdf


def robot_description(cache_dir: Optional[str] = None, model: str = MODEL) -> str:
    """Return the URDF text the simulator loads, with ``package://iCub/...`` mesh URIs.

    The model is :func:`aco_crawl.sim.world.stripped_urdf`'s (read, not
    rebuilt: it is what PyBullet simulates), whose absolute mesh paths under
    icub-models' share folder become ``package://iCub/`` URIs again, as in the
    model shipped by icub-models: RViz, Foxglove and Rerun resolve them.
    """
    from aco_crawl.sim.world import stripped_urdf        # imports pybullet: only when asked
    text = Path(stripped_urdf(cache_dir, model)).read_text()
    return _with_package_uris(text, icub_share(model))


def _with_package_uris(urdf: str, share: Path) -> str:
    """Return ``urdf`` with every mesh file name under ``share`` as a ``package://iCub/`` URI."""
    prefix = str(share).rstrip(os.sep) + '/'
    return urdf.replace(f'filename="{prefix}', f'filename="package://{ICUB_PACKAGE}/')


def resolve_package_uri(uri: str, model: str = MODEL) -> Path:
    """Return the file of icub-models that a ``package://iCub/...`` URI names; ValueError for any other.

    Refused: another scheme or package, an absolute or empty path, ``..`` or a
    link that leads out of the package's share folder, a file that does not exist.
    """
    scheme = f'package://{ICUB_PACKAGE}/'
    if not uri.startswith(scheme):
        raise ValueError(f'not a package://{ICUB_PACKAGE}/ URI: {uri!r}')
    rest = uri[len(scheme):]
    parts = rest.split('/')
    if not rest or rest.startswith('/') or '..' in parts or '\\' in rest or '\0' in rest:
        raise ValueError(f'not a path inside package {ICUB_PACKAGE}: {uri!r}')
    share = icub_share(model).resolve()
    path = (share / rest).resolve()
    if share not in path.parents:
        raise ValueError(f'{uri!r} leads outside package {ICUB_PACKAGE}')
    if not path.is_file():
        raise ValueError(f'no such file in package {ICUB_PACKAGE}: {uri!r}')
    return path


# --- the board --------------------------------------------------------------------
@dataclass(frozen=True)
class Box:
    """A box of the board in the map frame: a visualization_msgs/Marker CUBE (``ns``, ``id``) as data.

    ``centre`` (m), ``size`` the full extents along the box's own x, y, z (m),
    ``yaw`` its rotation about z (rad, the grid's origin yaw), ``colour`` RGBA 0..1.
    Obstacle ids are the cell's OccupancyGrid index ``y·width + x``: the same
    cell keeps its id when /map changes.
    """

    ns: str
    id: int
    centre: Tuple[float, float, float]
    size: Tuple[float, float, float]
    yaw: float
    colour: RGBA

    @property
    def quaternion(self) -> Tuple[float, float, float, float]:
        """Return the box's orientation, a unit quaternion in the order x, y, z, w."""
        return 0.0, 0.0, math.sin(self.yaw / 2.0), math.cos(self.yaw / 2.0)

    @property
    def half_size(self) -> Tuple[float, float, float]:
        return tuple(v / 2.0 for v in self.size)


def _to_map(grid, lx: float, ly: float) -> Tuple[float, float]:
    """Board-frame (from the lower-left corner, along the rows) to map-frame coordinates."""
    ox, oy, yaw = grid.origin
    c, s = math.cos(yaw), math.sin(yaw)
    return ox + c * lx - s * ly, oy + s * lx + c * ly


def obstacle_boxes(grid) -> List[Box]:
    """Return a box on every obstacle cell of ``grid``, in OccupancyGrid order (row-major from the origin)."""
    res, yaw = grid.resolution, grid.origin[2]
    boxes = []
    for y, x in zip(*np.nonzero(grid.occupied)):
        cx, cy = _to_map(grid, (x + 0.5) * res, (y + 0.5) * res)
        boxes.append(Box(OBSTACLES, int(y) * grid.width + int(x), (cx, cy, BOX_HEIGHT / 2),
                         (res, res, BOX_HEIGHT), yaw, BOX_COLOUR))
    return boxes


def wall_boxes(grid) -> List[Box]:
    """Return the four walls around the board (south, north, west, east), outside its cells."""
    width, depth = grid.width * grid.resolution, grid.height * grid.resolution
    t, h, yaw = WALL_THICKNESS, WALL_HEIGHT, grid.origin[2]
    walls = (((width / 2, -t / 2), (width + 2 * t, t)),
             ((width / 2, depth + t / 2), (width + 2 * t, t)),
             ((-t / 2, depth / 2), (t, depth)),
             ((width + t / 2, depth / 2), (t, depth)))
    return [Box(WALLS, i, (*_to_map(grid, lx, ly), h / 2), (sx, sy, h), yaw, WALL_COLOUR)
            for i, ((lx, ly), (sx, sy)) in enumerate(walls)]


def floor_boxes(grid) -> List[Box]:
    """Return the floor's chess-like tiles, one per cell (dark where x + y is even), ids as obstacles'."""
    res, yaw = grid.resolution, grid.origin[2]
    tiles = []
    for y in range(grid.height):
        for x in range(grid.width):
            cx, cy = _to_map(grid, (x + 0.5) * res, (y + 0.5) * res)
            colour = DARK_TILE_COLOUR if (x + y) % 2 == 0 else LIGHT_TILE_COLOUR
            tiles.append(Box(FLOOR, y * grid.width + x, (cx, cy, TILE_THICKNESS / 2),
                             (res, res, TILE_THICKNESS), yaw, colour))
    return tiles


def board_boxes(grid) -> List[Box]:
    """Return the whole board of ``grid`` as boxes: the floor's tiles, the walls, the obstacles."""
    return floor_boxes(grid) + wall_boxes(grid) + obstacle_boxes(grid)


# --- the colony -------------------------------------------------------------------
def pheromone_values(tau: Sequence[float], width: int, height: int,
                     occupied: Optional[np.ndarray] = None) -> np.ndarray:
    """Return the pheromone τ of every cell as OccupancyGrid data: int8, 0..100, row-major from the origin.

    ``tau`` holds τ per cell, flat (index ``y·width + x``, as the colony keeps it
    in ``planning.aco``) or [height, width]. The scale is proportional,
    ``round(100·τ/max τ)``: the most marked cell is 100, a cell with no
    pheromone 0, and ratios between cells are kept (MAX-MIN's τ_min shows as
    its share of τ_max). All zero stays 0. Cells where ``occupied[y, x]`` is
    True are -1 (unknown): no ant stands on an obstacle. ValueError for a
    negative or non-finite τ or a size that is not ``width × height``.
    """
    values = np.asarray(tau, dtype=np.float64)
    if width <= 0 or height <= 0 or values.size != width * height:
        raise ValueError(f'pheromone has {values.size} cells, expected {width}x{height}')
    values = values.reshape(-1)
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValueError('pheromone must be finite and non-negative on every cell')
    top = float(values.max())
    scaled = np.zeros(values.size) if top == 0.0 else np.rint(100.0 * values / top)
    out = scaled.astype(np.int8)
    if occupied is not None:
        mask = np.asarray(occupied, dtype=bool)
        if mask.shape != (height, width):
            raise ValueError(f'occupied is {mask.shape}, expected ({height}, {width})')
        out[mask.reshape(-1)] = -1
    return out


# --- the trunk's trail ------------------------------------------------------------
@dataclass
class Trail:
    """The trunk's trail in the map frame: a point when it moved ``spacing`` m from the last one.

    ``max_points`` bounds it: beyond that the oldest points go. :meth:`add`
    says whether the point was kept (a viewer redraws the trail only then).
    """

    spacing: float = 0.02
    max_points: int = 10000
    points: List[Tuple[float, float, float]] = field(default_factory=list)

    def add(self, x: float, y: float, z: float) -> bool:
        """Add the trunk's position if it is ``spacing`` from the last point kept; return whether it was."""
        if not all(math.isfinite(v) for v in (x, y, z)):
            return False
        if self.points and math.dist(self.points[-1], (x, y, z)) < self.spacing:
            return False
        self.points.append((float(x), float(y), float(z)))
        if len(self.points) > self.max_points:
            del self.points[:len(self.points) - self.max_points]
        return True
