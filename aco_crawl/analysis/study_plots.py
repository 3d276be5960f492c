"""The parameter study's figures: one PNG per thesis figure of §2.6 (matplotlib, Agg), drawn from the rows."""
from __future__ import annotations

import math
from pathlib import Path
from typing import List, Sequence

import numpy as np

from aco_crawl.analysis.study_design import (AXIS_LABELS, FIGURES, PRESET_CHOICES, THESIS_CLAIMS, Figure, Sweep,
                                             number_text, optimum)
from aco_crawl.analysis.study_report import PRESET_STYLE, by_value, select, stats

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
            ax.set_xticks(range(len(betas)), [number_text(b) for b in betas], fontsize=7)
            ax.set_yticks(range(len(alphas)), [number_text(a) for a in alphas], fontsize=7)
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
