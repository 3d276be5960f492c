"""Start and goal of a plan request (map-frame points) turned into cells, or Nav2's reason why not.

The planner's own check (``aco._check_endpoints``) works on cells; this one
works on what a nav_msgs/srv/GetPlan request carries: frames, points and a
goal tolerance. The codes are Nav2's planner vocabulary (the upper-case form
of ``aco.REASONS``). No ROS here.
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np

from .grid import Cell, Grid

START_OUTSIDE_MAP = 'START_OUTSIDE_MAP'
GOAL_OUTSIDE_MAP = 'GOAL_OUTSIDE_MAP'
START_OCCUPIED = 'START_OCCUPIED'
GOAL_OCCUPIED = 'GOAL_OCCUPIED'


@dataclass(frozen=True)
class Endpoints:
    """Both cells when ``code`` is None; else the Nav2 code and a one-line message."""

    code: Optional[str]
    message: str = ''
    start: Optional[Cell] = None
    goal: Optional[Cell] = None


def check_cells(grid: Grid, start: Cell, goal: Cell) -> Endpoints:
    """Return both cells when each lies on a free cell of ``grid``; else the Nav2 code and one line why."""
    for name, cell in (('start', start), ('goal', goal)):
        if not grid.in_bounds(cell):
            return Endpoints(f'{name.upper()}_OUTSIDE_MAP',
                             f'the {name} {list(cell)} is outside the {grid.width}x{grid.height} map')
        if not grid.is_free(cell):
            return Endpoints(f'{name.upper()}_OCCUPIED', f'the {name} cell {list(cell)} is an obstacle')
    return Endpoints(None, '', tuple(start), tuple(goal))


def _xy(x: float, y: float) -> str:
    """Format a point for a message: three significant digits, so 1e300 stays short."""
    return f'({x:.3g}, {y:.3g})'


def nonfinite_pose(name: str, position: Sequence[float], orientation: Sequence[float]) -> Optional[Endpoints]:
    """Return START/GOAL_OUTSIDE_MAP if any coordinate of a pose (x, y, z; qx, qy, qz, qw) is NaN or infinite."""
    for label, values in (('position', position), ('orientation', orientation)):
        for axis, value in zip('xyzw' if label == 'orientation' else 'xyz', values):
            if not math.isfinite(value):
                return Endpoints(f'{name.upper()}_OUTSIDE_MAP',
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
    """
    for frame, name in ((start_frame, 'start'), (goal_frame, 'goal')):
        if frame not in ('', grid.frame_id):
            return Endpoints(f'{name.upper()}_OUTSIDE_MAP', f'{name} is in frame {frame!r}, plans are in '
                             f'{grid.frame_id!r} (no tf here)')
    (sx, sy), (gx, gy) = start, goal
    start_cell = _cell(grid, sx, sy)
    if start_cell is None or not grid.in_bounds(start_cell):
        return Endpoints(START_OUTSIDE_MAP, f'start {_xy(sx, sy)} is outside the map')
    if not grid.is_free(start_cell):
        return Endpoints(START_OCCUPIED, f'start cell {list(start_cell)} is an obstacle')
    goal_cell = goal_within_tolerance(grid, gx, gy, max(float(tolerance), 0.0))
    if goal_cell is None:
        under = _cell(grid, gx, gy)
        if under is None or not grid.in_bounds(under):
            return Endpoints(GOAL_OUTSIDE_MAP, f'goal {_xy(gx, gy)} is outside the map')
        return Endpoints(GOAL_OCCUPIED, f'goal cell {list(under)} is an obstacle and no free cell lies '
                         f'within the tolerance of {tolerance:.3g} m')
    return Endpoints(None, '', start_cell, goal_cell)
