"""Each limb's contacts and slip per eighth of its CPG unit's phase, from an in-process trial.

The ground truth (``sim.ground_truth``) says how much a crawl slips; this says
when in the stride and which way, the reading every gait change of issue 19 was
judged by (docs/crawl.md, "Contacts that hold", "The walk's contacts"):

    python -m aco_crawl.analysis.contact_phases --gait walk [--seconds 24] [--pipeline]
        [--nodes-start] [--shape '{"stance": 0.8}'] [--json] [--plot FILE]

Once a state (after its physics steps, after the same start-up as the ground
truth's), for each limb: its unit's phase θ = atan2(z, x − y) (0 at the start of
the CPG stance, π at the start of its swing), the floor's normal force on it, and
its slip, the velocity of the link's material point at each contact point along
the floor (the ground truth's definition), normal-force weighted, split into the
trunk's forward and the limb's outward direction. Per limb and eighth of θ:

- ``down``: the share of the eighth's samples with the limb down (the ground
  truth's ``contact_force_n``);
- ``force_n``: the mean normal force while down;
- ``slipping``: the eighth's samples down and slipping (> 2 cm/s) as a share of
  all the trial's down samples, over every limb (the eighths of all limbs add up
  to ``slipping_share``, the ground truth's ``slip_over_2cm_share`` sampled once a
  state);
- ``forward_mps``, ``outward_mps``: the mean slip velocity while slipping.

``support`` is the share of the states each set of limbs carried more than
``--loaded-n`` (default 20 N) each.
"""
import argparse
import contextlib
import dataclasses
import json
import math
import sys
from typing import Dict, Iterator, List, Optional

import numpy as np

from aco_crawl.locomotion import icub
from aco_crawl.sim.ground_truth import SLIP_LIMIT_MPS

EIGHTHS = 8
LOADED_N = 20.0


def check_shape(overrides: Dict[str, float]) -> None:
    """Raise ValueError unless every key of ``overrides`` is a numeric :class:`GaitShape` field."""
    from aco_crawl.locomotion import cpg
    fields = {f.name for f in dataclasses.fields(cpg.GaitShape)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(f'not a GaitShape field: {", ".join(unknown)} (fields: {", ".join(sorted(fields))})')
    bad = sorted(k for k, v in overrides.items() if isinstance(v, bool) or not isinstance(v, (int, float))
                 or not math.isfinite(v))
    if bad:
        raise ValueError(f'GaitShape fields must be finite numbers: {", ".join(bad)}')


def parse_shape(text: str) -> Dict[str, float]:
    """Return the GaitShape overrides of a JSON object (``'{"stance": 0.8}'``); ValueError says what is wrong."""
    try:
        shape = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f'is not JSON: {exc}') from None
    if not isinstance(shape, dict):
        raise ValueError('must be a JSON object, e.g. {"stance": 0.8}')
    check_shape(shape)
    return shape


@contextlib.contextmanager
def shape_overrides(gait: str, overrides: Dict[str, float]) -> Iterator[None]:
    """Run with ``cpg.GAIT_SHAPES[gait]``'s fields replaced by ``overrides`` (restored after)."""
    from aco_crawl.locomotion import cpg
    check_shape(overrides)
    before = cpg.GAIT_SHAPES[gait]
    cpg.GAIT_SHAPES[gait] = dataclasses.replace(before, **{k: float(v) for k, v in overrides.items()})
    try:
        yield
    finally:
        cpg.GAIT_SHAPES[gait] = before


class PhaseReader:
    """The ``on_tick`` of :func:`aco_crawl.analysis.trial.run_trial`: one sample per limb per state."""

    def __init__(self, loaded_n: float = LOADED_N, startup_s: Optional[float] = None):
        from aco_crawl.analysis.crawl_metrics import STARTUP_S
        self.loaded_n = float(loaded_n)
        self.startup_s = STARTUP_S if startup_s is None else float(startup_s)
        n = len(icub.LIMBS)
        self.samples = np.zeros((n, EIGHTHS), np.int64)
        self.down = np.zeros((n, EIGHTHS), np.int64)
        self.force = np.zeros((n, EIGHTHS))
        self.slipping = np.zeros((n, EIGHTHS), np.int64)
        self.slip_sum = np.zeros((n, EIGHTHS, 2))        # forward, outward (m/s) while slipping
        self.support: Dict[str, int] = {}
        self.states = 0
        self._t0: Optional[float] = None
        self._links: Optional[Dict[int, int]] = None

    def __call__(self, world, gait) -> None:
        import pybullet as p
        if self._t0 is None:
            self._t0 = world.sim_time
        if world.sim_time - self._t0 < self.startup_s:
            return
        truth = world.truth
        if self._links is None:
            order = {limb: k for k, limb in enumerate(icub.LIMBS)}
            self._links = {link: order[truth.limbs[k]] for link, k in truth.limb_links().items()}
        n = len(icub.LIMBS)
        state = gait.state()
        eighth = (np.mod(np.arctan2(state['z'], state['x']), 2.0 * math.pi) / (2.0 * math.pi) * EIGHTHS).astype(int)
        eighth = np.minimum(eighth, EIGHTHS - 1)
        heading = world.trunk().heading
        forward = np.array([math.cos(heading), math.sin(heading), 0.0])
        left = np.array([-math.sin(heading), math.cos(heading), 0.0])
        force = np.zeros(n)
        slip = np.zeros((n, 3))
        contacts = [c for c in p.getContactPoints(bodyA=world.robot, physicsClientId=world.client)
                    if c[2] in truth.floor_ids and c[9] > 0.0 and c[3] in self._links]
        motion = truth.link_motions({c[3] for c in contacts})
        for c in contacts:
            k = self._links[c[3]]
            com, linear, angular = motion[c[3]]
            velocity = np.asarray(linear) + np.cross(angular, np.asarray(c[5]) - np.asarray(com))
            normal = np.asarray(c[7])
            force[k] += c[9]
            slip[k] += c[9] * (velocity - velocity.dot(normal) * normal)
        self.states += 1
        loaded = []
        for k, limb in enumerate(icub.LIMBS):
            e = eighth[k]
            self.samples[k, e] += 1
            if force[k] > self.loaded_n:
                loaded.append(limb)
            if force[k] <= truth.contact_force_n:
                continue
            self.down[k, e] += 1
            self.force[k, e] += force[k]
            v = slip[k] / force[k]
            if math.sqrt(float(v.dot(v))) > SLIP_LIMIT_MPS:
                self.slipping[k, e] += 1
                side = 1.0 if limb.startswith('L') else -1.0
                self.slip_sum[k, e] += (v.dot(forward), side * v.dot(left))
        key = '+'.join(loaded) or 'none'
        self.support[key] = self.support.get(key, 0) + 1

    def summary(self) -> dict:
        """Return the per-limb, per-eighth table, the slipping share and the support patterns."""
        all_down = int(self.down.sum())
        limbs = {}
        for k, limb in enumerate(icub.LIMBS):
            rows = []
            for e in range(EIGHTHS):
                n, d, s = int(self.samples[k, e]), int(self.down[k, e]), int(self.slipping[k, e])
                rows.append({
                    'eighth': e, 'samples': n,
                    'down': round(d / n, 3) if n else None,
                    'force_n': round(self.force[k, e] / d, 1) if d else None,
                    'slipping': round(s / all_down, 4) if all_down else None,
                    'forward_mps': round(self.slip_sum[k, e, 0] / s, 3) if s else None,
                    'outward_mps': round(self.slip_sum[k, e, 1] / s, 3) if s else None})
            limbs[limb] = rows
        support = {key: round(count / self.states, 3) for key, count in
                   sorted(self.support.items(), key=lambda kv: -kv[1])} if self.states else {}
        return {'states': self.states, 'loaded_n': self.loaded_n,
                'slipping_share': round(int(self.slipping.sum()) / all_down, 4) if all_down else None,
                'limbs': limbs, 'support': support}


def read_phases(gait: str = 'walk', seconds: float = 24.0, pipeline: bool = False, nodes_start: bool = False,
                shape: Optional[Dict[str, float]] = None, forward: float = 0.1, turn: float = 0.0,
                loaded_n: float = LOADED_N) -> dict:
    """Run one in-process trial of ``gait`` and return its ground-truth figures and the per-phase reading."""
    from aco_crawl.analysis.trial import Trial, run_trial
    from aco_crawl.locomotion.cpg import GaitParams
    reader = PhaseReader(loaded_n)
    with shape_overrides(gait, shape or {}):
        result = run_trial(Trial(seconds=seconds, forward=forward, turn=turn, gait=GaitParams(gait=gait),
                                 pipeline=pipeline, nodes_start=nodes_start), reader)
    keys = ('fell', 'speed_mps', 'slip_over_2cm_share', 'stance_slip_median_max_mps', 'two_plus_down_share',
            'torque_cap_worst')
    return {'gait': gait, 'shape': shape or {}, 'pipeline': pipeline, 'nodes_start': nodes_start,
            'trial': {k: result.get(k) for k in keys}, 'phases': reader.summary()}


def format_table(reading: dict) -> List[str]:
    """Plain-text lines: the trial's figures, then per limb the eighths' down, force, slipping, direction."""
    t, ph = reading['trial'], reading['phases']
    lines = [f"{reading['gait']}: {t['speed_mps']} m/s, slipping {t['slip_over_2cm_share']} of stance "
             f"(ground truth; {ph['slipping_share']} sampled once a state), worst median slip "
             f"{t['stance_slip_median_max_mps']} m/s, fell {t['fell']}",
             'eighth of the CPG phase (0-3 stance, 4-7 swing):   ' + ' '.join(f'{e:>6d}' for e in range(EIGHTHS))]
    for limb, rows in ph['limbs'].items():
        for label, key, fmt in (('down', 'down', '{:6.2f}'), ('force N', 'force_n', '{:6.0f}'),
                                ('slipping', 'slipping', '{:6.3f}'), ('fwd m/s', 'forward_mps', '{:6.3f}'),
                                ('out m/s', 'outward_mps', '{:6.3f}')):
            cells = ' '.join('     -' if r[key] is None else fmt.format(r[key]) for r in rows)
            lines.append(f'{limb} {label:<9s}{"":38s}{cells}')
    support = ', '.join(f'{k} {v:.0%}' for k, v in list(ph['support'].items())[:6])
    lines.append(f"support (limbs over {ph['loaded_n']:.0f} N): {support}")
    return lines


def plot(reading: dict, path: str) -> None:
    """Two heat maps, limb × eighth: the share down and the slipping share."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    limbs = list(reading['phases']['limbs'])
    grid = {key: np.array([[np.nan if r[key] is None else r[key] for r in reading['phases']['limbs'][limb]]
                           for limb in limbs]) for key in ('down', 'slipping')}
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
    for ax, key, title in zip(axes, ('down', 'slipping'),
                              ('share of the eighth down', 'slipping, share of all stance samples')):
        image = ax.imshow(grid[key], cmap='viridis', aspect='auto')
        ax.set_yticks(range(len(limbs)), limbs)
        ax.set_xticks(range(EIGHTHS))
        ax.set_xlabel('eighth of the CPG phase (0-3 stance, 4-7 swing)')
        ax.set_title(title)
        fig.colorbar(image, ax=ax)
    fig.suptitle(f"{reading['gait']}: slipping {reading['trial']['slip_over_2cm_share']} of stance")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    from aco_crawl.locomotion.cpg import GAITS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--gait', default='walk', choices=tuple(GAITS))
    parser.add_argument('--seconds', type=float, default=24.0, help='simulated s of the trial')
    parser.add_argument('--forward', type=float, default=0.1, help='/cmd_vel linear.x (m/s)')
    parser.add_argument('--turn', type=float, default=0.0, help='/cmd_vel angular.z (rad/s)')
    parser.add_argument('--pipeline', action='store_true', help="each state stepped with the answer to the one before")
    parser.add_argument('--nodes-start', action='store_true',
                        help="the first state answered with the posture, as cpg_gait answers it")
    parser.add_argument('--shape', default='{}', help='JSON object of GaitShape fields to override')
    parser.add_argument('--loaded-n', type=float, default=LOADED_N, help='a limb carries above this (N)')
    parser.add_argument('--json', action='store_true', help='print the reading as JSON')
    parser.add_argument('--plot', default='', help='PNG of the per-phase heat maps')
    args = parser.parse_args(argv)
    if not 0.0 < args.seconds <= 3600.0:
        parser.error(f'--seconds must be in (0, 3600], not {args.seconds}')
    try:
        shape = parse_shape(args.shape)
    except ValueError as exc:
        parser.error(f'--shape: {exc}')
    reading = read_phases(args.gait, args.seconds, args.pipeline, args.nodes_start, shape,
                          args.forward, args.turn, args.loaded_n)
    print('\n'.join(format_table(reading)))
    if args.plot:
        plot(reading, args.plot)
        print(f'wrote {args.plot}')
    if args.json:
        print(json.dumps(reading))
    return 0


if __name__ == '__main__':
    sys.exit(main())
