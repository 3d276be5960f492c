"""A campaign's results: results.csv, one row per crossing written as it finishes, ``--resume``, Wilson intervals.

The success rate of n crossings with k successes is k / n; its 95 % interval is
Wilson's score interval (E. B. Wilson, "Probable inference, the law of succession,
and statistical inference", JASA 22, 1927), which stays inside [0, 1] and is not
empty at k = 0 or k = n, unlike the normal approximation:

    centre = (p + z²/2n) / (1 + z²/n),   half = z / (1 + z²/n) * sqrt(p(1 - p)/n + z²/4n²)

with p = k / n and z = 1.959964 (the 97.5 % quantile of the normal distribution).
A success is an outcome of ``crossing.SUCCESS`` (REACHED); every other outcome, the
campaign's own ERROR (the crossing could not run past its retries) and WORKER_DIED
(its worker died more often than the scheduler allows) included, is a failure.
No rclpy and no Dask here.
"""
import csv
import math
import os
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

from aco_crawl.crossing import SUCCESS

#: The 97.5 % quantile of the standard normal distribution: a two-sided 95 % interval.
Z_95 = 1.959963984540054
#: results.csv's columns, in order.
COLUMNS = ('name', 'board', 'seed', 'scenario', 'gait', 'cell_m', 'outcome', 'success', 'reached_goal',
           'collisions', 'replans', 'sim_s', 'wall_s', 'startup_s', 'attempts', 'domain_id', 'host', 'reason', 'dir')
#: Outcomes of the campaign itself, beside crossing.Outcome's.
ERROR, WORKER_DIED = 'ERROR', 'WORKER_DIED'
#: The groups a report gives a success rate for (results.csv's columns).
GROUPS = ('gait', 'scenario', 'cell_m')
_SUCCESS_VALUES = frozenset(o.value for o in SUCCESS)


def is_success(outcome: Optional[str]) -> bool:
    return outcome in _SUCCESS_VALUES


def wilson(successes: int, n: int, z: float = Z_95) -> Tuple[float, float]:
    """Return Wilson's score interval (low, high) of ``successes`` in ``n`` trials; (0, 1) for n = 0."""
    if n <= 0:
        return 0.0, 1.0
    if not 0 <= successes <= n:
        raise ValueError(f'{successes} successes in {n} trials')
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # The interval holds p; rounding can put 0/n or n/n a hair outside it (1 - 1e-16 as the top of 10/10).
    return min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half))


@dataclass(frozen=True)
class Rate:
    """Successes of n crossings, the rate and its Wilson 95 % interval."""

    n: int
    successes: int

    @property
    def rate(self) -> Optional[float]:
        return self.successes / self.n if self.n else None

    @property
    def interval(self) -> Tuple[float, float]:
        return wilson(self.successes, self.n)

    def to_dict(self) -> Dict[str, Any]:
        low, high = self.interval
        return {'crossings': self.n, 'successes': self.successes,
                'success_rate': round(self.rate, 4) if self.rate is not None else None,
                'wilson95': [round(low, 4), round(high, 4)]}

    def text(self) -> str:
        low, high = self.interval
        if not self.n:
            return '0 crossings'
        return f'{self.successes}/{self.n} = {100 * self.rate:.1f} % (95 % CI {100 * low:.1f}-{100 * high:.1f} %)'


def rate_of(rows: Iterable[Mapping[str, Any]]) -> Rate:
    rows = list(rows)
    return Rate(len(rows), sum(1 for row in rows if is_success(row.get('outcome'))))


def by_group(rows: Sequence[Mapping[str, Any]], key: str) -> 'OrderedDict[str, Rate]':
    """Return {value of ``key``: Rate} over the rows, values in the order they first appear."""
    groups: 'OrderedDict[str, List[Mapping[str, Any]]]' = OrderedDict()
    for row in rows:
        groups.setdefault(str(row.get(key)), []).append(row)
    return OrderedDict((value, rate_of(members)) for value, members in groups.items())


def row_of(task, result: Mapping[str, Any], attempts: int) -> Dict[str, Any]:
    """Return the results.csv row of a task and the result its crossing gave (or its failure)."""
    outcome = result.get('outcome') or ERROR
    row = {'name': task.name, 'board': task.board_label, 'seed': task.seed, 'scenario': task.scenario_label,
           'gait': task.gait_label, 'cell_m': task.cell, 'outcome': outcome, 'success': is_success(outcome),
           'reached_goal': bool(result.get('reached_goal')), 'attempts': attempts}
    for key in ('collisions', 'replans', 'sim_s', 'wall_s', 'startup_s', 'domain_id', 'host', 'reason', 'dir'):
        row[key] = result.get(key)
    return row


# --- results.csv ------------------------------------------------------------------------------------
class ResultsFile:
    """results.csv: a row appended (and flushed to disk) as each crossing finishes; read back for ``--resume``."""

    def __init__(self, path: Path):
        self.path = Path(path)

    def exists(self) -> bool:
        return self.path.is_file() and self.path.stat().st_size > 0

    def read(self) -> List[Dict[str, Any]]:
        """Return the rows written so far, typed (numbers, booleans; an empty cell is None)."""
        if not self.exists():
            return []
        with open(self.path, newline='') as handle:
            return [_typed(row) for row in csv.DictReader(handle) if row.get('name')]

    def append(self, row: Mapping[str, Any]) -> None:
        new = not self.exists()
        with open(self.path, 'a', newline='') as handle:
            writer = csv.DictWriter(handle, COLUMNS, extrasaction='ignore')
            if new:
                writer.writeheader()
            writer.writerow({key: '' if row.get(key) is None else row.get(key) for key in COLUMNS})
            handle.flush()
            os.fsync(handle.fileno())


_INTS = ('seed', 'collisions', 'replans', 'attempts', 'domain_id')
_FLOATS = ('cell_m', 'sim_s', 'wall_s', 'startup_s')
_BOOLS = ('success', 'reached_goal')


def _typed(row: Mapping[str, str]) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    for key, text in row.items():
        if text is None or text == '':
            out[key] = None
        elif key in _INTS:
            out[key] = int(float(text))
        elif key in _FLOATS:
            out[key] = float(text)
        elif key in _BOOLS:
            out[key] = text == 'True'
        else:
            out[key] = text
    return out


def pending(tasks: Sequence, done_rows: Sequence[Mapping[str, Any]]) -> List:
    """Return the tasks without a row among ``done_rows`` (``--resume``: what is left to run), in order."""
    done = {row['name'] for row in done_rows}
    return [task for task in tasks if task.name not in done]


def summary_of(rows: Sequence[Mapping[str, Any]]) -> Dict[str, Any]:
    """Return the campaign's summary: the rate and interval overall and per group, outcomes, times."""
    summary = rate_of(rows).to_dict()
    outcomes: Dict[str, int] = {}
    for row in rows:
        outcomes[row['outcome']] = outcomes.get(row['outcome'], 0) + 1
    summary['outcomes'] = outcomes
    summary['groups'] = {key: {value: rate.to_dict() for value, rate in by_group(rows, key).items()}
                         for key in GROUPS}
    walls = [row['wall_s'] for row in rows if row.get('wall_s') is not None]
    sims = [row['sim_s'] for row in rows if row.get('sim_s') is not None]
    summary['wall_s_total'] = round(sum(walls), 1)
    summary['sim_s_total'] = round(sum(sims), 1)
    summary['retried'] = sum(1 for row in rows if (row.get('attempts') or 1) > 1)
    return summary
