"""When the simulator steps: real-time pacing, lockstep with the gait, and holding the start for listeners.

A pure state machine (no ROS, no PyBullet): the simulator node asks it on
every timer tick, and tells it when a joint command answers the current state.

- Start: with ``wait_for_subscribers`` > 0 the first step waits until /odom
  has that many subscribers; the initial state is re-sent every 0.25 s
  meanwhile, and once more when everyone listens (START).
- Lockstep: every step, the first included, waits for the gait's answer to
  the current state (runs repeat exactly); the state is re-sent every 0.25 s
  in case the gait was not listening yet; after ``lockstep_timeout`` wall
  seconds without an answer the simulation steps on anyway (0 = never).
- Pipelined lockstep (``pipeline``): the step from state k is made with the
  answer to state k-1 (the first step's with the answer to the initial state),
  so the gait computes its answer to state k while the physics steps from k on
  the other core; the simulation waits only for an answer that is late. As
  deterministic as plain lockstep: which command acts on which step is fixed by
  the stamps, not by who is quicker. The cost is one state (1/state_rate s) of
  control delay, as in a digital controller whose command goes out at the next
  sample. :meth:`command_until` says which answers the coming step uses.
- Real time: with ``real_time_factor`` > 0 a step waits until its simulated
  time is due; after a pause of more than 0.5 simulated s it does not race
  to catch up but restarts the clock.
- Barriers (repeatable crossings): besides the gait, other nodes can hold the
  simulation. Each barrier is a node that answers some states only (steering
  every 1/control_rate simulated s, grid_publisher at its scenario's event
  times): with every answer it says the time of the next state it must answer
  (``barrier(name, until)``), and no state at or past a barrier's time is
  stepped from until that barrier has moved past it. Every barrier starts at 0:
  the initial state waits for all of them. A barrier that holds does not make
  the state be re-sent (its node has the state: it is working on it, e.g.
  steering waiting for a plan), and with ``resend_after_start`` false no state
  is re-sent once the gait has answered one, so a recorder sees each state once
  but for the initial one.
"""
import enum
import math
from typing import Iterable


class Decision(enum.Enum):
    HOLD = 'hold'                  # do nothing this tick
    RESEND = 'resend'              # publish the current state again (nobody has answered it)
    START = 'start'                # everyone listens: publish the initial state again, the run begins
    STEP = 'step'                  # step the physics and publish the new state
    STEP_UNANSWERED = 'step_unanswered'   # lockstep timed out: step without the gait's answer


class Pacer:
    #: Wall seconds between re-sends of a state nobody has answered.
    RESEND_PERIOD = 0.25
    #: Simulated seconds behind schedule after which real-time pacing restarts its clock.
    CATCH_UP_LIMIT = 0.5

    #: Barrier times closer than this (s) to a state's time count as reaching it (stamps are whole ns).
    EPS = 1e-6

    def __init__(self, wall: float, *, lockstep: bool = False, lockstep_timeout: float = 2.0,
                 real_time_factor: float = 1.0, wait_for_subscribers: int = 0, barriers: Iterable[str] = (),
                 resend_after_start: bool = True, pipeline: bool = False):
        """``wall`` is the (monotonic) time at which the initial state was published."""
        self.pipeline = pipeline
        #: the newest stamp the gait has answered (s); the state whose answer the next step needs
        self.newest = -math.inf
        self.needed = 0.0
        self._stepping_with = 0.0
        #: name -> the time of the next state that barrier must answer before it is stepped from
        self.barriers = {name: 0.0 for name in barriers}
        self.resend_after_start = resend_after_start
        self._ever_answered = False
        self.lockstep = lockstep
        self.lockstep_timeout = lockstep_timeout
        self.rtf = real_time_factor
        self.wait_for_subscribers = wait_for_subscribers
        self.started = wait_for_subscribers == 0
        self._last_publish = wall
        self._waiting_since = None
        self._wall0, self._sim0 = wall, 0.0

    @property
    def answered(self) -> bool:
        """Whether the answer the next step needs is in (always, out of lockstep).

        In lockstep even the first step waits for the gait's answer to the initial
        state, so every run starts from the same exchange (and the same CPG time).
        """
        return not self.lockstep or self.newest >= self.needed - self.EPS

    def answer(self, stamp: float, sim_time: float) -> bool:
        """Take a joint command stamped ``stamp`` (s); True when the node should step at once."""
        if stamp <= self.newest:
            return False                    # an older state's answer, or this one's again
        was_answered = self.answered
        self.newest = stamp
        self._ever_answered = True
        return (not was_answered and self.answered and self.lockstep and self.started
                and not self.held(sim_time))

    def command_until(self) -> float:
        """Return the state (s) whose answer the step just decided uses: answers stamped later wait."""
        return self._stepping_with

    def barrier(self, name: str, until: float, sim_time: float) -> bool:
        """Take barrier ``name``'s answer: no state from ``until`` on before its next; True to step at once."""
        if name not in self.barriers or until <= self.barriers[name]:
            return False
        was_held = self.held(sim_time)
        self.barriers[name] = until
        return was_held and not self.held(sim_time) and self.started and self.answered

    def held(self, sim_time: float) -> bool:
        """Whether a barrier holds the state at ``sim_time`` (its node has not answered it yet)."""
        return any(sim_time >= until - self.EPS for until in self.barriers.values())

    def decide(self, wall: float, sim_time: float, subscribers: int = 0) -> Decision:
        """Decide what to do now.

        At wall time ``wall`` and simulated time ``sim_time``, with ``subscribers`` on /odom
        (only read before the start).
        """
        if not self.started:
            if subscribers < self.wait_for_subscribers:
                return self._resend_if_due(wall)
            # Everyone is listening now: the new subscribers get the initial state again and
            # (in lockstep) the gait's answer to this copy is awaited.
            self.started = True
            self.newest = -math.inf           # an answer to an earlier copy does not count
            self._wall0, self._sim0 = wall, sim_time
            self._last_publish = wall
            return Decision.START
        decision = Decision.STEP
        if self.lockstep and not self.answered:
            if self._waiting_since is None:
                self._waiting_since = wall
            if not self.lockstep_timeout or wall - self._waiting_since < self.lockstep_timeout:
                return self._resend_if_due(wall)      # the gait may not have been listening yet
            decision = Decision.STEP_UNANSWERED
        self._waiting_since = None
        if self.held(sim_time):
            return Decision.HOLD
        if self.rtf > 0.0:
            due = self._sim0 + (wall - self._wall0) * self.rtf
            if sim_time > due:
                return Decision.HOLD
            if due - sim_time > self.CATCH_UP_LIMIT:    # fell far behind (a pause): do not catch up
                self._wall0, self._sim0 = wall, sim_time
        # This step uses the answer to this state (pipelined: to the one before). The next step
        # needs the answer to this state (pipelined: it is computed while the physics steps) or
        # to the next one (a stamp past this state's).
        self._stepping_with = self.needed if self.pipeline else sim_time
        self.needed = sim_time if self.pipeline else sim_time + 2 * self.EPS
        self._last_publish = wall
        return decision

    def _resend_if_due(self, wall: float) -> Decision:
        if self._ever_answered and not self.resend_after_start:
            return Decision.HOLD
        if wall - self._last_publish > self.RESEND_PERIOD:
            self._last_publish = wall
            return Decision.RESEND
        return Decision.HOLD


class ControlSchedule:
    """The control times of a node that answers every 1/``rate`` simulated s: the states at n/rate.

    ``due(t)`` is true for the first state stamped at or after the next control
    time; the next is then the following multiple of 1/rate. Steering in
    repeatable mode steps on these states and tells the simulator ``next``, so
    the two agree on which states wait for it.
    """

    EPS = Pacer.EPS

    def __init__(self, rate: float):
        self.rate = rate
        self.next = 0.0
        self.last = None

    def due(self, t: float) -> bool:
        """Whether the state at ``t`` s is a control time (then ``last`` is ``t`` and ``next`` moves on)."""
        if t < self.next - self.EPS:
            return False
        self.last = t
        self.next = (math.floor(t * self.rate + self.EPS) + 1) / self.rate
        return True
