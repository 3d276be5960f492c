"""Ant Colony Optimization path planner on an occupancy grid (thesis chapter 2), with improvements.

Method (thesis §2.1–2.5; the symbols are the thesis's):

* Pheromone τ lives on cells, τ = τ0 everywhere at the start (§2.4, τ0 = 10).
* Each generation ``ants`` ants walk from the start. From its cell an ant may go
  to the 8-connected neighbours allowed by the move rules (corner rule, heading
  limit of Fig. 4.2/4.3: grid.MoveRules) that it has not visited yet (§2.1). It
  picks the next cell by the pseudo-random proportional rule, eq. (2.1): draw
  q ∈ [0, 1); if q < q0 take the neighbour maximising τ^α·η^β, otherwise draw a
  neighbour with probability τ_i^α η_i^β / Σ τ^α η^β. η_i = 1/h_i with h_i the
  Euclidean distance from cell i to the goal, eq. (2.2); a neighbour that is the
  goal (h = 0, η = ∞) is always taken.
* After the generation every cell evaporates, τ ← τ(1 − ρ) (§2.3), then the
  generation-best and the best-so-far ant (best since the last restart) deposit
  Δτ = Q/J on their cells (Dorigo's elitist update), Q = 1; J is the number of
  squares of the path (thesis) or its Euclidean length (objective ``length``).
* Termination after ``generations`` generations or ``time_limit_s`` (§2.5; the
  limit is checked before every ant, so it holds inside a long generation);
  restart on stagnation and best-of-several executions (§2.5, §4.3).

Improvements, on by default on top of the thesis's values; preset ``thesis``
switches every one of them off (and the output optimisations of §4.1):

* ``progress_heuristic``: η_i = 1/(1.5 + h_i − h_c) with h_c the distance of the
  ant's own cell: the same Euclidean distance, taken relative to the ant, so it
  guides as firmly 100 cells from the goal as next to it (1/h_i differs by under
  1 % between neighbours there). On 128x128 maps it cut the mean excess over
  the optimum from about 4 % to about 1 % and the planning time by half.
* ``dead_ends``: no ant makes a move after which the goal cannot be reached
  (an exact reverse search over (cell, heading) states, so with a heading limit a
  corridor the robot could not turn round in is never entered), and an ant that
  traps itself in its own trail backs out (the cell stays taboo for that ant)
  instead of dying.
* ``normalised_deposit``: Q = ρ·τ0·J_best, so the best ant's deposit balances the
  evaporation at τ0 (with Q = 1 a deposit of about 1/30 beside τ0 = 10 tells the
  ants little until evaporation has brought τ down, some 20 generations).
* ``max_min``: MAX-MIN bounds τ_min ≤ τ ≤ τ_max (Stützle & Hoos), τ_max = Q/(ρ·J_best),
  τ_min = ``tau_min_ratio``·τ_max: the colony keeps exploring.
* ``ant_shortcut``: every arriving ant's path is shortened (a later path cell
  adjacent to an earlier one is jumped to, where the move rules allow) before
  it is scored and deposits — a cheap local search.
* ``walk_limit``: an ant that has made more than ``walk_limit`` times as many
  moves (and back-outs) as the best path so far has cells gives up: it could
  not deposit anyway, and such wanderers are most of the cost of the first,
  exploring generations.
* ``restart_after``: pheromone reset to τ0 after that many generations without
  improvement (stagnation restart; the best path is kept), provided at least as
  many generations remain for the colony to converge again.
* ``optimise_path``: the returned path gets the thesis Fig. 4.4 optimisations and
  the same shortening (smoothing.optimise), each applied only where it stays legal.

Turning on the spot at the start (:func:`plan_from_heading`, what aco_planner
answers): the heading limit binds every move, the first one too (from the
robot's yaw), but the gait can also turn on the spot before it sets off, at
about ω = 15°/s (cpg_gait's full turn, 14–16°/s measured), and it crawls at about
v = 0.1 m/s, so a turn of θ on the spot costs θ/ω·v metres of path (in the
objective's units, metres / cell size: a move counts one cell). The planner weighs
(a) the best path whose first move obeys the heading limit from the start heading
against (b) the best path with any first move plus the cost of the turn on the
spot that faces its first move, and returns the cheaper; a tie goes to (a).
(b) is not planned when (a) costs no more than any path (b) could be (a first move
beyond the limit with its turn, then the straight-line rest); it gets what
remains of ``time_limit_s`` after (a). ``PlanResult.spin_deg`` says which was
chosen: the turn on the spot (b) needs, 0 for (a).

The ant walk runs compiled with numba (``@njit(cache=True)``); without numba, or
with ``ACO_CRAWL_NO_NUMBA=1``, the same functions run as plain Python (slow, same
results). Random numbers come from an MRG32k3a generator carried in the call, so a
plan is a pure function of its inputs and seed: deterministic and thread-safe.
"""
from __future__ import annotations

import math
import os
import threading
import time
from dataclasses import dataclass, field, fields, replace
from typing import Callable, List, NamedTuple, Optional, Tuple

import numpy as np

from .aco_choices import OBJECTIVES, PRESETS
from .endpoints import ENDPOINT_ERRORS, PlanError, check_cells
from .grid import DIRECTIONS, Cell, Grid, MoveRules, direction_of, path_length, path_steps, turn_deg

# ---------------------------------------------------------------------------
# Compilation: numba when available, the same code in Python otherwise.
# ---------------------------------------------------------------------------
USE_NUMBA = os.environ.get('ACO_CRAWL_NO_NUMBA', '') not in ('1', 'true', 'yes')
if USE_NUMBA:
    try:
        from numba import njit as _njit
    except ImportError:          # pragma: no cover - depends on the installation
        USE_NUMBA = False


def _compiled(function):
    return _njit(cache=True, nogil=True)(function) if USE_NUMBA else function


def _inlined(function):
    """Make a kernel helper, inlined into its caller by numba (saves the per-call array reference counting)."""
    return _njit(cache=True, nogil=True, inline='always')(function) if USE_NUMBA else function


# ---------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------
def _meta(help_text: str, lo=None, hi=None) -> dict:
    return {'help': help_text, 'min': lo, 'max': hi}


@dataclass(frozen=True)
class AcoParams:
    """Settings of one planning request; thesis values (§2.4, §2.6.4) and the improvements."""

    ants: int = field(default=100, metadata=_meta('ants per generation (thesis §2.6.4: 100)', 1, None))
    generations: int = field(default=100, metadata=_meta(
        'generations per execution (thesis §2.6.4: 100)', 1, None))
    alpha: float = field(default=2.0, metadata=_meta('pheromone factor α of eq. (2.1) (thesis: 2)', 0.0, None))
    beta: float = field(default=1.0, metadata=_meta('heuristic factor β of eq. (2.1) (thesis: 1)', 0.0, None))
    q0: float = field(default=0.5, metadata=_meta(
        'selection parameter q0 of eq. (2.1): probability of the greedy choice (thesis: 0.5)', 0.0, 1.0))
    rho: float = field(default=0.1, metadata=_meta(
        'evaporation factor ρ in (0, 1], τ <- τ(1 - ρ) each generation (thesis: 0.1)', 0.0, 1.0))
    tau0: float = field(default=10.0, metadata=_meta('initial pheromone τ0 on every cell (thesis: 10)', 0.0, None))
    time_limit_s: float = field(default=0.0, metadata=_meta(
        'planning time limit in seconds over all executions (0 = none)', 0.0, None))
    executions: int = field(default=1, metadata=_meta(
        'independent executions, the best path is kept (thesis §2.5, §4.3)', 1, None))
    objective: str = field(default='steps', metadata=_meta(
        "what is minimised: 'steps' (number of moves, thesis) or 'length' (Euclidean, diagonal √2)"))
    preset: str = field(default='default', metadata=_meta(
        "'default' (improvements on) or 'thesis' (every improvement off); see AcoParams.from_preset"))
    # -- improvements over the thesis (all off in preset 'thesis') -------------
    progress_heuristic: bool = field(default=True, metadata=_meta(
        'improvement: η = 1/(1.5 + h_next - h_here), the distance to the goal relative to the ant, '
        'instead of 1/h_next, whose pull fades far from the goal'))
    dead_ends: bool = field(default=True, metadata=_meta(
        'improvement: never enter cells that cannot reach the goal; ants back out of dead ends'))
    normalised_deposit: bool = field(default=True, metadata=_meta(
        'improvement: deposit Q = ρ·τ0·J_best instead of the thesis Q = 1, so deposits weigh against τ0'))
    max_min: bool = field(default=True, metadata=_meta(
        'improvement: MAX-MIN pheromone bounds τ_min <= τ <= τ_max = Q/(ρ·J_best)'))
    tau_min_ratio: float = field(default=0.05, metadata=_meta(
        'τ_min as a fraction of τ_max when max_min is on', 0.0, 1.0))
    ant_shortcut: bool = field(default=True, metadata=_meta(
        'improvement: shorten every arriving ant path (jump to later adjacent path cells) before scoring'))
    walk_limit: float = field(default=2.0, metadata=_meta(
        "improvement: an ant gives up after this many times the best path's cell count of moves and "
        'back-outs (0 = never)', 0.0, None))
    restart_after: int = field(default=50, metadata=_meta(
        'improvement: reset the pheromone after this many generations without improvement, if as many '
        'remain (0 = never)', 0, None))
    optimise_path: bool = field(default=True, metadata=_meta(
        'apply the thesis Fig. 4.4 optimisations and shortening to the returned path'))

    @classmethod
    def improvement_fields(cls) -> Tuple[str, ...]:
        """Names of the fields preset 'thesis' changes."""
        return tuple(THESIS_OVERRIDES)

    @classmethod
    def from_preset(cls, preset: str = 'default', **overrides) -> 'AcoParams':
        """Return the preset's values with ``overrides`` on top ('thesis': every improvement off)."""
        if preset not in PRESETS:
            raise ValueError(f'preset must be one of {", ".join(PRESETS)}, not {preset!r}')
        unknown = sorted(set(overrides) - {f.name for f in fields(cls)} - {'preset'})
        if unknown:
            raise ValueError(f'unknown ACO parameter {unknown[0]!r}')
        base = dict(THESIS_OVERRIDES) if preset == 'thesis' else {}
        base.update(overrides)
        base['preset'] = preset
        return cls(**base)

    def validate(self) -> None:
        """Raise ValueError with a one-line message if a value is out of range."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ('int', int):
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                    raise ValueError(f'{f.name} must be an integer, not {value!r}')
            elif f.type in ('float', float):
                if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                    raise ValueError(f'{f.name} must be a number, not {value!r}')
                if not math.isfinite(value):
                    raise ValueError(f'{f.name} must be a finite number, not {value!r}')
            elif f.type in ('bool', bool):
                if not isinstance(value, (bool, np.bool_)):
                    raise ValueError(f'{f.name} must be true or false, not {value!r}')
                continue
            else:
                continue
            lo, hi = f.metadata['min'], f.metadata['max']
            if lo is not None and value < lo:
                raise ValueError(f'{f.name} must be at least {lo}, not {value}')
            if hi is not None and value > hi:
                raise ValueError(f'{f.name} must be at most {hi}, not {value}')
        if self.rho <= 0.0:
            raise ValueError(f'rho must be in (0, 1], not {self.rho}')
        if self.tau0 <= 0.0:
            raise ValueError(f'tau0 must be positive, not {self.tau0}')
        if self.objective not in OBJECTIVES:
            raise ValueError(f'objective must be one of {", ".join(OBJECTIVES)}, not {self.objective!r}')
        if self.preset not in PRESETS:
            raise ValueError(f'preset must be one of {", ".join(PRESETS)}, not {self.preset!r}')


# Preset 'thesis': the colony of thesis chapter 2 exactly as §2.1-2.5 describe it.
THESIS_OVERRIDES = {
    'progress_heuristic': False,
    'dead_ends': False,
    'normalised_deposit': False,
    'max_min': False,
    'ant_shortcut': False,
    'restart_after': 0,
    'walk_limit': 0.0,
    'optimise_path': False,
}


# ---------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------
@dataclass
class PlanResult:
    """What a planning request produced; ``reason`` uses Nav2's planner error vocabulary."""

    found: bool
    path: List[Cell]
    steps: int
    length: float
    generations: int               # generations run (of the execution that gave the path)
    best_generation: int           # generation where that path's colony best was first found (-1: none)
    elapsed_s: float               # planning time only
    history_best: List[float]      # generation-best objective per generation (nan: no ant arrived)
    history_mean: List[float]      # mean objective of the arriving ants per generation
    reason: str = ''               # '' on success, else a PlanError (Nav2's code)
    message: str = ''
    objective: str = 'steps'
    colony_steps: int = -1         # steps of the colony's best before the output optimisations
    executions: int = 0            # executions run
    restarts: int = 0              # stagnation restarts (all executions)
    seed: int = 0
    spin_deg: float = 0.0          # turn on the spot (deg, + left) before the first move; 0: within the limit
    #: The colony's pheromone τ on every cell at the end (of the execution that gave the answer), flat,
    #: index y·width + x; None when no colony ran (an endpoint error, start == goal, no move).
    pheromone: Optional[np.ndarray] = field(default=None, repr=False, compare=False)

    def to_json(self) -> dict:
        """Return a JSON-ready dict (NaN becomes null)."""
        def clean(values):
            return [None if not math.isfinite(v) else round(float(v), 6) for v in values]
        return {
            'found': self.found,
            'path': [[int(x), int(y)] for x, y in self.path],
            'steps': self.steps,
            'length': round(self.length, 6),
            'generations': self.generations,
            'best_generation': self.best_generation,
            'elapsed_s': round(self.elapsed_s, 6),
            'history': {'best': clean(self.history_best), 'mean': clean(self.history_mean)},
            'reason': str(self.reason),
            'message': self.message,
            'objective': self.objective,
            'colony_steps': self.colony_steps,
            'executions': self.executions,
            'restarts': self.restarts,
            'seed': self.seed,
            'spin_deg': round(self.spin_deg, 6),
        }


# ---------------------------------------------------------------------------
# Random numbers: MRG32k3a (L'Ecuyer 1999), int64 arithmetic without overflow,
# identical in numba and in Python.
# ---------------------------------------------------------------------------
_M1, _M2 = 4294967087, 4294944443


@_inlined
def _uniform(s):
    """Next uniform in (0, 1) from the state s (int64[6]), advanced in place."""
    p1 = (1403580 * s[1] - 810728 * s[0]) % 4294967087
    s[0] = s[1]
    s[1] = s[2]
    s[2] = p1
    p2 = (527612 * s[5] - 1370589 * s[3]) % 4294944443
    s[3] = s[4]
    s[4] = s[5]
    s[5] = p2
    d = p1 - p2
    if d <= 0:
        d += 4294967087
    return d * 2.328306549295727688e-10


def _rng_state(seed: int, execution: int) -> np.ndarray:
    words = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(seed) >> 32 & 0xFFFFFFFF,
                                    execution]).generate_state(6, np.uint64)
    state = np.array([int(w) % (_M1 - 1) + 1 for w in words[:3]]
                     + [int(w) % (_M2 - 1) + 1 for w in words[3:]], dtype=np.int64)
    return state


# ---------------------------------------------------------------------------
# Compiled kernels. Cells are flat indices c = y * width + x; nbr[c, k] is the
# cell reached from c in direction k, or -1 when the move is not allowed (obstacle,
# border, corner rule); turn_ok[h, k] says whether direction k may follow heading
# h (h = 8: the start, whose heading comes from the request).
# ---------------------------------------------------------------------------
START_HEADING = 8

# A colony's state between kernel calls, packed into two arrays (numba passes arrays
# by reference, so the kernel updates them in place): the slots of ``ints`` ...
STAMP = 0                   # the last ant's stamp (visited[c] == stamp: the ant has been on c)
BEST_SIZE = 1               # cell count of the best path so far (0: none yet)
RESTART_BEST_SIZE = 2       # cell count of the best path since the last restart (0: none)
STAGNATION = 3              # generations without improvement of the restart-best
BEST_GENERATION = 4         # generation that found the best path (-1: none)
RESTARTS = 5                # stagnation restarts so far
N_INTS = 6
# ... and of ``floats``: (objective, tie-break) of the best and of the restart-best path
BEST_OBJ, BEST_TIE, RESTART_BEST_OBJ, RESTART_BEST_TIE = 0, 1, 2, 3
N_FLOATS = 4
# Offset of the progress heuristic: above sqrt 2 (the largest step towards the goal)
# so η stays positive; 1.5 was best of 1.45/1.5/1.75/2 on 128x128 maps, 25 % obstacles
# (bench/bench_planner.py), with no loss on the 18x18 maps.
PROGRESS_OFFSET = 1.5


@_compiled
def _live_moves(nbr, turn_ok, goal):
    """Find the live moves: a reverse search over (cell, heading) states.

    Bit k of moves[c]: the move from c in direction k is allowed and the goal can still be
    reached after it (arriving with heading k; the no-revisit rule ignored, so this never
    removes a move of a real path).
    """
    n = nbr.shape[0]
    live = np.zeros((n, 8), dtype=np.bool_)
    queue = np.empty(n * 8, dtype=np.int64)
    for k in range(8):
        live[goal, k] = True
        queue[k] = goal * 8 + k
    head, tail = 0, 8
    while head < tail:
        m = queue[head] // 8
        k = queue[head] % 8
        head += 1
        c = nbr[m, (k + 4) % 8]        # moves are reversible: the cell that reaches m in direction k
        if c < 0:
            continue
        for h in range(8):
            if turn_ok[h, k] and not live[c, h]:
                live[c, h] = True
                queue[tail] = c * 8 + h
                tail += 1
    moves = np.zeros(n, dtype=np.int64)
    for c in range(n):
        for k in range(8):
            m = nbr[c, k]
            if m >= 0 and live[m, k]:
                moves[c] |= 1 << k
    return moves


def plain_moves(nbr: np.ndarray) -> np.ndarray:
    """Bit k of moves[c]: the move from c in direction k is allowed (dead ends included)."""
    return ((nbr >= 0) * (1 << np.arange(8, dtype=np.int64))).sum(axis=1).astype(np.int64)


def turn_masks(turn_ok: np.ndarray) -> np.ndarray:
    """Bit k of turns[h]: direction k may follow heading h (h = 8: the start)."""
    return (turn_ok * (1 << np.arange(8, dtype=np.int64))).sum(axis=1).astype(np.int64)


def offsets(width: int) -> np.ndarray:
    """Flat index step of each direction."""
    return np.array([dx + dy * width for dx, dy in DIRECTIONS], dtype=np.int64)


@_inlined
def _walk(moves, steps, turns, offset, weights, start, goal, q0, backtrack, rng,
          visited, stamp, path, heading, cand, cand_w, budget):
    """One ant from start (eq. 2.1 at each step).

    Returns (cells, loops): the path's cell count (0 if the ant failed), and whether
    a path cell is a neighbour of an earlier one other than its predecessor (only
    then can ``_shortcut`` shorten the path). path[i] is the i-th cell, heading[i]
    the direction of the move into it (8 for the start); visited[c] == stamp marks
    the cells this ant has been on.
    """
    path[0] = start
    heading[0] = START_HEADING
    visited[start] = stamp
    size = 1
    loops = False
    while True:
        budget -= 1
        if budget < 0:
            return 0, False
        c = path[size - 1]
        previous = path[size - 2] if size > 1 else -1
        if c == goal:
            near = steps[c]
            for k in range(8):
                if (near >> k) & 1:
                    m = c + offset[k]
                    if visited[m] == stamp and m != previous:
                        loops = True
            return size, loops
        near = steps[c]
        allowed = moves[c] & turns[heading[size - 1]]
        count = 0
        chosen = -1
        best = 0
        total = 0.0
        for k in range(8):
            if not (near >> k) & 1:
                continue
            m = c + offset[k]
            if visited[m] == stamp:
                if m != previous:
                    loops = True
                continue
            if not (allowed >> k) & 1:
                continue
            if m == goal:                      # η = 1/0: the goal wins every draw
                chosen = k
                continue
            w = weights[c, k]
            cand[count] = k
            cand_w[count] = w
            total += w
            if w > cand_w[best]:
                best = count
            count += 1
        if chosen < 0:
            if count == 0:
                if backtrack and size > 1:     # dead end: back out, the cell stays taboo
                    size -= 1
                    continue
                return 0, False
            q = _uniform(rng)
            if q < q0:                         # exploitation: argmax τ^α η^β
                chosen = cand[best]
            else:                              # biased exploration: P(S_i) of eq. (2.1)
                r = (q - q0) / (1.0 - q0)      # q given q >= q0 is uniform again
                if total > 0.0:
                    target = r * total
                    pick = count - 1
                    acc = 0.0
                    for i in range(count):
                        acc += cand_w[i]
                        if acc >= target:
                            pick = i
                            break
                else:                          # all weights underflowed: uniform
                    pick = min(int(r * count), count - 1)
                chosen = cand[pick]
        m = c + offset[chosen]
        path[size] = m
        heading[size] = chosen
        visited[m] = stamp
        size += 1


@_inlined
def _shortcut(moves, turns, offset, path, heading, size, where, mark, stamp):
    """Shorten a path in place; return the new size.

    From each cell jump to the latest adjacent path cell the move rules allow (the turn
    into it and the turn out of it).
    """
    if size <= 2:
        return size
    for i in range(size):
        where[path[i]] = i
        mark[path[i]] = stamp
    out = 0
    i = 0
    h = START_HEADING
    while True:
        c = path[i]
        path[out] = c
        heading[out] = h
        out += 1
        if i == size - 1:
            return out
        best_j = i + 1
        best_k = heading[i + 1]
        allowed = moves[c] & turns[h]
        for k in range(8):
            if not (allowed >> k) & 1:
                continue
            m = c + offset[k]
            if mark[m] != stamp:
                continue
            j = where[m]
            if j <= best_j or j >= size:
                continue
            if j < size - 1 and not (turns[k] >> heading[j + 1]) & 1:
                continue
            best_j = j
            best_k = k
        h = best_k
        i = best_j


@_inlined
def _score(heading, size, steps_objective):
    """(objective, tie-break) of a path: (steps, length) or (length, steps)."""
    diagonals = 0
    for i in range(1, size):
        if heading[i] % 2 == 1:
            diagonals += 1
    steps = size - 1
    length = (steps - diagonals) + diagonals * 1.4142135623730951
    if steps_objective:
        return float(steps), length
    return length, float(steps)


@_compiled
def _colony(first_gen, last_gen, generations, moves, steps, turns, offset, eta_beta, start, goal,
            ants, alpha, q0, rho, tau0, backtrack, shortcut, max_min, tau_min_ratio,
            normalised, restart_after, walk_limit, steps_objective,
            tau, rng, visited, where, mark, ints, floats,
            path, heading, gen_path, best_path, rb_path, hist_best, hist_mean, stop):
    """Run generations first_gen .. last_gen - 1 of one colony, resuming from its state; return the next one.

    ``ints`` and ``floats`` hold the colony's state, slots named STAMP .. RESTARTS and
    BEST_OBJ .. RESTART_BEST_TIE above. ``stop[0]`` != 0 (set by the time limit's
    timer thread) ends the run after the ant that is walking: the ants of that
    generation so far still count for the best path, nothing else of it is done.
    """
    n = tau.shape[0]
    tau_alpha = np.empty(n, dtype=np.float64)
    weights = np.empty((n, 8), dtype=np.float64)
    cand = np.empty(8, dtype=np.int64)
    cand_w = np.empty(8, dtype=np.float64)
    for g in range(first_gen, last_gen):
        # τ^α η^β of every move, once per generation
        for c in range(n):
            if alpha == 1.0:
                tau_alpha[c] = tau[c]
            elif alpha == 2.0:
                tau_alpha[c] = tau[c] * tau[c]
            else:
                tau_alpha[c] = tau[c] ** alpha
        for c in range(n):
            for k in range(8):
                if eta_beta[c, k] > 0.0:
                    weights[c, k] = tau_alpha[c + offset[k]] * eta_beta[c, k]
                else:
                    weights[c, k] = 0.0
        gen_size = 0
        gen_obj = np.inf
        gen_tie = np.inf
        total = 0.0
        arrived = 0
        # walk limit: moves and back-outs allowed per ant, from the best path so far
        budget = int(walk_limit * ints[BEST_SIZE]) if walk_limit > 0.0 and ints[BEST_SIZE] > 0 else 1 << 40
        halted = False
        for _ in range(ants):
            if stop[0] != 0:
                halted = True
                break
            ints[STAMP] += 1
            stamp = ints[STAMP]
            size, loops = _walk(moves, steps, turns, offset, weights, start, goal, q0, backtrack, rng,
                                visited, stamp, path, heading, cand, cand_w,
                                budget)
            if size == 0:
                continue
            if shortcut and loops:
                size = _shortcut(moves, turns, offset, path, heading, size, where, mark, stamp)
            obj, tie = _score(heading, size, steps_objective)
            arrived += 1
            total += obj
            if obj < gen_obj or (obj == gen_obj and tie < gen_tie):
                gen_obj = obj
                gen_tie = tie
                gen_size = size
                gen_path[:size] = path[:size]
        if arrived == 0:
            hist_best[g] = np.nan
            hist_mean[g] = np.nan
        else:
            hist_best[g] = gen_obj
            hist_mean[g] = total / arrived
            if gen_obj < floats[BEST_OBJ] or (gen_obj == floats[BEST_OBJ] and gen_tie < floats[BEST_TIE]):
                floats[BEST_OBJ] = gen_obj
                floats[BEST_TIE] = gen_tie
                ints[BEST_SIZE] = gen_size
                best_path[:gen_size] = gen_path[:gen_size]
                ints[BEST_GENERATION] = g
            if gen_obj < floats[RESTART_BEST_OBJ] or (gen_obj == floats[RESTART_BEST_OBJ]
                                                      and gen_tie < floats[RESTART_BEST_TIE]):
                floats[RESTART_BEST_OBJ] = gen_obj
                floats[RESTART_BEST_TIE] = gen_tie
                ints[RESTART_BEST_SIZE] = gen_size
                rb_path[:gen_size] = gen_path[:gen_size]
                ints[STAGNATION] = 0
            else:
                ints[STAGNATION] += 1
        if halted:
            return g + 1
        if arrived == 0 and ints[RESTART_BEST_SIZE] > 0:
            ints[STAGNATION] += 1
        # evaporation on every cell (§2.3)
        for c in range(n):
            tau[c] *= 1.0 - rho
        # elitist deposit Δτ = Q/J by the generation-best and the (restart-)best ant
        if ints[RESTART_BEST_SIZE] > 0:
            j_best = floats[RESTART_BEST_OBJ] if not steps_objective else float(ints[RESTART_BEST_SIZE])
            q = rho * tau0 * j_best if normalised else 1.0
            if arrived > 0:
                j_gen = gen_obj if not steps_objective else float(gen_size)
                d = q / j_gen
                for i in range(gen_size):
                    tau[gen_path[i]] += d
            d = q / j_best
            for i in range(ints[RESTART_BEST_SIZE]):
                tau[rb_path[i]] += d
            if max_min:
                tau_max = q / (rho * j_best)
                tau_min = tau_min_ratio * tau_max
                for c in range(n):
                    if tau[c] > tau_max:
                        tau[c] = tau_max
                    elif tau[c] < tau_min:
                        tau[c] = tau_min
        # stagnation restart (§2.5), when enough generations remain to converge again
        if restart_after > 0 and ints[STAGNATION] >= restart_after and generations - 1 - g >= restart_after:
            for c in range(n):
                tau[c] = tau0
            ints[RESTART_BEST_SIZE] = 0
            ints[STAGNATION] = 0
            floats[RESTART_BEST_OBJ] = np.inf
            floats[RESTART_BEST_TIE] = np.inf
            ints[RESTARTS] += 1
    return last_gen


# ---------------------------------------------------------------------------
# Problem tables
# ---------------------------------------------------------------------------
def neighbour_table(grid: Grid, rules: MoveRules) -> np.ndarray:
    """nbr[c, k]: flat index of the cell reached from c in direction k, -1 if the rules refuse."""
    h, w = grid.height, grid.width
    free = np.zeros((h + 2, w + 2), dtype=bool)
    free[1:-1, 1:-1] = ~grid.occupied
    index = np.full((h + 2, w + 2), -1, dtype=np.int64)
    index[1:-1, 1:-1] = np.arange(h * w).reshape(h, w)
    table = np.full((h * w, 8), -1, dtype=np.int64)

    def shifted(a, sx, sy):
        return a[1 + sy:h + 1 + sy, 1 + sx:w + 1 + sx]

    for k, (dx, dy) in enumerate(DIRECTIONS):
        ok = shifted(free, dx, dy).copy()
        if dx and dy:
            side_a, side_b = shifted(free, dx, 0), shifted(free, 0, dy)
            ok &= (side_a & side_b) if rules.corner_rule == 'strict' else (side_a | side_b)
        ok &= free[1:-1, 1:-1]
        table[:, k] = np.where(ok, shifted(index, dx, dy), -1).ravel()
    return table


def turn_table(rules: MoveRules, start_heading_deg: Optional[float]) -> np.ndarray:
    """turn_ok[h, k]: may a move in direction k follow heading h (row 8: the start heading)."""
    table = np.ones((9, 8), dtype=np.bool_)
    for k in range(8):
        for h in range(8):
            table[h, k] = rules.turn_allowed(45.0 * h, k)
        table[START_HEADING, k] = rules.turn_allowed(start_heading_deg, k)
    return table


def heuristic_table(grid: Grid, goal: Cell, beta: float, steps: np.ndarray, progress: bool) -> np.ndarray:
    """eta[c, k] = η^β of the move from c in direction k (0 where there is no move).

    Thesis, eq. (2.2): η = 1/h_i, h_i the Euclidean distance from the cell entered to
    the goal. ``progress``: η = 1/(PROGRESS_OFFSET + h_i - h_c), the same distance
    taken relative to the ant's cell c, so the pull towards the goal does not fade
    far from it. The goal itself is not weighed: the walk takes it when it can.
    """
    n = grid.width * grid.height
    ys, xs = np.mgrid[0:grid.height, 0:grid.width]
    h = np.hypot(xs - goal[0], ys - goal[1]).ravel()
    has_move = ((steps[:, None] >> np.arange(8)) & 1) > 0
    target = np.where(has_move, np.arange(n)[:, None] + offsets(grid.width)[None, :], 0)
    denominator = (PROGRESS_OFFSET + h[target] - h[:, None]) if progress else h[target]
    ok = has_move & (denominator > 0)
    eta = np.divide(1.0, denominator, out=np.zeros((n, 8)), where=ok)
    return np.ascontiguousarray(eta ** beta * ok)


# ---------------------------------------------------------------------------
# Planning
# ---------------------------------------------------------------------------
def _failure(reason: str, message: str, t0: float, params: AcoParams, seed: int,
             generations: int = 0, history=((), ()), pheromone: Optional[np.ndarray] = None) -> PlanResult:
    return PlanResult(False, [], 0, 0.0, generations, -1, time.perf_counter() - t0,
                      list(history[0]), list(history[1]), reason, message, params.objective,
                      seed=seed, pheromone=pheromone)


def _as_cell(value, name: str) -> Cell:
    try:
        x, y = value
        cell = (int(x), int(y))
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a cell (x, y), not {value!r}') from None
    if cell != (x, y):
        raise ValueError(f'{name} must have integer coordinates, not {value!r}')
    return cell


class KernelTables(NamedTuple):
    """The problem as the kernels see it: flat cell indices, move bit masks (module comment above)."""

    moves: np.ndarray         # int64[n]: bit k, the ant may move in direction k (dead ends removed or not)
    steps: np.ndarray         # int64[n]: bit k, the move rules allow direction k (plain_moves)
    turns: np.ndarray         # int64[9]: bit k of turns[h], direction k may follow heading h (turn_masks)
    offset: np.ndarray        # int64[8]: flat index step of each direction (offsets)
    eta_beta: np.ndarray      # float64[n, 8]: η^β of each move (heuristic_table)
    start: int                # flat index of the start cell
    goal: int                 # flat index of the goal cell


class _Execution:
    """The state of one colony (one execution), advanced generation by generation."""

    def __init__(self, tables: KernelTables, params: AcoParams, seed: int, index: int):
        self.tables = tables
        self.params = params
        n = tables.moves.shape[0]
        self.tau = np.full(n, params.tau0, dtype=np.float64)
        self.rng = _rng_state(seed, index)
        self.visited = np.zeros(n, dtype=np.int64)
        self.where = np.zeros(n, dtype=np.int64)
        self.mark = np.zeros(n, dtype=np.int64)
        self.ints = np.zeros(N_INTS, dtype=np.int64)
        self.ints[BEST_GENERATION] = -1
        self.floats = np.full(N_FLOATS, np.inf, dtype=np.float64)
        self.path = np.zeros(n, dtype=np.int64)
        self.heading = np.zeros(n, dtype=np.int64)
        self.gen_path = np.zeros(n, dtype=np.int64)
        self.best_path = np.zeros(n, dtype=np.int64)
        self.rb_path = np.zeros(n, dtype=np.int64)
        self.hist_best = np.full(params.generations, np.nan)
        self.hist_mean = np.full(params.generations, np.nan)
        self.done = 0
        #: Set to 1 by the time limit's timer: the kernel stops after the ant that is walking.
        self.stop = np.zeros(1, dtype=np.int64)

    @property
    def stopped(self) -> bool:
        return bool(self.stop[0])

    def run(self, generations: int) -> None:
        p, t = self.params, self.tables
        last = min(self.done + generations, p.generations)
        self.done = _colony(
            self.done, last, p.generations, t.moves, t.steps, t.turns, t.offset, t.eta_beta,
            t.start, t.goal, p.ants, float(p.alpha), float(p.q0), float(p.rho),
            float(p.tau0), p.dead_ends, p.ant_shortcut, p.max_min, float(p.tau_min_ratio),
            p.normalised_deposit, p.restart_after, float(p.walk_limit), p.objective == 'steps',
            self.tau, self.rng, self.visited, self.where, self.mark, self.ints, self.floats,
            self.path, self.heading, self.gen_path, self.best_path, self.rb_path,
            self.hist_best, self.hist_mean, self.stop)

    @property
    def finished(self) -> bool:
        return self.done >= self.params.generations

    @property
    def best_key(self) -> Tuple[float, float]:
        return float(self.floats[BEST_OBJ]), float(self.floats[BEST_TIE])

    def best_cells(self, width: int) -> List[Cell]:
        return [(int(c % width), int(c // width)) for c in self.best_path[:self.ints[BEST_SIZE]]]


def plan(grid: Grid, start: Cell, goal: Cell, params: AcoParams = AcoParams(),
         rules: MoveRules = MoveRules(), start_heading_deg: Optional[float] = None,
         seed: int = 0, progress: Optional[Callable[[int, float], None]] = None) -> PlanResult:
    """Plan a path from ``start`` to ``goal`` with the ant colony; see the module docstring.

    ``progress(generation, best_objective)`` is called after every generation
    (best is nan until an ant arrived). Raises ValueError on invalid params,
    cells or heading; problems of the request itself come back as ``reason``.
    """
    t0 = time.perf_counter()
    params.validate()
    start, goal = _as_cell(start, 'start'), _as_cell(goal, 'goal')
    if start_heading_deg is not None and not math.isfinite(start_heading_deg):
        raise ValueError(f'start heading must be a finite angle, not {start_heading_deg!r}')
    ends = check_cells(grid, start, goal)
    if ends.code:
        return _failure(ends.code, ends.message, t0, params, seed)
    if start == goal:
        return PlanResult(True, [start], 0, 0.0, 0, 0, time.perf_counter() - t0, [], [], '',
                          'start is the goal', params.objective, 0, 0, 0, seed)

    width = grid.width
    nbr = neighbour_table(grid, rules)
    turn_ok = turn_table(rules, start_heading_deg)
    s, g = start[1] * width + start[0], goal[1] * width + goal[0]
    live = _live_moves(nbr, turn_ok, g)
    turns = turn_masks(turn_ok)
    if not live[s] & turns[START_HEADING]:
        return _failure(PlanError.NO_VALID_PATH, f'no path from {start} to {goal} under the move rules '
                        f'(corner rule {rules.corner_rule}, max turn {rules.max_turn_deg:g} deg)',
                        t0, params, seed)
    steps = plain_moves(nbr)
    tables = KernelTables(moves=live if params.dead_ends else steps, steps=steps, turns=turns,
                          offset=offsets(width),
                          eta_beta=heuristic_table(grid, goal, params.beta, steps, params.progress_heuristic),
                          start=s, goal=g)

    deadline = t0 + params.time_limit_s if params.time_limit_s > 0 else math.inf
    chunk = 1 if (progress is not None or math.isfinite(deadline)) else params.generations
    executions: List[_Execution] = []
    timed_out = False
    for index in range(params.executions):
        if time.perf_counter() >= deadline:
            timed_out = True
            break
        run = _Execution(tables, params, seed, index)
        executions.append(run)
        # each execution may use its share of the time that is left
        share_end = (time.perf_counter() + (deadline - time.perf_counter()) / (params.executions - index)
                     if math.isfinite(deadline) else math.inf)
        # The time limit also holds inside a generation: a timer thread raises the kernel's stop flag
        # (the kernels release the GIL), checked before every ant.
        timer = None
        if math.isfinite(share_end):
            timer = threading.Timer(max(0.0, share_end - time.perf_counter()), run.stop.fill, (1,))
            timer.daemon = True
            timer.start()
        try:
            while not run.finished:
                if time.perf_counter() >= share_end or run.stopped:
                    timed_out = True
                    break
                run.run(chunk)
                if progress is not None:
                    best_so_far = min(e.best_key[0] for e in executions)
                    progress(run.done + index * params.generations,
                             best_so_far if math.isfinite(best_so_far) else math.nan)
            timed_out = timed_out or run.stopped
        finally:
            if timer is not None:
                timer.cancel()

    if not executions:
        return _failure(PlanError.TIMEOUT, f'the time limit of {params.time_limit_s:g} s ended before planning',
                        t0, params, seed)
    best = min(executions, key=lambda e: e.best_key)
    restarts = int(sum(e.ints[RESTARTS] for e in executions))
    history = (best.hist_best[:best.done].tolist(), best.hist_mean[:best.done].tolist())
    tau = best.tau.copy()                   # the colony's final τ: what /pheromone and the plots show
    if best.ints[BEST_SIZE] == 0:
        if timed_out:
            return _failure(PlanError.TIMEOUT, f'no path found within the time limit of {params.time_limit_s:g} s',
                            t0, params, seed, best.done, history, tau)
        return _failure(PlanError.NO_VALID_PATH, f'no ant reached the goal in {best.done} generations',
                        t0, params, seed, best.done, history, tau)
    path = best.best_cells(width)
    colony_steps = path_steps(path)
    if params.optimise_path:
        from .smoothing import optimise
        path = optimise(grid, path, rules, start_heading_deg)
    steps = path_steps(path)
    note = ' (time limit reached)' if timed_out else ''
    return PlanResult(True, path, steps, path_length(path), best.done, int(best.ints[BEST_GENERATION]),
                      time.perf_counter() - t0, history[0], history[1], '',
                      f'path of {steps} steps, length {path_length(path):.2f}, found in generation '
                      f'{int(best.ints[BEST_GENERATION])} of {best.done}{note}',
                      params.objective, colony_steps, len(executions), restarts, seed, pheromone=tau)


@dataclass(frozen=True)
class SpinCost:
    """What a turn on the spot before the first move costs: θ/ω·v metres of path (module docstring)."""

    spin_cost: bool = field(default=True, metadata=_meta(
        'weigh a turn on the spot at the start: the best path whose first move obeys the heading limit against '
        'the best with any first move plus the turn on the spot to face it (false: the limit binds the first move)'))
    spin_turn_rate_deg_s: float = field(default=15.0, metadata=_meta(   # cpg_gait turn_full: 14-16 deg/s measured
        'yaw rate of the turn on the spot (deg/s; cpg_gait turn_full 0.25 rad/s turns 14-16 deg/s, measured)',
        0.1, 360.0))
    crawl_speed_m_s: float = field(default=0.1, metadata=_meta(        # cpg_gait speed_full: ~0.1 m/s measured
        'crawling speed that prices the turn on the spot (m/s; cpg_gait speed_full, about 0.1 m/s measured)',
        0.001, 10.0))

    def validate(self) -> None:
        """Raise ValueError with a one-line message if a rate or speed is not a positive finite number."""
        for name in ('spin_turn_rate_deg_s', 'crawl_speed_m_s'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0.0:
                raise ValueError(f'{name} must be a positive number, not {value!r}')

    def metres(self, turn_deg: float) -> float:
        """Path length (m) the crawl would cover in the time a turn of ``turn_deg`` on the spot takes."""
        return abs(turn_deg) / self.spin_turn_rate_deg_s * self.crawl_speed_m_s


def _objective(result: PlanResult) -> float:
    return float(result.steps) if result.objective == 'steps' else result.length


def _first_turn(path: List[Cell], heading_deg: float) -> float:
    """Signed turn (deg, + left) from ``heading_deg`` to the path's first move."""
    return (45.0 * direction_of(path[0], path[1]) - heading_deg + 180.0) % 360.0 - 180.0


def _cheapest_spin_path(grid: Grid, start: Cell, goal: Cell, rules: MoveRules, heading_deg: float,
                        objective: str, spin: SpinCost) -> float:
    """Return a lower bound of (b): a first move beyond the heading limit, its turn, the straight-line rest."""
    bound = math.inf
    for k in range(8):
        if rules.turn_allowed(heading_deg, k) or not rules.step_allowed(grid, start, k):
            continue
        dx, dy = DIRECTIONS[k]
        rx, ry = abs(goal[0] - start[0] - dx), abs(goal[1] - start[1] - dy)
        if objective == 'steps':
            rest, move = float(max(rx, ry)), 1.0
        else:
            rest, move = max(rx, ry) + (math.sqrt(2.0) - 1.0) * min(rx, ry), math.hypot(dx, dy)
        bound = min(bound, move + rest + spin.metres(turn_deg(heading_deg, k)) / grid.resolution)
    return bound


def plan_from_heading(grid: Grid, start: Cell, goal: Cell, params: AcoParams = AcoParams(),
                      rules: MoveRules = MoveRules(), start_heading_deg: Optional[float] = None,
                      seed: int = 0, spin: SpinCost = SpinCost()) -> PlanResult:
    """Plan from a start heading, weighing a turn on the spot first against the heading limit (module docstring).

    Without a heading, with ``spin.spin_cost`` off or without a heading limit
    this is :func:`plan`. The answer's ``spin_deg`` is the turn on the spot the
    path needs (0: its first move obeys the limit) and its message says the choice.
    """
    spin.validate()
    limited = plan(grid, start, goal, params, rules, start_heading_deg, seed)
    if (not spin.spin_cost or start_heading_deg is None or rules.max_turn_deg >= 180.0
            or limited.reason in ENDPOINT_ERRORS or tuple(start) == tuple(goal)):
        return limited
    bound = _cheapest_spin_path(grid, tuple(start), tuple(goal), rules, start_heading_deg, params.objective, spin)
    if limited.found and _objective(limited) <= bound + 1e-9:
        return limited
    left = params.time_limit_s - limited.elapsed_s if params.time_limit_s > 0 else 0.0
    if params.time_limit_s > 0 and left <= 0.0:
        return limited
    free = plan(grid, start, goal, replace(params, time_limit_s=left), rules, None, seed)
    if not free.found:
        return limited
    turn = _first_turn(free.path, start_heading_deg)
    cost = _objective(free) + spin.metres(turn) / grid.resolution
    if limited.found and _objective(limited) <= cost + 1e-9:
        return limited
    unit = 'steps' if params.objective == 'steps' else 'cells'
    within = (f'{_objective(limited):.2f} within the heading limit' if limited.found
              else 'no path within the heading limit')
    return replace(free, spin_deg=turn, elapsed_s=limited.elapsed_s + free.elapsed_s,
                   message=f'turn on the spot {turn:+.0f} deg first (costs {spin.metres(turn):.2f} m), then a '
                           f'{free.message}: {cost:.2f} {unit} in all against {within}')


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels on a tiny map; call at start-up."""
    grid = Grid(np.zeros((2, 3), dtype=bool))
    plan(grid, (0, 0), (2, 1), AcoParams(ants=2, generations=2), seed=0)
