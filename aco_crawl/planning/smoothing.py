"""Path optimisations of thesis Fig. 4.4, and shortening: pure functions over a path of cells.

* ``straighten_double_steers`` (Fig. 4.4 a): where the path steps off a straight
  line and back (a right-then-left double steer, cells a, m, b with b two
  squares from a along an axis), m is replaced by the square between a and b.
* ``cut_right_angles`` (Fig. 4.4 b): where the path makes a 90° turn (a, m, b
  with b diagonal to a), m is dropped and the robot moves diagonally.
* ``shortcut``: from each cell, jump to the latest later path cell that is a
  neighbour (removes detours and loops; Fig. 4.4 b is its shortest case).

Each change is made only where the new path stays legal under the MoveRules
(free cells, corner rule, heading limit from ``start_heading_deg``) and visits no
cell twice; none makes a path longer in steps or in Euclidean length.
"""
from __future__ import annotations

from typing import List, Optional, Sequence

from .grid import DIRECTIONS, Cell, Grid, MoveRules, direction_of


def _heading_before(path: Sequence[Cell], index: int, start_heading_deg: Optional[float]) -> Optional[float]:
    """Return the robot's heading on arriving at path[index] (the start heading at index 0)."""
    if index == 0:
        return start_heading_deg
    return 45.0 * direction_of(path[index - 1], path[index])


def _moves_legal(grid: Grid, path: Sequence[Cell], first: int, last: int, rules: MoveRules,
                 start_heading_deg: Optional[float]) -> bool:
    """Whether the moves path[m] -> path[m + 1], first <= m <= last, obey the rules."""
    for m in range(max(first, 0), min(last, len(path) - 2) + 1):
        a, b = path[m], path[m + 1]
        delta = (b[0] - a[0], b[1] - a[1])
        if delta not in DIRECTIONS:
            return False
        k = DIRECTIONS.index(delta)
        if not rules.step_allowed(grid, a, k):
            return False
        if not rules.turn_allowed(_heading_before(path, m, start_heading_deg), k):
            return False
    return True


def straighten_double_steers(grid: Grid, path: Sequence[Cell], rules: MoveRules = MoveRules(),
                             start_heading_deg: Optional[float] = None) -> List[Cell]:
    """Fig. 4.4 a: replace the middle of a step-off-and-back by the square on the straight line."""
    out = list(path)
    on_path = set(out)
    for i in range(1, len(out) - 1):
        a, m, b = out[i - 1], out[i], out[i + 1]
        dx, dy = b[0] - a[0], b[1] - a[1]
        if sorted((abs(dx), abs(dy))) != [0, 2]:
            continue
        mid = (a[0] + dx // 2, a[1] + dy // 2)
        if mid == m or mid in on_path or not grid.is_free(mid):
            continue
        trial = out[:i] + [mid] + out[i + 1:]
        if _moves_legal(grid, trial, i - 1, i + 1, rules, start_heading_deg):
            out = trial
            on_path.discard(m)
            on_path.add(mid)
    return out


def cut_right_angles(grid: Grid, path: Sequence[Cell], rules: MoveRules = MoveRules(),
                     start_heading_deg: Optional[float] = None) -> List[Cell]:
    """Fig. 4.4 b: drop the corner square of a 90° turn, moving diagonally instead."""
    out = list(path)
    i = 1
    while i < len(out) - 1:
        a, b = out[i - 1], out[i + 1]
        if abs(b[0] - a[0]) == 1 and abs(b[1] - a[1]) == 1:
            trial = out[:i] + out[i + 1:]
            if _moves_legal(grid, trial, i - 1, i, rules, start_heading_deg):
                out = trial
                continue
        i += 1
    return out


def shortcut(grid: Grid, path: Sequence[Cell], rules: MoveRules = MoveRules(),
             start_heading_deg: Optional[float] = None) -> List[Cell]:
    """From each cell jump to the latest neighbouring path cell the rules allow (turn in and out)."""
    where = {cell: i for i, cell in enumerate(path)}
    if len(where) != len(path):
        raise ValueError('shortcut needs a path that visits no cell twice')
    out: List[Cell] = []
    i = 0
    heading = start_heading_deg
    while i < len(path):
        cell = path[i]
        out.append(cell)
        if i == len(path) - 1:
            break
        best_j = i + 1
        for k in rules.moves(grid, cell, heading):
            dx, dy = DIRECTIONS[k]
            j = where.get((cell[0] + dx, cell[1] + dy), -1)
            if j <= best_j:
                continue
            if j < len(path) - 1 and not rules.turn_allowed(45.0 * k, direction_of(path[j], path[j + 1])):
                continue
            best_j = j
        heading = 45.0 * direction_of(cell, path[best_j])
        i = best_j
    return out


def optimise(grid: Grid, path: Sequence[Cell], rules: MoveRules = MoveRules(),
             start_heading_deg: Optional[float] = None) -> List[Cell]:
    """Apply Fig. 4.4 b, Fig. 4.4 a and shortcut until none changes the path any more."""
    current = list(path)
    while True:
        improved = cut_right_angles(grid, current, rules, start_heading_deg)
        improved = straighten_double_steers(grid, improved, rules, start_heading_deg)
        improved = shortcut(grid, improved, rules, start_heading_deg)
        if improved == current:
            return current
        current = improved
