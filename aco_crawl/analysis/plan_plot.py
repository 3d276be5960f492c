"""A planning result as a picture: the map with the path, the colony's pheromone, its convergence per generation."""
import math
from typing import Optional, Sequence

from aco_crawl.planning.grid import Cell, Grid


def plot_plan(grid: Grid, path: Sequence[Cell], history_best: Sequence[float],
              history_mean: Sequence[float], out: str, title: str = '',
              optimum: Optional[int] = None, pheromone=None) -> None:
    """Write a PNG: the map (obstacles black, path in red), the pheromone if given, best and mean per generation.

    ``pheromone`` is the colony's τ as OccupancyGrid values ([height, width] or
    flat, 0-100, -1 on obstacles: :func:`aco_crawl.scene.pheromone_values`).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    if pheromone is None:
        fig, (ax_map, ax_hist) = plt.subplots(1, 2, figsize=(10, 4.6), gridspec_kw={'width_ratios': [1, 1.3]})
    else:
        fig, (ax_map, ax_tau, ax_hist) = plt.subplots(1, 3, figsize=(14.5, 4.6),
                                                      gridspec_kw={'width_ratios': [1, 1.15, 1.3]})
        draw_pheromone(ax_tau, np.asarray(pheromone).reshape(grid.height, grid.width), path)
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


def draw_pheromone(ax, values, path: Sequence[Cell] = (), extent=None) -> None:
    """Draw OccupancyGrid pheromone values ([height, width], 0-100, -1 obstacles) on ``ax``, obstacles black."""
    import numpy as np
    height, width = values.shape
    extent = extent or (0, width, 0, height)
    shown = np.ma.masked_less(values.astype(float), 0)
    ax.set_facecolor('black')
    image = ax.imshow(shown, cmap='YlOrRd', origin='lower', vmin=0, vmax=100, extent=extent,
                      interpolation='nearest')
    if path:
        sx, sy = (extent[1] - extent[0]) / width, (extent[3] - extent[2]) / height
        xs, ys = zip(*[(extent[0] + (x + 0.5) * sx, extent[2] + (y + 0.5) * sy) for x, y in path])
        ax.plot(xs, ys, '-', color='tab:blue', lw=1, alpha=0.7)
    ax.figure.colorbar(image, ax=ax, shrink=0.8, label='pheromone τ (% of the largest)')
    ax.set_aspect('equal')
    ax.set_title('pheromone at the end', fontsize=9)
