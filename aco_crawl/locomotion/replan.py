"""When steering asks for a plan and what it does with the answer: the replan policy, a pure state machine.

The steering node forwards its events here and carries out the actions it gets
back, like the simulator with ``sim.pacer``: :meth:`ReplanPolicy.set_goal` (a
goal point), :meth:`ReplanPolicy.map_changed` (a new /map),
:meth:`ReplanPolicy.tick` (every control period, with the robot's pose) and
:meth:`ReplanPolicy.answer` (the planner's path, empty when it found none). Each
returns :class:`Action` s: ASK (send a plan request), FOLLOW, KEEP, WAIT,
TRAPPED, REFUSE or NOTHING, with the lines to log. The policy drives the
:class:`~aco_crawl.locomotion.steering.PathFollower` it was given. No ROS here,
and no clock: ``now`` is the caller's time in seconds (the node gives its
monotonic wall clock), so the same events at the same times give the same actions.

The rules (thesis ch. 4):

* **Goal.** A goal point outside the map is refused. One on an obstacle cell is
  refused with the cell named, or, with ``goal_tolerance`` > 0 m, moved to the
  nearest free cell whose centre lies within it (Nav2's GetPlan tolerance); the
  request carries the tolerance. Before every request the goal is checked on the
  newest map again: a goal that became an obstacle moves within the tolerance the
  same way, or the robot is TRAPPED (goal occupied) until a /map frees it.
* **Asking.** A plan is asked for from the robot's cell and heading when a goal
  comes, when a /map blocks the rest of the path (REPLANNING, thesis §4.2), when
  the robot leaves the route (thesis Fig. 4.9), when a /map changes while TRAPPED,
  and every ``replan_every_cells`` cells (thesis §4.3: the path is kept unless the
  new one is shorter). One request at a time; a new goal or block supersedes the
  one in flight (its answer is ignored). No answer within ``plan_timeout_s`` is
  an empty one.
* **Empty answers.** While our own map joins the robot to the goal, an empty
  answer is the planner's doubt, not ours (it may not have the map yet, NO_MAP, or
  plan on an older one): the robot stays stopped and asks again every
  ``EMPTY_RETRY_S``, ``MAX_EMPTY_ANSWERS`` times, before it believes it. With
  ``spin_fallback`` an empty answer to a request with the heading is first asked
  again with any first move (for a planner that does not weigh a turn on the spot
  itself; aco_planner does, with its ``spin_cost``). Then: TRAPPED (thesis Fig.
  4.8), and while TRAPPED the plan is asked again every ``TRAPPED_RETRY_S``.
* **Stale answers.** A path that crosses an obstacle of our newest map (the
  planner answered from an older one) is never followed: it is asked again, up to
  ``MAX_STALE_ANSWERS`` times in a row, then TRAPPED.
"""
import enum
import math
from dataclasses import dataclass, field
from typing import Optional, Sequence, Tuple

from aco_crawl.locomotion.steering import MOVING, STOP, Command, PathFollower, Point, Pose, State
from aco_crawl.planning.endpoints import goal_within_tolerance
from aco_crawl.planning.exact import reachable
from aco_crawl.planning.grid import Cell, Grid, MoveRules

#: Paths in a row that cross an obstacle of the newest map before steering gives up (TRAPPED).
MAX_STALE_ANSWERS = 20
#: While TRAPPED, a new plan is asked this often (s of the caller's clock), beside every /map change.
TRAPPED_RETRY_S = 2.0
#: Empty answers in a row while our own map has a path (the planner may not have this map yet,
#: NO_MAP, or have an older one) before steering believes it (TRAPPED), and the wait between asks.
MAX_EMPTY_ANSWERS = 5
EMPTY_RETRY_S = 1.0
#: The reason of a periodic replan (thesis §4.3): its answer replaces the path only when shorter.
PERIODIC = 'periodic'


@dataclass
class ReplanParams:
    """When steering plans again; the metadata makes each a ROS parameter of `steering` (applied at once)."""

    replan_every_cells: int = field(default=5, metadata={   # thesis §4.3: "for instance after every 5 steps"
        'help': 'plan again every this many cells and keep the path unless the new one is shorter '
                '(thesis §4.3: 5; 0 = never)', 'min': 0, 'max': 10000})
    plan_timeout_s: float = field(default=10.0, metadata={   # aco_planner bounds its own search at 5 s
        'help': 'wall seconds to wait for a /plan answer; none by then counts as an empty one',
        'min': 0.1, 'max': 600.0})
    spin_fallback: bool = field(default=False, metadata={
        'help': "ask again with any first move when no path obeys the heading limit from the robot's yaw "
                "(for a planner that does not weigh a turn on the spot itself: aco_planner's spin_cost does)"})
    goal_tolerance: float = field(default=0.0, metadata={
        'help': 'a goal on an obstacle cell moves to the nearest free cell whose centre lies within this '
                'distance (m; the plan request carries it); 0 = such a goal is refused', 'min': 0.0, 'max': 1000.0})


class Do(enum.Enum):
    """What an :class:`Action` asks of the node, or tells it happened."""

    NOTHING = 'nothing'        # nothing to do
    ASK = 'ask'                # send a plan request (why, with_heading, ticket)
    FOLLOW = 'follow'          # a new path is being followed
    KEEP = 'keep'              # a periodic replan's answer was not better: the path is kept
    WAIT = 'wait'              # stopped: the plan is asked again later
    TRAPPED = 'trapped'        # no path: stopped until a path opens
    REFUSE = 'refuse'          # a goal was refused


@dataclass(frozen=True)
class Action:
    """One decision of the policy: what to do, and the lines (level, text) the node logs."""

    do: Do
    why: str = ''
    with_heading: bool = True
    ticket: int = 0
    log: Tuple[Tuple[str, str], ...] = ()

    def logged(self, *lines: Tuple[str, str]) -> 'Action':
        """Return this action with ``lines`` logged before its own."""
        return Action(self.do, self.why, self.with_heading, self.ticket, tuple(lines) + self.log)


NOTHING = Action(Do.NOTHING)


def info(text: str) -> Tuple[str, str]:
    return ('info', text)


def warning(text: str) -> Tuple[str, str]:
    return ('warning', text)


@dataclass(frozen=True)
class Ask:
    """The request in flight: its ticket, when it was sent, why, with the robot's heading or any first move."""

    ticket: int
    sent: float
    why: str
    with_heading: bool


def resolve_goal(grid: Grid, x: float, y: float, tolerance: float) -> Tuple[Optional[Cell], str]:
    """Return the goal cell of the point (x, y) and a note, or (None, why not).

    The cell under the point when it is free (no note); on an obstacle, the
    nearest free cell whose centre lies within ``tolerance`` m (the note says it
    moved), else None with the occupied cell named.
    """
    cell = grid.world_to_cell(x, y)
    if cell is None:
        return None, 'outside the map'
    if grid.is_free(cell):
        return cell, ''
    moved = goal_within_tolerance(grid, x, y, tolerance)
    if moved is None:
        return None, (f'the goal cell {list(cell)} is an obstacle' + (
            f' and no free cell lies within goal_tolerance {tolerance:g} m' if tolerance > 0 else
            ' (goal_tolerance 0: set it to move such a goal to the nearest free cell)'))
    return moved, (f'the goal cell {list(cell)} is an obstacle: the goal moves to the nearest free cell '
                   f'{list(moved)}, within goal_tolerance {tolerance:g} m')


def start_goal(goal_x: float, goal_y: float) -> Optional[Point]:
    """Return the start-up goal (x, y) of two parameters where NaN means none; ValueError names both otherwise.

    Both NaN: no goal (one comes on goal_pose). One alone, or either infinite, is an error.
    """
    given = [not math.isnan(value) for value in (goal_x, goal_y)]
    if any(given) and not all(given):
        pair = ('goal_x', 'goal_y') if given[0] else ('goal_y', 'goal_x')
        raise ValueError(f'{pair[0]} is set and {pair[1]} is not: goal_x and goal_y give the start-up '
                         'goal together (both NaN = none)')
    if not any(given):
        return None
    if not all(math.isfinite(value) for value in (goal_x, goal_y)):
        raise ValueError(f'goal_x and goal_y must be finite numbers, not ({goal_x:g}, {goal_y:g})')
    return float(goal_x), float(goal_y)


@dataclass(frozen=True)
class Tick:
    """What one control period gives: the command for /cmd_vel and the actions, in order."""

    command: Command
    actions: Tuple[Action, ...]


class ReplanPolicy:
    """Decide when to ask for a plan and what to do with the answer (module docstring); drives ``follower``."""

    def __init__(self, follower: PathFollower, rules: MoveRules, params: Optional[ReplanParams] = None):
        self.follower = follower
        self.rules = rules
        self.params = params or ReplanParams()
        follower.replan_every_cells = self.params.replan_every_cells
        self.goal_xy: Optional[Point] = None      # the goal point as given (the goal cell is follower.goal)
        self.want: Optional[str] = None           # why a plan is to be asked for (None: none is)
        self.ask_after = -math.inf                # the wanted plan is not asked for before this time
        self.asking: Optional[Ask] = None         # the request in flight
        self.tickets = 0
        self.stale_answers = 0                    # paths in a row that crossed an obstacle of our map
        self.empty_answers = 0                    # empty answers in a row while our map has a path
        self.trapped_at = -math.inf               # when TRAPPED began or was last asked again
        self.trapped_reason = ''

    @property
    def in_flight(self) -> Optional[int]:
        """Return the ticket of the request in flight, None when there is none."""
        return None if self.asking is None else self.asking.ticket

    @property
    def wanted(self) -> Optional[str]:
        """Return why a plan is to be asked for and is not yet (None: none is)."""
        return self.want

    def set_params(self, params: ReplanParams) -> None:
        self.params = params
        self.follower.replan_every_cells = params.replan_every_cells

    # -- events -------------------------------------------------------------------------
    def set_goal(self, x: float, y: float) -> Action:
        """Take a goal point (map frame): plan to its cell, or refuse it with the reason."""
        cell, note = resolve_goal(self.follower.grid, x, y, self.params.goal_tolerance)
        if cell is None:
            return Action(Do.REFUSE, log=(warning(f'refusing goal ({x:g}, {y:g}): {note}'),))
        self.goal_xy = (x, y)
        self.follower.set_goal(cell)
        self._plan_again('goal')
        lines = (info(note),) if note else ()
        return Action(Do.NOTHING, log=lines + (info(f'goal ({x:g}, {y:g}), cell {list(cell)}'),))

    def map_changed(self, grid: Grid) -> Action:
        """Take a new map: replan if it blocks the rest of the path, try again if TRAPPED."""
        follower = self.follower
        follower.set_grid(grid)
        if follower.state in MOVING and follower.needs_replan(grid):
            self._replan('blocked')
            return Action(Do.NOTHING, log=(info('the new /map blocks the path: stopping to replan'),))
        if follower.state is State.TRAPPED:
            self._replan('map changed')
            return Action(Do.NOTHING, log=(info('a new /map: trying again'),))
        return NOTHING

    def tick(self, now: float, pose: Pose, service_ready: bool = True) -> Tick:
        """One control period at time ``now`` with the robot at ``pose``: the command and the actions."""
        actions = []
        if self.asking is not None and now - self.asking.sent > self.params.plan_timeout_s:
            why, self.asking = self.asking.why, None
            actions.append(self._handle([], False, why, now).logged(
                warning(f'no answer from /plan within {self.params.plan_timeout_s:g} s')))
        follower = self.follower
        if (follower.state is State.TRAPPED and self.want is None and self.asking is None
                and self.trapped_reason != 'goal' and now - self.trapped_at > TRAPPED_RETRY_S):
            # Trapped: ask again now and then (the planner may have answered before it had the
            # map, NO_MAP); an answer with a path ends it, an empty one keeps it.
            self.trapped_at = now
            self.want = 'trapped'
        if self.want is not None and self.asking is None and now >= self.ask_after:
            actions.extend(self._ask_wanted(now, service_ready))
        command = follower.update(pose)
        if follower.state in MOVING:
            if follower.off_route():
                cell = follower.robot_cell()
                self._replan('off route')
                actions.append(Action(Do.NOTHING, log=(info(f'off route in cell {list(cell)}: replanning'),)))
                command = STOP
            elif follower.replan_due() and self.asking is None and self.want is None:
                follower.restart_cell_count()
                actions.append(self._ask(PERIODIC, True, now))
        return Tick(command, tuple(a for a in actions if a != NOTHING))

    def ask_again(self, now: float) -> Tuple[Action, ...]:
        """Ask at once for the plan a WAIT put off, whatever the wait's end.

        Repeatable steering holds the simulation while it waits for a doubted answer (the
        planner had no map yet, or an older one) and asks again at the same simulated
        time: however long the planner takes to get the map, the path lands at the
        control time that asked for it.
        """
        if self.want is None or self.asking is not None:
            return ()
        return self._ask_wanted(now, True)

    def answer(self, ticket: int, points: Sequence[Point], now: float) -> Action:
        """Take the planner's answer to request ``ticket`` (cell centres; empty: no path)."""
        if self.asking is None or ticket != self.asking.ticket:       # superseded (a new goal or a new block)
            return NOTHING
        ask, self.asking = self.asking, None
        return self._handle(list(points), ask.with_heading, ask.why, now)

    # -- decisions ----------------------------------------------------------------------
    def _plan_again(self, why: str) -> None:
        self.want, self.ask_after, self.asking = why, -math.inf, None    # an answer in flight is ignored

    def _replan(self, why: str) -> None:
        self.follower.replanning()
        self._plan_again(why)

    def _ask(self, why: str, with_heading: bool, now: float) -> Action:
        self.tickets += 1
        self.asking = Ask(self.tickets, now, why, with_heading)
        return Action(Do.ASK, why, with_heading, self.tickets)

    def _ask_wanted(self, now: float, service_ready: bool) -> Tuple[Action, ...]:
        """Ask the wanted plan once the goal is checked on the newest map (and the service is up)."""
        goal = self._check_goal(now)
        if goal.do is Do.TRAPPED:
            self.want = None
            return (goal,)
        if not service_ready:
            return (goal,)
        why, self.want = self.want, None
        return (self._ask(why, True, now).logged(*goal.log),)

    def _check_goal(self, now: float) -> Action:
        """Move a goal that became an obstacle within the tolerance (logged), or TRAPPED: the goal is occupied."""
        follower = self.follower
        if follower.goal is None or follower.grid.is_free(follower.goal) or self.goal_xy is None:
            return NOTHING
        cell, note = resolve_goal(follower.grid, *self.goal_xy, self.params.goal_tolerance)
        if cell is None:
            return self._trapped('goal', now, f'{note}: TRAPPED until a /map frees it')
        state = follower.state
        follower.set_goal(cell)
        if state is not State.PLANNING:
            follower.replanning()
        return Action(Do.NOTHING, log=(info(note),))

    def _trapped(self, reason: str, now: float, line: str) -> Action:
        """Stop until a path opens; log the reason when it is new."""
        new = self.follower.state is not State.TRAPPED or reason != self.trapped_reason
        self.follower.no_path()
        self.trapped_at, self.trapped_reason = now, reason
        return Action(Do.TRAPPED, log=(warning(line),) if new else ())

    def _map_has_path(self) -> bool:
        """Whether our own map joins the robot's cell to the goal under the move rules (any first move)."""
        follower = self.follower
        cell = follower.robot_cell()
        if cell is None or follower.goal is None:
            return False
        return reachable(follower.grid, cell, follower.goal, self.rules)

    def _handle(self, points, with_heading: bool, why: str, now: float) -> Action:
        follower = self.follower
        if why == PERIODIC:
            if follower.accept(points):
                return Action(Do.FOLLOW, why, log=(info(f'replanned every {self.params.replan_every_cells} cells: '
                                                        f'a shorter path of {len(points) - 1} moves'),))
            if follower.state is State.TRAPPED:
                self.trapped_at, self.trapped_reason = now, 'no path'
                return Action(Do.TRAPPED, why)
            return Action(Do.KEEP, why)
        if not points:
            goal = self._check_goal(now)
            if goal.do is Do.TRAPPED:
                return goal
            if goal.log:                        # the goal moved off the new obstacle: ask for the new goal
                self.want = why
                return goal
            if self._map_has_path():
                if with_heading and self.params.spin_fallback:
                    return self._ask(why, False, now).logged(
                        info('no path within the heading limit: planning with a turn on the spot'))
                if self.empty_answers < MAX_EMPTY_ANSWERS:
                    # Not trapped on our map: the planner may not have it yet (NO_MAP at start-up) or
                    # still plan on an older one. Stay stopped where we are and ask again shortly.
                    self.empty_answers += 1
                    self.want, self.ask_after = why, now + EMPTY_RETRY_S
                    return Action(Do.WAIT, why, log=(info(
                        'no path from /plan, but the map has one (the planner may not have it yet): '
                        f'asking again in {EMPTY_RETRY_S:g} s'),))
            self.empty_answers = 0
            return self._trapped('no path', now, 'no path to the goal: TRAPPED until a path opens')
        self.empty_answers = 0
        if follower.crosses_obstacles(points):
            # The planner answered from an older /map than ours (the two subscriptions see a new
            # map at slightly different times): ask again, never follow it into an obstacle.
            self.stale_answers += 1
            if self.stale_answers <= MAX_STALE_ANSWERS:
                self.want = why
                return Action(Do.WAIT, why, log=(info('the path crosses an obstacle of the newest map: asking again'),))
            self.stale_answers = 0
            return self._trapped('stale', now, f'{MAX_STALE_ANSWERS} paths in a row cross obstacles: TRAPPED')
        self.stale_answers = 0
        follower.set_path(points)
        return Action(Do.FOLLOW, why, log=(info(f'following a path of {len(points) - 1} moves ({why})'),))
