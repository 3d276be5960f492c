"""The crawling iCub's footprint on a board's cells, and obstacles that wait until the robot has left a cell.

No ROS and no PyBullet here: grid_publisher (the map) and the simulator (the
boxes) apply the same rule to the same footprint, so they agree on which
obstacle waits.

The footprint is the rectangle the crawling robot covers on the floor, around
its trunk (base_link) and turned with its heading: :data:`AHEAD` m forward (the
hands), :data:`BEHIND` m back (the feet), :data:`HALF_WIDTH` m to each side
(0.92 m long, 0.57 m wide; the links' bounding boxes in the settled crawl
posture, measured in sim.world), grown by :data:`MARGIN` on every side for the
limbs' swing. A cell is under the robot when its square and the footprint
overlap (touching edges do not count).

Cells are (x, y): x the column, y the row counted from the bottom, as in
planning.grid; the board frame has its origin at the board's lower-left corner
and its x axis along the rows (the map's origin pose turns and shifts it).
"""
import math
from typing import FrozenSet, Iterable, List, Sequence, Set, Tuple

Cell = Tuple[int, int]

#: Reach of the crawling iCub from its trunk (m): forward to the fingertips, back to the toes, to each side.
AHEAD = 0.48
BEHIND = 0.44
HALF_WIDTH = 0.29
#: Added on every side of the footprint (m): the limbs swing beyond the settled posture's reach.
MARGIN = 0.05


def to_board(x: float, y: float, origin: Sequence[float]) -> Tuple[float, float]:
    """Map-frame (x, y) to board-frame coordinates, the board's lower-left corner at ``origin`` (x, y, yaw)."""
    ox, oy, yaw = (tuple(origin) + (0.0,))[:3]
    c, s = math.cos(yaw), math.sin(yaw)
    return c * (x - ox) + s * (y - oy), -s * (x - ox) + c * (y - oy)


def footprint_corners(x: float, y: float, heading: float, margin: float = MARGIN) -> List[Tuple[float, float]]:
    """Return the footprint's four corners (front left, front right, back right, back left) in the frame of (x, y)."""
    c, s = math.cos(heading), math.sin(heading)
    ahead, behind, half = AHEAD + margin, BEHIND + margin, HALF_WIDTH + margin
    return [(x + c * f - s * lat, y + s * f + c * lat)
            for f, lat in ((ahead, half), (ahead, -half), (-behind, -half), (-behind, half))]


def footprint_cells(x: float, y: float, heading: float, resolution: float, origin: Sequence[float],
                    shape: Tuple[int, int], margin: float = MARGIN) -> FrozenSet[Cell]:
    """Cells of a board that the robot's footprint overlaps, its trunk at map (x, y) facing ``heading`` (rad).

    ``shape`` is the board's (rows, columns); cells off the board are left out. A
    pose that is not finite covers no cell.
    """
    if not all(math.isfinite(v) for v in (x, y, heading)) or not resolution > 0:
        return frozenset()
    bx, by = to_board(x, y, origin)
    yaw = heading - (tuple(origin) + (0.0, 0.0, 0.0))[2]
    corners = [(cx / resolution, cy / resolution)                  # in cells
               for cx, cy in footprint_corners(bx, by, yaw, margin)]
    rows, cols = shape
    xs, ys = [c[0] for c in corners], [c[1] for c in corners]
    x0, x1 = max(0, math.floor(min(xs))), min(cols - 1, math.ceil(max(xs)) - 1)
    y0, y1 = max(0, math.floor(min(ys))), min(rows - 1, math.ceil(max(ys)) - 1)
    axes = [(math.cos(yaw), math.sin(yaw)), (-math.sin(yaw), math.cos(yaw))]
    spans = [_span(corners, axis) for axis in axes]
    cells = set()
    for cy in range(y0, y1 + 1):
        for cx in range(x0, x1 + 1):
            if min(xs) >= cx + 1 or max(xs) <= cx or min(ys) >= cy + 1 or max(ys) <= cy:
                continue
            square = ((cx, cy), (cx + 1, cy), (cx + 1, cy + 1), (cx, cy + 1))
            if all(_overlap(_span(square, axis), span) for axis, span in zip(axes, spans)):
                cells.add((cx, cy))
    return frozenset(cells)


def _span(points, axis) -> Tuple[float, float]:
    values = [px * axis[0] + py * axis[1] for px, py in points]
    return min(values), max(values)


def _overlap(a: Tuple[float, float], b: Tuple[float, float]) -> bool:
    return a[0] < b[1] - 1e-9 and b[0] < a[1] - 1e-9


class ObstacleDeferral:
    """Obstacles added onto the robot's cells wait until the robot has left them (issue 16: a box dropped on it).

    Whatever adds an obstacle (a click, a scenario event, a /map published by hand)
    tells :meth:`added` the cells that became obstacles; those under the robot now
    are *pending*: kept free until :meth:`moved` reports a footprint without them.
    A pending cell that is no longer wanted as an obstacle (toggled back, removed
    by an event) is forgotten with :meth:`removed`. An obstacle that was already
    there when the robot came onto it is none of this class's business.
    """

    def __init__(self):
        #: The cells under the robot now (empty until its pose is known).
        self.robot: FrozenSet[Cell] = frozenset()
        #: Obstacle cells that wait for the robot to leave them.
        self.pending: Set[Cell] = set()

    def added(self, cells: Iterable[Cell]) -> List[Cell]:
        """Take cells that just became obstacles; return those deferred now (under the robot), sorted."""
        deferred = sorted(c for c in set(cells) if c in self.robot and c not in self.pending)
        self.pending.update(deferred)
        return deferred

    def removed(self, cells: Iterable[Cell]) -> None:
        """Forget pending cells that are no longer to become obstacles."""
        self.pending.difference_update(cells)

    def moved(self, robot_cells: Iterable[Cell]) -> List[Cell]:
        """Take the cells now under the robot; return the pending cells it has left (now obstacles), sorted."""
        self.robot = frozenset(robot_cells)
        released = sorted(c for c in self.pending if c not in self.robot)
        self.pending.difference_update(released)
        return released

    def clear(self) -> None:
        """Forget every pending cell (a new board: its cells are other cells)."""
        self.pending.clear()
