"""The thesis's ACO parameter study (§2.6, Figures 2.2–2.15): sweeps, parallel runs, results.csv, figures, report.md.

Thesis §2.6 runs the colony on three 18×18 environments (start top left, goal
bottom right), 10 runs per setting, and plots the solution length against the
number of ants, the number of generations, α and β, one figure per sweep. The
text gives each sweep's environment and fixed values; the figures' x values are
not in the text, so the values below are chosen to span what the text discusses
(up to 200 ants and 200 generations, "α, β bigger than 1", 1 ≤ α, β ≤ 4).

* ``SWEEPS`` / ``FIGURES``: one sweep per thesis figure (Fig. 2.4 plots the
  standard deviation of Fig. 2.2's runs, so it shares that sweep).
* ``run_study``: every (sweep point, preset, run) is one ``planning.aco.plan``
  call with seed = run index (the same seeds at every setting: common random
  numbers, so a difference between two settings is not seed noise; under preset
  thesis a run of G generations is the first G generations of the same seed's
  longer run).
  Runs go over a process pool; each result is appended to results.csv as it
  arrives, so an interrupted study keeps what it did; the finished file is
  rewritten in a fixed order.
* Ablation: under preset thesis, the setting of each result the thesis text
  reports (``THESIS_CLAIMS``) is also run with one improvement at a time
  switched back on (sweep label ``<figure>+<improvement>``), so the report can
  say which improvement closes the gap to the optimum.
* ``write_figures`` / ``write_report``: the figures (matplotlib Agg) and
  report.md, every number computed from the rows.

The study uses the default ``grid.MoveRules()`` (strict corner rule, 90° turn
limit); the presets only switch the planner's improvements (aco.THESIS_OVERRIDES).
"""
from __future__ import annotations

import csv
import itertools
import math
import os
import signal
import time
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from aco_crawl.planning.aco import AcoParams
from aco_crawl.planning.grid import MoveRules

ENVIRONMENTS = ('env1', 'env2', 'env3')
PRESET_CHOICES = ('thesis', 'default')
THESIS_RUNS = 10          # §2.6: "for each set of parameters values we performed 10 different runs"
QUICK_RUNS = 3
RULES = MoveRules()       # the study's move rules: the robot's defaults

# x values of the sweeps (full study / --quick)
ANTS = (5, 10, 20, 50, 100, 150, 200)
GENERATIONS = (10, 20, 30, 50, 80, 100, 150, 200)
FACTORS = (0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0)            # α or β
GRID_FACTORS = (1.0, 2.0, 3.0, 4.0)                      # Fig. 2.14: 1 ≤ α, β ≤ 4
GRID_GENERATIONS = (10, 20, 50, 100)                     # Fig. 2.14: "for increasing number of generations"
QUICK = {'ants': (5, 20, 50), 'generations': (10, 20, 40), 'factors': (0.5, 1.0, 3.0),
         'grid_factors': (1.0, 2.0), 'grid_generations': (10, 40)}


@dataclass(frozen=True)
class Sweep:
    """The runs behind one thesis figure: a product of axes on one environment, other values fixed."""

    figure: str                                    # thesis figure number, '2.2'
    env: str
    caption: str                                   # the thesis caption, shortened
    axes: Tuple[Tuple[str, Tuple[float, ...]], ...]
    fixed: Tuple[Tuple[str, float], ...]

    @property
    def parameter(self) -> str:
        """The x-axis parameter (the first axis)."""
        return self.axes[0][0]

    def points(self) -> List[Dict[str, float]]:
        """The AcoParams overrides of every setting, axes varied, in a fixed order."""
        names = [name for name, _ in self.axes]
        out = []
        for combo in itertools.product(*(values for _, values in self.axes)):
            point = dict(self.fixed)
            point.update(zip(names, combo))
            out.append({k: (int(v) if k in ('ants', 'generations') else float(v)) for k, v in point.items()})
        return out

    def describe_fixed(self) -> str:
        return ', '.join(f'{SYMBOLS.get(k, k)} = {_number(v)}' for k, v in self.fixed)


@dataclass(frozen=True)
class Figure:
    """One thesis figure: which sweep it plots and how ('mean', 'std' or 'grid')."""

    number: str
    sweep: str
    kind: str
    caption: str

    @property
    def filename(self) -> str:
        return f'fig{self.number.replace(".", "_")}.png'


SYMBOLS = {'ants': 'ants', 'generations': 'generations', 'alpha': 'α', 'beta': 'β'}
AXIS_LABELS = {'ants': 'ants per generation', 'generations': 'generations',
               'alpha': 'α (pheromone factor)', 'beta': 'β (heuristic factor)'}


def sweeps(quick: bool = False) -> List[Sweep]:
    """The sweeps of thesis §2.6, one per figure, with the fixed values the text gives."""
    q = QUICK if quick else {'ants': ANTS, 'generations': GENERATIONS, 'factors': FACTORS,
                             'grid_factors': GRID_FACTORS, 'grid_generations': GRID_GENERATIONS}
    one = 1.0
    return [
        # §2.6.1 environment 1
        Sweep('2.2', 'env1', 'increasing ants', (('ants', q['ants']),),
              (('generations', 50), ('alpha', one), ('beta', one))),
        Sweep('2.3', 'env1', 'increasing generations', (('generations', q['generations']),),
              (('ants', 20), ('alpha', one), ('beta', one))),
        Sweep('2.5', 'env1', 'various values of α', (('alpha', q['factors']),),
              (('ants', 20), ('generations', 100), ('beta', one))),
        Sweep('2.6', 'env1', 'various values of β', (('beta', q['factors']),),
              (('ants', 20), ('generations', 100), ('alpha', one))),
        # §2.6.2 environment 2
        Sweep('2.8', 'env2', 'increasing generations, 20 ants', (('generations', q['generations']),),
              (('ants', 20), ('alpha', one), ('beta', one))),
        Sweep('2.9', 'env2', 'increasing generations, 100 ants', (('generations', q['generations']),),
              (('ants', 100), ('alpha', one), ('beta', one))),
        Sweep('2.10', 'env2', 'different values of α', (('alpha', q['factors']),),
              (('ants', 20), ('generations', 50), ('beta', one))),
        Sweep('2.11', 'env2', 'different values of β', (('beta', q['factors']),),
              (('ants', 20), ('generations', 50), ('alpha', one))),
        # §2.6.3 environment 3
        Sweep('2.13', 'env3', 'increasing generations, 100 ants', (('generations', q['generations']),),
              (('ants', 100), ('alpha', one), ('beta', one))),
        Sweep('2.14', 'env3', 'combinations of α and β, 20 ants',
              (('alpha', q['grid_factors']), ('beta', q['grid_factors']), ('generations', q['grid_generations'])),
              (('ants', 20),)),
        # the text gives no fixed values for Fig. 2.15: those of Fig. 2.13 and §2.6.4's 100 generations
        Sweep('2.15', 'env3', 'increasing ants (best of the runs)', (('ants', q['ants']),),
              (('generations', 100), ('alpha', one), ('beta', one))),
    ]


FIGURES = (
    Figure('2.2', '2.2', 'mean', 'Increasing ants at the first environment'),
    Figure('2.3', '2.3', 'mean', 'Increasing generations at the first environment'),
    Figure('2.4', '2.2', 'std', 'Variance of the solution found for increasing ants at the first environment'),
    Figure('2.5', '2.5', 'mean', 'Solutions found for various values of alpha at the first environment'),
    Figure('2.6', '2.6', 'mean', 'Solutions found for various values of beta at the first environment'),
    Figure('2.8', '2.8', 'mean', 'Length of solutions for increasing generations, 20 ants, environment 2'),
    Figure('2.9', '2.9', 'mean', 'Length of solutions for increasing generations, 100 ants, environment 2'),
    Figure('2.10', '2.10', 'mean', 'Length of solutions for different values of alpha, environment 2'),
    Figure('2.11', '2.11', 'mean', 'Length of solutions for different values of beta, environment 2'),
    Figure('2.13', '2.13', 'mean', 'Length of solutions for increasing generations, 100 ants, environment 3'),
    Figure('2.14', '2.14', 'grid', 'Different combinations of alpha and beta, environment 3'),
    Figure('2.15', '2.15', 'mean', 'Length of solutions for increasing ants, environment 3'),
)


@dataclass(frozen=True)
class Claim:
    """A result the thesis text reports, and the sweep point it belongs to (the last x value)."""

    env: str
    figure: str
    thesis_steps: float
    quote: str


# What thesis §2.6 reports in its text (the plateau of each curve, read at its largest x value).
THESIS_CLAIMS = (
    Claim('env1', '2.2', 28, '"it nearly stabilizes to 28 steps" (50 generations, α = β = 1)'),
    Claim('env1', '2.3', 30, '"it stabilizes at almost 30 steps" (20 ants, α = β = 1)'),
    Claim('env2', '2.8', 47, '"it stabilizes at about 47 steps" (20 ants)'),
    Claim('env2', '2.9', 41, '"a better solution of almost 41 steps" (100 ants)'),
    Claim('env3', '2.13', 40, '"a relatively good solution (around 40 steps)" (100 ants)'),
)

# ---------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------
PARAM_COLUMNS = tuple(f.name for f in fields(AcoParams) if f.name != 'preset')
METRIC_COLUMNS = ('found', 'best_steps', 'colony_steps', 'mean_generation_best_steps', 'mean_ant_steps',
                  'best_generation', 'first_best_generation', 'generations_run', 'restarts', 'elapsed_s')
COLUMNS = (('sweep', 'environment', 'preset', 'run', 'seed') + PARAM_COLUMNS
           + ('corner_rule', 'max_turn_deg', 'optimum_steps') + METRIC_COLUMNS)


@dataclass(frozen=True)
class Task:
    order: int
    sweep: str
    env: str
    preset: str
    point: Tuple[Tuple[str, float], ...]
    run: int

    @property
    def seed(self) -> int:
        return self.run

    def params(self) -> AcoParams:
        return AcoParams.from_preset(self.preset, **dict(self.point))


# Ablation at each reported setting and at the same setting cut to EARLY_GENERATIONS
# generations (how fast, not only how far): the thesis rules with one improvement switched
# on, and the defaults with one switched off.
NONE, ALL = 'none', 'all'           # variants: the thesis rules as they are / every improvement (defaults)
OFF = '-'                           # '-<improvement>': the defaults with that improvement off
EARLY_GENERATIONS = 20


def improvements() -> Tuple[str, ...]:
    """The planner switches preset thesis turns off (aco.THESIS_OVERRIDES)."""
    return AcoParams.improvement_fields()


def one_on_variants() -> Tuple[str, ...]:
    return (NONE,) + improvements() + (ALL,)


def one_off_variants() -> Tuple[str, ...]:
    return (ALL,) + tuple(OFF + name for name in improvements())


def ablation_variants(presets: Sequence[str] = PRESET_CHOICES) -> Tuple[str, ...]:
    """The variants the presets allow: the thesis rules and each improvement on over them
    (preset thesis), the defaults and each improvement off (preset default)."""
    out: Tuple[str, ...] = ()
    if 'thesis' in presets:
        out += (NONE,) + improvements()
    if 'default' in presets:
        out += one_off_variants()
    return out


def variant_params(variant: str) -> Tuple[str, dict]:
    """(preset, overrides) of an ablation variant."""
    if variant in (NONE, ALL):
        return ('thesis' if variant == NONE else 'default'), {}
    if variant.startswith(OFF):
        name = variant[len(OFF):]
        return 'default', {name: getattr(AcoParams.from_preset('thesis'), name)}
    return 'thesis', {variant: getattr(AcoParams(), variant)}


def ablation_label(figure: str, variant: str, early: bool = False) -> str:
    """The sweep label of an ablation run: '<figure>+<variant>', '<figure>@<generations>+<variant>'."""
    return f'{figure}{f"@{EARLY_GENERATIONS}" if early else ""}+{variant}'


def ablation_budgets(point: dict) -> Tuple[bool, ...]:
    """(False,) or (False, True): the reported setting, and its early cut if it runs longer."""
    return (False, True) if point['generations'] > EARLY_GENERATIONS else (False,)


def tasks(selected: Sequence[Sweep], presets: Sequence[str], runs: int) -> List[Task]:
    """Every run of the study, in report order.

    The setting of each thesis claim in ``selected`` is also run under every
    ablation variant the presets allow (``ablation_variants``), at the reported
    generations and cut to EARLY_GENERATIONS.
    """
    out: List[Task] = []

    def add(label: str, env: str, preset: str, point: dict) -> None:
        for run in range(runs):
            out.append(Task(len(out), label, env, preset, tuple(point.items()), run))

    for sweep in selected:
        for preset in presets:
            for point in sweep.points():
                add(sweep.figure, sweep.env, preset, point)
    named = {s.figure: s for s in selected}
    for claim in THESIS_CLAIMS:
        if claim.figure not in named:
            continue
        last = named[claim.figure].points()[-1]
        for early in ablation_budgets(last):
            point = dict(last, generations=EARLY_GENERATIONS) if early else last
            for variant in ablation_variants(presets):
                preset, switch = variant_params(variant)
                add(ablation_label(claim.figure, variant, early), claim.env, preset, dict(point, **switch))
    return out


_GRIDS: Dict[str, object] = {}
_OPTIMA: Dict[str, int] = {}


def board(env: str):
    """The environment's grid (loaded once per process)."""
    if env not in _GRIDS:
        from aco_crawl.paths import board_path
        from aco_crawl.planning.grid import load_map
        _GRIDS[env] = load_map(board_path(env))
    return _GRIDS[env]


def optimum(env: str) -> int:
    """The fewest moves from S to G under the study's move rules (exact search)."""
    if env not in _OPTIMA:
        from aco_crawl.planning.exact import optimum_steps
        grid = board(env)
        _OPTIMA[env] = optimum_steps(grid, grid.start, grid.goal, RULES)
    return _OPTIMA[env]


def _nanmean(values) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def first_best_generation(history_best: Sequence[float]) -> int:
    """The first generation whose generation-best equals the run's best (-1: no ant arrived).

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
                'mean_generation_best_steps': _nanmean(result.history_best),
                'mean_ant_steps': _nanmean(result.history_mean),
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


# ---------------------------------------------------------------------------
# Statistics
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Stats:
    """Best steps over the runs of one setting (runs that found no path are counted apart)."""

    n: int
    failures: int
    mean: float
    std: float                   # sample standard deviation (ddof = 1) of the runs' best steps
    best: float
    at_optimum: int              # runs whose best equals the optimum
    mean_generation_best: float
    mean_ant: float
    median_first_best_generation: float    # of first_best_generation

    def text(self) -> str:
        if self.n == self.failures:
            return f'no path in {self.n} runs'
        note = f', {self.failures} of {self.n} runs without a path' if self.failures else ''
        return f'{self.mean:.1f} ± {self.std:.1f} (best {self.best:.0f}){note}'


def stats(rows: Sequence[dict]) -> Stats:
    found = [r for r in rows if r['found']]
    steps = np.array([r['best_steps'] for r in found], dtype=float)
    if len(found) == 0:
        nan = math.nan
        return Stats(len(rows), len(rows), nan, nan, nan, 0, nan, nan, nan)
    return Stats(len(rows), len(rows) - len(found), float(steps.mean()),
                 float(steps.std(ddof=1)) if len(steps) > 1 else 0.0, float(steps.min()),
                 int(sum(r['best_steps'] == r['optimum_steps'] for r in found)),
                 _nanmean([r['mean_generation_best_steps'] for r in found]),
                 _nanmean([r['mean_ant_steps'] for r in found]),
                 float(np.median([r['first_best_generation'] for r in found])))


def select(rows: Sequence[dict], **where) -> List[dict]:
    return [r for r in rows if all(r[k] == v for k, v in where.items())]


def by_value(rows: Sequence[dict], sweep: Sweep, preset: str, **where) -> List[Tuple[float, Stats]]:
    """(x value, Stats) along the sweep's parameter for one preset."""
    chosen = select(rows, sweep=sweep.figure, preset=preset, **where)
    xs = sorted({r[sweep.parameter] for r in chosen})
    return [(x, stats([r for r in chosen if r[sweep.parameter] == x])) for x in xs]


# ---------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------
PRESET_STYLE = {'thesis': {'color': 'tab:red', 'label': 'preset thesis'},
                'default': {'color': 'tab:blue', 'label': 'defaults (improved)'}}
DPI = 80


def write_figures(rows: Sequence[dict], out: Path, selected: Sequence[Sweep]) -> List[Path]:
    """One PNG per thesis figure whose sweep is in ``selected``; returns their paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    named = {s.figure: s for s in selected}
    presets = [p for p in PRESET_CHOICES if any(r['preset'] == p for r in rows)]
    written = []
    for figure in FIGURES:
        sweep = named.get(figure.sweep)
        if sweep is None:
            continue
        if figure.kind == 'grid':
            fig = _grid_figure(plt, rows, sweep, presets, figure)
        else:
            fig = _line_figure(plt, rows, sweep, presets, figure)
        path = out / figure.filename
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
        written.append(path)
    return written


def _title(figure: Figure, sweep: Sweep) -> str:
    return f'Fig. {figure.number} ({sweep.env}): {sweep.caption}\n{sweep.describe_fixed()}'


def _line_figure(plt, rows, sweep: Sweep, presets, figure: Figure):
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for preset in presets:
        series = by_value(rows, sweep, preset)
        xs = np.array([x for x, _ in series])
        style = PRESET_STYLE[preset]
        if figure.kind == 'std':
            ax.plot(xs, [s.std for _, s in series], 'o-', color=style['color'], label=f'{style["label"]}: std')
            continue
        mean = np.array([s.mean for _, s in series])
        std = np.array([s.std for _, s in series])
        ax.plot(xs, mean, 'o-', color=style['color'], label=f'{style["label"]}: mean')
        ax.fill_between(xs, mean - std, mean + std, color=style['color'], alpha=0.18, linewidth=0)
        ax.plot(xs, [s.best for _, s in series], 'v--', color=style['color'], alpha=0.8,
                label=f'{style["label"]}: best')
    if figure.kind == 'std':
        ax.set_ylabel('standard deviation of the best steps')
    else:
        ax.axhline(optimum(sweep.env), color='black', linestyle=':', label=f'optimum {optimum(sweep.env)}')
        ax.set_ylabel('path length (steps)')
        claim = next((c for c in THESIS_CLAIMS if c.figure == figure.number), None)
        if claim is not None:
            ax.axhline(claim.thesis_steps, color='grey', linestyle='-.', label=f'thesis ≈ {claim.thesis_steps:g}')
    ax.set_xlabel(AXIS_LABELS[sweep.parameter])
    ax.set_title(_title(figure, sweep), fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _grid_figure(plt, rows, sweep: Sweep, presets, figure: Figure):
    axes_values = dict(sweep.axes)
    alphas, betas, gens = axes_values['alpha'], axes_values['beta'], axes_values['generations']
    fig, axes = plt.subplots(len(presets), len(gens), figsize=(2.3 * len(gens) + 1.0, 2.4 * len(presets) + 0.8),
                             squeeze=False)
    means, failures = {}, {}
    for preset in presets:
        for g in gens:
            cells = [[stats(select(rows, sweep=sweep.figure, preset=preset, alpha=a, beta=b, generations=g))
                      for b in betas] for a in alphas]
            means[preset, g] = np.array([[s.mean for s in line] for line in cells])
            failures[preset, g] = np.array([[s.failures for s in line] for line in cells])
    finite = [v for m in means.values() for v in m.ravel() if math.isfinite(v)]
    lo, hi = (min(finite), max(finite)) if finite else (0.0, 1.0)
    image = None
    for i, preset in enumerate(presets):
        for j, g in enumerate(gens):
            ax = axes[i, j]
            m = means[preset, g]
            image = ax.imshow(m, origin='lower', cmap='viridis_r', vmin=lo, vmax=hi, aspect='equal')
            for (a, b), v in np.ndenumerate(m):
                fail = failures[preset, g][a, b]
                label = ('–' if not math.isfinite(v) else f'{v:.1f}') + (f'\n{fail}✗' if fail else '')
                ax.text(b, a, label, ha='center', va='center', fontsize=7,
                        color='white' if math.isfinite(v) and v > (lo + hi) / 2 else 'black')
            ax.set_xticks(range(len(betas)), [_number(b) for b in betas], fontsize=7)
            ax.set_yticks(range(len(alphas)), [_number(a) for a in alphas], fontsize=7)
            ax.set_title(f'{PRESET_STYLE[preset]["label"]}\n{g} generations', fontsize=8)
            if i == len(presets) - 1:
                ax.set_xlabel('β', fontsize=8)
            if j == 0:
                ax.set_ylabel('α', fontsize=8)
    fig.suptitle(f'Fig. {figure.number} ({sweep.env}): mean best steps, {sweep.describe_fixed()}, '
                 f'optimum {optimum(sweep.env)} (k✗: k runs without a path)', fontsize=9)
    fig.tight_layout()
    if image is not None:
        fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.8, label='steps')
    return fig


# ---------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------
def _number(value: float) -> str:
    return f'{value:g}'


def _last_point(rows, sweep: Sweep, preset: str) -> Tuple[float, Stats]:
    return by_value(rows, sweep, preset)[-1]


def _gap(value: float, optimum_steps: int) -> str:
    return f'{100.0 * (value - optimum_steps) / optimum_steps:+.0f}%'


def write_report(rows: Sequence[dict], out: Path, selected: Sequence[Sweep], info: dict) -> Path:
    """report.md: thesis vs ours, why they differ, and a table per figure."""
    named = {s.figure: s for s in selected}
    presets = [p for p in PRESET_CHOICES if any(r['preset'] == p for r in rows)]
    lines = ['# ACO parameter study: thesis §2.6 reproduced, then beaten', '',
             f'Generated by `{info["command"]}` on {info["date"]}: {len(rows)} runs '
             f'({info["runs"]} per setting, presets: {", ".join(presets)}) over {info["jobs"]} '
             f'process{"es" if info["jobs"] != 1 else ""} '
             f'in {info["wall_s"]:.0f} s wall time. Every number below is computed from the runs (`results.csv` '
             'in the output folder, one row per run); the seeds are fixed (seed = run index), so the command '
             f'reproduces them all except the times. Planner source: {info["revision"]}.', '',
             f'Move rules: corner rule `{RULES.corner_rule}`, largest turn {RULES.max_turn_deg:g}° '
             '(grid.MoveRules defaults). Preset `thesis` is the colony of thesis §2.1–2.5 with every '
             f'improvement off ({", ".join(f"`{n}`" for n in improvements())}); the thesis makes the deposit '
             '"proportional to 1/J" and the preset takes Q = 1. The defaults switch the improvements on. '
             'Steps are those of the returned path; mean ± sample standard deviation over the runs, '
             'best = the shortest of the runs.', '',
             '| Environment | Optimum (exact) |', '| --- | --- |']
    for env in ENVIRONMENTS:
        if any(s.env == env for s in selected):
            lines.append(f'| {env} | {optimum(env)} |')
    lines += ['', '## Thesis against ours', '',
              '| Environment | Figure | Setting (largest x of the sweep) | Thesis | Optimum | '
              + ' | '.join(f'Ours, {PRESET_STYLE[p]["label"]}' for p in presets) + ' |',
              '| --- | --- | --- | --- | --- | ' + ' | '.join('---' for _ in presets) + ' |']
    claims = [c for c in THESIS_CLAIMS if c.figure in named]
    for claim in claims:
        sweep = named[claim.figure]
        cells = [_last_point(rows, sweep, preset)[1].text() for preset in presets]
        x = by_value(rows, sweep, presets[0])[-1][0]
        setting = f'{SYMBOLS[sweep.parameter]} = {_number(x)}, {sweep.describe_fixed()}'
        lines.append(f'| {claim.env} | {claim.figure} | {setting} | ≈ {claim.thesis_steps:g} | '
                     f'{optimum(claim.env)} | ' + ' | '.join(cells) + ' |')
    lines += ['', 'Thesis wording: ' + '; '.join(f'Fig. {c.figure}: {c.quote}' for c in claims) + '.', '']
    lines += ['## Where and why the results differ', '']
    lines += [f'- {text}' for text in explain(rows, selected, presets)]
    if claims:
        lines += [''] + _ablation_tables(rows, claims)[:-1]
    lines += ['', '## Figures', '']
    for figure in FIGURES:
        sweep = named.get(figure.sweep)
        if sweep is None:
            continue
        lines += [f'### Fig. {figure.number}: {figure.caption}', '',
                  f'{sweep.env}; {AXIS_LABELS[sweep.parameter]} swept; {sweep.describe_fixed()}.', '',
                  f'![Fig. {figure.number}]({figure.filename})', '']
        if figure.number == figure.sweep and figure.kind != 'grid':
            lines += _sweep_table(rows, sweep, presets)
        elif figure.kind == 'grid':
            lines += _grid_table(rows, sweep, presets)
    path = out / 'report.md'
    path.write_text('\n'.join(lines) + '\n')
    return path


def _sweep_table(rows, sweep: Sweep, presets) -> List[str]:
    head = f'| {SYMBOLS[sweep.parameter]} | ' + ' | '.join(PRESET_STYLE[p]['label'] for p in presets) + ' |'
    lines = [head, '| --- | ' + ' | '.join('---' for _ in presets) + ' |']
    series = {p: dict(by_value(rows, sweep, p)) for p in presets}
    for x in sorted(series[presets[0]]):
        lines.append(f'| {_number(x)} | ' + ' | '.join(series[p][x].text() for p in presets) + ' |')
    return lines + ['']


def _grid_table(rows, sweep: Sweep, presets) -> List[str]:
    gens = dict(sweep.axes)['generations']
    lines = ['| α | β | ' + ' | '.join(f'{PRESET_STYLE[p]["label"]}, {g} gen.' for p in presets for g in gens)
             + ' |', '| --- | --- | ' + ' | '.join('---' for _ in presets for _ in gens) + ' |']
    values = dict(sweep.axes)
    for a in values['alpha']:
        for b in values['beta']:
            cells = [_grid_cell(stats(select(rows, sweep=sweep.figure, preset=p, alpha=a, beta=b, generations=g)))
                     for p in presets for g in gens]
            lines.append(f'| {_number(a)} | {_number(b)} | ' + ' | '.join(cells) + ' |')
    return lines + ['']


def _grid_cell(s: Stats) -> str:
    return f'{s.mean:.1f}' + (f' ({s.failures} of {s.n} no path)' if s.failures else '')


def explain(rows: Sequence[dict], selected: Sequence[Sweep], presets: Sequence[str]) -> List[str]:
    """Findings computed from the rows: each sentence's numbers come from the data."""
    named = {s.figure: s for s in selected}
    claims = [c for c in THESIS_CLAIMS if c.figure in named]
    notes: List[str] = []
    if 'thesis' in presets and claims:
        diffs, parts = [], []
        for c in claims:
            s = _last_point(rows, named[c.figure], 'thesis')[1]
            diffs.append(s.mean - c.thesis_steps)
            parts.append(f'Fig. {c.figure} {s.mean:.1f} vs ≈ {c.thesis_steps:g} ({_gap(s.mean, optimum(c.env))} '
                         f'vs {_gap(c.thesis_steps, optimum(c.env))} over the optimum)')
        side = ('below' if max(diffs) < 0 else 'above' if min(diffs) > 0 else 'on both sides of')
        notes.append(f'Under the thesis rules our colony ends {side} the thesis\'s reported lengths '
                     f'(by {min(diffs):+.1f} to {max(diffs):+.1f} steps): ' + '; '.join(parts) + '. '
                     'The boards are reconstructions of the thesis figures (their optima are the thesis\'s '
                     '21/32/34, their exact obstacle layout is not), the study keeps the robot\'s 90° turn '
                     'limit of thesis chapter 4, which the chapter 2 colony did not have, and the thesis does '
                     'not publish its code: the comparison is of the curves\' shape, not of their level.')
        ant = [(c, _last_point(rows, named[c.figure], 'thesis')[1]) for c in claims]
        notes.append('The average path of all arriving ants (not the best one), averaged over the run, is '
                     + '; '.join(f'{s.mean_ant:.1f} for Fig. {c.figure}' for c, s in ant)
                     + ' — ' + ('closer to' if np.mean([abs(s.mean_ant - c.thesis_steps) for c, s in ant])
                               < np.mean([abs(s.mean - c.thesis_steps) for c, s in ant]) else 'no closer to')
                     + ' the thesis\'s numbers than the best path is; the thesis does not say which '
                     'length its curves average.')
    gen_rows = [r for r in rows if r['sweep'] in named and named[r['sweep']].parameter == 'generations'
                and r['generations'] == max(dict(named[r['sweep']].axes)['generations']) and r['found']]
    if gen_rows and 'thesis' in presets:
        thesis_rows = select(gen_rows, preset='thesis')
        j = float(np.median([r['best_steps'] for r in thesis_rows]))
        tau0, rho = thesis_rows[0]['tau0'], thesis_rows[0]['rho']
        g_star = math.log(tau0 * rho * j / 2.0) / -math.log(1.0 - rho)
        text = (f'Learning under the thesis rules is slow: with Q = 1 and J ≈ {j:.0f} steps the two elitist '
                f'deposits give a path cell at most about 2/(ρ·J) = {2.0 / (rho * j):.2f} of pheromone, beside '
                f'τ0 = {tau0:g} on every cell, so the pheromone only starts to steer the ants once evaporation '
                f'(ρ = {rho:g}) has brought the uniform τ down to that size, after about '
                f'ln(τ0·ρ·J/2)/−ln(1−ρ) = {g_star:.0f} generations; in the generation sweeps\' longest runs '
                f'the colony\'s shortest path first appeared in generation '
                f'{stats(thesis_rows).median_first_best_generation:.0f} (median)')
        if 'default' in presets:
            text += (f' under the thesis rules and in generation '
                     f'{stats(select(gen_rows, preset="default")).median_first_best_generation:.0f} under the '
                     'defaults (normalised deposit Q = ρ·τ0·J among them)')
        notes.append(text + '.')
    if 'default' in presets and claims:
        parts, total, hits = [], 0, 0
        for c in claims:
            s = _last_point(rows, named[c.figure], 'default')[1]
            total += s.n
            hits += s.at_optimum
            parts.append(f'Fig. {c.figure} {s.mean:.1f} ({_gap(s.mean, optimum(c.env))})')
        text = ('With the improved defaults the same settings end at ' + '; '.join(parts)
                + f' over the optimum; {hits} of {total} of these runs return an optimal path.')
        if 'thesis' in presets:
            t_hits = sum(_last_point(rows, named[c.figure], 'thesis')[1].at_optimum for c in claims)
            text += f' Under the thesis rules {t_hits} of {total} do.'
        notes.append(text)
    notes += _convergence_note(rows, named, presets)
    notes += _failure_note(rows, named, presets)
    notes += _ablation_note(rows, claims)
    notes += _variance_note(rows, named, presets)
    notes += _factor_notes(rows, named, presets)
    notes += _grid_note(rows, named, presets)
    return notes


def _convergence_note(rows, named, presets) -> List[str]:
    """How many generations each preset needs before its mean is within one step of the optimum."""
    parts = []
    for sweep in named.values():
        if sweep.parameter != 'generations' or len(sweep.axes) != 1:
            continue
        reached = []
        for p in presets:
            series = by_value(rows, sweep, p)
            first = next((x for x, s in series if s.failures == 0 and s.mean <= optimum(sweep.env) + 1), None)
            if first is None:
                when = f'not within {_number(series[-1][0])}'
            else:
                when = ('already at ' if first == series[0][0] else 'from ') + _number(first)
            reached.append(f'{PRESET_STYLE[p]["label"]} {when}')
        parts.append(f'Fig. {sweep.figure} ({sweep.env}): ' + ', '.join(reached))
    if not parts:
        return []
    return ['Generations until the mean best is within one step of the optimum — ' + '; '.join(parts) + '.']


def _failure_note(rows, named, presets) -> List[str]:
    notes = []
    for p in presets:
        mine = [r for r in select(rows, preset=p) if r['sweep'] in named]
        failed = [r for r in mine if not r['found']]
        text = f'{len(failed)} of {len(mine)} runs under the {"thesis rules" if p == "thesis" else "defaults"} ' \
               'found no path'
        if failed:
            worst = sorted({(r['sweep'], r['ants'], r['generations']) for r in failed})
            text += (' (no ant reached the goal in any generation; settings: '
                     + ', '.join(f'Fig. {f} with {a} ants × {g} generations' for f, a, g in worst) + ')')
            if p == 'thesis':
                text += ': without dead-end handling an ant that walks into a pocket dies, and few ants × few ' \
                        'generations can all die'
        notes.append(text + '.')
    return notes


def _ablation_cells(rows, claim: Claim, early: bool) -> Dict[str, Stats]:
    """variant -> Stats of the claim's setting (or its early cut) under that ablation variant."""
    out = {}
    for variant in one_on_variants() + one_off_variants()[1:]:
        mine = select(rows, sweep=ablation_label(claim.figure, variant, early))
        if mine:
            out[variant] = stats(mine)
    return out


def _budget(early: bool) -> str:
    return f'cut to {EARLY_GENERATIONS} generations' if early else 'at the reported settings'


def _ablation_note(rows, claims) -> List[str]:
    notes = []
    for early in (False, True):
        parts = []
        for c in claims:
            cells = _ablation_cells(rows, c, early)
            if NONE not in cells:
                continue
            none = cells[NONE]
            every = f'; all: {cells[ALL].mean:.1f}' if ALL in cells else ''
            singles = [(n, cells[n]) for n in improvements()]
            name, best = min(singles, key=lambda ns: (ns[1].failures > 0, ns[1].mean, ns[0]))
            if best.mean < none.mean:
                parts.append(f'Fig. {c.figure}: {name} ({none.mean:.1f} → {best.mean:.1f}{every})')
            else:
                parts.append(f'Fig. {c.figure}: none helps alone ({none.mean:.1f}{every})')
        if parts:
            notes.append(f'One improvement at a time over the thesis rules, {_budget(early)} (tables below), the '
                         'one that shortens the path most: ' + '; '.join(parts) + '.')
    for early in (False, True):
        parts = []
        for c in claims:
            cells = _ablation_cells(rows, c, early)
            if ALL not in cells or not any(v.startswith(OFF) for v in cells):
                continue
            every = cells[ALL]
            offs = [(v[len(OFF):], cells[v]) for v in one_off_variants()[1:] if v in cells]
            name, worst = max(offs, key=lambda ns: (ns[1].failures, ns[1].mean, ns[0]))
            better = [f'{n} ({st.mean:.1f})' for n, st in offs if st.failures == 0 and st.mean < every.mean]
            text = (f'Fig. {c.figure}: without {name} {worst.mean:.1f} against {every.mean:.1f}'
                    if worst.mean > every.mean else f'Fig. {c.figure}: no single one ({every.mean:.1f})')
            if better:
                text += ', and better without ' + ', '.join(better)
            parts.append(text)
        if parts:
            notes.append(f'The defaults with one improvement off, {_budget(early)}: the one whose loss costs most — '
                         + '; '.join(parts) + '.')
    return notes


def _ablation_tables(rows, claims) -> List[str]:
    heads = {NONE: 'thesis rules', ALL: 'all (defaults)'}
    help_of = {f.name: f.metadata.get('help', '') for f in fields(AcoParams)}
    lines = ['## One improvement at a time', '',
             'The thesis rules with a single improvement switched on, and the defaults with a single one '
             'switched off (mean ± std (best) of the runs\' steps), at the settings of the first table and with '
             f'the same settings cut to {EARLY_GENERATIONS} generations. The switches (aco.AcoParams):', '']
    lines += [f'- `{name}`: {help_of[name].removeprefix("improvement: ")}' for name in improvements()] + ['']
    for title, variants in (('One on over the thesis rules', one_on_variants()),
                            ('One off from the defaults', one_off_variants())):
        for early in (False, True):
            body = []
            for c in claims:
                cells = _ablation_cells(rows, c, early)
                if any(v in cells for v in variants if v not in (NONE, ALL)):
                    body.append(f'| {c.figure} ({c.env}) | '
                                + ' | '.join(cells[v].text() if v in cells else 'not run' for v in variants) + ' |')
            if body:
                lines += [f'### {title}, {_budget(early)}', '',
                          '| Figure | ' + ' | '.join(heads.get(v, ('− ' + v[1:]) if v.startswith(OFF) else f'+ {v}')
                                                  for v in variants) + ' |',
                          '| --- | ' + ' | '.join('---' for _ in variants) + ' |'] + body + ['']
    return lines


def _variance_note(rows, named, presets) -> List[str]:
    sweep = named.get('2.2')
    if sweep is None:
        return []
    parts = []
    for p in presets:
        series = by_value(rows, sweep, p)
        (x0, s0), (x1, s1) = series[0], series[-1]
        trend = 'falls' if s1.std < s0.std else 'rises' if s1.std > s0.std else 'stays the same'
        parts.append(f'{PRESET_STYLE[p]["label"]}: the standard deviation {trend} ({s0.std:.2f} at '
                     f'{_number(x0)} ants, {s1.std:.2f} at {_number(x1)} ants)')
    return ['Fig. 2.4 (thesis: the variance decreases as the ants increase) — ' + '; '.join(parts) + '.']


def _factor_notes(rows, named, presets) -> List[str]:
    notes = []
    for fa, fb, env in (('2.5', '2.6', 'env1'), ('2.10', '2.11', 'env2')):
        if fa not in named or fb not in named:
            continue
        parts = []
        for p in presets:
            a = by_value(rows, named[fa], p)
            b = by_value(rows, named[fb], p)
            best_a, best_b = _best_setting(a), _best_setting(b)
            parts.append(f'{PRESET_STYLE[p]["label"]}: best α = {_number(best_a[0])} ({best_a[1].mean:.1f}), '
                         f'largest α = {_number(a[-1][0])} gives {a[-1][1].mean:.1f}; best β = '
                         f'{_number(best_b[0])} ({best_b[1].mean:.1f}), largest β = {_number(b[-1][0])} gives '
                         f'{b[-1][1].mean:.1f}')
        notes.append(f'α and β on {env} (Figs. {fa}, {fb}; thesis: a large α stagnates'
                     + (', a larger β than α helps on this simple board' if env == 'env1'
                        else ', a large β is worse because the Euclidean heuristic leads into blocked areas')
                     + ') — ' + '; '.join(parts) + '.')
    return notes


def _best_setting(series: Sequence[Tuple[float, Stats]]) -> Tuple[float, Stats]:
    """The x with the lowest mean among those where every run found a path (ties: the smaller x)."""
    return min(series, key=lambda xs: (xs[1].failures > 0, xs[1].mean, xs[0]))


def _grid_note(rows, named, presets) -> List[str]:
    sweep = named.get('2.14')
    if sweep is None:
        return []
    values = dict(sweep.axes)
    gens = values['generations']
    parts = []
    for p in presets:
        spreads = []
        for g in (gens[0], gens[-1]):
            cells = {(a, b): stats(select(rows, sweep='2.14', preset=p, alpha=a, beta=b, generations=g))
                     for a in values['alpha'] for b in values['beta']}
            best = min(cells, key=lambda k: (cells[k].failures > 0, cells[k].mean, k))
            failed = sum(s.failures for s in cells.values())
            cells = {k: s.mean for k, s in cells.items()}
            spreads.append(f'after {g} generations the {len(cells)} means span {min(cells.values()):.1f}–'
                           f'{max(cells.values()):.1f}, best α = {_number(best[0])}, β = {_number(best[1])}'
                           + (f' ({failed} runs without a path)' if failed else ''))
        parts.append(f'{PRESET_STYLE[p]["label"]}: ' + '; '.join(spreads))
    return ['α × β on env3 (Fig. 2.14; thesis: all combinations end at about the same quality, at different '
            'speeds, α = 2, β = 1 among the fastest) — ' + ' | '.join(parts) + '.']


# ---------------------------------------------------------------------------
# The whole study
# ---------------------------------------------------------------------------
def select_sweeps(quick: bool, only: Optional[Sequence[str]] = None) -> List[Sweep]:
    """The sweeps to run: all, or those behind the figures named in ``only`` ('2.4' runs sweep 2.2)."""
    every = sweeps(quick)
    if not only:
        return every
    known = {f.number: f.sweep for f in FIGURES}
    unknown = [n for n in only if n not in known]
    if unknown:
        raise ValueError(f'no thesis figure {unknown[0]!r} in the study (figures: {", ".join(known)})')
    wanted = {known[n] for n in only}
    return [s for s in every if s.figure in wanted]


def revision() -> str:
    """The planner's source revision: git commit, and whether planning/ differs from it."""
    import subprocess
    repo = Path(__file__).resolve().parent.parent.parent
    try:
        head = subprocess.run(['git', '-C', str(repo), 'rev-parse', '--short', 'HEAD'], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(['git', '-C', str(repo), 'status', '--porcelain', '--untracked-files=no', '--',
                                'aco_crawl/planning'],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return 'unknown (not a git checkout)'
    return f'commit {head}' + (' with uncommitted changes in aco_crawl/planning' if dirty else '')


def run_study(out: Path, quick: bool = False, runs: Optional[int] = None, jobs: int = 1,
              presets: Sequence[str] = PRESET_CHOICES, only: Optional[Sequence[str]] = None,
              progress: Optional[Callable[[int, int], None]] = None, command: str = 'aco-crawl study') -> dict:
    """Run the study into ``out``: results.csv, the figures and report.md. Returns a summary."""
    selected = select_sweeps(quick, only)
    runs = runs if runs is not None else (QUICK_RUNS if quick else THESIS_RUNS)
    out.mkdir(parents=True, exist_ok=True)
    todo = tasks(selected, presets, runs)
    t0 = time.perf_counter()
    rows = execute(todo, out / 'results.csv', jobs, progress)
    wall = time.perf_counter() - t0
    info = {'command': command, 'date': time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()),
            'runs': runs, 'jobs': jobs, 'wall_s': wall, 'revision': revision()}
    figures = write_figures(rows, out, selected)
    report = write_report(rows, out, selected, info)
    return {'runs': len(rows), 'wall_s': wall, 'figures': figures, 'report': report,
            'csv': out / 'results.csv'}
