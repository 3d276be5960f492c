"""Footfall (gait) diagram of a crawl: one bar row per limb, black while the limb is on the ground.

The timeline is :meth:`aco_crawl.sim.ground_truth.GroundTruth.timeline`'s:
a sequence of (time s, limbs down) with limbs in the order LA, RA, LL, RL.
"""
from typing import Sequence, Tuple

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

LIMB_LABELS = ('left hand', 'right hand', 'left knee', 'right knee')   # LA, RA, LL, RL


def _segments(times: np.ndarray, down: np.ndarray) -> Sequence[Tuple[float, float]]:
    """(start s, width s) of each run of True in ``down``; sample i lasts until sample i + 1."""
    if len(times) == 0:
        return []
    step = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    ends = np.append(times[1:], times[-1] + step)
    edges = np.diff(np.concatenate(([0], down.astype(int), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(times[a]), float(ends[b] - times[a])) for a, b in zip(starts, stops)]


def plot_footfall(timeline: Sequence[Tuple[float, Sequence[bool]]], path: str, title: str = '',
                  labels: Sequence[str] = LIMB_LABELS) -> None:
    """Write the footfall diagram of ``timeline`` to the PNG ``path``; the left hand is the top row."""
    times = np.array([t for t, _ in timeline], float)
    down = np.array([list(d) for _, d in timeline], bool).reshape(len(times), -1)
    n = down.shape[1] if down.size else len(labels)
    fig, ax = plt.subplots(figsize=(10, 0.5 * n + 1.2))
    for row in range(n):
        y = n - 1 - row
        ax.broken_barh(_segments(times, down[:, row]) if down.size else [], (y - 0.4, 0.8), facecolors='black')
    ax.set_yticks(range(n))
    ax.set_yticklabels(list(labels[:n])[::-1])
    ax.set_ylim(-0.6, n - 0.4)
    if len(times):
        ax.set_xlim(times[0], times[-1])
    ax.set_xlabel('time (s)')
    ax.set_title(title)
    ax.grid(axis='x', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
