"""The turning schema of thesis §3.2: torso yaw and roll ramped per crawl step, outer limbs' amplitude up.

The thesis's schema for a right turn, applied once per crawl step::

    if the angle of the y-axis is less than 0.43 do
        angle of the y-axis += 0.05      (torso yaw: the leg half rotates against the arm half)
        angle of the x-axis += 0.012     (torso roll: so that the inner leg still touches the ground)
        leftFactor  += 0.025             (outer limbs step longer)
        rightFactor += -0.025            (inner limbs step shorter)
    amplitude of left limbs  = leftFactor  * amplitude of left limbs
    amplitude of right limbs = rightFactor * amplitude of right limbs

a left turn is the mirror image, and going straight resets the angles to 0
and both factors to 1. Here ``direction`` is signed like a ROS yaw rate
(positive = left, counter-clockwise), its magnitude (0..1) scales the yaw
limit, and the angles are signed the same way; which joint sign that is on
the robot is the gait's business (``CrawlGait``). No ROS here.

On the hands-and-knees crawl of this model the torso rotations turn little and
cost support (measured in bench/bench_crawl.py), so the yaw limit is small and
the amplitude factors carry the turn, with the lateral sweep of the stance
limbs (``CrawlGait``). The factors move in steps of at most ``factor_step``
per crawl step towards targets set by the command: each is the forward
command's share (1 − spin) plus a turning part that grows with the command,
towards ``outer_max`` and ``inner_min`` while crawling and ``outer_max_spin``
and ``inner_min_spin`` on the spot. A negative factor reverses the inner limbs'
sweep (they step backwards): that turns the robot on the spot, which the
thesis's schema (factors 1 ± 0.025 per step) cannot.

The targets are set for a slow turn whose stance limbs roll with the body
instead of sliding (issue 8: stance slip < 0.03 m/s at every limb while
turning): about 15°/s at the full command, in place and crawling. Seen from
the trunk, a stance limb at (x, y) from the turning centre moves by
(φ·y, −φ·x) while the body turns by φ: the fore-aft part is the difference
between the outer and the inner factors, the sideways part is the lateral
sweep. On the spot the factors are small and of opposite sign (0.35, −0.25),
so the limbs mostly sweep sideways; a turn commanded faster than the limbs
can follow only slides them (the landed 35°/s turn slipped 0.06 m/s at the
hands).
"""
from dataclasses import dataclass, field
from typing import Tuple


@dataclass
class TurningSchema:
    # metadata: the ROS parameter of each setting (cpg_gait declares them all from it); the state has none
    yaw_step: float = field(default=0.05, metadata={      # rad per crawl step (thesis §3.2)
        'param': 'turn_yaw_step', 'help': 'torso yaw added per crawl step (rad; thesis 0.05)',
        'min': 0.0, 'max': 0.5})
    roll_step: float = field(default=0.012, metadata={    # rad per crawl step (thesis §3.2)
        'param': 'turn_roll_step', 'help': 'torso roll added per crawl step (rad; thesis 0.012)',
        'min': 0.0, 'max': 0.5})
    # Amplitude factors: each moves at most factor_step per crawl step towards its target (the
    # thesis moves them 0.025 per step with the yaw; here they have targets of their own, below).
    factor_step: float = field(default=0.15, metadata={
        'param': 'turn_factor_step', 'help': 'largest outer/inner amplitude factor change per crawl step '
        '(thesis 0.025)', 'min': 0.0, 'max': 1.0})
    # Limits of the torso rotations (thesis: yaw 0.43, roll 0.103 = 0.43 / 0.05 · 0.012). On this
    # model's crawl a torso yaw of 0.1 cut the (earlier, fast) turn on the spot from 8 to 2 deg/s
    # and 0.43 turns it the wrong way while the feet drag (bench_crawl.py): off by default. The
    # roll is kept small for the slow turn: 0.03 and 0 turn alike (15.3 and 14.9 deg/s crawling).
    # Factor targets at a full turn (the slow, non-sliding turn of the module docstring; searched
    # over 60 trials against the ground truth's stance slip, both directions, crawling and on the
    # spot): crawling, the outer limbs 0.85 and the inner 0.1 (the crawl slows to ~0.06 m/s, so a
    # 90 deg turn stays inside 0.45 m; with the outer at 1 the circle was 0.54 m); on the spot
    # 0.35 and −0.25.
    max_yaw: float = field(default=0.0, metadata={
        'param': 'turn_max_yaw', 'help': 'largest torso yaw of a turn (rad; thesis 0.43)',
        'min': 0.0, 'max': 0.87})
    max_roll: float = field(default=0.03, metadata={
        'param': 'turn_max_roll', 'help': 'largest torso roll of a turn (rad; thesis 0.103)',
        'min': 0.0, 'max': 0.52})
    outer_max: float = field(default=0.85, metadata={
        'param': 'turn_outer_max', 'help': 'outer limbs\' amplitude factor at a full turn (thesis: above 1)',
        'min': 0.0, 'max': 2.0})
    inner_min: float = field(default=0.1, metadata={
        'param': 'turn_inner_min', 'help': 'inner limbs\' amplitude factor at a full turn while crawling '
        '(< 0: they step backwards)', 'min': -1.0, 'max': 1.0})
    outer_max_spin: float = field(default=0.35, metadata={
        'param': 'turn_outer_max_spin', 'help': 'outer limbs\' amplitude factor at a full turn on the spot '
        '(forward = 0)', 'min': -1.0, 'max': 2.0})
    inner_min_spin: float = field(default=-0.25, metadata={
        'param': 'turn_inner_min_spin', 'help': 'inner limbs\' amplitude factor at a full turn on the spot '
        '(forward = 0)', 'min': -1.0, 'max': 1.0})
    yaw: float = 0.0
    roll: float = 0.0
    left_factor: float = 1.0
    right_factor: float = 1.0

    def reset(self) -> None:
        """Crawling straight: angles back to zero, both factors back to one."""
        self.yaw = self.roll = 0.0
        self.left_factor = self.right_factor = 1.0

    def crawl_step(self, direction: float, spin: float = 0.0) -> None:
        """Advance the schema by one crawl step.

        ``direction`` in [−1, 1]: > 0 turns left, 0 goes straight; ``spin`` in [0, 1]:
        0 while crawling at full speed, 1 turning on the spot (no forward command).
        """
        if direction == 0.0:
            self.reset()
            return
        sign = 1.0 if direction > 0 else -1.0
        size = min(1.0, abs(direction))
        # The torso angles ramp a step at a time to their limits, scaled by the command.
        self.yaw = _towards(self.yaw, sign * self.max_yaw * size, self.yaw_step)
        self.roll = _towards(self.roll, sign * self.max_roll * size, self.roll_step)
        left, right = self.factor_targets(direction, spin)
        self.left_factor = _towards(self.left_factor, left, self.factor_step)
        self.right_factor = _towards(self.right_factor, right, self.factor_step)

    def factor_targets(self, direction: float, spin: float = 0.0) -> Tuple[float, float]:
        """Return the (left, right) amplitude factors a turn ``direction`` at ``spin`` moves towards."""
        if direction == 0.0:
            return 1.0, 1.0
        size = min(1.0, abs(direction))
        # Each factor is the forward command's share (1 − spin) plus the turn's part, which grows
        # with the command: from the crawling targets' difference to 1 (spin 0) to the targets on
        # the spot (spin 1), so a small turn on the spot steps little instead of crawling ahead.
        spin = min(1.0, max(0.0, spin))
        forward = 1.0 - spin
        inner = forward + size * (forward * (self.inner_min - 1.0) + spin * self.inner_min_spin)
        outer = forward + size * (forward * (self.outer_max - 1.0) + spin * self.outer_max_spin)
        # Turning left (direction > 0): the right limbs are the outer ones.
        return (inner, outer) if direction > 0 else (outer, inner)

    def start_on_the_spot(self, direction: float) -> None:
        """Start a turn on the spot with both factors at their targets at once.

        Ramped from 1 (crawling straight, or stopped) a factor step at a time, the
        inner limbs go on stepping forwards for the first crawl steps and the
        robot lunges 0.15 m (from a stop) to 0.3 m (from the full crawl) before it
        turns: next to a box it hits it (bench/bench_crossing.py). On the spot
        there is no forward motion to keep smooth; the oscillators' own Hopf
        dynamics bound how fast the new amplitudes are reached.
        """
        self.left_factor, self.right_factor = self.factor_targets(direction, spin=1.0)


def _towards(value: float, target: float, step: float) -> float:
    """``value`` moved towards ``target`` by at most ``step``."""
    return value + max(-step, min(step, target - value))
