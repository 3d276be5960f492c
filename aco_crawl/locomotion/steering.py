"""Path following for the crawling iCub: a planned path and the robot's pose in, a /cmd_vel command out.

This is the layer above the gait. ``turning.py`` (thesis §3.2) turns a *turn
command* into limb amplitudes and torso angles inside the CPG, one crawl step
at a time; it knows nothing about where the robot is or should go. This module
knows the path and the pose and nothing about limbs: it decides the command
(forward m/s, turn rad/s) that ``cpg_gait`` takes on /cmd_vel, and when the
path no longer fits the world (thesis ch. 4):

* **Following.** The path is the polyline through the planned cells' centres
  (map frame). The robot aims at a carrot ``lookahead`` cells ahead of its
  projection on the *current segment* (the carrot never rounds a corner, so
  the robot does not cut past an obstacle's corner): crawl and steer while the
  heading error is small, turn on the spot when it exceeds ``spin_deg``
  (TURNING) until it is below ``resume_deg``. The segment changes when the
  robot is within ``corner_cells`` of its end or past it. The command's map to
  the yaw rate is not linear (the full turn, 0.25 rad/s, makes about 16°/s; while
  crawling 0.1 rad/s makes about 5°/s and 0.05 rad/s hardly 1°/s), so the loop is
  closed on the measured yaw, with a smallest correcting turn ``turn_min`` outside
  a ``deadband_deg``.
* **Reached** when the trunk is inside the goal cell by ``goal_margin`` cells.
* **Decisions for the replan policy** (``replan.py``): :meth:`PathFollower.needs_replan` (a changed map
  blocks a remaining cell or makes a remaining move illegal under the move
  rules: thesis §4.2, "stops and recomputes a plan"), :meth:`PathFollower.off_route`
  (the robot could not steer enough and left the path, thesis Fig. 4.9),
  :meth:`PathFollower.replan_due` (every N cells, thesis §4.3) and
  :meth:`PathFollower.accept` (stable replanning: a new path replaces a still
  valid one only when it is shorter).

States: IDLE (no goal), PLANNING (goal set, waiting for the first path),
FOLLOWING, TURNING (on the spot), REPLANNING (stopped, waiting for a new path),
TRAPPED (no path: stopped until the map changes, thesis Fig. 4.8), REACHED.
No ROS and no PyBullet here.
"""
import math
from dataclasses import dataclass, field
from enum import Enum
from typing import List, Optional, Sequence, Tuple

from aco_crawl.planning.grid import Cell, Grid, MoveRules, direction_of

Point = Tuple[float, float]
Pose = Tuple[float, float, float]          # x, y (m, map frame), yaw (rad)


class State(str, Enum):
    IDLE = 'IDLE'
    PLANNING = 'PLANNING'
    FOLLOWING = 'FOLLOWING'
    TURNING = 'TURNING'
    REPLANNING = 'REPLANNING'
    TRAPPED = 'TRAPPED'
    REACHED = 'REACHED'


#: States in which the robot moves along a path.
MOVING = (State.FOLLOWING, State.TURNING)


@dataclass(frozen=True)
class Command:
    """What /cmd_vel carries: forward speed (m/s, linear.x) and turn rate (rad/s, angular.z, + = left)."""

    forward: float = 0.0
    turn: float = 0.0


STOP = Command()


@dataclass
class SteeringParams:
    """Gains and limits of the path follower; the metadata makes each a ROS parameter of `steering`."""

    forward_speed: float = field(default=0.1, metadata={       # cpg_gait's speed_full: the full crawl, ~0.1 m/s
        'help': 'forward command while following a straight segment (m/s; cpg_gait speed_full = full crawl)',
        'min': 0.0, 'max': 1.0})
    max_turn: float = field(default=0.25, metadata={           # cpg_gait's turn_full: about 16 deg/s
        'help': 'largest turn command (rad/s; cpg_gait turn_full = the full turn)', 'min': 0.0, 'max': 5.0})
    heading_gain: float = field(default=2.0, metadata={
        'help': 'turn command per rad of heading error while crawling (1/s)', 'min': 0.0, 'max': 20.0})
    turn_min: float = field(default=0.1, metadata={             # ~5 deg/s crawling; 0.05 rad/s hardly 1 deg/s
        'help': 'smallest turn command outside the deadband (rad/s): the gait barely turns below it',
        'min': 0.0, 'max': 5.0})
    deadband_deg: float = field(default=3.0, metadata={
        'help': 'heading error (deg) under which no turn is commanded', 'min': 0.0, 'max': 45.0})
    spin_deg: float = field(default=35.0, metadata={
        'help': 'heading error (deg) above which the robot stops and turns on the spot', 'min': 1.0, 'max': 180.0})
    resume_deg: float = field(default=12.0, metadata={
        'help': 'heading error (deg) under which a turn on the spot ends and the crawl resumes',
        'min': 0.0, 'max': 180.0})
    lookahead: float = field(default=0.6, metadata={
        'help': 'carrot distance ahead of the projection on the current segment (cells)', 'min': 0.05, 'max': 5.0})
    corner_cells: float = field(default=0.2, metadata={
        'help': 'distance to a segment end (cells) at which the next segment is taken', 'min': 0.0, 'max': 1.0})
    goal_margin: float = field(default=0.15, metadata={
        'help': 'the trunk is at least this far inside the goal cell to count as reached (cells)',
        'min': 0.0, 'max': 0.49})
    off_route_cells: float = field(default=0.8, metadata={
        'help': 'distance from the rest of the path (cells) beyond which the robot is off route',
        'min': 0.1, 'max': 10.0})

    def validate(self) -> None:
        if self.resume_deg > self.spin_deg:
            raise ValueError(f'resume_deg ({self.resume_deg:g}) must not exceed spin_deg ({self.spin_deg:g})')
        if self.turn_min > self.max_turn:
            raise ValueError(f'turn_min ({self.turn_min:g}) must not exceed max_turn ({self.max_turn:g})')


def wrap(angle: float) -> float:
    """Return an angle wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _project(p: Point, a: Point, b: Point) -> Tuple[float, float]:
    """(t, distance) of the point on segment a-b nearest to p; t in [0, 1] along it (0 on a point segment)."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2))
    return t, math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def distance_to_polyline(p: Point, points: Sequence[Point]) -> float:
    """Distance from p to the polyline through ``points`` (to the point itself when there is one)."""
    if len(points) == 1:
        return math.hypot(p[0] - points[0][0], p[1] - points[0][1])
    return min(_project(p, a, b)[1] for a, b in zip(points, points[1:]))


def _along(p: Point, a: Point, b: Point) -> float:
    """Unclamped position of p's projection along a-b (1 = at b)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    return 1.0 if length2 == 0.0 else ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length2


def cells_length(cells: Sequence[Cell]) -> float:
    """Length of a cell path in cells (a diagonal move counts sqrt 2)."""
    return float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(cells, cells[1:])))


class PathFollower:
    """Follow a planned path segment by segment; say when to replan.

    ``set_goal`` → PLANNING; ``set_path`` (the planned cell centres) → FOLLOWING;
    ``update(pose)`` every control tick returns the command; the replan policy
    (``replan.ReplanPolicy``) asks ``needs_replan`` / ``off_route`` / ``replan_due``
    and reports the answers with ``replanning``, ``set_path``, ``accept`` and ``no_path``.
    """

    def __init__(self, grid: Grid, rules: MoveRules = MoveRules(), params: Optional[SteeringParams] = None,
                 replan_every_cells: int = 0):
        self.grid = grid
        self.rules = rules
        self.params = params or SteeringParams()
        self.params.validate()
        self.replan_every_cells = int(replan_every_cells)
        self.state = State.IDLE
        self.goal: Optional[Cell] = None
        self.points: List[Point] = []
        self.cells: List[Cell] = []
        self.segment = 0                   # following points[segment] -> points[segment + 1]
        self.pose: Optional[Pose] = None
        self.heading_error = 0.0           # rad, at the last update
        self.cells_since_plan = 0
        self._last_cell: Optional[Cell] = None

    # -- goal and path ------------------------------------------------------------------
    def set_goal(self, goal: Cell) -> None:
        """Take a new goal cell: stop and wait for its path (PLANNING)."""
        self.goal = tuple(goal)
        self.points, self.cells, self.segment = [], [], 0
        self.state = State.PLANNING

    def set_grid(self, grid: Grid) -> None:
        self.grid = grid

    def set_path(self, points: Sequence[Point]) -> None:
        """Follow a new path (cell centres, map frame) from its start; an empty path means TRAPPED."""
        points = [(float(x), float(y)) for x, y in points]
        if not points:
            self.no_path()
            return
        self.points = points
        self.cells = [self.grid.cell_at(x, y) for x, y in points]
        self.segment = 0
        self.restart_cell_count()
        self._last_cell = self.robot_cell()
        if self.goal is None:
            self.goal = self.cells[-1]
        self.state = State.FOLLOWING
        if self.pose is not None and self.in_goal(self.pose):
            self.state = State.REACHED

    def restart_cell_count(self) -> None:
        """Count the path cells entered for :meth:`replan_due` from zero again (a plan was asked for)."""
        self.cells_since_plan = 0

    def replanning(self) -> None:
        """Stop until the new path the node asked for (after a block or leaving the route) comes."""
        self.state = State.REPLANNING

    def no_path(self) -> None:
        """Stop until the map changes: the planner found no path (thesis Fig. 4.8)."""
        self.state = State.TRAPPED

    # -- control ------------------------------------------------------------------------
    def update(self, pose: Pose) -> Command:
        """Return the command for the robot at ``pose`` (x, y, yaw in the map frame); update the state."""
        self.pose = (float(pose[0]), float(pose[1]), float(pose[2]))
        if self.state not in MOVING:
            return STOP
        if self.in_goal(self.pose):
            self.state = State.REACHED
            return STOP
        self._advance()
        cell = self.robot_cell()
        if cell != self._last_cell:
            self._last_cell = cell
            if cell in self.cells[self.segment:]:
                self.cells_since_plan += 1
        target = self._carrot()
        x, y, yaw = self.pose
        error = wrap(math.atan2(target[1] - y, target[0] - x) - yaw)
        self.heading_error = error
        p = self.params
        size = abs(math.degrees(error))
        if self.state is State.TURNING and size < p.resume_deg:
            self.state = State.FOLLOWING
        elif self.state is State.FOLLOWING and size > p.spin_deg:
            self.state = State.TURNING
        if self.state is State.TURNING:
            return Command(0.0, math.copysign(p.max_turn, error))
        turn = 0.0
        if size > p.deadband_deg:
            turn = math.copysign(min(p.max_turn, max(p.turn_min, p.heading_gain * abs(error))), error)
        return Command(p.forward_speed * max(0.0, math.cos(error)), turn)

    def _advance(self) -> None:
        """Move to the next segment when the robot is near the current one's end or past it."""
        p = (self.pose[0], self.pose[1])
        reach = self.params.corner_cells * self.grid.resolution
        while self.segment < len(self.points) - 2:
            a, b = self.points[self.segment], self.points[self.segment + 1]
            if math.hypot(p[0] - b[0], p[1] - b[1]) <= reach or _along(p, a, b) >= 1.0:
                self.segment += 1
            else:
                break

    def _carrot(self) -> Point:
        """Return the point ``lookahead`` cells past the robot's projection on the current segment."""
        if len(self.points) == 1:
            return self.points[0]
        a, b = self.points[self.segment], self.points[self.segment + 1]
        t, _ = _project((self.pose[0], self.pose[1]), a, b)
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        if length == 0.0:
            return b
        t = min(1.0, t + self.params.lookahead * self.grid.resolution / length)
        return a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])

    # -- where the robot is -------------------------------------------------------------
    def robot_cell(self) -> Optional[Cell]:
        return None if self.pose is None else self.grid.cell_at(self.pose[0], self.pose[1])

    def in_goal(self, pose: Pose) -> bool:
        """Whether the trunk is inside the goal cell by at least ``goal_margin`` cells."""
        if self.goal is None:
            return False
        cx, cy = self.grid.cell_center(self.goal)
        half = (0.5 - self.params.goal_margin) * self.grid.resolution
        yaw = self.grid.origin[2]
        dx, dy = pose[0] - cx, pose[1] - cy
        lx, ly = math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy
        return abs(lx) <= half and abs(ly) <= half

    def distance_to_path(self) -> float:
        """Distance (m) from the robot to the rest of the path (from the current segment on)."""
        if self.pose is None or not self.points:
            return 0.0
        return distance_to_polyline((self.pose[0], self.pose[1]), self.points[self.segment:])

    # -- decisions for the node ---------------------------------------------------------
    def remaining_cells(self) -> List[Cell]:
        """Cells still ahead: the current segment's start and everything after it."""
        return self.cells[self.segment:]

    def needs_replan(self, grid: Optional[Grid] = None) -> bool:
        """Whether ``grid`` (a changed map; default the follower's) blocks the rest of the path.

        Blocked: a cell still to be entered is occupied, or a remaining move breaks the
        move rules (a diagonal now clips an obstacle's corner). The cell the current
        segment starts from may be left behind already and is not checked.
        """
        grid = self.grid if grid is None else grid
        if self.state not in MOVING or len(self.cells) < 2:
            return False
        rest = self.remaining_cells()
        for a, b in zip(rest, rest[1:]):
            try:
                k = direction_of(a, b)
            except KeyError:
                return True
            if not self.rules.step_allowed(grid, a, k):
                return True
        return False

    def crosses_obstacles(self, points: Sequence[Point]) -> bool:
        """Whether a path (cell centres) enters an obstacle cell or breaks a move rule on this grid.

        A planner that had not yet seen the newest map answers with such a path.
        """
        cells = [self.grid.cell_at(x, y) for x, y in points]
        if any(cell is None for cell in cells):
            return True
        for a, b in zip(cells, cells[1:]):
            try:
                k = direction_of(a, b)
            except KeyError:
                return True
            if not self.rules.step_allowed(self.grid, a, k):
                return True
        return False

    def off_route(self) -> bool:
        """Whether the robot left the path (it could not steer enough, thesis Fig. 4.9).

        Off route: its cell is neither on the rest of the path nor next to the current
        segment's cells, or it is farther than ``off_route_cells`` from the rest of the path.
        """
        if self.state not in MOVING or self.pose is None or not self.cells:
            return False
        cell = self.robot_cell()
        rest = self.remaining_cells()
        near = rest[:2]
        adjacent = any(max(abs(cell[0] - c[0]), abs(cell[1] - c[1])) <= 1 for c in near)
        if cell not in rest and not adjacent:
            return True
        return self.distance_to_path() > self.params.off_route_cells * self.grid.resolution

    def replan_due(self) -> bool:
        """Whether ``replan_every_cells`` path cells were entered since the last plan (thesis §4.3; 0 = never)."""
        return (self.state in MOVING and self.replan_every_cells > 0
                and self.cells_since_plan >= self.replan_every_cells)

    def remaining_length(self) -> float:
        """Length (cells) of the rest of the current path from the robot's cell (+1 move to rejoin it)."""
        cell = self.robot_cell()
        rest = self.remaining_cells()
        if cell in rest:
            return cells_length(rest[rest.index(cell):])
        return 1.0 + cells_length(rest[1:])

    def accept(self, points: Sequence[Point]) -> bool:
        """Stable replanning: take a periodic replan's path only when it is better; return whether it was taken.

        The current path is kept while it is still valid (not blocked, not off route)
        and the new one is not shorter (no dithering between equal paths). An empty
        new path keeps a valid current path. Either way the cell count restarts.
        """
        self.restart_cell_count()
        if not points:
            if self.state in MOVING and not self.needs_replan():
                return False
            self.no_path()
            return False
        valid = self.state in MOVING and not self.needs_replan() and not self.off_route()
        if valid:
            new = [self.grid.cell_at(x, y) for x, y in points]
            if cells_length(new) >= self.remaining_length() - 1e-6:
                return False
        self.set_path(points)
        return True
