"""Where the simulator's thread spends a state: the physics, the ground truth, the node's own work, the rest.

The simulator's thread is the lockstep's critical path: the share of it spent in
``pybullet.stepSimulation`` is what a crawl's real-time factor can reach of the
bare physics'. :class:`StateBudget` splits it without a profiler (cProfile made
the Python parts twice as dear). The parts are CPU time of the thread
(``time.thread_time``): on two cores a wall clock also counts the time the kernel
gave the thread's core to another node (a publish that woke the gait took 1.1 ms of
wall time a state). Reading that clock costs 0.8 us here, so only one state in
``every`` is split: the World times its physics, its ground truth and the rest of
its step while :attr:`World.cpu_timing` is on, the node times how it takes commands
and how it publishes (:meth:`StateBudget.add`). The thread's CPU time over every
state leaves the rest: rclpy's executor, the messages' deserialisation and what
else runs between callbacks.
"""
import time
from typing import Dict, Optional

#: The parts of a state, the World's first (World.cpu_s keys), then the node's.
WORLD_PARTS = ('physics', 'ground_truth', 'world_other')
NODE_PARTS = ('commands', 'publishing')
#: One state in this many is split into its parts.
EVERY = 8


class StateBudget:
    """Milliseconds per state of each part of the simulator's thread, counted from the first state."""

    def __init__(self, every: int = EVERY):
        self.every = every
        self.seconds: Dict[str, float] = dict.fromkeys(NODE_PARTS, 0.0)
        self.states = 0                          # states stepped since the first
        self.timed = 0                           # of which split into parts
        #: Whether the node times its parts now (from the start of a timed state to the start of the next).
        self.timing = False
        self._start: Optional[tuple] = None      # the thread's CPU s and the World's at the first state

    def begin_state(self, world) -> None:
        """Count a state about to be stepped; every ``every``-th one (the first included) is split into parts."""
        if self._start is None:
            self._start = (time.thread_time(), dict(world.cpu_s))
        self.timing = self.states % self.every == 0
        world.cpu_timing = self.timing
        self.states += 1
        self.timed += self.timing

    def add(self, part: str, seconds: float) -> None:
        self.seconds[part] += seconds

    def summary(self, world) -> Dict[str, float]:
        """Return {part: ms per state}: physics, ground_truth, world_other, commands, publishing, rest; and cpu.

        ``cpu`` is the thread's CPU time per state over every state; each part is its
        mean over the timed states; ``rest`` is what of ``cpu`` the parts leave. Empty
        before the first state.
        """
        if self._start is None or self.timed == 0:
            return {}
        cpu0, world0 = self._start
        parts = {part: (world.cpu_s[part] - world0[part]) / self.timed for part in WORLD_PARTS}
        parts.update({part: seconds / self.timed for part, seconds in self.seconds.items()})
        cpu = (time.thread_time() - cpu0) / self.states
        parts['rest'] = cpu - sum(parts.values())
        parts['cpu'] = cpu
        return {part: round(1000.0 * seconds, 4) for part, seconds in parts.items()}
