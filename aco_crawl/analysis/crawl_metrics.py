"""The crawl's figures from odometry samples (distance, speed, turn rate, tilt, falls, drift) and the ground truth.

A sample is a dict with ``t`` (simulated s), ``x``, ``y``, ``z`` (m, map frame)
and ``roll``, ``pitch``, ``yaw`` (rad) of the trunk. The ground truth is the dict
of ``sim.ground_truth.GroundTruth.summary()`` as the simulator reports it on
/diagnostics. Pure: no ROS, no PyBullet (the fall rule is ``locomotion.fall.has_fallen``).
"""
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from aco_crawl.locomotion.fall import has_fallen

#: Simulated seconds left out of the mean speed and turn rate (the gait's start-up).
STARTUP_S = 3.0
#: The trunk's way is summed over displacements of at least this (m): the sway of a crawl step is not way.
WAY_STEP_M = 0.05


class Way:
    """The trunk's way, counted as it goes: displacements of at least ``step`` (m); the last point closes it."""

    def __init__(self, step: float = WAY_STEP_M):
        self.step = step
        self._counted = 0.0
        self._last: Optional[Tuple[float, float]] = None     # the last point counted
        self._end: Optional[Tuple[float, float]] = None      # the newest point

    def add(self, x: float, y: float) -> None:
        self._end = (x, y)
        if self._last is None:
            self._last = self._end
            return
        d = math.hypot(x - self._last[0], y - self._last[1])
        if d >= self.step:
            self._counted, self._last = self._counted + d, self._end

    @property
    def length(self) -> float:
        """Length (m) so far, up to the newest point."""
        if self._end is None:
            return 0.0
        return self._counted + math.hypot(self._end[0] - self._last[0], self._end[1] - self._last[1])


def way_length(points: Sequence[Sequence[float]], step: float = WAY_STEP_M) -> float:
    """Length (m) of the trunk's way through ``points`` (x, y), counted as :class:`Way` does."""
    way = Way(step)
    for x, y, *_ in points:
        way.add(x, y)
    return way.length


def summarise(samples: Sequence[Dict[str, float]], wall_s: float, collisions: int = 0) -> dict:
    """Summarise a crawl from its odometry samples.

    The summary holds distance_m, speed_mps and yaw_rate_dps (after start-up), max_roll_deg,
    max_pitch_deg, fell, sim_s, wall_s, real_time_factor, lateral_m (drift across the start
    heading) and collisions.
    """
    first, last = samples[0], samples[-1]
    sim_s = last['t'] - first['t']
    yaw, prev, unwrapped = first['yaw'], first['yaw'], []
    for s in samples:
        yaw += math.remainder(s['yaw'] - prev, 2 * math.pi)
        prev = s['yaw']
        unwrapped.append(yaw)
    startup = min(STARTUP_S, sim_s / 3.0)
    k = next(i for i, s in enumerate(samples) if s['t'] - first['t'] >= startup)
    mid = samples[k]
    span = max(last['t'] - mid['t'], 1e-9)
    # Forward speed: progress along the heading, integrated sample to sample.
    progress = 0.0
    for a, b in zip(samples[k:], samples[k + 1:]):
        progress += (b['x'] - a['x']) * math.cos(a['yaw']) + (b['y'] - a['y']) * math.sin(a['yaw'])
    h0 = first['yaw']
    dx, dy = last['x'] - first['x'], last['y'] - first['y']
    fell = any(has_fallen(s['roll'], s['pitch'], s['z']) for s in samples)
    return {
        'distance_m': round(math.hypot(dx, dy), 3),
        'speed_mps': round(progress / span, 3),
        'yaw_rate_dps': round(math.degrees(unwrapped[-1] - unwrapped[k]) / span, 2),
        'max_roll_deg': round(math.degrees(max(abs(s['roll']) for s in samples)), 1),
        'max_pitch_deg': round(math.degrees(max(abs(s['pitch']) for s in samples)), 1),
        'fell': bool(fell),
        'sim_s': round(sim_s, 2),
        'wall_s': round(wall_s, 2),
        'real_time_factor': round(sim_s / wall_s, 2) if wall_s > 0 else None,
        'lateral_m': round(-dx * math.sin(h0) + dy * math.cos(h0), 3),
        'collisions': int(collisions),
    }


#: The ground truth's figures in a crawl summary: summary name -> ground-truth summary key.
GROUND_TRUTH_FIGURES = {
    'limbs_down_share': 'limbs_down_share',                 # share of steps with 0..4 limbs down (5 values)
    'two_plus_down_share': 'two_plus_down_share',
    'diagonal_pair_share': 'diagonal_pair_share',           # a diagonal pair (LA+RL or RA+LL) down
    'stance_slip_median_mps': 'stance_slip_median_mps',     # per limb: LA, RA, LL, RL
    'stance_slip_median_max_mps': 'stance_slip_median_max_mps',
    'slip_over_2cm_share': 'slip_over_2cm_share',
    'normal_force_p95_bw': 'normal_force_p95_bw',           # floor load, body weights
    'torque_cap_worst': 'torque_cap_worst',                 # joint and share of steps at its cap
    'clipped_share': 'clipped_share',                       # joint targets clipped to the limits
    'stride_hz': 'stride_hz_mean',
    'duty_factor': 'duty_factor_mean',
    'power_w': 'power_w',
    'cost_of_transport': 'cost_of_transport',               # None when the robot did not move
    'feet_down_share': 'feet_down_share',
    'ground_truth_s': 'seconds',                            # simulated s the ground truth covers
    'physics_real_time_factor': 'physics_real_time_factor',  # stepSimulation alone (the simulator node's)
    'state_budget_ms': 'state_budget_ms',                   # the simulator thread's ms per state, by part
}


def ground_truth_figures(truth: Mapping[str, Any], digits: int = 4) -> dict:
    """Return the ground truth's figures of a crawl summary (:data:`GROUND_TRUTH_FIGURES`).

    Floats keep ``digits`` significant digits (a tiny share stays non-zero); a
    value that is not finite (the cost of transport of a robot that did not move)
    is None, so the summary is plain JSON.
    """
    return {name: _significant(truth[key], digits) for name, key in GROUND_TRUTH_FIGURES.items() if key in truth}


def _significant(value: Any, digits: int) -> Any:
    if isinstance(value, Mapping):
        return {k: _significant(v, digits) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_significant(v, digits) for v in value]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return value
    if not math.isfinite(value):
        return None
    return float(f'{value:.{digits}g}')


#: Issue 19's targets for every gait, over 40 s of crawling: the crawl a roboticist would accept.
GAIT_TARGETS = {
    'speed_mps': 0.05,            # forward at least
    'drift': 0.10,                # sideways drift under this share of the way
    'two_plus_down_share': 0.90,  # two or more limbs down at least this share of the time
    'slip_median_mps': 0.02,      # the worst limb's median stance slip at most
    'slip_over_2cm_share': 0.25,  # slipping (> 2 cm/s) at most this share of stance time
    'clipped_share': 0.0,         # clipped joint commands: none
    'torque_cap_share': 0.10,     # every joint at its torque cap less than this share of the time
}


def gait_verdicts(summary: Mapping[str, Any], gait: str = '') -> list:
    """Return (target, figure, met) for each of :data:`GAIT_TARGETS` from a crawl summary.

    The summary is :func:`summarise`'s with the ground truth's figures
    (:func:`ground_truth_figures`), as ``aco-crawl crawl``, ``CrawlRun.run`` and
    ``analysis.trial.run_trial`` return it. A target whose figure is missing is not met.
    """
    t = GAIT_TARGETS
    prefix = f'{gait}: ' if gait else ''
    out = []

    def check(target, key, met):
        figure = summary.get(key) if isinstance(key, str) else key
        out.append((prefix + target, figure, bool(figure is not None and met(figure))))

    check('no fall', 'fell', lambda f: f is False)
    check(f'forward >= {t["speed_mps"]} m/s', 'speed_mps', lambda f: f >= t['speed_mps'])
    way = summary.get('distance_m')
    drift = (round(abs(summary['lateral_m']) / way, 4)
             if way and summary.get('lateral_m') is not None else None)
    check(f'drift < {t["drift"]:.0%} of the way', drift, lambda f: f < t['drift'])
    check(f'2+ limbs down >= {t["two_plus_down_share"]:.0%}', 'two_plus_down_share',
          lambda f: f >= t['two_plus_down_share'])
    check(f'worst limb median stance slip <= {t["slip_median_mps"]} m/s', 'stance_slip_median_max_mps',
          lambda f: f <= t['slip_median_mps'])
    check(f'slipping (> 2 cm/s) <= {t["slip_over_2cm_share"]:.0%} of stance', 'slip_over_2cm_share',
          lambda f: f <= t['slip_over_2cm_share'])
    check('0 % clipped commands', 'clipped_share', lambda f: f <= t['clipped_share'])
    cap = summary.get('torque_cap_worst')
    check(f'no joint at its torque cap >= {t["torque_cap_share"]:.0%}', cap,
          lambda f: f['share'] < t['torque_cap_share'])
    return out


#: The limb pairs whose support patterns tell the gaits apart, limbs in LA, RA, LL, RL order.
SUPPORT_PAIRS = {'diagonal': ((0, 3), (1, 2)), 'lateral': ((0, 2), (1, 3)), 'fore': ((0, 1),), 'hind': ((2, 3),)}


def support_pattern(timeline: Sequence[Tuple[float, Sequence[bool]]]) -> Dict[str, float]:
    """Share of the time each kind of pair (:data:`SUPPORT_PAIRS`) is down with nothing else, from a footfall timeline.

    ``timeline`` is ``GroundTruth.timeline()``: (time, limbs down in LA, RA, LL, RL
    order) at even steps. A trot stands on a diagonal pair alone between its
    four-limb moments, a pace on a lateral pair, a bound on the fore or the hind pair
    (Righetti & Ijspeert's gaits); ``three`` and ``four`` are the shares with three and
    four limbs down, ``other`` the rest (one limb or none).
    """
    counts = {name: 0 for name in SUPPORT_PAIRS}
    counts.update(three=0, four=0, other=0)
    for _, down in timeline:
        limbs = frozenset(k for k, d in enumerate(down) if d)
        if len(limbs) >= 3:
            counts['three' if len(limbs) == 3 else 'four'] += 1
            continue
        kind = next((name for name, pairs in SUPPORT_PAIRS.items() if limbs in {frozenset(p) for p in pairs}),
                    'other')
        counts[kind] += 1
    n = max(len(timeline), 1)
    return {name: round(c / n, 4) for name, c in counts.items()}


#: A touch-down counts after the limb was up at least this long (s): shorter lifts are a flicker.
TOUCHDOWN_UP_S = 0.05


def touchdowns(timeline: Sequence[Tuple[float, Sequence[bool]]], up_s: float = TOUCHDOWN_UP_S) -> List[List[float]]:
    """Each limb's touch-down times (s) in a footfall timeline: down after being up at least ``up_s``."""
    if not timeline:
        return []
    n = len(timeline[0][1])
    out: List[List[float]] = [[] for _ in range(n)]
    up_since: List[Optional[float]] = [None] * n
    for t, down in timeline:
        for k in range(n):
            if not down[k]:
                if up_since[k] is None:
                    up_since[k] = t
            elif up_since[k] is not None:
                if t - up_since[k] >= up_s:
                    out[k].append(t)
                up_since[k] = None
    return out


def footfall_lags(timeline: Sequence[Tuple[float, Sequence[bool]]], up_s: float = TOUCHDOWN_UP_S) -> Dict[str, Any]:
    """Return the gait at the floor: each limb's touch-down lag behind the left arm's, in its strides.

    The Hildebrand reading of a gait (limbs in LA, RA, LL, RL order, as
    ``cpg.GAIT_PHASES``): for each stride of the left arm (one touch-down to the
    next) each other limb's first touch-down in it, as a fraction of the stride;
    ``lags`` is their circular mean per limb (LA's 0), ``locking`` the length of the
    mean resultant (1: the same lag every stride, 0: none), ``stride_s`` the left
    arm's median stride and ``strides`` how many there were. A limb that never lands
    in a stride leaves it out; with no stride the lags are None.
    """
    downs = touchdowns(timeline, up_s)
    n = len(downs)
    if n == 0 or len(downs[0]) < 2:
        return {'lags': None, 'locking': None, 'stride_s': None, 'strides': 0}
    arm = downs[0]
    strides = list(zip(arm[:-1], arm[1:]))
    lags, locking = [0.0], [1.0]
    for k in range(1, n):
        phases = []
        for t0, t1 in strides:
            hit = next((t for t in downs[k] if t0 <= t < t1), None)
            if hit is not None:
                phases.append(2.0 * math.pi * (hit - t0) / (t1 - t0))
        if not phases:
            lags.append(None)
            locking.append(0.0)
            continue
        c, s = sum(math.cos(a) for a in phases) / len(phases), sum(math.sin(a) for a in phases) / len(phases)
        lags.append(round((math.atan2(s, c) / (2.0 * math.pi)) % 1.0, 3))
        locking.append(round(math.hypot(c, s) * len(phases) / len(strides), 3))
    durations = sorted(t1 - t0 for t0, t1 in strides)
    return {'lags': lags, 'locking': locking, 'stride_s': round(durations[len(durations) // 2], 3),
            'strides': len(strides)}


def footfall_error(footfalls: Mapping[str, Any], gait: str) -> float:
    """Return how far the floor's lags are from ``gait``'s (cpg.GAIT_PHASES), in strides: the worst limb's.

    0 when each limb lands at its cell's lag every stride; a limb's distance is
    the circular one (0-0.5) weighted up by a loose locking (a limb that lands at
    random counts 0.5, one that never lands 0.5).
    """
    from aco_crawl.locomotion.cpg import GAIT_PHASES
    lags, locking = footfalls.get('lags'), footfalls.get('locking')
    if not lags:
        return 0.5
    worst = 0.0
    for lag, lock, want in zip(lags[1:], locking[1:], GAIT_PHASES[gait][1:]):
        if lag is None:
            worst = 0.5
            continue
        distance = abs(math.remainder(lag - want, 1.0))
        worst = max(worst, lock * distance + (1.0 - lock) * 0.5)
    return round(worst, 4)


def in_phase_pairs(gait: str) -> List[Tuple[int, int]]:
    """Return the limb pairs (LA, RA, LL, RL indices) that ``gait``'s cells hold in phase (cpg.GAIT_PHASES)."""
    from aco_crawl.locomotion.cpg import GAIT_PHASES
    lags = GAIT_PHASES[gait]
    return [(i, j) for i in range(len(lags)) for j in range(i + 1, len(lags))
            if abs(math.remainder(lags[i] - lags[j], 1.0)) < 1e-9]


def pair_synchrony(timeline: Sequence[Tuple[float, Sequence[bool]]], gait: str) -> Optional[float]:
    """How much ``gait``'s in-phase pairs swing together at the floor: the worst pair's overlap of their lifts.

    For each pair of :func:`in_phase_pairs` (a trot's diagonals, a pace's lateral
    pairs, a bound's fore and hind pairs) the time both limbs are up over the time
    either is (1: they lift and land together, 0: never up at once). None for a
    gait with no such pair (the walk) or a timeline where no limb lifts.
    """
    pairs = in_phase_pairs(gait)
    if not pairs or not timeline:
        return None
    worst = None
    for i, j in pairs:
        both = sum(1 for _, down in timeline if not down[i] and not down[j])
        either = sum(1 for _, down in timeline if not down[i] or not down[j])
        if either:
            share = both / either
            worst = share if worst is None else min(worst, share)
    return None if worst is None else round(worst, 4)
