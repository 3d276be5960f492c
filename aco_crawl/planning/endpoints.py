"""Start and goal of a plan turned into cells, or Nav2's reason why not; the one vocabulary of plan errors.

:class:`PlanError` holds Nav2's planner error codes, the one spelling every
planner failure uses (``aco.PlanResult.reason``, the node's log lines,
``aco-crawl plan``). :func:`check_cells` is the one cell-level start/goal
check (the colony's, the crossing's); :func:`check_request` works on what a
nav_msgs/srv/GetPlan request carries (frames, points and a goal tolerance)
and ends in :func:`check_cells`. No ROS here.
"""
import enum
import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np

from .grid import Cell, Grid


class PlanError(enum.StrEnum):
    """Why a plan failed, in Nav2's planner vocabulary (nav2_msgs ComputePathToPose error codes)."""

    START_OUTSIDE_MAP = 'START_OUTSIDE_MAP'
    GOAL_OUTSIDE_MAP = 'GOAL_OUTSIDE_MAP'
    START_OCCUPIED = 'START_OCCUPIED'
    GOAL_OCCUPIED = 'GOAL_OCCUPIED'
    NO_VALID_PATH = 'NO_VALID_PATH'
    TIMEOUT = 'TIMEOUT'
    NO_MAP = 'NO_MAP'


START_OUTSIDE_MAP = PlanError.START_OUTSIDE_MAP
GOAL_OUTSIDE_MAP = PlanError.GOAL_OUTSIDE_MAP
START_OCCUPIED = PlanError.START_OCCUPIED
GOAL_OCCUPIED = PlanError.GOAL_OCCUPIED
#: The codes that are the request's fault (bad input), not the map's.
ENDPOINT_ERRORS = (START_OUTSIDE_MAP, GOAL_OUTSIDE_MAP, START_OCCUPIED, GOAL_OCCUPIED)


@dataclass(frozen=True)
class Endpoints:
    """Both cells when ``code`` is None; else the Nav2 code and a one-line message."""

    code: Optional[PlanError]
    message: str = ''
    start: Optional[Cell] = None
    goal: Optional[Cell] = None


def check_cells(grid: Grid, start: Cell, goal: Cell) -> Endpoints:
    """Return both cells when each lies on a free cell of ``grid``; else the Nav2 code and one line why."""
    for name, cell in (('start', start), ('goal', goal)):
        if not grid.in_bounds(cell):
            return Endpoints(PlanError[f'{name.upper()}_OUTSIDE_MAP'],
                             f'the {name} {list(cell)} is outside the {grid.width}x{grid.height} map')
        if not grid.is_free(cell):
            return Endpoints(PlanError[f'{name.upper()}_OCCUPIED'], f'the {name} cell {list(cell)} is an obstacle')
    return Endpoints(None, '', tuple(start), tuple(goal))


def _xy(x: float, y: float) -> str:
    """Format a point for a message: three significant digits, so 1e300 stays short."""
    return f'({x:.3g}, {y:.3g})'


def nonfinite_pose(name: str, position: Sequence[float], orientation: Sequence[float]) -> Optional[Endpoints]:
    """Return START/GOAL_OUTSIDE_MAP if any coordinate of a pose (x, y, z; qx, qy, qz, qw) is NaN or infinite."""
    for label, values in (('position', position), ('orientation', orientation)):
        for axis, value in zip('xyzw' if label == 'orientation' else 'xyz', values):
            if not math.isfinite(value):
                return Endpoints(PlanError[f'{name.upper()}_OUTSIDE_MAP'],
                                 f'{name} {label}.{axis} is {value}, not a finite number')
    return None


def _cell(grid: Grid, x: float, y: float) -> Optional[Cell]:
    """Return the cell under (x, y), also outside the map; None for a point that is not finite."""
    if not (math.isfinite(x) and math.isfinite(y)):
        return None
    return grid.cell_at(x, y)


def goal_within_tolerance(grid: Grid, x: float, y: float, tolerance: float) -> Optional[Cell]:
    """Return the free cell nearest to (x, y) whose centre lies within ``tolerance`` metres (Nav2 semantics).

    The cell under the point if it is free; the search covers only cells of the
    map, so any tolerance (even an infinite one) ends.
    """
    cell = _cell(grid, x, y)
    if cell is None:
        return None
    if grid.is_free(cell):
        return cell
    if not tolerance > 0.0:          # also NaN
        return None
    cx, cy = cell
    reach = tolerance / grid.resolution + 1.0          # cells; may be infinite: clip to the map
    x0, x1 = int(max(0.0, cx - reach)), int(min(grid.width, cx + reach + 1.0))
    y0, y1 = int(max(0.0, cy - reach)), int(min(grid.height, cy + reach + 1.0))
    if x0 >= x1 or y0 >= y1:
        return None
    gx, gy = np.mgrid[x0:x1, y0:y1]          # x-major, as the reference loop: same cell on ties
    # cell centres in the map frame (the grid's origin may be rotated)
    ox, oy, yaw = grid.origin
    lx, ly = (gx + 0.5) * grid.resolution, (gy + 0.5) * grid.resolution
    px = ox + math.cos(yaw) * lx - math.sin(yaw) * ly
    py = oy + math.sin(yaw) * lx + math.cos(yaw) * ly
    d = np.hypot(px - x, py - y)
    d[grid.occupied[y0:y1, x0:x1].T | (d > tolerance)] = np.inf
    index = int(np.argmin(d))                # the first of equal distances
    if not math.isfinite(d.flat[index]):
        return None
    return int(gx.flat[index]), int(gy.flat[index])


def check_request(grid: Grid, start: Tuple[float, float], goal: Tuple[float, float], tolerance: float = 0.0,
                  start_frame: str = '', goal_frame: str = '') -> Endpoints:
    """Return the start and goal cells of a plan request, or why it cannot be planned.

    A frame other than the map's (or '') is outside the map (there is no tf
    here); an occupied goal moves to the nearest free cell within ``tolerance``.
    The cells are then checked by :func:`check_cells` (the start first); a point
    outside the map is named by its coordinates, not its cell.
    """
    for frame, name in ((start_frame, 'start'), (goal_frame, 'goal')):
        if frame not in ('', grid.frame_id):
            return Endpoints(PlanError[f'{name.upper()}_OUTSIDE_MAP'], f'{name} is in frame {frame!r}, plans are '
                             f'in {grid.frame_id!r} (no tf here)')
    (sx, sy), (gx, gy) = start, goal
    outside = (-1, -1)                   # a point that is not finite has no cell: outside the map
    start_cell = _cell(grid, sx, sy) or outside
    goal_cell = goal_within_tolerance(grid, gx, gy, max(float(tolerance), 0.0)) or _cell(grid, gx, gy) or outside
    ends = check_cells(grid, start_cell, goal_cell)
    if ends.code is START_OUTSIDE_MAP:
        return Endpoints(START_OUTSIDE_MAP, f'start {_xy(sx, sy)} is outside the map')
    if ends.code is GOAL_OUTSIDE_MAP:
        return Endpoints(GOAL_OUTSIDE_MAP, f'goal {_xy(gx, gy)} is outside the map')
    if ends.code is GOAL_OCCUPIED:
        return Endpoints(GOAL_OCCUPIED, f'{ends.message} and no free cell lies within the tolerance of '
                         f'{tolerance:.3g} m')
    return ends
