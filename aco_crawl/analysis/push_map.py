"""Push-survival map of a gait: the pushes on the trunk (force × duration; left, right, behind) it rides out.

Each cell is one in-process trial (``analysis.trial``): the gait crawls, a
constant force acts on the trunk's centre of mass from ``push_at_s`` for the
cell's duration (``sim.terrain.Push``, map frame, the robot heading +x), and the
crawl goes on ``after_s`` more seconds; the cell is survived when the robot has
not fallen (``locomotion.fall.has_fallen``) by then.

    python -m aco_crawl.analysis.push_map --out docs/push_map_trot.png [--gait trot] [--json]

The static tipping force of a crawler with a support ``w`` wide under a centre
of mass ``h`` high is about m g w / (2 h): 33 kg, 0.37 m, 0.3 m give about 200 N.
"""
import argparse
import json
import sys
from typing import Dict, List, Sequence, Tuple

#: Push directions in the robot's frame at the start (it heads +x): unit force vectors.
DIRECTIONS: Dict[str, Tuple[float, float, float]] = {
    'left': (0.0, -1.0, 0.0),      # from the left: the force points to the robot's right (−y)
    'right': (0.0, 1.0, 0.0),
    'behind': (1.0, 0.0, 0.0),
}
FORCES_N: Tuple[float, ...] = (60.0, 80.0, 100.0, 120.0, 150.0, 180.0, 220.0)
DURATIONS_S: Tuple[float, ...] = (0.2, 0.3, 0.6, 1.0)
#: Issue 19's targets: (force N, duration s) every side must survive.
TARGETS: Tuple[Tuple[float, float], ...] = ((150.0, 0.3), (80.0, 1.0))


def survives(gait: str, direction: str, force_n: float, duration_s: float, push_at_s: float = 8.0,
             after_s: float = 4.0, feedback: bool = True) -> dict:
    """Crawl ``gait`` and push it once; return whether it stayed up, with the trial's peak roll and speed."""
    from aco_crawl.analysis.trial import Trial, run_trial
    from aco_crawl.locomotion.cpg import GaitParams, LoadFeedback
    force = tuple(force_n * c for c in DIRECTIONS[direction])
    r = run_trial(Trial(seconds=push_at_s + duration_s + after_s, gait=GaitParams(gait=gait),
                        feedback=LoadFeedback(enabled=feedback), push_n=force, push_at_s=push_at_s,
                        push_s=duration_s))
    return {'direction': direction, 'force_n': force_n, 'duration_s': duration_s, 'survived': not r['fell'],
            'max_roll_deg': r['max_roll_deg'], 'max_pitch_deg': r['max_pitch_deg']}


def push_map(gait: str = 'trot', forces: Sequence[float] = FORCES_N, durations: Sequence[float] = DURATIONS_S,
             directions: Sequence[str] = tuple(DIRECTIONS), progress=None) -> List[dict]:
    """Every (direction, force, duration) cell, one trial each, one after the other."""
    cells = []
    for direction in directions:
        for duration in durations:
            for force in forces:
                cells.append(survives(gait, direction, force, duration))
                if progress is not None:
                    progress(cells[-1])
    return cells


def target_verdicts(cells: Sequence[dict]) -> List[Tuple[str, bool]]:
    """(target, met) for each side and each of :data:`TARGETS`: that push and every weaker or shorter one survived."""
    out = []
    for direction in sorted({c['direction'] for c in cells}):
        side = [c for c in cells if c['direction'] == direction]
        for force, duration in TARGETS:
            weaker = [c for c in side if c['force_n'] <= force and c['duration_s'] <= duration]
            exact = any(c['force_n'] == force and c['duration_s'] == duration for c in weaker)
            out.append((f'{direction}: {force:.0f} N for {duration} s', exact and all(c['survived'] for c in weaker)))
    return out


def plot(cells: Sequence[dict], path: str, title: str) -> None:
    """One panel per direction: force against duration, a filled square survived, a cross fell."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    directions = [d for d in DIRECTIONS if any(c['direction'] == d for c in cells)]
    fig, axes = plt.subplots(1, len(directions), figsize=(3.6 * len(directions), 3.4), sharey=True)
    axes = list(axes) if len(directions) > 1 else [axes]
    for ax, direction in zip(axes, directions):
        side = [c for c in cells if c['direction'] == direction]
        up = [c for c in side if c['survived']]
        down = [c for c in side if not c['survived']]
        ax.scatter([c['duration_s'] for c in up], [c['force_n'] for c in up], marker='s', s=90, c='tab:green',
                   label='rode it out')
        ax.scatter([c['duration_s'] for c in down], [c['force_n'] for c in down], marker='x', s=90, c='tab:red',
                   label='fell')
        for force, duration in TARGETS:
            ax.plot(duration, force, marker='o', ms=16, mfc='none', mec='k')
        ax.set_title(f'push from {direction}')
        ax.set_xlabel('duration (s)')
        ax.grid(alpha=0.3)
    axes[0].set_ylabel('force on the trunk (N)')
    fig.suptitle(title + ' (circles: the targets)')
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.legend(*axes[0].get_legend_handles_labels(), loc='lower center', ncol=2, fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    from aco_crawl.locomotion.cpg import GAITS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--gait', default='trot', choices=tuple(GAITS))
    parser.add_argument('--out', default='', help='PNG of the map')
    parser.add_argument('--json', action='store_true', help='print every cell as JSON at the end')
    args = parser.parse_args(argv)
    cells = push_map(args.gait, progress=lambda c: print(
        f"{c['direction']:6s} {c['force_n']:5.0f} N {c['duration_s']:.1f} s: "
        f"{'up  ' if c['survived'] else 'FELL'} roll {c['max_roll_deg']} deg", flush=True))
    for target, met in target_verdicts(cells):
        print(f'{"MET " if met else "MISS"}  {target}')
    if args.out:
        plot(cells, args.out, f'{args.gait}: pushes it rides out')
    if args.json:
        print(json.dumps(cells))
    return 0


if __name__ == '__main__':
    sys.exit(main())
