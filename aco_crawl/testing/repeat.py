"""Repeatable crossings, run twice and compared: what test_repeatable and bench_repeatable share.

A repeatable crossing (``CrossingRun(repeatable=True)``) with one seed must give
the same summary figures (:data:`REPEATED`) and the same /odom track in its bag,
stamp for stamp (:func:`odom_track`).
"""
from pathlib import Path
from typing import List, Optional, Tuple

from aco_crawl.bag import read_bag

#: The figures of a summary that a repeatable crossing repeats.
REPEATED = ('outcome', 'sim_s', 'trajectory_length_m', 'planned_cells', 'replans', 'collisions', 'states',
            'final_cell')

Pose = Tuple[Tuple[float, float, float], Tuple[float, float, float, float]]


def odom_track(bag: Path) -> List[Tuple[Tuple[int, int], Pose]]:
    """Return the bag's /odom as ((sec, nanosec), (position, orientation)), in stamp order, each state once.

    The initial state goes out at start-up and once more when everyone listens: both
    copies must be the same state (ValueError otherwise).
    """
    track = {}
    for message in read_bag(bag, ['/odom']):
        stamp, p = message.message.header.stamp, message.message.pose.pose
        pose = ((p.position.x, p.position.y, p.position.z),
                (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))
        if track.setdefault((stamp.sec, stamp.nanosec), pose) != pose:
            raise ValueError(f'{bag}: two different /odom states stamped {stamp.sec}.{stamp.nanosec:09d}')
    return sorted(track.items())


def crossing(run_dir: Path, board: str, scenario: Optional[str] = None, seed: int = 0, repeatable: bool = True,
             timeout: float = 900.0) -> Tuple[dict, list]:
    """Cross ``board`` (repeatable by default); return (summary.json's dict, the bag's /odom track)."""
    from aco_crawl.orchestrate import CrossingRun
    with CrossingRun(run_dir=run_dir, repeatable=repeatable) as run:
        run.start(board, scenario=scenario, seed=seed)
        run.wait_for_outcome(timeout)
        run.shutdown()
        summary = run.summary().to_dict()
    return summary, odom_track(run_dir / 'bag')


def describe(track: list) -> str:
    """One line on an /odom track: its first and last stamps and the gaps between states (a state not recorded)."""
    if not track:
        return 'no state'
    times = [sec + nanosec * 1e-9 for (sec, nanosec), _ in track]
    steps = sorted(b - a for a, b in zip(times, times[1:]))
    step = steps[len(steps) // 2] if steps else 0.0
    gaps = [(a, b) for a, b in zip(times, times[1:]) if step and b - a > 1.5 * step]
    where = ', '.join(f'{a:.3f}-{b:.3f}' for a, b in gaps[:3]) + (' ...' if len(gaps) > 3 else '')
    return f'{times[0]:.3f} to {times[-1]:.3f} s, ' + (f'{len(gaps)} gaps: {where}' if gaps else 'no gap')


def differences(first: Tuple[dict, list], second: Tuple[dict, list]) -> List[str]:
    """Return what differs between two crossings (summary figures, /odom track); [] when they are the same."""
    (a, track_a), (b, track_b) = first, second
    out = [f'{key}: {a.get(key)!r} != {b.get(key)!r}' for key in REPEATED if a.get(key) != b.get(key)]
    if len(track_a) != len(track_b):
        out.append(f'/odom: {len(track_a)} != {len(track_b)} states ({describe(track_a)}; {describe(track_b)})')
    else:
        out += [f'/odom at {sa}: {pa} != {pb} (stamp {sb})' for (sa, pa), (sb, pb) in zip(track_a, track_b)
                if (sa, pa) != (sb, pb)][:3]
    return out
