"""The crawling CPG of thesis §3.1: discrete and rhythmic unit generators, a 4-cell network, load feedback.

Symbols follow the thesis (and Righetti & Ijspeert, whose network it uses):

Discrete unit generator of every joint, eq. 3.1–3.3 (a critically damped
system whose output ``y`` converges monotonically to its goal ``g``; ``h``
rising from 0 to ``p`` gives the bell-shaped velocity profile)::

    ḣ = d (p − h)                           (3.1)
    ẏ = h⁴ v                                (3.2)
    v̇ = p⁴ (−b²/4) (y − g) − b v            (3.3)

Rhythmic unit generator of every limb, eq. 3.4–3.6, a Hopf oscillator around
the discrete output ``y`` of its joint (the discrete movement injected into
the rhythmic one)::

    ẋ = α (m − r²)(x − y) − ω z                          (3.4)
    ż = α (m − r²) z + ω (x − y) + Σ_j k_ij z_j + u      (3.5)
    ω = ω_stance / (e^(−f z) + 1) + ω_swing / (e^(f z) + 1)   (3.6)

with ``r² = (x − y)² + z²``. For ``m > 0`` the unit oscillates with amplitude
√m at frequency ω around ``y``; ``m < 0`` stops it through the Hopf
bifurcation. The thesis prints 3.6 with a dot on ω; it is the algebraic
frequency of Righetti & Ijspeert (integrating a always-positive right-hand
side would make ω grow without bound), and is implemented so. ``z > 0`` is
the stance phase (ω → ω_stance), ``z < 0`` the swing phase.

Load feedback u_i (thesis §3.1, after Righetti & Ijspeert; their oscillator
state ``y`` is this ``z``)::

    u = −sign(z) F                   fast transition
    u = −ω (x − y) − Σ_j k_ij z_j    stop transition
    u = 0                            otherwise

Fast: in stance (z > 0) when the limb's load drops below ``unload_n``; in
swing (z < 0) when it touches down (load above ``contact_n``). Stop: at the
end of swing (z ≈ 0⁻) while the limb is not yet in contact, and at the end
of stance (z ≈ 0⁺) while it still carries more than ``support_n``.

No ROS and no PyBullet here.
"""
import math
from dataclasses import dataclass, field
from typing import Dict, Optional, Sequence

import numpy as np

# Couplings k_ij of the 4-cell network (thesis Fig. 3.1, Righetti & Ijspeert),
# cell order LA, RA, LL, RL. +1 pulls two cells into phase, −1 into anti-phase.
# Walk (asymmetric k_ij) gives the lateral-sequence walk infants crawl with:
# LL, LA, RL, RA a quarter period apart. test_cpg checks the phase relation
# each matrix produces (GAIT_PHASES).
GAITS: Dict[str, np.ndarray] = {
    'trot': np.array([[0, -1, -1, 1], [-1, 0, 1, -1], [-1, 1, 0, -1], [1, -1, -1, 0]], float),
    'pace': np.array([[0, -1, 1, -1], [-1, 0, -1, 1], [1, -1, 0, -1], [-1, 1, -1, 0]], float),
    'bound': np.array([[0, 1, -1, -1], [1, 0, -1, -1], [-1, -1, 0, 1], [-1, -1, 1, 0]], float),
    'walk': np.array([[0, -1, 1, -1], [-1, 0, -1, 1], [-1, 1, 0, -1], [1, -1, -1, 0]], float),
}

#: The phase (fraction of a period) by which each cell lags LA in each gait, order LA, RA, LL, RL.
GAIT_PHASES: Dict[str, Sequence[float]] = {
    'trot': (0.0, 0.5, 0.5, 0.0),
    'pace': (0.0, 0.5, 0.0, 0.5),
    'bound': (0.0, 0.0, 0.5, 0.5),
    'walk': (0.0, 0.5, 0.75, 0.25),
}


@dataclass(frozen=True)
class GaitShape:
    """A gait's own settings, the manager layer's levers (thesis §3.1) beside its couplings k_ij.

    ``coupling`` multiplies the k_ij: the load feedback's transitions (u_i) pull the
    cells out of a gait whose couplings are weaker than them (with k_ij = ±1 the walk's
    legs settled 0.39 of a period behind their arms instead of 0.75, the bound's right
    arm 0.19 behind the left); ``stance`` and ``swing`` multiply the tuned (trot)
    ω_stance and ω_swing of eq. 3.6
    (the duty factor is about ω_swing / (ω_stance + ω_swing)); ``amplitude`` and
    ``arm_amplitude`` multiply both units' √m and the arms' alone; ``linear_stance``
    (0..1) blends each limb's stance sweep from the Hopf unit's cosine towards a
    constant speed (its phase angle mapped linearly, see :meth:`CrawlGait._outputs`);
    the lifts are added to the GaitParams' elbow, knee and hip-roll lifts at mid-swing;
    ``sway`` and ``sway_arm`` (rad) roll the hips' and the shoulders' roll joints so the
    trunk moves over the side in stance (the pace's support line is beside the trunk),
    ``sway_lead`` (rad of phase) starts the move before that side's stance does;
    ``leg_roll`` (rad) swings each hip's roll joint with its unit, the abduction largest
    ``leg_roll_phase`` (rad of phase) after the touch-down, the adduction as long after the
    lift-off. ``hip_roll_offset`` and ``shoulder_roll_offset`` (rad) move the posture's hip and
    shoulder roll on both sides (< 0 adducts: the knees and the hands nearer the midline), the
    width of the support: a pace's lateral pair is a line beside the centre of mass, and only a
    narrower stance brings it under the trunk. ``shoulder_pitch_offset`` and
    ``hip_pitch_offset`` (rad) move the discrete goals of the rhythmic joints on both sides,
    the centre of each limb's sweep (the support's length: a bound's fore and hind pairs are
    lines ahead of and behind the centre of mass). ``arm_lift_lead`` (rad of phase) starts the
    arms' lifts (the elbow's) so much before their swing's middle, the knees' staying there.

    Turning (thesis §3.2, ``turning.TurningSchema``): ``turn_arm`` and ``turn_leg`` multiply
    the turning part of the arms' and the legs' amplitude factors (the factor less the
    forward command's share, 1 − spin) on the spot, ``turn_crawl_arm`` and ``turn_crawl_leg``
    while crawling at full speed (blended by the spin in between); ``turn_sway`` and
    ``turn_crawl_sway`` are the shares of the sway kept at a full turn on the spot and
    crawling (it fades with the lateral sweep, at its bounded rate); ``turn_roll`` and
    ``turn_crawl_roll`` the shares of the schema's torso roll (``turn_max_roll``) kept on the
    spot and crawling. All 1: the trot's turn. ``turn_leg_roll`` is the share of ``leg_roll`` kept
    at a full turn (it fades with the lateral sweep as the sway does); 0, the trot's.
    """

    coupling: float = 1.0
    stance: float = 1.0
    swing: float = 1.0
    amplitude: float = 1.0
    arm_amplitude: float = 1.0
    linear_stance: float = 0.0
    elbow_lift: float = 0.0
    knee_lift: float = 0.0
    hip_roll_lift: float = 0.0
    sway: float = 0.0
    sway_arm: float = 0.0
    sway_lead: float = 0.0
    leg_roll: float = 0.0
    leg_roll_phase: float = 0.0
    hip_roll_offset: float = 0.0
    shoulder_roll_offset: float = 0.0
    shoulder_pitch_offset: float = 0.0
    hip_pitch_offset: float = 0.0
    arm_lift_lead: float = 0.0
    turn_arm: float = 1.0
    turn_leg: float = 1.0
    turn_crawl_arm: float = 1.0
    turn_crawl_leg: float = 1.0
    turn_sway: float = 1.0
    turn_crawl_sway: float = 1.0
    turn_roll: float = 1.0
    turn_crawl_roll: float = 1.0
    turn_leg_roll: float = 0.0


#: Each gait's shape. The trot is the tuned crawl (GaitParams' values) with two levers against its
#: slip (issue 19; 40 s in process, pipelined, read per CPG phase, docs/crawl.md "Contacts that hold"):
#: - leg_roll 0.095 rad, leg_roll_phase 0.4: the trunk rocked side to side on its diagonals (roll
#:   +-3.9 deg over a stride, largest 5.5) and the stance contacts slid (slipping 0.45 of stance);
#:   the hips' roll swung with their units takes most of it out (largest 2.7 deg, slipping 0.28,
#:   forward 0.100 -> 0.090 m/s). It fades out of a turn (the wrists rode their caps 24 % there);
#: - linear_stance 0.75: a stance sweep nearer one speed (0.28 -> 0.22; alone it does nothing,
#:   0.45); at 1 the trot fell to 80 N for 1 s from the left (docs/crawl.md, Pushes).
#: The others were
#: searched (about 250 in-process trials of 20 s, analysis.trial, scored against issue 19's
#: targets) from the levers their trouble called for, read off the ground truth per CPG phase:
#: - all three: the linear stance (a walk's limbs are in stance at different phases, and with a
#:   cosine sweep they move back at different speeds: the hands slid 0.15 m/s);
#: - walk: couplings ×3 (with ×1 the load feedback held the legs 0.39 of a period behind their
#:   arms, not the lateral sequence's 0.75), a long stance and a quick swing (duty 0.8 by eq. 3.6),
#:   the arms' sweep ×1.3 (the hands were dragged forwards), a sway over the side in stance;
#: - pace: the sway (a lateral pair's support line is beside the trunk: without it the trunk
#:   rolled onto the swinging pair, which carried 140-180 N through their swing and walked the
#:   robot backwards, −0.024 m/s with no limb slipping);
#: - bound: couplings ×2 (with ×1 the right arm settled 0.19 of a period behind the left, half
#:   a trot; from ×3 the bound's agreeing couplings, +3 k z_i in eq. 3.5, stop the oscillators
#:   without load feedback, and ×2.5 already holds the legs 0.78 behind the arms, not 0.5),
#:   smaller sweeps, more hip abduction in swing.
#: - walk, its contacts (issue 19, docs/crawl.md "The walk's contacts"): the crawl had two attractors, and
#:   the nodes (whose first answer is the posture, a state before the CPG steps) landed in the worse: the
#:   lateral sequence at a 0.95 s period, the hands down through half their swing and dragged forwards
#:   (0.2-0.3 m/s), the torso yaw at its cap 37 % of the time, slipping 0.60 of stance. Couplings x2.54
#:   (were x3) hold the other in either start: a diagonal sequence (LA, LL, RA, RL a quarter apart) at
#:   2.6 s, the hands leaving the floor in their CPG stance's second half. Then searched (about 200
#:   in-process trials of 24-40 s, both starts, scored against the targets): a shorter sweep (x0.652,
#:   was 0.711), a slower swing (x1.612, was 1.805), more elbow lift (0.42, was 0.329), less knee and
#:   hip-roll lift, the sway later (-0.96, was -0.8). Over DDS slipping 0.60 -> 0.38, the worst median
#:   slip 0.085 -> 0.014 m/s, the torso yaw 37 % -> the worst joint 2.7 %, 0.063 -> 0.059 m/s.
#: Speed (issue 19, 40 s straight in process, run_trial, one run each; pipelined in brackets):
#: - pace: its stride is paced by the load feedback (0.26-0.31 Hz, the bound 0.7-0.8 Hz), so
#:   the knees' sweep had to lengthen: the legs' √m x0.78 (was 0.68), the arms' product kept
#:   (0.78 x 0.95 = 0.74, was 0.71), the stance x1.0 (0.921): 0.044 (0.057) -> 0.051 (0.052) m/s;
#:   the legs' median stance slip rose 0.035 -> 0.044 m/s, the hands' pipelined fell 0.09 -> 0.04;
#: - bound: its knees do not slip (median 0.001 m/s), its hands slide 0.08-0.09 m/s whatever
#:   their sweep, so a quicker cycle, not a longer stride: stance x1.05, swing x1.35 (were 0.926,
#:   1.154): 0.042 (0.042) -> 0.054 (0.056) m/s, drift 16 (2.4) -> 0.3 (4.3) %; a longer sweep
#:   (amplitude 0.9-0.95) gave 0.044-0.047 m/s with the hands slipping more.
#: Turning (docs/crawl.md, Turning; in-process trials of 10-20 s read against the ground truth's contacts per
#: CPG phase): the trot's turn alone gave the walk 3-5 deg/s on the spot, the pace 0, the bound 6.
#: - walk and pace: no sway while turning on the spot (the walk's none crawling either, the pace's half). With
#:   it the pace's hands were down 82 % of their CPG swing and 21 % of their stance on the spot (92-99 % and
#:   5-25 % crawling), so their turning sweeps pushed the wrong way: off, the pace turns 5.5 deg/s on the spot
#:   and the walk 8-9. With none crawling the pace went backwards (-0.02 m/s), the torso yaw 22 % at its cap;
#: - walk and bound: the legs' turning factors ×1.5 on the spot (the bound's arms' ×1.1), the bound's also
#:   crawling (5.4 -> 8 deg/s left);
#: - pace: the arms' ×1.8, on the spot and crawling (5.5 -> 6.5 deg/s on the spot).
#: - pace at speed (stance x1.0, legs' sweep 0.78): its crawling turn fell to 5.6-6.0 deg/s, the hands
#:   sliding 0.11 m/s; the legs' turning factors x1.3 crawling give 8.0-8.2 deg/s, worst median slip 0.04.
#: - pace on the spot: no torso roll (turn_roll 0). The torso yaw, never commanded (turn_max_yaw 0), was
#:   at its 40 N m cap 10.5-12.3 % of the time: its PD holds 0 within 0.003 rad against the trunk's twist,
#:   the torque swinging +-25 N m with the stride. Without the schema's 0.03 rad roll 8.5-9.1 %, the yaw
#:   rate 7.2 deg/s (was 7.3). Crawling the roll is kept: without it the wrists' pitch rode its cap 18-19 %.
GAIT_SHAPES: Dict[str, GaitShape] = {
    'trot': GaitShape(linear_stance=0.75, leg_roll=0.095, leg_roll_phase=0.4),
    'walk': GaitShape(coupling=2.54, stance=0.929, swing=1.612, amplitude=0.652, arm_amplitude=1.346,
                      linear_stance=1.0, elbow_lift=0.42, knee_lift=-0.009, hip_roll_lift=0.029,
                      sway=0.375, sway_arm=0.218, sway_lead=-0.96, turn_leg=1.5, turn_sway=0.0, turn_crawl_sway=0.0),
    'pace': GaitShape(stance=1.0, amplitude=0.78, arm_amplitude=0.95, linear_stance=1.0, elbow_lift=-0.145,
                      knee_lift=-0.004, sway=0.5, sway_arm=0.54, sway_lead=-0.41, turn_arm=1.8, turn_crawl_arm=1.8,
                      turn_crawl_leg=1.3, turn_sway=0.0, turn_crawl_sway=0.5, turn_roll=0.0),
    'bound': GaitShape(coupling=2.0, stance=1.05, swing=1.35, amplitude=0.815, arm_amplitude=0.7,
                       linear_stance=0.987, elbow_lift=-0.131, knee_lift=0.004, hip_roll_lift=0.073,
                       turn_arm=1.1, turn_leg=1.5, turn_crawl_leg=1.5),
}


#: Share of the way to the new gait's phase relation a gait switch moves the cells at once
#: (RhythmicNetwork.set_gait); the couplings do the rest within a few cycles.
SWITCH_NUDGE = 0.1

#: Fastest change of an applied amplitude factor (per s): the factors scale the limbs' output,
#: so a factor set at once (a turn on the spot started from the crawl) would jump the pitch
#: targets; at 2 /s a reversal 1 -> -1 takes 1 s, about the time a unit's amplitude (Hopf,
#: rate 2·α·m ≈ 2-7 /s) took when the factors set m.
FACTOR_RATE = 2.0


class DiscreteUnits:
    """Discrete unit generators, eq. 3.1–3.3, one per joint (vectorised)."""

    def __init__(self, goals: Sequence[float], b: float = 5.0, d: float = 10.0, p: float = 1.0):
        self.b, self.d, self.p = float(b), float(d), float(p)
        self.g = np.array(goals, float)
        self.y = self.g.copy()
        self.v = np.zeros_like(self.g)
        self.h = np.full_like(self.g, self.p)

    def reset(self, y: Sequence[float]) -> None:
        """Start at rest at ``y`` with its goals there too."""
        self.y = np.array(y, float)
        self.g = self.y.copy()
        self.v[:] = 0.0
        self.h[:] = self.p

    def set_goals(self, goals: Sequence[float]) -> None:
        """Set new goals g; each unit whose goal moved restarts its h ramp (eq. 3.1) from 0."""
        goals = np.asarray(goals, float)
        moved = np.abs(goals - self.g) > 1e-9
        self.h[moved] = 0.0
        self.g = goals.copy()

    def step(self, dt: float) -> np.ndarray:
        b, p = self.b, self.p
        self.h += dt * self.d * (p - self.h)                                       # (3.1)
        self.v += dt * (p ** 4 * (-b * b / 4.0) * (self.y - self.g) - b * self.v)  # (3.3)
        self.y += dt * self.h ** 4 * self.v                                        # (3.2)
        return self.y


@dataclass
class LoadFeedback:
    """Thresholds (N) and strength of the load feedback u_i; ``enabled=False`` gives u = 0.

    On by default, with the hand and knee loads (thesis §3.1): on the supported
    crawl the limbs lift in swing and carry the body in stance, so the loads say
    when a limb is down. bench/bench_crawl.py measures its effect against the
    feedback off (flat, rough floor, lateral pushes): the stance is held about
    0.1 s longer and the swing waits for touch-down, at 15 % of the speed.
    """

    # metadata: the ROS parameter of each field (cpg_gait declares them all from it)
    enabled: bool = field(default=True, metadata={
        'param': 'load_feedback', 'help': 'load feedback u_i of §3.1 on (fast and stop transitions)'})
    F: float = field(default=4.0, metadata={           # speed of a fast transition (rad/s²)
        'param': 'feedback_F', 'help': 'F: speed of a fast transition', 'min': 0.0, 'max': 1000.0})
    contact_n: float = field(default=20.0, metadata={  # a limb above this load is in contact with the ground
        'help': 'load (N) above which a limb is in contact', 'min': 0.0, 'max': 1000.0})
    unload_n: float = field(default=10.0, metadata={   # in stance, a load below this triggers the fast swing onset
        'help': 'stance load (N) below which swing starts at once', 'min': 0.0, 'max': 1000.0})
    support_n: float = field(default=150.0, metadata={  # at the end of stance, a load above this holds the stance
        'help': 'load (N) above which the end of stance is held', 'min': 0.0, 'max': 1000.0})
    edge: float = field(default=0.15, metadata={       # |z| below edge·√m counts as the end of a phase
        'param': 'phase_edge', 'help': '|z| under this fraction of √m is the end of a phase',
        'min': 0.0, 'max': 1.0})
    max_hold_s: float = field(default=0.15, metadata={  # a stop transition holds at most this long
        'help': 'longest a stop transition holds (s)', 'min': 0.0, 'max': 10.0})


class RhythmicNetwork:
    """Four coupled Hopf rhythmic units, eq. 3.4–3.6, with load feedback u_i."""

    def __init__(self, gait: str = 'trot', alpha: float = 50.0, omega_stance: float = 6.0,
                 omega_swing: float = 9.0, f: float = 100.0, coupling: float = 1.0,
                 feedback: Optional[LoadFeedback] = None):
        if gait not in GAITS:
            raise ValueError(f'unknown gait {gait!r}: one of {", ".join(GAITS)}')
        self.gait = gait
        self.coupling = float(coupling)
        self.scale = np.ones(4)
        self.k = self._couplings()
        self.alpha, self.f = float(alpha), float(f)
        self.omega_stance, self.omega_swing = float(omega_stance), float(omega_swing)
        self.feedback = feedback or LoadFeedback(enabled=False)
        self.m = np.full(4, -0.01)
        self.x = np.zeros(4)
        # A small start in each gait's phase relation, so the cells lock quickly.
        phase = -2 * math.pi * np.array(GAIT_PHASES[gait])      # cell i lags LA by GAIT_PHASES[i]
        self.x[:] = 0.02 * np.cos(phase)
        self.z = 0.02 * np.sin(phase)
        self.u = np.zeros(4)
        self.mode = np.zeros(4, int)    # 0 none, 1 fast, 2 stop (for plots)
        self._hold = np.zeros(4)
        self._lifted = np.zeros(4, bool)   # the limb has been off the ground during this swing
        self._loaded = np.zeros(4, bool)   # the limb has carried weight during this stance

    def set_gait(self, gait: str, coupling: float = 1.0, y: Optional[Sequence[float]] = None,
                 nudge: float = SWITCH_NUDGE) -> None:
        """Switch the couplings k_ij to another gait; the cells drift into its phase relation.

        With the units' offsets ``y``, each cell's phase is also moved ``nudge`` of the way
        towards the new relation (radius kept): the bound's state, arms together and legs
        together, is a symmetric equilibrium of the trot's couplings that they never leave.
        """
        if gait not in GAITS:
            raise ValueError(f'unknown gait {gait!r}: one of {", ".join(GAITS)}')
        self.gait = gait
        self.coupling = float(coupling)
        self.k = self._couplings()
        if y is not None and nudge > 0.0:
            xt = self.x - np.asarray(y, float)
            r, theta = np.hypot(xt, self.z), np.arctan2(self.z, xt)
            target = theta[0] - 2 * math.pi * np.array(GAIT_PHASES[gait])
            theta = theta + nudge * np.array([math.remainder(a, 2 * math.pi) for a in target - theta])
            self.x = np.asarray(y, float) + r * np.cos(theta)
            self.z = r * np.sin(theta)

    def set_scale(self, amplitudes: Sequence[float]) -> None:
        """Take the cells' nominal amplitudes: each cell feels the others' z at its own scale.

        Righetti & Ijspeert's cells all have one amplitude; here the arms swing √m = 0.15
        and the legs 0.262 rad, and k_ij z_j taken as it is skews the asymmetric walk
        matrix's quarter-period lags (0.12 instead of 0.25 between a leg and its arm).
        k_ij · a_i / a_j couples the normalised states z_j / a_j, which restores them.
        """
        scale = np.asarray(amplitudes, float)
        if np.all(scale > 0) and not np.allclose(scale, self.scale):
            self.scale = scale.copy()
            self.k = self._couplings()

    def _couplings(self) -> np.ndarray:
        return self.coupling * GAITS[self.gait] * np.outer(self.scale, 1.0 / self.scale)

    def omega(self) -> np.ndarray:
        """Eq. 3.6: ω_stance in stance (z > 0), ω_swing in swing (z < 0), a sigmoid in between."""
        fz = np.clip(self.f * self.z, -60.0, 60.0)
        return self.omega_stance / (np.exp(-fz) + 1.0) + self.omega_swing / (np.exp(fz) + 1.0)

    def load_feedback(self, y: np.ndarray, loads: Optional[Sequence[float]], dt: float) -> np.ndarray:
        """u_i of §3.1 from the limbs' loads (N), order LA, RA, LL, RL."""
        u = np.zeros(4)
        mode = np.zeros(4, int)
        fb = self.feedback
        if not fb.enabled or loads is None:
            self.u, self.mode = u, mode
            return u
        loads = np.asarray(loads, float)
        omega = self.omega()
        coupled = self.k @ self.z
        xt = self.x - y
        amp = np.sqrt(np.maximum(self.m, 1e-6))
        for i in range(4):
            if self.m[i] <= 0:
                continue
            at_edge = abs(self.z[i]) < fb.edge * amp[i]
            end_of_swing = at_edge and xt[i] > 0 and loads[i] < fb.contact_n
            end_of_stance = at_edge and xt[i] < 0 and loads[i] > fb.support_n
            if (end_of_swing or end_of_stance) and self._hold[i] < fb.max_hold_s:
                u[i] = -omega[i] * xt[i] - coupled[i]            # stop transition
                mode[i] = 2
                self._hold[i] += dt
                continue
            if not at_edge:
                self._hold[i] = 0.0
            if self.z[i] > 0:
                self._lifted[i] = False
                self._loaded[i] |= loads[i] > fb.contact_n
            else:
                self._loaded[i] = False
                self._lifted[i] |= loads[i] < fb.contact_n
            # Fast transitions only on a change within the second half of a phase: the
            # weight under a stance limb reduces, or a limb that was in the air touches
            # down (earlier, x − y would be pushed back across the phase it just left).
            if (self.z[i] > 0 and xt[i] < 0 and not at_edge and self._loaded[i]
                    and loads[i] < fb.unload_n):
                u[i] = -fb.F                                     # fast: stance → swing
                mode[i] = 1
            elif (self.z[i] < 0 and xt[i] > 0 and not at_edge and self._lifted[i]
                    and loads[i] > fb.contact_n):
                u[i] = fb.F                                      # fast: swing → stance (touch-down)
                mode[i] = 1
        self.u, self.mode = u, mode
        return u

    def step(self, dt: float, y: np.ndarray, loads: Optional[Sequence[float]] = None) -> None:
        """One Euler step of eq. 3.4–3.5 around the offsets ``y`` (the rhythmic joints' discrete outputs)."""
        u = self.load_feedback(y, loads, dt)
        xt = self.x - y
        r2 = xt * xt + self.z * self.z
        omega = self.omega()
        grow = self.alpha * (self.m - r2)
        dx = grow * xt - omega * self.z                                   # (3.4)
        dz = grow * self.z + omega * xt + self.k @ self.z + u             # (3.5)
        self.x = self.x + dt * dx
        self.z = self.z + dt * dz

    @property
    def amplitude(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.m, 0.0))


@dataclass
class PhaseTimer:
    """Measures stance (z > 0) and swing (z < 0) durations of each cell."""

    t: float = 0.0
    last_sign: np.ndarray = field(default_factory=lambda: np.zeros(4))
    last_change: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    stance: list = field(default_factory=lambda: [[] for _ in range(4)])
    swing: list = field(default_factory=lambda: [[] for _ in range(4)])

    def update(self, t: float, z: np.ndarray) -> np.ndarray:
        """Record phase changes at time ``t``; return a bool mask of the cells that just started a swing."""
        sign = np.sign(z)
        onset = np.zeros(4, bool)
        for i in range(4):
            if sign[i] == 0 or sign[i] == self.last_sign[i]:
                continue
            if self.last_sign[i] != 0 and not math.isnan(self.last_change[i]):
                (self.stance if self.last_sign[i] > 0 else self.swing)[i].append(t - self.last_change[i])
            if self.last_sign[i] > 0 and sign[i] < 0:
                onset[i] = True
            self.last_sign[i] = sign[i]
            self.last_change[i] = t
        return onset

    def summary(self, skip: int = 2) -> Dict[str, float]:
        """Mean stance and swing durations (s) over all cells, the first ``skip`` of each left out."""
        st = [d for cell in self.stance for d in cell[skip:]]
        sw = [d for cell in self.swing for d in cell[skip:]]
        mean = (lambda v: float(np.mean(v)) if v else float('nan'))
        return {'stance_s': mean(st), 'swing_s': mean(sw), 'stance_n': len(st), 'swing_n': len(sw),
                'duty_factor': mean(st) / (mean(st) + mean(sw)) if st and sw else float('nan')}


@dataclass
class GaitParams:
    """Everything that shapes the crawl; defaults are the tuned values (config/params.yaml has sources)."""

    # metadata: the ROS parameter of each field (cpg_gait declares them all from it)
    gait: str = field(default='trot', metadata={
        'help': f'coupling of the 4-cell network: {", ".join(GAITS)}', 'choices': tuple(GAITS),
        'read_only': True})
    arm_amplitude: float = field(default=0.15, metadata={   # √m of the arms' rhythmic units (rad)
        'help': 'full amplitude √m of the shoulder-pitch units (rad)', 'min': 0.0, 'max': 0.8})
    leg_amplitude: float = field(default=0.262, metadata={   # √m of the legs' rhythmic units (rad)
        'help': 'full amplitude √m of the hip-pitch units (rad)', 'min': 0.0, 'max': 0.8})
    omega_stance: float = field(default=3.1, metadata={     # rad/s (eq. 3.6)
        'help': 'ω_stance of eq. 3.6 (rad/s)', 'min': 0.1, 'max': 50.0})
    omega_swing: float = field(default=4.9, metadata={      # rad/s (eq. 3.6)
        'help': 'ω_swing of eq. 3.6 (rad/s)', 'min': 0.1, 'max': 50.0})
    alpha: float = field(default=50.0, metadata={           # convergence to the limit cycle (eq. 3.4–3.5)
        'help': 'α of eq. 3.4-3.5: convergence to the limit cycle', 'min': 0.1, 'max': 1000.0})
    f: float = field(default=100.0, metadata={              # stance/swing switching steepness (eq. 3.6)
        'help': 'f of eq. 3.6: steepness of the stance/swing switch', 'min': 0.1, 'max': 1000.0})
    coupling: float = field(default=1.0, metadata={         # scale of the network's k_ij
        'help': 'scale of the gait couplings k_ij', 'min': 0.0, 'max': 10.0})
    b: float = field(default=5.0, metadata={                # discrete convergence (eq. 3.3; RobotCub demo b = 5)
        'help': 'b of eq. 3.3: discrete convergence speed', 'min': 0.1, 'max': 100.0})
    d: float = field(default=10.0, metadata={               # h ramp rate (eq. 3.1)
        'help': 'd of eq. 3.1: ramp rate of h', 'min': 0.1, 'max': 100.0})
    speed_full: float = field(default=0.1, metadata={       # /cmd_vel linear.x (m/s) that gives the full amplitude
        'help': '/cmd_vel linear.x (m/s) for the full amplitude', 'min': 0.01, 'max': 5.0})
    # /cmd_vel angular.z (rad/s) that gives the full turn: about the yaw rate the full turn makes
    # (15-16 deg/s, 0.27 rad/s, in place and crawling; bench_crawl), so a smaller command asks
    # for about its own rate (0.15 rad/s: 8-10 deg/s).
    turn_full: float = field(default=0.25, metadata={
        'help': '/cmd_vel angular.z (rad/s) for the full turn schema', 'min': 0.01, 'max': 10.0})
    turn_drive: float = field(default=1.0, metadata={       # amplitude scale when turning without forward command
        'help': 'amplitude scale when turning with no forward command', 'min': 0.0, 'max': 1.0})
    min_drive: float = field(default=0.05, metadata={       # below this the rhythmic units stop (m < 0)
        'help': 'amplitude scale under which the crawl stops (m < 0)', 'min': 0.0, 'max': 1.0})
    torso_yaw_sign: float = field(default=1.0, metadata={   # torso_yaw joint sign for a left turn
        'help': 'sign of torso_yaw for a left turn', 'min': -1.0, 'max': 1.0})
    torso_roll_sign: float = field(default=-1.0, metadata={  # torso_roll joint sign for a left turn
        'help': 'sign of torso_roll for a left turn', 'min': -1.0, 'max': 1.0})
    elbow_lift: float = field(default=0.55, metadata={       # extra elbow flexion at the middle of a swing (rad)
        'help': 'extra elbow flexion at mid-swing (rad)', 'min': -1.0, 'max': 1.0})
    knee_lift: float = field(default=-0.09, metadata={        # extra knee flexion at the middle of a swing (rad)
        'help': 'extra knee angle at mid-swing (rad, < 0 flexes)', 'min': -1.0, 'max': 1.0})
    hip_roll_lift: float = field(default=0.03, metadata={    # extra hip abduction at the middle of a swing (rad)
        'help': 'extra hip abduction at mid-swing (rad)', 'min': -1.0, 'max': 1.0})
    # Lateral sweep of a full turn, matched to its rotation (stance slip < 0.03 m/s at every limb,
    # searched with the factor targets of turning.py): the hands sweep, the knees barely (they
    # carry two thirds of the weight, and the body turns about a point near them).
    turn_sweep_arm: float = field(default=0.9, metadata={  # shoulder roll per rad of the arm's unit, full turn
        'help': 'shoulder roll swept per rad of the arm unit at a full turn: the hands follow the rotation',
        'min': 0.0, 'max': 4.0})
    turn_sweep_leg: float = field(default=0.05, metadata={  # hip roll per rad of the leg's unit, full turn
        'help': 'hip roll swept per rad of the leg unit at a full turn: the knees follow the rotation',
        'min': 0.0, 'max': 4.0})
    turn_sweep_rate: float = field(default=0.5, metadata={  # per s: a full reversal takes 4 s
        'help': 'fastest change of the lateral sweep (full turn = 1) per second', 'min': 0.01, 'max': 100.0})
    wrist_levelling: float = field(default=1.0, metadata={  # share of icub.WRIST_LEVELLING applied
        'help': 'wrist levelling: 1 keeps the palms level while the arms sweep, 0 holds the wrists still',
        'min': 0.0, 'max': 1.5})
    heading_gain: float = field(default=1.0, metadata={     # factor difference per rad of heading error, straight
        'help': 'amplitude factor difference per rad of heading error while going straight '
                '(0 = no heading hold)',
        'min': 0.0, 'max': 10.0})
    heading_max: float = field(default=0.15, metadata={     # at most this factor difference for the heading
        'help': 'largest amplitude factor difference used to hold the heading', 'min': 0.0, 'max': 0.8})
    max_substep: float = 0.004         # integration step (s); not a node parameter (no metadata)


class CrawlGait:
    """The whole crawl controller: discrete units on every joint, the rhythmic network, §3.2 turning.

    ``set_command(forward, turn)`` takes /cmd_vel's linear.x (m/s) and angular.z
    (rad/s); ``step(dt, loads)`` advances the generators and returns the joint
    targets in :data:`aco_crawl.locomotion.icub.JOINTS` order.
    """

    def __init__(self, params: Optional[GaitParams] = None, feedback: Optional[LoadFeedback] = None,
                 turning=None, posture: Optional[Dict[str, float]] = None):
        from aco_crawl.locomotion import icub
        from aco_crawl.locomotion.turning import TurningSchema
        self.icub = icub
        self.params = params or GaitParams()
        prm = self.params
        self.turning = turning or TurningSchema()
        self.posture = dict(icub.CRAWL_POSTURE)
        self.posture.update(posture or {})
        self.discrete = DiscreteUnits([self.posture[j] for j in icub.JOINTS], b=prm.b, d=prm.d)
        self.network = RhythmicNetwork(prm.gait, alpha=prm.alpha, omega_stance=prm.omega_stance,
                                       omega_swing=prm.omega_swing, f=prm.f,
                                       coupling=prm.coupling * GAIT_SHAPES[prm.gait].coupling,
                                       feedback=feedback)
        self._apply_timing()
        idx = {name: k for k, name in enumerate(icub.JOINTS)}
        self._rhythmic = np.array([idx[icub.RHYTHMIC_JOINT[limb]] for limb in icub.LIMBS])
        self._sign = np.array([icub.STANCE_SIGN[limb] for limb in icub.LIMBS], float)
        self._factor = np.ones(4)                    # each limb's amplitude factor as applied now
        self._factor_target = np.ones(4)             # ... and as the turn and heading hold set it
        self._lift = [(idx[j], limb, attr) for limb, joints in icub.SWING_LIFT.items()
                      for j, attr in joints]
        self._torso_yaw, self._torso_roll = idx['torso_yaw'], idx['torso_roll']
        # Lateral sweep of a turn: each limb's roll joint, in LIMBS order, and the side (+1 left).
        self._roll = np.array([idx[icub.LATERAL_JOINT[limb]] for limb in icub.LIMBS])
        self._side = np.array([1.0 if limb.startswith('L') else -1.0 for limb in icub.LIMBS])
        # Wrist levelling: (wrist joint, its arm's shoulder pitch, gain, limits, the posture's shoulder
        # pitch) for both arms: levelled from the posture, so a gait's shoulder_pitch_offset is too.
        self._levelling = [(idx[f'{s}_{j}'], idx[f'{s}_shoulder_pitch'], gain,
                            icub.JOINT_LIMITS[f'{s}_{j}'][0] + icub.LIMIT_MARGIN,
                            icub.JOINT_LIMITS[f'{s}_{j}'][1] - icub.LIMIT_MARGIN, self.posture[f'{s}_shoulder_pitch'])
                           for s in 'lr' for j, gain in icub.WRIST_LEVELLING.items()]
        self.network.x = self.network.x + self.discrete.y[self._rhythmic]
        self.timer = PhaseTimer()
        self.t = 0.0
        self.forward = 0.0
        self.turn = 0.0
        self.steps = 0
        self.heading: Optional[float] = None        # from odometry, when there is some
        self.heading_ref: Optional[float] = None    # held while the command is straight
        self.heading_correction = 0.0
        self.targets = self.discrete.y.copy()
        self._goals = self.discrete.g.copy()
        self.sweep = 0.0                # the turn's lateral sweep, −1..1, following turn_direction
        self._update_goals()            # no command yet: the rhythmic units stopped (m < 0), no creep

    @property
    def drive(self) -> float:
        """Amplitude scale 0..1 from the forward command (turning alone crawls at ``turn_drive``)."""
        prm = self.params
        drive = min(1.0, max(0.0, self.forward / prm.speed_full))
        if self.turn_direction != 0.0:
            drive = max(drive, prm.turn_drive)
        return drive if drive >= prm.min_drive else 0.0

    @property
    def spin(self) -> float:
        """How much of a turn is on the spot: 1 with no forward command, 0 at full forward speed."""
        return 1.0 - min(1.0, max(0.0, self.forward / self.params.speed_full))

    def spot_or_crawl(self, on_the_spot: float, crawling: float) -> float:
        """Blend a gait's turning share by the spin: ``on_the_spot`` at spin 1, ``crawling`` at spin 0."""
        spin = self.spin
        return spin * on_the_spot + (1.0 - spin) * crawling

    @property
    def turn_direction(self) -> float:
        """Give the turn command as −1..1 (> 0 left); small commands count as straight."""
        d = max(-1.0, min(1.0, self.turn / self.params.turn_full))
        return 0.0 if abs(d) < 0.05 else d

    @property
    def shape(self) -> GaitShape:
        """Return the current gait's :class:`GaitShape`."""
        return GAIT_SHAPES[self.params.gait]

    def set_gait(self, gait: str) -> None:
        """Switch gait, the manager layer's job (thesis §3.1): new couplings, timing and shape, same oscillators."""
        self.network.set_gait(gait, self.params.coupling * GAIT_SHAPES[gait].coupling,
                              self.discrete.y[self._rhythmic])
        self.params.gait = gait
        self._apply_timing()
        self._update_goals()

    def _apply_timing(self) -> None:
        """Set the network's stance and swing frequencies for the gait (:data:`GAIT_SHAPES`)."""
        shape = self.shape
        self.network.omega_stance = self.params.omega_stance * shape.stance
        self.network.omega_swing = self.params.omega_swing * shape.swing

    def set_command(self, forward: float, turn: float) -> None:
        self.forward, self.turn = float(forward), float(turn)
        if self.turn_direction == 0.0:
            self.turning.reset()
        elif self.spin >= 1.0:
            self.turning.start_on_the_spot(self.turn_direction)
        self._update_goals()

    def set_heading(self, heading: float) -> None:
        """Take the trunk's heading (rad, from odometry): held while the command is straight.

        /cmd_vel's angular.z is a yaw-rate command, so 0 means keep the heading;
        the crawl's own yaw wander is corrected as a turn is made, with the
        amplitude factors: outer limbs up and inner ones down by the heading
        error times ``heading_gain``, at most ``heading_max``.
        """
        self.heading = float(heading)
        if self.turn_direction != 0.0 or self.drive == 0.0 or self.params.heading_gain == 0.0:
            self.heading_ref = None
            correction = 0.0
        else:
            if self.heading_ref is None:
                self.heading_ref = self.heading
            error = math.remainder(self.heading_ref - self.heading, 2 * math.pi)
            limit = self.params.heading_max
            correction = max(-limit, min(limit, self.params.heading_gain * error))
        if abs(correction - self.heading_correction) > 0.01:
            self.heading_correction = correction
            self._update_goals()

    def _update_goals(self) -> None:
        icub, prm, tr = self.icub, self.params, self.turning
        goals = np.array([self.posture[j] for j in icub.JOINTS])
        shape = self.shape
        goals[self._roll[:2]] += shape.shoulder_roll_offset     # the support's width (GaitShape)
        goals[self._roll[2:]] += shape.hip_roll_offset
        goals[self._rhythmic[:2]] += shape.shoulder_pitch_offset
        goals[self._rhythmic[2:]] += shape.hip_pitch_offset
        goals[self._torso_yaw] += prm.torso_yaw_sign * tr.yaw
        roll = tr.roll
        if roll != 0.0 and (self.shape.turn_roll != 1.0 or self.shape.turn_crawl_roll != 1.0):
            # The gait's share of the schema's torso roll: on the spot turn_roll, crawling turn_crawl_roll.
            roll *= self.spot_or_crawl(self.shape.turn_roll, self.shape.turn_crawl_roll)
        goals[self._torso_roll] += prm.torso_roll_sign * roll
        self.discrete.set_goals(goals)
        self._goals = goals
        drive = self.drive
        arm = prm.arm_amplitude * shape.arm_amplitude
        base = shape.amplitude * np.array([arm, arm, prm.leg_amplitude, prm.leg_amplitude])
        self.network.set_scale(base)
        # Holding the heading steers like a turn, with the amplitude factors: > 0 turns left.
        hold = self.heading_correction
        left, right = tr.left_factor, tr.right_factor
        scaled = (shape.turn_arm, shape.turn_leg, shape.turn_crawl_arm, shape.turn_crawl_leg) != (1.0,) * 4
        if self.turn_direction != 0.0 and scaled:
            # The gait's own share of a turn per limb pair: the turning part of each factor (the
            # factor less the forward command's share) scaled, on the spot by turn_arm and turn_leg,
            # crawling by turn_crawl_arm and turn_crawl_leg; the trot's turn where all are 1.
            forward = 1.0 - self.spin
            arm_k = self.spot_or_crawl(shape.turn_arm, shape.turn_crawl_arm)
            leg_k = self.spot_or_crawl(shape.turn_leg, shape.turn_crawl_leg)
            arms = forward + arm_k * (np.array([left, right]) - forward)
            legs = forward + leg_k * (np.array([left, right]) - forward)
            factor = np.array([arms[0] - hold, arms[1] + hold, legs[0] - hold, legs[1] + hold])
        else:
            factor = np.array([left - hold, right + hold, left - hold, right + hold])
        # The factors scale each limb's fore-aft sweep at the output (_outputs), not its unit's
        # amplitude: the units keep one amplitude, so a small or zero factor (a turn on the spot)
        # leaves a unit that still keeps the gait's rhythm, its phase and the lateral sweep. They
        # reach their targets at FACTOR_RATE (step advances them), as a unit's amplitude would.
        # A negative factor reverses the limb's sweep: it steps backwards (the inner limbs of a
        # turn on the spot).
        self._factor_target = factor
        amp = base * drive
        # m > 0: oscillate with amplitude √m; m < 0 stops through the Hopf bifurcation, at the
        # rate α·|m|: at least 0.09 (4.5 /s), so the couplings (k_ij = ±1) cannot keep it going.
        self.network.m = np.where(amp != 0, amp ** 2, -np.maximum(base, 0.3) ** 2)

    def step(self, dt: float, loads: Optional[Sequence[float]] = None) -> np.ndarray:
        """Advance ``dt`` seconds with the limbs' loads (N, order LA, RA, LL, RL); return joint targets."""
        n = max(1, int(math.ceil(dt / self.params.max_substep - 1e-9)))
        h = dt / n
        for _ in range(n):
            y = self.discrete.step(h)
            self.network.step(h, y[self._rhythmic], loads)
            self.t += h
            rate = h * self.params.turn_sweep_rate
            step = h * FACTOR_RATE
            self._factor += np.clip(self._factor_target - self._factor, -step, step)
            self.sweep += max(-rate, min(rate, self.turn_direction - self.sweep))
            onsets = self.timer.update(self.t, self.network.z)
            if onsets.any() and self.turn_direction != 0.0:
                for _ in range(int(onsets.sum())):
                    self.turning.crawl_step(self.turn_direction, self.spin)
                    self.steps += 1
                self._update_goals()
        return self._outputs()

    def _outputs(self) -> np.ndarray:
        q = self.discrete.y.copy()
        net = self.network
        unit = net.x - q[self._rhythmic]                # each unit's x − y, before any reshaping
        theta = np.arctan2(net.z, unit)                 # its phase: 0 → π the stance, π → 2π the swing
        radius = np.hypot(net.z, unit)
        xt = unit
        shape = self.shape
        if shape.linear_stance > 0.0:
            # A constant-speed stance: the phase angle θ runs 0 → π through the stance at
            # about ω_stance; r (1 − 2θ/π) sweeps the limb back at one speed,
            # where r cos θ starts and ends slowly. Limbs in stance at different phases (the
            # walk's quarter lags) then move back at one speed and none of them must slide.
            linear = radius * (1.0 - 2.0 * theta / math.pi)
            xt = np.where(net.z > 0.0, xt + shape.linear_stance * (linear - xt), xt)
        # Stance (z > 0, x decreasing) must move each limb backward: STANCE_SIGN orients the joint.
        q[self._rhythmic] += self._sign * self._factor * xt
        amp = np.maximum(net.amplitude, 1e-6)
        swing = np.clip(-net.z / amp, 0.0, 1.0)       # 0 in stance, 1 at the middle of a swing
        if shape.arm_lift_lead != 0.0:
            # The arms' lift earlier in the phase: -sin(θ + lead) scaled by the unit's radius.
            swing[:2] = np.clip(-radius[:2] / amp[:2] * np.sin(theta[:2] + shape.arm_lift_lead), 0.0, 1.0)
        prm = self.params
        limb_index = {limb: k for k, limb in enumerate(self.icub.LIMBS)}
        for j, limb, attr in self._lift:
            k = limb_index[limb]
            lift = getattr(self.params, attr) + getattr(shape, attr)
            q[j] += lift * swing[k] * (net.amplitude[k] > 0)
        # Turning, the body rotates over the limbs in stance: seen from the trunk a stance hand moves
        # sideways towards the outside of the turn, a knee towards its inside. Each limb's roll joint
        # sweeps with its rhythmic unit (at the unit's full amplitude, whatever its factor), so the
        # stance limbs follow the rotation instead of sliding.
        # The sweep follows the turn command at a bounded rate (turn_sweep_rate): reversed at once, a
        # full turn's sweep would throw the roll joints 0.6 rad in one step and roll the robot over.
        if self.sweep != 0.0:
            gain = np.array([prm.turn_sweep_arm, prm.turn_sweep_arm, -prm.turn_sweep_leg, -prm.turn_sweep_leg])
            q[self._roll] += gain * self._side * self.sweep * xt
        if shape.sway != 0.0 or shape.sway_arm != 0.0:
            # Lean over the side in stance: σ > 0 while the left limbs are in stance (their phase
            # θ in (0, π), advanced by sway_lead), < 0 while the right ones are. The trunk moves
            # left over its limbs when the left limbs adduct and the right ones abduct.
            stance = np.sin(theta + shape.sway_lead) * (net.amplitude > 0)
            sigma = float(np.sum(self._side * stance)) / 4.0
            gain = np.array([shape.sway_arm, shape.sway_arm, shape.sway, shape.sway])
            if self.sweep != 0.0 and (shape.turn_sway != 1.0 or shape.turn_crawl_sway != 1.0):
                # Turning, the sway fades with the lateral sweep to the share the gait keeps.
                keep = self.spot_or_crawl(shape.turn_sway, shape.turn_crawl_sway)
                gain = gain * (1.0 + (keep - 1.0) * min(1.0, abs(self.sweep)))
            q[self._roll] -= self._side * gain * sigma
        if shape.leg_roll != 0.0:
            # The legs' roll joints oscillate with their unit: each hip abducts most leg_roll_phase
            # after its touch-down (θ = 0) and adducts most as long after its lift-off (θ = π), in
            # proportion to the unit's radius (no jump when it starts or stops through the Hopf
            # bifurcation). Measured in the trot, this takes most of the trunk's side-to-side rocking
            # out of the diagonal stance (docs/crawl.md, "Contacts that hold").
            size = np.minimum(1.0, radius / net.scale)
            # Turning, it fades with the lateral sweep to turn_leg_roll (0: the trot's turn, whose
            # wrists and shoulders otherwise rode their caps 15-24 % of the time).
            keep = 1.0 + (shape.turn_leg_roll - 1.0) * min(1.0, abs(self.sweep))
            legs = self._roll[2:]
            q[legs] += keep * shape.leg_roll * size[2:] * np.cos(theta[2:] - shape.leg_roll_phase)
        # The wrists keep each palm level while its arm sweeps (icub.WRIST_LEVELLING).
        level = self.params.wrist_levelling
        for j, shoulder, gain, lo, hi, ref in self._levelling:
            q[j] = min(hi, max(lo, q[j] + level * gain * (q[shoulder] - ref)))
        self.targets = q
        return q

    def state(self) -> Dict[str, np.ndarray]:
        """Return the oscillator states for plots: x − y, z, ω, m, u, feedback mode, per cell."""
        net = self.network
        y = self.discrete.y[self._rhythmic]
        return {'x': net.x - y, 'z': net.z.copy(), 'omega': net.omega(), 'm': net.m.copy(),
                'u': net.u.copy(), 'mode': net.mode.astype(float), 'y': y.copy()}
