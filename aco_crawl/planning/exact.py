"""Exact reference planner: Dijkstra over (cell, heading) states.

Used by the tests, the benchmarks, the study and ``aco-crawl plan --plot`` as the
optimum to compare the ACO planner against (the planner proves a goal unreachable
with its own compiled check over the same states). With a heading limit the state is
the cell and the direction of the last move, so the search is exact for the move
rules of grid.MoveRules. It may in principle revisit a cell with another heading,
which an ant never does; its answer is then a lower bound (on the shipped boards
the optimal paths are simple).
"""
from __future__ import annotations

import heapq
import math
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from .grid import DIRECTIONS, Cell, Grid, MoveRules

START = -1   # pseudo-direction of the start state
_State = Tuple[Cell, int]


def _heading(state: _State, start_heading_deg: Optional[float]) -> Optional[float]:
    return start_heading_deg if state[1] == START else 45.0 * state[1]


def _cost(direction: int, objective: str) -> float:
    if objective == 'steps':
        return 1.0
    dx, dy = DIRECTIONS[direction]
    return math.sqrt(2.0) if dx and dy else 1.0


def _unroll(parents: Dict[_State, Optional[_State]], state: _State) -> List[Cell]:
    cells: List[Cell] = []
    cur: Optional[_State] = state
    while cur is not None:
        cells.append(cur[0])
        cur = parents[cur]
    return cells[::-1]


def shortest_path(grid: Grid, start: Cell, goal: Cell, rules: MoveRules = MoveRules(),
                  start_heading_deg: Optional[float] = None, objective: str = 'steps',
                  first_move_cost: Optional[Callable[[int], float]] = None) -> Optional[List[Cell]]:
    """Return an optimal path from ``start`` to ``goal`` under ``rules``, or None if there is none.

    ``objective`` is ``steps`` (number of moves, thesis §2.3) or ``length``
    (Euclidean, a diagonal counts sqrt 2). ``first_move_cost(k)``, when given,
    is added to a first move in direction k and replaces the start heading's
    limit (any first move, inf refuses one): the reference for the planner's
    turn on the spot (aco.plan_from_heading).
    """
    if objective not in ('steps', 'length'):
        raise ValueError(f'objective must be steps or length, not {objective!r}')
    if not (grid.is_free(start) and grid.is_free(goal)):
        return None
    # Without a heading limit the direction is irrelevant: one state per cell.
    track_heading = rules.max_turn_deg < 180.0
    origin: _State = (start, START)
    parents: Dict[_State, Optional[_State]] = {origin: None}
    best: Dict[_State, float] = {origin: 0.0}
    frontier: List[Tuple[float, int, _State]] = [(0.0, 0, origin)]
    counter = 0
    while frontier:
        dist, _, state = heapq.heappop(frontier)
        if dist > best[state]:
            continue
        cell = state[0]
        if cell == goal:
            return _unroll(parents, state)
        first = state[1] == START and first_move_cost is not None
        for k in rules.moves(grid, cell, None if first else _heading(state, start_heading_deg)):
            dx, dy = DIRECTIONS[k]
            nxt: _State = ((cell[0] + dx, cell[1] + dy), k if track_heading else 0)
            nd = dist + _cost(k, objective) + (first_move_cost(k) if first else 0.0)
            if nd < best.get(nxt, math.inf) - 1e-12:
                best[nxt] = nd
                parents[nxt] = state
                counter += 1
                heapq.heappush(frontier, (nd, counter, nxt))
    return None


def reachable(grid: Grid, start: Cell, goal: Cell, rules: MoveRules = MoveRules(),
              start_heading_deg: Optional[float] = None) -> bool:
    """Whether any path under ``rules`` joins ``start`` to ``goal`` (an exact connectivity check)."""
    return shortest_path(grid, start, goal, rules, start_heading_deg) is not None


def optimum_steps(grid: Grid, start: Cell, goal: Cell, rules: MoveRules = MoveRules(),
                  start_heading_deg: Optional[float] = None) -> Optional[int]:
    """Return the fewest moves from start to goal, or None when the goal is unreachable."""
    path = shortest_path(grid, start, goal, rules, start_heading_deg)
    return None if path is None else len(path) - 1


def is_simple(path: Sequence[Cell]) -> bool:
    """Whether a path visits no cell twice."""
    return len(set(path)) == len(path)
