"""Plot the 4-cell CPG network of thesis §3.1 in each gait: start and stop through the Hopf bifurcation.

    .venv/bin/python -m aco_crawl.analysis.cpg_plot [--out docs/cpg_gaits.png]

Each panel runs the rhythmic network alone (no robot, no load feedback): m < 0
(at rest), then m > 0 (the cells oscillate with amplitude √m, locked into the
gait's phase relation by the couplings k_ij), then m < 0 again (they stop).
"""
import argparse
import sys

import numpy as np

from aco_crawl.locomotion.cpg import GAITS, RhythmicNetwork

LIMB_NAMES = ('left arm', 'right arm', 'left leg', 'right leg')
DT = 0.001
PHASES = ((0.5, -0.01), (4.0, 0.09), (1.5, -0.01))    # (seconds, m): rest, crawl (√m = 0.3), stop


def simulate(gait: str):
    """Run the rest / crawl / stop schedule; return the times and the cells' x − y (rad)."""
    net = RhythmicNetwork(gait)
    y = np.zeros(4)
    times, xs = [], []
    t = 0.0
    for seconds, m in PHASES:
        net.m = np.full(4, m)
        for _ in range(int(round(seconds / DT))):
            net.step(DT, y)
            t += DT
            times.append(t)
            xs.append(net.x - y)
    return np.array(times), np.array(xs)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', default='docs/cpg_gaits.png', help='PNG file to write')
    args = parser.parse_args(argv)
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(GAITS), 1, figsize=(8, 2.0 * len(GAITS)), sharex=True)
    for ax, gait in zip(axes, GAITS):
        t, x = simulate(gait)
        for i, name in enumerate(LIMB_NAMES):
            ax.plot(t, x[:, i], lw=1.2, ls='-' if i < 2 else '--', label=name)
        start, crawl_end = PHASES[0][0], PHASES[0][0] + PHASES[1][0]
        ax.axvspan(start, crawl_end, color='0.93', zorder=0)
        ax.set_ylabel(f'{gait}\nx − y (rad)')
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=4, fontsize=8, loc='upper right')
    axes[0].set_title('4-cell CPG network (eq. 3.4–3.6): m > 0 in the shaded span, m < 0 outside')
    axes[-1].set_xlabel('time (s)')
    fig.tight_layout()
    try:
        fig.savefig(args.out, dpi=80)
    except OSError as error:
        print(f'cpg_plot: error: cannot write {args.out}: {error.strerror}', file=sys.stderr)
        return 2
    print(args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
