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
"""
from dataclasses import dataclass, field


@dataclass
class TurningSchema:
    # metadata: the ROS parameter of each setting (cpg_gait declares them all from it); the state has none
    yaw_step: float = field(default=0.05, metadata={      # rad per crawl step (thesis §3.2)
        'param': 'turn_yaw_step', 'help': 'torso yaw added per crawl step (rad; thesis 0.05)',
        'min': 0.0, 'max': 0.5})
    roll_step: float = field(default=0.012, metadata={    # rad per crawl step (thesis §3.2)
        'param': 'turn_roll_step', 'help': 'torso roll added per crawl step (rad; thesis 0.012)',
        'min': 0.0, 'max': 0.5})
    # Amplitude factor per crawl step. The thesis (§3.2) says 0.025, which turns this model only
    # 3-5 deg/s on the spot; 0.05 turns it 21-26 deg/s without falling, 0.1 rolls it over
    # (bench/bench_crawl.py and a sweep, see the README).
    factor_step: float = field(default=0.05, metadata={
        'param': 'turn_factor_step', 'help': 'outer/inner amplitude factor change per crawl step '
        '(thesis 0.025)', 'min': -0.5, 'max': 0.5})
    max_yaw: float = field(default=0.43, metadata={       # rad (thesis §3.2: steering more makes the robot fall)
        'param': 'turn_max_yaw', 'help': 'largest torso yaw of a turn (rad; thesis 0.43)',
        'min': 0.0, 'max': 0.87})
    yaw: float = 0.0
    roll: float = 0.0
    left_factor: float = 1.0
    right_factor: float = 1.0

    def reset(self) -> None:
        """Crawling straight: angles back to zero, both factors back to one."""
        self.yaw = self.roll = 0.0
        self.left_factor = self.right_factor = 1.0

    def crawl_step(self, direction: float) -> None:
        """One crawl step of the schema; ``direction`` in [−1, 1], > 0 turns left, 0 goes straight."""
        if direction == 0.0:
            self.reset()
            return
        sign = 1.0 if direction > 0 else -1.0
        limit = self.max_yaw * min(1.0, abs(direction))
        if sign * self.yaw < limit - 1e-9:
            self._ramp(sign)
        elif sign * self.yaw > limit + self.yaw_step - 1e-9:    # a weaker command: ramp back down
            self._ramp(-sign)

    def _ramp(self, sign: float) -> None:
        self.yaw += sign * self.yaw_step
        self.roll += sign * self.roll_step
        # Turning left (sign > 0): the right limbs are the outer ones.
        self.right_factor += sign * self.factor_step
        self.left_factor -= sign * self.factor_step
