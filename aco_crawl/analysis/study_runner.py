"""Runs the parameter study's tasks over a process pool, one results.csv row per run as it arrives.

Every task is one ``planning.aco.plan`` call on its environment's board. Each
row is appended to results.csv as it comes, so an interrupted study keeps what it
did; the finished file is rewritten in task order. ``read_rows`` reads it back.
"""
from __future__ import annotations

import csv
import math
import os
import signal
from dataclasses import fields
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from aco_crawl.analysis.study_design import RULES, Task, board, optimum
from aco_crawl.planning.aco import AcoParams

PARAM_COLUMNS = tuple(f.name for f in fields(AcoParams) if f.name != 'preset')
METRIC_COLUMNS = ('found', 'best_steps', 'colony_steps', 'mean_generation_best_steps', 'mean_ant_steps',
                  'best_generation', 'first_best_generation', 'generations_run', 'restarts', 'elapsed_s')
COLUMNS = (('sweep', 'environment', 'preset', 'run', 'seed') + PARAM_COLUMNS
           + ('corner_rule', 'max_turn_deg', 'optimum_steps') + METRIC_COLUMNS)


def nanmean(values) -> float:
    """Return the mean of the finite values (nan if there are none)."""
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def first_best_generation(history_best: Sequence[float]) -> int:
    """Return the first generation whose generation-best equals the run's best (-1: no ant arrived).

    Unlike PlanResult.best_generation this ignores later paths of the same steps that
    only win the tie-break on length.
    """
    finite = [v for v in history_best if math.isfinite(v)]
    if not finite:
        return -1
    return next(g for g, v in enumerate(history_best) if v == min(finite))


def run_task(task: Task) -> dict:
    """One planner run: a results.csv row."""
    from aco_crawl.planning.aco import plan
    grid = board(task.env)
    params = task.params()
    result = plan(grid, grid.start, grid.goal, params, RULES, seed=task.seed)
    row = {'sweep': task.sweep, 'environment': task.env, 'preset': task.preset, 'run': task.run,
           'seed': task.seed}
    row.update({name: getattr(params, name) for name in PARAM_COLUMNS})
    row.update({'corner_rule': RULES.corner_rule, 'max_turn_deg': RULES.max_turn_deg,
                'optimum_steps': optimum(task.env), 'found': result.found,
                'best_steps': result.steps if result.found else math.nan,
                'colony_steps': result.colony_steps if result.found else math.nan,
                'mean_generation_best_steps': nanmean(result.history_best),
                'mean_ant_steps': nanmean(result.history_mean),
                'best_generation': result.best_generation,
                'first_best_generation': first_best_generation(result.history_best),
                'generations_run': result.generations,
                'restarts': result.restarts, 'elapsed_s': result.elapsed_s})
    return row


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the parent stops the pool on Ctrl-C


def _format(value) -> str:
    if isinstance(value, float):
        return '' if math.isnan(value) else repr(value)
    return str(value)


def _write_rows(path: Path, rows: Iterable[dict]) -> None:
    tmp = path.with_suffix('.tmp')
    with open(tmp, 'w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([_format(row[c]) for c in COLUMNS])
    os.replace(tmp, path)


def execute(todo: Sequence[Task], csv_path: Path, jobs: int,
            progress: Optional[Callable[[int, int], None]] = None) -> List[dict]:
    """Run the tasks over ``jobs`` processes, appending each row to ``csv_path`` as it comes.

    Returns the rows in task order (csv_path is then rewritten in that order). On
    KeyboardInterrupt the workers are terminated, the rows so far stay in the
    file, and the interrupt propagates.
    """
    from aco_crawl.planning.aco import warm_up
    import multiprocessing
    warm_up()                          # compile once; the workers load the kernels from numba's cache
    for env in {t.env for t in todo}:
        optimum(env)
    done: Dict[int, dict] = {}
    with open(csv_path, 'w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)

        def keep(order: int, row: dict) -> None:
            done[order] = row
            writer.writerow([_format(row[c]) for c in COLUMNS])
            f.flush()
            if progress is not None:
                progress(len(done), len(todo))

        if jobs <= 1:
            for task in todo:
                keep(task.order, run_task(task))
        else:
            context = multiprocessing.get_context(_start_method())
            if context.get_start_method() == 'forkserver':
                context.set_forkserver_preload([__name__])
            pool = context.Pool(jobs, initializer=_ignore_sigint)
            try:
                # longest runs first, so no process is left with a long one at the end
                ordered = sorted(todo, key=lambda t: -_cost(t))
                chunk = max(1, min(8, len(todo) // (jobs * 20)))
                for order, row in pool.imap_unordered(_run_indexed, ordered, chunksize=chunk):
                    keep(order, row)
                pool.close()
            except BaseException:
                pool.terminate()
                raise
            finally:
                pool.join()
    rows = [done[t.order] for t in todo]
    _write_rows(csv_path, rows)
    return rows


def _start_method() -> str:
    """'fork' (fast: the workers inherit the compiled kernels), unless rclpy is loaded.

    A process that has run rclpy, such as a test session, has DDS threads whose locks
    a forked child can inherit held, and deadlock on; a fork server is a fresh process
    that forks the workers instead.
    """
    import multiprocessing
    import sys
    methods = multiprocessing.get_all_start_methods()
    if 'rclpy' not in sys.modules and 'fork' in methods:
        return 'fork'
    return 'forkserver' if 'forkserver' in methods else 'spawn'


def _run_indexed(task: Task) -> Tuple[int, dict]:
    return task.order, run_task(task)


def _cost(task: Task) -> float:
    point = dict(task.point)
    return point['ants'] * point['generations'] * (3.0 if task.preset == 'default' else 1.0)


def read_rows(csv_path: Path) -> List[dict]:
    """results.csv back as rows with numbers, booleans and NaN (empty cells) restored."""
    ints = {'run', 'seed', 'ants', 'generations', 'executions', 'restart_after', 'optimum_steps',
            'best_generation', 'first_best_generation', 'generations_run', 'restarts'}
    bools = {f.name for f in fields(AcoParams) if f.type in ('bool', bool)} | {'found'}
    texts = {'sweep', 'environment', 'preset', 'objective', 'corner_rule'}
    rows = []
    with open(csv_path, newline='') as f:
        for raw in csv.DictReader(f):
            row = {}
            for key, text in raw.items():
                if key in texts:
                    row[key] = text
                elif key in bools:
                    row[key] = text == 'True'
                elif key in ints:
                    row[key] = int(text)
                else:
                    row[key] = float(text) if text else math.nan
            rows.append(row)
    return rows
