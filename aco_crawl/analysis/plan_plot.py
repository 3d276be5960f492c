"""A planning result as a picture: the map with the path, and the colony's convergence per generation."""
import math
from typing import Optional, Sequence

from aco_crawl.planning.grid import Cell, Grid


def plot_plan(grid: Grid, path: Sequence[Cell], history_best: Sequence[float],
              history_mean: Sequence[float], out: str, title: str = '',
              optimum: Optional[int] = None) -> None:
    """Write a PNG: left the map (obstacles black, path in red), right best and mean per generation."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    fig, (ax_map, ax_hist) = plt.subplots(1, 2, figsize=(10, 4.6), gridspec_kw={'width_ratios': [1, 1.3]})
    ax_map.imshow(grid.occupied, cmap='Greys', origin='lower', vmin=0, vmax=1.4,
                  extent=(0, grid.width, 0, grid.height))
    if path:
        xs, ys = zip(*[(x + 0.5, y + 0.5) for x, y in path])
        ax_map.plot(xs, ys, '-o', color='tab:red', ms=3, lw=2, label=f'path, {len(path) - 1} steps')
        ax_map.plot(xs[0], ys[0], 's', color='tab:green', ms=9, label='start')
        ax_map.plot(xs[-1], ys[-1], '*', color='tab:blue', ms=13, label='goal')
        ax_map.legend(loc='upper center', bbox_to_anchor=(0.5, -0.04), ncol=3, fontsize=8, frameon=False)
    ax_map.set_xticks(range(0, grid.width + 1, max(1, grid.width // 8)))
    ax_map.set_yticks(range(0, grid.height + 1, max(1, grid.height // 8)))
    ax_map.grid(alpha=0.25)
    ax_map.set_aspect('equal')
    gens = np.arange(len(history_best))
    best = np.array([v if v is not None and math.isfinite(v) else np.nan for v in history_best], float)
    mean = np.array([v if v is not None and math.isfinite(v) else np.nan for v in history_mean], float)
    ax_hist.plot(gens, mean, color='tab:orange', label='mean of the arriving ants')
    ax_hist.plot(gens, best, color='tab:red', label='generation best')
    ax_hist.plot(gens, np.fmin.accumulate(np.where(np.isnan(best), np.inf, best)), ':', color='k',
                 label='best so far')
    if optimum is not None:
        ax_hist.axhline(optimum, color='tab:green', lw=1, ls='--', label=f'optimum {optimum}')
    ax_hist.set_xlabel('generation')
    ax_hist.set_ylabel('path length (colony objective)')
    ax_hist.grid(alpha=0.3)
    ax_hist.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    try:
        fig.savefig(out, dpi=80)
    finally:
        plt.close(fig)
