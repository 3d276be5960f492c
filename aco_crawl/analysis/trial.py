"""A crawl trial in one process: the World and the CrawlGait at the nodes' rates, measured like a node run.

No ROS here. The simulator node steps the World 6 physics steps (1/240 s) per
state and the cpg_gait node answers each state (40 Hz); :func:`run_trial` does
the same in one process, deterministically, so benchmarks and tuning can run
many trials fast. The result has the odometry figures of
``analysis.crawl_metrics.summarise`` (the ones ``aco-crawl crawl`` prints) and
the simulator's ground truth (``World.truth``), measured after the same
start-up.
"""
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Tuple

from aco_crawl.analysis.crawl_metrics import STARTUP_S, ground_truth_figures, summarise
from aco_crawl.locomotion import icub
from aco_crawl.locomotion.cpg import CrawlGait, GaitParams, LoadFeedback
from aco_crawl.locomotion.turning import TurningSchema
from aco_crawl.sim.terrain import Push
from aco_crawl.sim.world import World

#: The nodes' control rate: one gait step per state, every 1/40 s of simulated time.
CONTROL_PERIOD_S = 1.0 / 40.0


@dataclass
class Trial:
    """What to run: seconds under a constant command, the gait's settings, the world's, disturbances."""

    seconds: float = 20.0
    forward: float = 0.1                      # /cmd_vel linear.x (m/s)
    turn: float = 0.0                         # /cmd_vel angular.z (rad/s)
    gait: GaitParams = field(default_factory=GaitParams)
    feedback: LoadFeedback = field(default_factory=LoadFeedback)
    turning: TurningSchema = field(default_factory=TurningSchema)
    world: Dict[str, object] = field(default_factory=dict)          # World keyword arguments
    push_n: Optional[Tuple[float, float, float]] = None             # a push on the trunk (N, map frame)
    push_at_s: float = 8.0
    push_s: float = 0.2
    gait_switch: Optional[Tuple[float, str]] = None                 # (time, gait) a run-time switch
    frames_every_s: float = 0.0                                     # render every so many s (0: none)
    frame_size: Tuple[int, int] = (480, 360)
    camera: Dict[str, float] = field(default_factory=lambda: {'distance': 1.2, 'yaw': 0.0, 'pitch': -8.0})
    #: Step each state with the gait's answer to the state before it, as the nodes' pipelined
    #: lockstep does (sim.pacer, CrawlRun): the first step with the answer to the first state.
    pipeline: bool = False
    #: Answer the first state as cpg_gait does, with its targets before the CPG has stepped
    #: (the node's first state has no time since the one before): its CPG then runs one state
    #: behind this trial's default (docs/crawl.md, "The walk's contacts").
    nodes_start: bool = False


def run_trial(trial: Trial, on_tick: Optional[Callable[[World, CrawlGait], None]] = None) -> dict:
    """Run ``trial``; return the odometry summary, the ground-truth figures and the gait's phase timing.

    The result also holds ``frames`` (RGB arrays, if asked for) and ``timeline``
    (the ground truth's footfall timeline after the start-up).
    """
    wall0 = time.monotonic()
    with World(**trial.world) as world:
        world.reset_robot()
        world.settle(1.0)
        gait = CrawlGait(trial.gait, trial.feedback, trial.turning)
        gait.set_command(trial.forward, trial.turn)
        per_state = max(1, int(round(CONTROL_PERIOD_S / world.time_step)))
        push = (Push(world.client, world.robot, trial.push_n, trial.push_at_s, trial.push_s)
                if trial.push_n is not None else None)
        samples: List[Dict[str, float]] = []
        frames, next_frame, measuring = [], 0.0, False
        previous = None                             # the answer to the state before (pipeline)
        t0 = world.sim_time
        for _ in range(int(round(trial.seconds / (per_state * world.time_step)))):
            t = world.sim_time - t0
            trunk = world.trunk()
            samples.append({'t': t, 'x': float(trunk.position[0]), 'y': float(trunk.position[1]),
                            'z': float(trunk.position[2]), 'roll': float(trunk.rpy[0]),
                            'pitch': float(trunk.rpy[1]), 'yaw': float(trunk.rpy[2])})
            if not measuring and t >= STARTUP_S:
                world.truth.reset()                 # the ground truth after the same start-up
                measuring = True
            if trial.gait_switch is not None and t >= trial.gait_switch[0] and gait.params.gait != trial.gait_switch[1]:
                gait.set_gait(trial.gait_switch[1])
            gait.set_heading(trunk.heading)
            if trial.nodes_start and previous is None:
                answer = gait.targets
            else:
                answer = gait.step(per_state * world.time_step, [world.loads[n] for n in icub.LIMB_LOAD])
            world.set_targets(answer if not trial.pipeline or previous is None else previous)
            previous = answer
            for _ in range(per_state):
                if push is not None:
                    push.apply(world.sim_time - t0)
                world.step()
            if on_tick is not None:
                on_tick(world, gait)
            if trial.frames_every_s > 0 and t >= next_frame:
                next_frame += trial.frames_every_s
                frames.append(world.render(*trial.frame_size, **trial.camera))
            if world.fallen():
                break
        result = summarise(samples, time.monotonic() - wall0)
        result['fell'] = result['fell'] or world.fallen()
        result.update(ground_truth_figures(world.truth.summary()))
        timing = gait.timer.summary()
        result['cpg_stance_s'] = round(timing['stance_s'], 3)
        result['cpg_swing_s'] = round(timing['swing_s'], 3)
        result['timeline'] = world.truth.timeline()
        result['frames'] = frames
        return result


def turn_circle_m(seconds: float = 40.0, forward: float = 0.1, turn: Optional[float] = None,
                  degrees: float = 90.0) -> Tuple[Optional[float], float]:
    """Turn ``degrees`` under a constant command; return the seconds it took (None: not done) and the radius.

    The radius is the largest distance of the trunk from where the turn began.
    """
    params = GaitParams()
    turn = params.turn_full if turn is None else turn
    start: List[Optional[Tuple[float, float, float]]] = [None]
    state = {'done_s': None, 'radius': 0.0, 'yaw': 0.0, 'prev': None}

    def on_tick(world: World, gait: CrawlGait) -> None:
        trunk = world.trunk()
        if start[0] is None:
            start[0] = (float(trunk.position[0]), float(trunk.position[1]), world.sim_time)
        if state['prev'] is not None:
            state['yaw'] += math.remainder(trunk.heading - state['prev'], 2 * math.pi)
        state['prev'] = trunk.heading
        if state['done_s'] is None:
            x, y, t = start[0]
            state['radius'] = max(state['radius'], math.hypot(trunk.position[0] - x, trunk.position[1] - y))
            if abs(math.degrees(state['yaw'])) >= degrees:
                state['done_s'] = world.sim_time - t

    run_trial(Trial(seconds=seconds, forward=forward, turn=turn), on_tick)
    return state['done_s'], state['radius']
