"""The thesis's ACO parameter study (§2.6, Figures 2.2–2.15): sweeps, parallel runs, results.csv, figures, report.md.

``run_study`` is the front door; the work is split by job:

* ``study_design``: the environments, one sweep per thesis figure (``sweeps``,
  ``FIGURES``), the results the thesis reports (``THESIS_CLAIMS``) with their
  ablation, and every run of the study (``tasks``): seed = run index, the same
  seeds at every setting (common random numbers, so a difference between two
  settings is not seed noise; under preset thesis a run of G generations is the
  first G generations of the same seed's longer run).
* ``study_runner``: the runs over a process pool, each appended to results.csv
  as it arrives, so an interrupted study keeps what it did (``execute``,
  ``read_rows``).
* ``study_report``: the statistics of the rows and report.md, every number
  computed from the rows (``write_report``).
* ``study_plots``: the figures, matplotlib Agg (``write_figures``).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Optional, Sequence

from aco_crawl.analysis.study_design import (  # noqa: F401  (the study's public API)
    ALL, ENVIRONMENTS, EARLY_GENERATIONS, FIGURES, NONE, OFF, PRESET_CHOICES, QUICK_RUNS, RULES, THESIS_CLAIMS,
    THESIS_OPTIMA, THESIS_RUNS, Claim, Figure, Sweep, Task, ablation_label, ablation_variants, board, improvements,
    one_off_variants, one_on_variants, optimum, select_sweeps, sweeps, tasks, variant_params)
from aco_crawl.analysis.study_plots import write_figures
from aco_crawl.analysis.study_report import Stats, by_value, explain, select, stats, write_report  # noqa: F401
from aco_crawl.analysis.study_runner import (  # noqa: F401
    COLUMNS, execute, first_best_generation, read_rows, run_task)


def revision() -> str:
    """Return the planner's source revision: git commit, and whether planning/ differs from it."""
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
