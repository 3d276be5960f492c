"""Ground truth of a crawl measured from PyBullet every physics step: contacts, slip, loads, torque caps, power.

No ROS here. :class:`GroundTruth` is told once which bodies, links and joints
matter (explicit PyBullet ids), then :meth:`GroundTruth.record` is called once
per physics step, after ``stepSimulation``; :meth:`GroundTruth.summary` turns
what it saw into plain floats that say whether the gait is credible crawling
(supported on hands and knees, not sliding, inside the joint and torque limits).

Definitions (per physics step of ``time_step`` s)
- A limb is *down* when the floor's normal force summed over its links'
  contact points exceeds ``contact_force_n``.
- Slip of a contact point: the velocity of the robot link's material point at
  the contact position, v = v_com + ω × (p − p_com), relative to the static
  floor, minus its component along the contact normal. A limb's slip in a step
  is the normal-force-weighted mean over its contact points; the slip
  statistics are over the (step, limb down) samples.
- Phases (stance, swing) are debounced: a contact or a gap shorter than
  ``debounce_s`` (80 ms) does not start a new phase. The crawl's limbs bounce
  for 30-50 ms at touch-down and its swings last over 0.5 s: a shorter gap is
  a bounce, not a step (the raw contacts stay in ``duty_factor`` and the
  timeline). ``stride_hz`` counts debounced
  touchdowns; ``duty_factor`` is the raw share of steps down.
- Torque at the cap: |applied motor torque| ≥ 0.99 · cap. Clipped: the target
  sent differs from the one requested by more than 1e-9 rad.
- Mechanical power: Σ_joints |τ · q̇| (W).

Medians and percentiles come from fixed-width histograms (slip: 0.5 mm/s bins
up to 5 m/s; normal force: 0.005 body weights up to 20), so memory stays
bounded however long the run; maxima are exact.
"""
import math
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import pybullet as p

GRAVITY_MPS2 = 9.81
SLIP_BIN_MPS = 0.0005
SLIP_BINS = 10000                  # up to 5 m/s; faster goes into the last bin
FORCE_BIN_BW = 0.005
FORCE_BINS = 4000                  # up to 20 body weights
SLIP_LIMIT_MPS = 0.02              # "slipping" above 2 cm/s
TORQUE_CAP_RATIO = 0.99
CLIP_TOLERANCE_RAD = 1e-9
DIAGONALS = (('LA', 'RL'), ('RA', 'LL'))
JOINT_BATCH_STEPS = 240           # joint samples buffered before they are counted in bulk


class GroundTruth:
    """Per-step measurement of contacts, slip, floor load, torque caps, clipping and power for one robot."""

    def __init__(self, client: int, robot: int, floor_ids: Sequence[int],
                 limb_links: Mapping[str, Sequence[int]], foot_links: Sequence[int],
                 joint_ids: Sequence[int], joint_names: Sequence[str],
                 lower: Sequence[float], upper: Sequence[float], torque_caps: Sequence[float],
                 mass_kg: float, time_step: float,
                 contact_force_n: float = 1.0, debounce_s: float = 0.08,
                 timeline_every: int = 4, timeline_max: int = 20000):
        self.client = int(client)
        self.robot = int(robot)
        self.floor_ids = frozenset(int(b) for b in floor_ids)
        self.limbs: Tuple[str, ...] = tuple(limb_links)
        self._limb_of: Dict[int, int] = {}
        for k, name in enumerate(self.limbs):
            for link in limb_links[name]:
                self._limb_of[int(link)] = k
        self._feet = frozenset(int(i) for i in foot_links)
        self.joint_ids = [int(i) for i in joint_ids]
        self.joint_names = tuple(joint_names)
        self.lower = np.asarray(lower, float)
        self.upper = np.asarray(upper, float)
        self.torque_caps = np.asarray(torque_caps, float)
        if not (len(self.joint_ids) == len(self.joint_names) == len(self.lower) == len(self.upper)
                == len(self.torque_caps)):
            raise ValueError('joint_ids, joint_names, lower, upper and torque_caps must have one entry per joint')
        self._cap_threshold = TORQUE_CAP_RATIO * self.torque_caps
        self.mass_kg = float(mass_kg)
        self.weight_n = self.mass_kg * GRAVITY_MPS2
        self.time_step = float(time_step)
        self.contact_force_n = float(contact_force_n)
        self.debounce_steps = max(1, int(round(debounce_s / self.time_step)))
        self.diagonals = [(self.limbs.index(a), self.limbs.index(b)) for a, b in DIAGONALS
                          if a in self.limbs and b in self.limbs]
        self.timeline_every = int(timeline_every)
        self.timeline_max = int(timeline_max)
        self._p = dict(physicsClientId=self.client)
        self.reset()

    @classmethod
    def for_world(cls, world, **kwargs) -> 'GroundTruth':
        """Make a GroundTruth wired to an :class:`aco_crawl.sim.world.World` (its ground, limbs, feet, joints)."""
        from aco_crawl.locomotion import icub
        links = world._link_index
        limb_links = {'LA': [links['l_hand']], 'RA': [links['r_hand']],
                      'LL': [links['l_lower_leg']], 'RL': [links['r_lower_leg']]}
        feet = [links[n] for n in ('l_foot', 'r_foot', 'l_ankle_1', 'l_ankle_2', 'r_ankle_1', 'r_ankle_2')
                if n in links]
        return cls(world.client, world.robot, [world.ground], limb_links, feet, world.joint_ids,
                   icub.JOINTS, world.limits[:, 0], world.limits[:, 1], world.forces,
                   world.mass, world.time_step, **kwargs)

    def limb_links(self) -> Dict[int, int]:
        """Each limb link's index in :attr:`limbs`, by PyBullet link index."""
        return dict(self._limb_of)

    # ------------------------------------------------------------ recording
    def reset(self) -> None:
        """Forget everything recorded."""
        n_limbs, n_joints = len(self.limbs), len(self.joint_ids)
        self.steps = 0
        self._down_count_hist = [0] * (n_limbs + 1)   # steps with k limbs down
        self._diagonal_steps = 0
        self._feet_steps = 0
        self._limb_steps = [0] * n_limbs               # steps down, raw
        self._slip_hist = np.zeros((n_limbs, SLIP_BINS), np.int64)     # arrays: summary() reads them at once
        self._slip_over = [0] * n_limbs
        self._force_hist = np.zeros(FORCE_BINS, np.int64)
        self._force_max_n = 0.0
        self._cap_steps = np.zeros(n_joints, int)
        self._clip_steps = np.zeros(n_joints, int)
        self._excess_max_rad = np.zeros(n_joints)
        self._energy_j = 0.0
        self._buf_tau: List[List[float]] = []
        self._buf_qdot: List[List[float]] = []
        self._buf_commanded: List[np.ndarray] = []
        self._buf_applied: List[np.ndarray] = []
        self._start_xy: Optional[Tuple[float, float]] = None
        self._last_xy: Optional[Tuple[float, float]] = None
        # Debounced phases, per limb: state, step it began, steps the raw state has disagreed.
        self._phase = [None] * n_limbs
        self._phase_start = [0] * n_limbs
        self._disagree = [0] * n_limbs
        self._first_phase = [True] * n_limbs
        self._touchdowns = [0] * n_limbs
        self._phase_sum = [[0, 0] for _ in range(n_limbs)]     # [swing, stance] steps of complete phases
        self._phase_n = [[0, 0] for _ in range(n_limbs)]
        self._partial_sum = [[0, 0] for _ in range(n_limbs)]   # the truncated first phase
        self._partial_n = [[0, 0] for _ in range(n_limbs)]
        self._timeline: List[Tuple[float, Tuple[bool, ...]]] = []
        self._timeline_stride = self.timeline_every

    def record(self, commanded: Optional[Sequence[float]], applied: Sequence[float],
               contacts: Optional[Sequence[tuple]] = None,
               motor_torques: Optional[Sequence[Tuple[int, float]]] = None) -> None:
        """Measure the step just simulated.

        ``commanded``: joint targets (rad) as requested, before clipping (None: as applied);
        ``applied``: the targets sent to the motors; ``contacts``: this step's
        ``getContactPoints(bodyA=robot)`` if already fetched (not fetched again);
        ``motor_torques``: (index in ``joint_ids``, torque N·m) of joints under torque
        control, whose torque PyBullet does not report (they replace its reading).
        """
        P = self._p
        if contacts is None:
            contacts = p.getContactPoints(bodyA=self.robot, **P)
        n_limbs = len(self.limbs)
        limb_force = [0.0] * n_limbs
        limb_slip_weighted = [0.0] * n_limbs
        total_force = 0.0
        feet = False
        loaded = []                 # (limb, contact) of the limbs' contacts pressing on the floor
        for c in contacts:
            if c[2] not in self.floor_ids or c[1] != self.robot:
                continue
            fn = c[9]
            if fn <= 0.0:
                continue
            total_force += fn
            link = c[3]
            if link in self._feet:
                feet = True
            k = self._limb_of.get(link)
            if k is not None:
                loaded.append((k, c))
        motion = self.link_motions({c[3] for _, c in loaded})
        for k, c in loaded:
            fn = c[9]
            (cx, cy, cz), (vx, vy, vz), (wx, wy, wz) = motion[c[3]]
            rx, ry, rz = c[5][0] - cx, c[5][1] - cy, c[5][2] - cz
            ux = vx + wy * rz - wz * ry           # v_com + ω × (p − p_com)
            uy = vy + wz * rx - wx * rz
            uz = vz + wx * ry - wy * rx
            nx, ny, nz = c[7]
            un = ux * nx + uy * ny + uz * nz
            slip = math.sqrt(max(0.0, ux * ux + uy * uy + uz * uz - un * un))
            limb_force[k] += fn
            limb_slip_weighted[k] += fn * slip
        down = [f > self.contact_force_n for f in limb_force]
        n_down = 0
        for k in range(n_limbs):
            if down[k]:
                n_down += 1
                self._limb_steps[k] += 1
                slip = limb_slip_weighted[k] / limb_force[k]
                self._slip_hist[k, min(int(slip / SLIP_BIN_MPS), SLIP_BINS - 1)] += 1
                if slip > SLIP_LIMIT_MPS:
                    self._slip_over[k] += 1
        self._down_count_hist[n_down] += 1
        if any(down[a] and down[b] for a, b in self.diagonals):
            self._diagonal_steps += 1
        if feet:
            self._feet_steps += 1
        self._force_hist[min(int(total_force / self.weight_n / FORCE_BIN_BW), FORCE_BINS - 1)] += 1
        if total_force > self._force_max_n:
            self._force_max_n = total_force
        self._record_joints(commanded, applied, motor_torques)
        pos = p.getBasePositionAndOrientation(self.robot, **P)[0]
        if self._start_xy is None:
            self._start_xy = (pos[0], pos[1])
        self._last_xy = (pos[0], pos[1])
        self._update_phases(down)
        if self.steps % self._timeline_stride == 0:
            self._timeline.append(((self.steps + 1) * self.time_step, tuple(down)))
            if len(self._timeline) >= self.timeline_max:
                self._timeline = self._timeline[::2]
                self._timeline_stride *= 2
        self.steps += 1

    def link_motions(self, links) -> Dict[int, tuple]:
        """Centre of mass position, linear and angular velocity of each link (-1: the base), world frame.

        One getLinkStates call for them all: a getLinkState a link cost three times as much.
        """
        motion = {}
        if -1 in links:
            pos = p.getBasePositionAndOrientation(self.robot, **self._p)[0]
            lin, ang = p.getBaseVelocity(self.robot, **self._p)
            motion[-1] = pos, lin, ang
        others = [link for link in links if link != -1]
        if others:
            for link, s in zip(others, p.getLinkStates(self.robot, others, computeLinkVelocity=1, **self._p)):
                motion[link] = s[0], s[6], s[7]
        return motion

    def _record_joints(self, commanded, applied, motor_torques=None) -> None:
        """Buffer this step's joint torques, speeds and targets; :meth:`_flush_joints` counts them in bulk."""
        if not self.joint_ids:
            return
        states = p.getJointStates(self.robot, self.joint_ids, **self._p)
        tau = [s[3] for s in states]
        for k, torque in motor_torques or ():
            tau[k] = torque
        self._buf_tau.append(tau)
        self._buf_qdot.append([s[1] for s in states])
        applied = np.array(applied, float)
        self._buf_applied.append(applied)
        self._buf_commanded.append(applied if commanded is None else np.array(commanded, float))
        if len(self._buf_tau) >= JOINT_BATCH_STEPS:
            self._flush_joints()

    def _flush_joints(self) -> None:
        if not self._buf_tau:
            return
        tau, q_dot = np.array(self._buf_tau), np.array(self._buf_qdot)
        commanded, applied = np.array(self._buf_commanded), np.array(self._buf_applied)
        self._buf_tau, self._buf_qdot, self._buf_commanded, self._buf_applied = [], [], [], []
        self._cap_steps += (np.abs(tau) >= self._cap_threshold).sum(axis=0)
        self._energy_j += float(np.abs(tau * q_dot).sum()) * self.time_step
        self._clip_steps += (np.abs(commanded - applied) > CLIP_TOLERANCE_RAD).sum(axis=0)
        excess = np.maximum(self.lower - commanded, commanded - self.upper).max(axis=0)
        np.maximum(self._excess_max_rad, excess, out=self._excess_max_rad)

    def _update_phases(self, down: List[bool]) -> None:
        step = self.steps
        for k, raw in enumerate(down):
            state = self._phase[k]
            if state is None:
                self._phase[k] = raw
                self._phase_start[k] = step
                continue
            if raw == state:
                self._disagree[k] = 0
                continue
            self._disagree[k] += 1
            if self._disagree[k] < self.debounce_steps:
                continue
            began = step - self._disagree[k] + 1     # the new phase began when the raw state changed
            self._close_phase(k, began)
            self._phase[k] = raw
            self._phase_start[k] = began
            self._disagree[k] = 0
            if raw:
                self._touchdowns[k] += 1

    def _close_phase(self, k: int, end_step: int) -> None:
        s = int(self._phase[k])
        length = end_step - self._phase_start[k]
        if self._first_phase[k]:
            self._partial_sum[k][s] += length
            self._partial_n[k][s] += 1
            self._first_phase[k] = False
        else:
            self._phase_sum[k][s] += length
            self._phase_n[k][s] += 1

    # -------------------------------------------------------------- results
    def timeline(self) -> List[Tuple[float, Tuple[bool, ...]]]:
        """(time s, limbs down in ``limbs`` order) every few steps, for :func:`footfall_plot.plot_footfall`."""
        return list(self._timeline)

    def summary(self, distance_m: Optional[float] = None) -> Dict:
        """Summarise what was recorded, as plain floats (lists and dicts of them); see the module docstring."""
        self._flush_joints()
        n = max(self.steps, 1)
        seconds = self.steps * self.time_step
        limbs = self.limbs
        contact_steps = sum(self._limb_steps)
        slip_median = {}
        for k, name in enumerate(limbs):
            slip_median[name] = _hist_quantile(self._slip_hist[k], 0.5, SLIP_BIN_MPS)
        all_slip = self._slip_hist.sum(axis=0) if limbs else []
        duty = {name: self._limb_steps[k] / n for k, name in enumerate(limbs)}
        stance, swing = {}, {}
        for k, name in enumerate(limbs):
            swing[name], stance[name] = (self._mean_phase_s(k, s) for s in (0, 1))
        cap_share = self._cap_steps / n
        clip_share = self._clip_steps / n
        names = self.joint_names
        if self._start_xy is not None and distance_m is None:
            distance_m = math.hypot(self._last_xy[0] - self._start_xy[0], self._last_xy[1] - self._start_xy[1])
        distance_m = float(distance_m or 0.0)
        speed = distance_m / seconds if seconds > 0 else 0.0
        power = self._energy_j / seconds if seconds > 0 else 0.0
        down_share = [c / n for c in self._down_count_hist]
        worst_cap = int(np.argmax(cap_share)) if len(names) else None
        worst_clip = int(np.argmax(clip_share)) if len(names) else None
        worst_excess = int(np.argmax(self._excess_max_rad)) if len(names) else None
        return {
            'seconds': float(seconds),
            'steps': int(self.steps),
            'limbs': list(limbs),
            'limbs_down_share': down_share,
            'two_plus_down_share': float(sum(down_share[2:])),
            'three_plus_down_share': float(sum(down_share[3:])),
            'diagonal_pair_share': self._diagonal_steps / n,
            'feet_down_share': self._feet_steps / n,
            'stance_slip_median_mps': slip_median,
            'stance_slip_median_max_mps': max(slip_median.values(), default=0.0),
            'stance_slip_median_all_mps': _hist_quantile(all_slip, 0.5, SLIP_BIN_MPS),
            'slip_over_2cm_share': sum(self._slip_over) / contact_steps if contact_steps else 0.0,
            'normal_force_p95_bw': _hist_quantile(self._force_hist, 0.95, FORCE_BIN_BW),
            'normal_force_median_bw': _hist_quantile(self._force_hist, 0.5, FORCE_BIN_BW),
            'normal_force_max_bw': self._force_max_n / self.weight_n,
            'torque_cap_share': {j: float(s) for j, s in zip(names, cap_share)},
            'torque_cap_worst': ({'joint': names[worst_cap], 'share': float(cap_share[worst_cap])}
                                 if worst_cap is not None else {'joint': '', 'share': 0.0}),
            'clipped_share': float(clip_share.mean()) if len(names) else 0.0,
            'clipped_share_per_joint': {j: float(s) for j, s in zip(names, clip_share)},
            'clipped_worst': ({'joint': names[worst_clip], 'share': float(clip_share[worst_clip])}
                              if worst_clip is not None else {'joint': '', 'share': 0.0}),
            'limit_excess_max_rad': {j: float(e) for j, e in zip(names, self._excess_max_rad)},
            'limit_excess_worst': ({'joint': names[worst_excess],
                                    'rad': float(self._excess_max_rad[worst_excess])}
                                   if worst_excess is not None else {'joint': '', 'rad': 0.0}),
            'stride_hz': {name: self._touchdowns[k] / seconds if seconds > 0 else 0.0
                          for k, name in enumerate(limbs)},
            'stride_hz_mean': (sum(self._touchdowns) / len(limbs) / seconds
                               if seconds > 0 and limbs else 0.0),
            'duty_factor': duty,
            'duty_factor_mean': sum(duty.values()) / len(duty) if duty else 0.0,
            'stance_s': stance,
            'swing_s': swing,
            'power_w': float(power),
            'distance_m': distance_m,
            'speed_mps': float(speed),
            'cost_of_transport': (float(power / (self.weight_n * speed)) if speed > 0 else math.inf),
        }

    def _mean_phase_s(self, k: int, state: int) -> float:
        """Mean duration (s) of the limb's complete phases in ``state``; failing that of its truncated ones."""
        if self._phase_n[k][state]:
            return self._phase_sum[k][state] / self._phase_n[k][state] * self.time_step
        total, count = self._partial_sum[k][state], self._partial_n[k][state]
        if self._phase[k] is not None and int(self._phase[k]) == state:   # the phase still running
            total += self.steps - self._phase_start[k]
            count += 1
        return total / count * self.time_step if count else 0.0


def _hist_quantile(hist, q: float, bin_width: float) -> float:
    """Return the q-quantile of histogrammed samples, interpolated inside its bin (0 when empty)."""
    counts = np.asarray(hist, float)
    total = counts.sum()
    if total <= 0:
        return 0.0
    cum = np.cumsum(counts)
    target = q * total
    i = int(np.searchsorted(cum, target))
    before = cum[i - 1] if i > 0 else 0.0
    inside = (target - before) / counts[i] if counts[i] > 0 else 0.0
    return float((i + inside) * bin_width)
