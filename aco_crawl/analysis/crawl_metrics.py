"""The crawl's figures from odometry samples: distance, forward speed, turn rate, tilt, falls, drift.

A sample is a dict with ``t`` (simulated s), ``x``, ``y``, ``z`` (m, map frame)
and ``roll``, ``pitch``, ``yaw`` (rad) of the trunk. Pure: no ROS, no PyBullet
(the fall rule is ``locomotion.fall.has_fallen``).
"""
import math
from typing import Dict, Sequence

from aco_crawl.locomotion.fall import has_fallen

#: Simulated seconds left out of the mean speed and turn rate (the gait's start-up).
STARTUP_S = 3.0


def summarise(samples: Sequence[Dict[str, float]], wall_s: float, collisions: int = 0) -> dict:
    """Summarise a crawl from its odometry samples.

    The summary holds distance_m, speed_mps and yaw_rate_dps (after start-up), max_roll_deg,
    max_pitch_deg, fell, sim_s, wall_s, real_time_factor, lateral_m (drift across the start
    heading) and collisions.
    """
    first, last = samples[0], samples[-1]
    sim_s = last['t'] - first['t']
    yaw, prev, unwrapped = first['yaw'], first['yaw'], []
    for s in samples:
        yaw += math.remainder(s['yaw'] - prev, 2 * math.pi)
        prev = s['yaw']
        unwrapped.append(yaw)
    startup = min(STARTUP_S, sim_s / 3.0)
    k = next(i for i, s in enumerate(samples) if s['t'] - first['t'] >= startup)
    mid = samples[k]
    span = max(last['t'] - mid['t'], 1e-9)
    # Forward speed: progress along the heading, integrated sample to sample.
    progress = 0.0
    for a, b in zip(samples[k:], samples[k + 1:]):
        progress += (b['x'] - a['x']) * math.cos(a['yaw']) + (b['y'] - a['y']) * math.sin(a['yaw'])
    h0 = first['yaw']
    dx, dy = last['x'] - first['x'], last['y'] - first['y']
    fell = any(has_fallen(s['roll'], s['pitch'], s['z']) for s in samples)
    return {
        'distance_m': round(math.hypot(dx, dy), 3),
        'speed_mps': round(progress / span, 3),
        'yaw_rate_dps': round(math.degrees(unwrapped[-1] - unwrapped[k]) / span, 2),
        'max_roll_deg': round(math.degrees(max(abs(s['roll']) for s in samples)), 1),
        'max_pitch_deg': round(math.degrees(max(abs(s['pitch']) for s in samples)), 1),
        'fell': bool(fell),
        'sim_s': round(sim_s, 2),
        'wall_s': round(wall_s, 2),
        'real_time_factor': round(sim_s / wall_s, 2) if wall_s > 0 else None,
        'lateral_m': round(-dx * math.sin(h0) + dy * math.cos(h0), 3),
        'collisions': int(collisions),
    }
