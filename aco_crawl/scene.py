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
from typing import Dict, List, Optional, Sequence, Tuple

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


# --- the robot's links ------------------------------------------------------------
#: base_link's axes in the model's root_link frame (columns: forward, left, up), as aco_crawl.sim.world
#: converts them: the model's root x points backward, y right, z towards the head (test_scene checks).
ROOT_TO_BASE = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
#: The robot's frames: /odom's child (REP 105) and the model's root link.
BASE_FRAME, ROOT_LINK = 'base_link', 'root_link'

Pose = Tuple[np.ndarray, np.ndarray]        # (position [3], quaternion [x, y, z, w])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Return the rotation matrix of URDF's rpy (fixed axes x, then y, then z)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_angle_matrix(axis: Sequence[float], angle: float) -> np.ndarray:
    """Return the rotation by ``angle`` (rad) about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def quaternion_matrix(q: Sequence[float]) -> np.ndarray:
    """Return the rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_quaternion(m: np.ndarray) -> np.ndarray:
    """Return the unit quaternion (x, y, z, w, w >= 0) of a rotation matrix."""
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4.0)
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1e-300, 1.0 + m[i, i] - m[j, j] - m[k, k]))
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i], q[j], q[k] = s / 4.0, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
    q = np.array(q, dtype=np.float64)
    return q if q[3] >= 0.0 else -q


def _transform(xyz: Sequence[float], rotation: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, xyz
    return out


def _origin(element) -> np.ndarray:
    """Return the 4x4 transform of a URDF element's <origin> (identity without one)."""
    origin = element.find('origin') if element is not None else None
    if origin is None:
        return np.eye(4)
    xyz = [float(v) for v in origin.get('xyz', '0 0 0').split()]
    rpy = [float(v) for v in origin.get('rpy', '0 0 0').split()]
    return _transform(xyz, rpy_matrix(*rpy))


def root_in_base() -> np.ndarray:
    """Return the root link's frame in base_link's (a rotation only: :data:`ROOT_TO_BASE`)."""
    return _transform((0.0, 0.0, 0.0), ROOT_TO_BASE.T)


def pose_of(matrix: np.ndarray) -> Pose:
    """Return (position, quaternion) of a 4x4 transform."""
    return matrix[:3, 3].copy(), matrix_quaternion(matrix[:3, :3])


def matrix_of(position: Sequence[float], quaternion: Sequence[float]) -> np.ndarray:
    """Return the 4x4 transform of a position and a unit quaternion (x, y, z, w)."""
    return _transform(position, quaternion_matrix(quaternion))


@dataclass(frozen=True)
class Joint:
    """A URDF joint: ``origin`` the child's frame in the parent's at zero angle, ``axis`` in the child's frame."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: Tuple[float, float, float]


@dataclass(frozen=True)
class Visual:
    """A link's visual: a mesh (``mesh`` a package:// URI, ``scale``) or a box (``size``), at ``origin`` in the link."""

    link: str
    index: int
    origin: np.ndarray
    colour: RGBA
    mesh: str = ''
    scale: Tuple[float, float, float] = (1.0, 1.0, 1.0)
    size: Tuple[float, float, float] = (0.0, 0.0, 0.0)


class RobotModel:
    """The robot's kinematic tree from its URDF, and every link's pose from the joints and the trunk (no pybullet).

    :meth:`link_poses` is the forward kinematics of robot_state_publisher: the
    root link placed under base_link (:data:`ROOT_TO_BASE`), then every joint's
    origin and its rotation about its axis by the joint's angle (revolute and
    continuous; prismatic moves along it; a joint not given stays at 0).
    """

    def __init__(self, urdf: str):
        import xml.etree.ElementTree as ET
        try:
            root = ET.fromstring(urdf)
        except ET.ParseError as error:
            raise ValueError(f'not a URDF: {error}') from None
        self.joints: List[Joint] = []
        self.visuals: List[Visual] = []
        children = set()
        for joint in root.findall('joint'):
            axis = joint.find('axis')
            xyz = tuple(float(v) for v in (axis.get('xyz', '1 0 0') if axis is not None else '1 0 0').split())
            norm = math.sqrt(sum(v * v for v in xyz)) or 1.0
            self.joints.append(Joint(joint.get('name'), joint.get('type'), joint.find('parent').get('link'),
                                     joint.find('child').get('link'), _origin(joint),
                                     tuple(v / norm for v in xyz)))
            children.add(self.joints[-1].child)
        self.links = [link.get('name') for link in root.findall('link')]
        roots = [name for name in self.links if name not in children]
        if len(roots) != 1:
            raise ValueError(f'a URDF with one root link expected, found {roots}')
        self.root = roots[0]
        self.joints = self._tree_order()
        for link in root.findall('link'):
            for index, visual in enumerate(link.findall('visual')):
                self._add_visual(link.get('name'), index, visual)

    def _tree_order(self) -> List[Joint]:
        """Return the joints sorted so every parent link is placed before its children."""
        placed, ordered, left = {self.root}, [], list(self.joints)
        while left:
            ready = [j for j in left if j.parent in placed]
            if not ready:
                raise ValueError(f'joints not connected to {self.root}: {[j.name for j in left]}')
            for joint in ready:
                ordered.append(joint)
                placed.add(joint.child)
                left.remove(joint)
        return ordered

    def _add_visual(self, link: str, index: int, visual) -> None:
        colour = visual.find('material/color')
        rgba = tuple(float(v) for v in colour.get('rgba').split()) if colour is not None else (0.8, 0.8, 0.8, 1.0)
        mesh, box = visual.find('geometry/mesh'), visual.find('geometry/box')
        if mesh is not None:
            scale = tuple(float(v) for v in mesh.get('scale', '1 1 1').split())
            self.visuals.append(Visual(link, index, _origin(visual), rgba, mesh=mesh.get('filename'), scale=scale))
        elif box is not None:
            size = tuple(float(v) for v in box.get('size').split())
            self.visuals.append(Visual(link, index, _origin(visual), rgba, size=size))

    @property
    def joint_names(self) -> List[str]:
        """Return the names of the joints that move (not fixed)."""
        return [j.name for j in self.joints if j.kind != 'fixed']

    def local_transforms(self, angles: Dict[str, float]) -> List[Tuple[Joint, np.ndarray]]:
        """Return each joint with its child's frame in its parent's at ``angles`` (rad or m; missing: 0)."""
        out = []
        for joint in self.joints:
            value = float(angles.get(joint.name, 0.0)) if joint.kind != 'fixed' else 0.0
            if not math.isfinite(value):
                value = 0.0
            if joint.kind in ('revolute', 'continuous') and value:
                motion = _transform((0.0, 0.0, 0.0), axis_angle_matrix(joint.axis, value))
            elif joint.kind == 'prismatic' and value:
                motion = _transform(np.array(joint.axis) * value, np.eye(3))
            else:
                motion = np.eye(4)
            out.append((joint, joint.origin @ motion))
        return out

    def link_matrices(self, base: np.ndarray, angles: Dict[str, float]) -> Dict[str, np.ndarray]:
        """Return every link's 4x4 transform in the frame of ``base`` (base_link's 4x4 transform there)."""
        frames = {self.root: base @ root_in_base()}
        for joint, local in self.local_transforms(angles):
            frames[joint.child] = frames[joint.parent] @ local
        return frames

    def link_poses(self, position: Sequence[float], quaternion: Sequence[float],
                   angles: Dict[str, float]) -> Dict[str, Pose]:
        """Return every link's (position, quaternion) in the map frame, base_link at ``position``, ``quaternion``."""
        frames = self.link_matrices(matrix_of(position, quaternion), angles)
        return {name: pose_of(m) for name, m in frames.items()}

    def visual_poses(self, frames: Dict[str, np.ndarray]) -> List[Tuple[Visual, Pose]]:
        """Return every visual with its pose, from the links' transforms of :meth:`link_matrices`."""
        return [(v, pose_of(frames[v.link] @ v.origin)) for v in self.visuals if v.link in frames]


def robot_model(cache_dir: Optional[str] = None, model: str = MODEL) -> RobotModel:
    """Return the :class:`RobotModel` of :func:`robot_description`'s URDF."""
    return RobotModel(robot_description(cache_dir, model))


# --- the scene_publisher node's parameters -----------------------------------------
#: How scene_publisher shows the robot's links: tf2_msgs/TFMessage on /tf and /tf_static (RViz's RobotModel
#: and Foxglove's URDF layer draw /robot_description on them), mesh markers on /robot_markers, or 'auto':
#: /tf where tf2_msgs is importable (a ROS 2 install, or the venv make venv builds it into), else the markers
#: (the Jazzy wheels of PyPI alone lack it).
LINK_ROUTES = ('auto', 'tf', 'markers')


@dataclass
class ScenePublisherParams:
    """What scene_publisher reads at start-up; the metadata makes each field a ROS parameter (docs/nodes.md)."""

    rate: float = field(default=10.0, metadata={
        'help': 'Rate (Hz, wall clock) at which the links\' poses are computed from the newest /joint_states and '
                '/odom and published; nothing is sent while neither changed. A viewer needs no more, and the '
                'crossing pays for every message (the simulator publishes its state at 40 Hz).',
        'min': 0.5, 'max': 100.0, 'read_only': True})
    links: str = field(default='auto', metadata={
        'help': 'How the robot\'s links are published: tf (tf2_msgs/TFMessage on /tf and /tf_static; needs '
                'tf2_msgs), markers (every link\'s mesh as a visualization_msgs/Marker on /robot_markers, in the '
                'odometry\'s frame), or auto: tf where tf2_msgs is importable (a ROS 2 install; the venv of make '
                'venv, which builds it), markers otherwise.',
        'choices': LINK_ROUTES, 'read_only': True})
    trail_spacing: float = field(default=0.02, metadata={
        'help': 'The trunk\'s trail (a LINE_STRIP on /robot_markers) keeps a point each time the trunk has moved '
                'this far (m).',
        'min': 0.001, 'max': 10.0, 'read_only': True})
    trail_points: int = field(default=5000, metadata={
        'help': 'Most points the trail keeps (the oldest go first).', 'min': 0, 'max': 100000, 'read_only': True})


# --- a viewer and the simulation's start -------------------------------------------
class StartWatch:
    """Whether a simulation runs: a stamp has come that differs from the first one seen."""

    def __init__(self):
        self.first: Optional[Tuple[int, int]] = None
        self.running = False

    def seen(self, stamp: Optional[Tuple[int, int]]) -> bool:
        """Take one stamp; return True the first time the stamps have moved on."""
        if self.running or stamp is None:
            return False
        if self.first is None:
            self.first = stamp
            return False
        self.running = stamp != self.first
        return self.running
