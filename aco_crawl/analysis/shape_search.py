"""Search a gait's GaitShape levers against issue 19's targets: in-process trials, both starts, a JSONL log.

    python -m aco_crawl.analysis.shape_search --gait walk --levers stance=0.05,swing=0.1,sway=0.05
        [--trials 200] [--seconds 24] [--seed 1] [--workers 2] [--log out/search_walk.jsonl]

Every shape is crawled twice (``analysis.trial``, forward 0.1 m/s): from the
trial's start and from the nodes' (pipelined, the first state answered with the
posture), because a gait's shape can have two attractors and the nodes land in
either (docs/crawl.md, "The walk's contacts"); and twice more on each floor of
``--friction``, because a shape searched on one floor alone can fail on another.
Its score is its worst crawl's :func:`objective`: the shortfalls from the targets of ``crawl_metrics.GAIT_TARGETS``
(:func:`target_score`, 0 when every one is met) plus a fifth of the slipping
share, so that of two shapes meeting them the one slipping less wins.

The search is a (1+λ) evolution strategy: λ shapes a round, each moving 1-4
levers by a normal step (the lever's step × σ) from the best so far; σ grows
after a round that improved and shrinks after one that did not. Every trial is a
line of the log, so a search cut off goes on from its log (``--log`` again).

The shapes are the gait's only (cpg.GAIT_SHAPES); a shape found here is a
candidate to measure over DDS (``bench/bench_crawl.py --gaits``), not a result.
"""
import argparse
import dataclasses
import json
import math
import random
import sys
import time
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Tuple

from aco_crawl.analysis.crawl_metrics import GAIT_TARGETS

#: Weight of one target's shortfall, in units of the target (a 0.35 slipping share against 0.25
#: scores 0.4) except where the figure has its own scale; a fall outweighs everything.
FALL_SCORE = 10.0
#: The objective adds this much of the slipping share (a tie-break: less slip is better).
SLIP_TIEBREAK = 0.2
#: Where a lever means something (GaitShape's docstring): a step is clipped into these.
LEVER_BOUNDS: Dict[str, Tuple[float, float]] = {
    'coupling': (0.0, 10.0), 'stance': (0.1, 5.0), 'swing': (0.1, 5.0), 'amplitude': (0.0, 3.0),
    'arm_amplitude': (0.0, 3.0), 'linear_stance': (0.0, 1.0),
}


def target_score(figures: Dict[str, float], synchrony: float = 0.0) -> float:
    """Return how far a trial's figures are from :data:`GAIT_TARGETS`: 0 when all are met.

    ``synchrony`` > 0 also asks the gait's in-phase pairs to swing together at the
    floor (``crawl_metrics.pair_synchrony`` at least this; a gait without such pairs,
    the walk, has none to ask).
    """
    t = GAIT_TARGETS
    score = FALL_SCORE if figures['fell'] else 0.0
    if synchrony > 0.0 and figures.get('pair_synchrony') is not None:
        score += max(0.0, synchrony - figures['pair_synchrony']) / synchrony
    score += max(0.0, t['speed_mps'] - figures['speed_mps']) / t['speed_mps']
    score += max(0.0, figures['drift'] - t['drift']) / t['drift']
    score += max(0.0, t['two_plus_down_share'] - figures['two_plus_down_share']) / (1.0 - t['two_plus_down_share'])
    score += max(0.0, figures['slip_median_mps'] - t['slip_median_mps']) / t['slip_median_mps']
    score += max(0.0, figures['slip_share'] - t['slip_over_2cm_share']) / t['slip_over_2cm_share']
    score += (figures['clipped_share'] > t['clipped_share']) * (1.0 + 100.0 * figures['clipped_share'])
    score += max(0.0, figures['torque_cap_share'] - t['torque_cap_share']) / t['torque_cap_share']
    return round(score, 5)


def objective(figures: Dict[str, float], synchrony: float = 0.0) -> float:
    """Return what the search minimises: :func:`target_score` plus :data:`SLIP_TIEBREAK` × the slipping share."""
    return round(target_score(figures, synchrony) + SLIP_TIEBREAK * figures['slip_share'], 5)


def crawl_figures(gait: str, shape: Dict[str, float], seconds: float, nodes_start: bool,
                  friction: Optional[float] = None) -> Dict[str, float]:
    """Crawl ``gait`` with ``shape``'s levers for ``seconds`` in process; return the figures the score reads.

    ``friction``: the effective coefficient (PyBullet multiplies the robot's and the
    floor's, as bench_crawl's floors); None, the World's default floor (0.64).
    """
    from aco_crawl.analysis.contact_phases import shape_overrides
    from aco_crawl.analysis.crawl_metrics import pair_synchrony
    from aco_crawl.analysis.trial import Trial, run_trial
    from aco_crawl.locomotion.cpg import GaitParams
    world = {} if friction is None else {'friction': math.sqrt(friction)}
    with shape_overrides(gait, shape):
        r = run_trial(Trial(seconds=seconds, gait=GaitParams(gait=gait), pipeline=nodes_start,
                            nodes_start=nodes_start, world=world))
    way = r.get('distance_m') or 0.0
    return {'fell': bool(r['fell']), 'speed_mps': r['speed_mps'],
            'drift': abs(r['lateral_m']) / way if way > 0.0 else 1.0,
            'two_plus_down_share': r['two_plus_down_share'], 'slip_median_mps': r['stance_slip_median_max_mps'],
            'slip_share': r['slip_over_2cm_share'], 'clipped_share': r['clipped_share'],
            'torque_cap_share': (r.get('torque_cap_worst') or {}).get('share', 1.0),
            'pair_synchrony': pair_synchrony(r['timeline'], gait)}


def _crawl(job: Tuple[str, Dict[str, float], float, bool, Optional[float]]) -> Dict[str, float]:
    return crawl_figures(*job)


def run_label(nodes_start: bool, friction: Optional[float]) -> str:
    """Name one crawl of a shape in the log: its start, and its floor if not the default."""
    start = 'nodes_start' if nodes_start else 'trial_start'
    return start if friction is None else f'{start} friction {friction:g}'


class ShapeSearch:
    """The (1+λ) strategy over ``levers`` (name → step), from ``start``, with an ``evaluate`` of its crawls.

    ``evaluate(shapes)`` returns, for each shape, the figures of each of its crawls
    by name (:func:`run_label`: both starts, on each floor); :meth:`run` scores a
    shape by its worst crawl's :func:`objective` and writes each to ``log`` (a text
    stream) as it goes.
    """

    def __init__(self, levers: Dict[str, float], start: Dict[str, float],
                 evaluate: Callable[[List[Dict[str, float]]], List[Dict[str, Dict[str, float]]]],
                 seed: int = 1, per_round: int = 3, log=None, synchrony: float = 0.0):
        self.levers = dict(levers)
        self.synchrony = float(synchrony)
        self.best = {k: float(start[k]) for k in levers}
        self.best_score = math.inf
        self.best_missed = math.inf          # the best shape's target_score (0: every target met)
        self.evaluate = evaluate
        self.rng = random.Random(seed)
        self.per_round = int(per_round)
        self.sigma = 1.0
        self.trials = 0
        self.log = log

    def resume(self, rows: Iterable[dict]) -> None:
        """Continue from the rows of an earlier log: its best shape and score, its count of trials."""
        for row in rows:
            self.trials += 1
            if row['score'] < self.best_score and set(row['shape']) == set(self.levers):
                self.best_score, self.best = row['score'], dict(row['shape'])
                self.best_missed = row.get('targets_missed_by', math.inf)

    def _propose(self) -> Dict[str, float]:
        shape = dict(self.best)
        for name in self.rng.sample(sorted(self.levers), k=self.rng.randint(1, min(4, len(self.levers)))):
            value = shape[name] + self.rng.gauss(0.0, self.sigma * self.levers[name])
            low, high = LEVER_BOUNDS.get(name, (-math.inf, math.inf))
            shape[name] = round(min(high, max(low, value)), 4)
        return shape

    def _score(self, shapes: List[Dict[str, float]]) -> List[Tuple[float, float]]:
        scores = []
        for shape, runs in zip(shapes, self.evaluate(shapes)):
            score = max(objective(f, self.synchrony) for f in runs.values())
            missed = max(target_score(f, self.synchrony) for f in runs.values())
            scores.append((score, missed))
            self.trials += 1
            if self.log is not None:
                self.log.write(json.dumps({'shape': shape, 'score': score, 'targets_missed_by': missed,
                                           **runs}) + '\n')
                self.log.flush()
        return scores

    def run(self, trials: int, progress: Optional[Callable[[str], None]] = None,
            deadline: Optional[float] = None) -> Tuple[Dict[str, float], float]:
        """Evaluate up to ``trials`` more shapes (or until ``deadline``, time.monotonic); return the best."""
        done = 0
        if math.isinf(self.best_score):
            self.best_score, self.best_missed = self._score([self.best])[0]
            done += 1
            if progress:
                progress(f'start: score {self.best_score}')
        while done < trials and (deadline is None or time.monotonic() < deadline):
            shapes = [self._propose() for _ in range(min(self.per_round, trials - done))]
            scores = self._score(shapes)
            done += len(shapes)
            (score, missed), shape = min(zip(scores, shapes), key=lambda pair: pair[0][0])
            if score < self.best_score:
                self.best_score, self.best_missed, self.best = score, missed, shape
                self.sigma = min(2.0, self.sigma * 1.3)
                if progress:
                    progress(f'{self.trials} trials: score {score} {json.dumps(shape)}')
            else:
                self.sigma = max(0.2, self.sigma * 0.93)
        return self.best, self.best_score


def parse_levers(text: str) -> Dict[str, float]:
    """``name=step,name=step`` → {name: step}; every name a numeric GaitShape field, every step > 0."""
    from aco_crawl.analysis.contact_phases import check_shape
    levers = {}
    for item in filter(None, (part.strip() for part in text.split(','))):
        name, eq, value = item.partition('=')
        try:
            step = float(value)
        except ValueError:
            step = math.nan
        if not eq or not math.isfinite(step) or step <= 0.0:
            raise ValueError(f'{item!r} is not name=step with a step > 0')
        levers[name.strip()] = step
    if not levers:
        raise ValueError('no levers given (name=step,...)')
    check_shape(levers)
    return levers


def main(argv=None) -> int:
    from aco_crawl.locomotion import cpg
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--gait', default='walk', choices=tuple(cpg.GAITS))
    parser.add_argument('--levers', required=True, help='GaitShape fields and their steps: stance=0.05,swing=0.1')
    parser.add_argument('--trials', type=int, default=200, help='shapes to crawl (each from both starts)')
    parser.add_argument('--minutes', type=float, default=0.0, help='stop after so many minutes (0: no limit)')
    parser.add_argument('--seconds', type=float, default=24.0, help='simulated s of each trial')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--workers', type=int, default=2, help='trials at once (1: in this process)')
    parser.add_argument('--log', default='', help='JSONL of every trial; an existing one is resumed')
    parser.add_argument('--friction', default='', help='also crawl on these floors (effective friction, e.g. 0.4,1.0)')
    parser.add_argument('--synchrony', type=float, default=0.0,
                        help="also score the gait's in-phase pairs swinging together at the floor, at least this "
                             "(crawl_metrics.pair_synchrony, 0-1; 0: not scored)")
    parser.add_argument('--start', default='{}',
                        help="JSON object of GaitShape fields the search starts from instead of the gait's own")
    args = parser.parse_args(argv)
    if not 0.0 <= args.synchrony <= 1.0:
        parser.error(f'--synchrony must be in [0, 1], not {args.synchrony}')
    try:
        frictions = [None] + [float(f) for f in args.friction.split(',') if f.strip()]
    except ValueError:
        parser.error(f'--friction must be numbers separated by commas, not {args.friction!r}')
    if not all(f is None or (math.isfinite(f) and 0.0 < f <= 4.0) for f in frictions):
        parser.error('--friction: each coefficient must be in (0, 4]')
    try:
        levers = parse_levers(args.levers)
    except ValueError as exc:
        parser.error(f'--levers: {exc}')
    if args.trials < 1 or args.workers < 1 or not 4.0 <= args.seconds <= 600.0 or args.minutes < 0.0:
        parser.error('--trials and --workers must be >= 1, --seconds in [4, 600], --minutes >= 0')
    rows = []
    if args.log and Path(args.log).exists():
        try:
            rows = [json.loads(line) for line in Path(args.log).read_text().splitlines() if line.strip()]
        except json.JSONDecodeError as exc:
            parser.error(f'--log {args.log} is not a search log: {exc}')
        if not all(isinstance(r, dict) and 'shape' in r and 'score' in r for r in rows):
            parser.error(f'--log {args.log} is not a search log (rows need shape and score)')
    from aco_crawl.analysis.contact_phases import parse_shape
    start = dataclasses.asdict(cpg.GAIT_SHAPES[args.gait])
    try:
        start.update(parse_shape(args.start))
    except ValueError as exc:
        parser.error(f'--start: {exc}')
    pool = None
    if args.workers > 1:
        from concurrent.futures import ProcessPoolExecutor
        pool = ProcessPoolExecutor(args.workers)
    mapper = pool.map if pool is not None else map

    def evaluate(shapes):
        crawls = [(nodes, mu) for mu in frictions for nodes in (False, True)]
        jobs = [(args.gait, shape, args.seconds, nodes, mu) for shape in shapes for nodes, mu in crawls]
        figures = list(mapper(_crawl, jobs))
        n = len(crawls)
        return [{run_label(nodes, mu): f for (nodes, mu), f in zip(crawls, figures[n * k:n * (k + 1)])}
                for k in range(len(shapes))]

    log = open(args.log, 'a') if args.log else None
    deadline = time.monotonic() + 60.0 * args.minutes if args.minutes > 0.0 else None
    try:
        search = ShapeSearch(levers, start, evaluate, seed=args.seed, log=log, synchrony=args.synchrony)
        search.resume(rows)
        best, score = search.run(args.trials, progress=lambda line: print(line, flush=True), deadline=deadline)
    except KeyboardInterrupt:
        print('interrupted: the log holds every trial finished', file=sys.stderr)
        return 130
    finally:
        if log is not None:
            log.close()
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    met = 'every target met in both starts' if search.best_missed == 0.0 else \
        f'targets missed by {search.best_missed}'
    print(f'best after {search.trials} trials: score {score}, {met}')
    print(json.dumps(best))
    return 0


if __name__ == '__main__':
    sys.exit(main())
