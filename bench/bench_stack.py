"""Where a crawl's wall time goes: the bare physics, the physics and the gait in one process, the stack over DDS.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=47 .venv/bin/python bench/bench_stack.py
        [--seconds 20] [--no-crossing] [--json]

In one process run, one after the other (never two simulations at once: on two
cores they would slow each other):

1. ``physics``: World.step alone (pybullet.stepSimulation and the ground truth
   measured every step) under fixed crawl-posture targets, and stepSimulation alone;
2. ``physics + gait``: the World and the CrawlGait in one process at the nodes'
   rates (analysis.trial), no DDS;
3. ``stack over DDS``: the simulator and cpg_gait nodes in lockstep, as fast as
   they go (orchestrate.CrawlRun: what ``aco-crawl crawl --json`` measures),
   pipelined (the default: the gait answers state k while the physics steps from
   k with the answer to k-1) and in plain lockstep (each step waits for the answer
   to its own state), one after the other;
4. ``crossing``: board8 from S to G with every node and the recorder
   (orchestrate.CrossingRun), its wall time against what the bare physics of its
   simulated seconds would take, and each process's CPU seconds: the nodes share
   two cores, so the wall time is at least their sum over two.

Each is printed as a real-time factor and as a share of the bare physics
(stepSimulation alone) of the same run: the machine's speed moves by a factor of
two within an hour here, so only the ratios of one run compare. The pipelined DDS
stack's line is followed by its per-state budget: one state's wall time, and the
simulator's thread (the lockstep's critical path) split into its CPU time in the
physics, the ground truth, the rest of World.step, taking commands, publishing and
the rest (rclpy's executor, deserialisation), from the simulator's own
``state_budget_ms`` on /diagnostics (sim.budget; no profiler).
"""
import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

STATE_RATE_HZ = 40.0


def bare_physics(seconds: float) -> dict:
    """Step the World ``seconds`` simulated s under the crawl posture's targets; the real-time factors."""
    from aco_crawl.locomotion.cpg import CrawlGait
    from aco_crawl.locomotion import icub
    from aco_crawl.sim.world import World
    with World() as world:
        world.reset_robot()
        world.settle(1.0)
        gait = CrawlGait()
        world.set_targets(gait.step(0.0, [world.loads[n] for n in icub.LIMB_LOAD]))
        steps = int(round(seconds / world.time_step))
        stepping0 = world.physics_wall_s
        wall0 = time.perf_counter()
        for _ in range(steps):
            world.step()
        wall = time.perf_counter() - wall0
        stepping = world.physics_wall_s - stepping0
    return {'sim_s': round(steps * world.time_step, 3), 'wall_s': round(wall, 3),
            'world_step_rtf': round(steps * world.time_step / wall, 2),
            'step_simulation_rtf': round(steps * world.time_step / stepping, 2)}


def physics_and_gait(seconds: float) -> dict:
    from aco_crawl.analysis.trial import Trial, run_trial
    result = run_trial(Trial(seconds=seconds))
    return {'sim_s': result['sim_s'], 'wall_s': result['wall_s'], 'rtf': result['real_time_factor'],
            'physics_rtf': result.get('physics_real_time_factor')}


def stack_over_dds(seconds: float, pipeline: bool = True) -> dict:
    from aco_crawl.orchestrate import CrawlRun
    with CrawlRun(sim_params={'pipeline': pipeline}) as crawl:
        result = crawl.run(seconds, 0.1, 0.0)
    return {'sim_s': result['sim_s'], 'wall_s': result['wall_s'], 'rtf': result['real_time_factor'],
            'physics_rtf': result.get('physics_real_time_factor'), 'state_budget_ms': result.get('state_budget_ms')}


def _cpu_s(process) -> float:
    """Return the CPU seconds (user + system) of a psutil process and its children so far."""
    import psutil
    total = 0.0
    for proc in [process] + process.children(recursive=True):
        try:
            times = proc.cpu_times()
        except psutil.Error:
            continue
        total += times.user + times.system
    return total


def crossing(board: str = 'board8') -> dict:
    """Cross ``board`` with every node and the recorder; the figures and each process's CPU seconds.

    The crossing's nodes share two cores: its wall time is at least their CPU
    seconds over two, which ``cpu_s`` splits by node (start-up included; ``client`` is
    this process, the orchestrator's).
    """
    import psutil

    from aco_crawl.orchestrate import CrossingRun
    me = psutil.Process()

    def own_cpu_s() -> float:            # this process alone: the nodes are its children
        times = me.cpu_times()
        return times.user + times.system
    client0 = own_cpu_s()
    with tempfile.TemporaryDirectory(prefix='bench_stack_') as folder:
        with CrossingRun(run_dir=Path(folder) / 'run') as run:
            run.start(board)
            outcome = run.wait_for_outcome(900.0)
            cpu = {}
            for name, node in run.nodes.nodes.items():
                try:
                    cpu[name] = round(_cpu_s(psutil.Process(node.proc.pid)), 2)
                except psutil.Error:
                    pass
            cpu['client'] = round(own_cpu_s() - client0, 2)
            run.shutdown()
            summary = run.summary()
    return {'outcome': outcome.value, 'sim_s': summary.sim_s, 'wall_s': summary.wall_s,
            'startup_s': summary.startup_s, 'rtf': round(summary.sim_s / summary.wall_s, 2),
            'cpu_s': dict(sorted(cpu.items(), key=lambda item: -item[1]))}


def budget_text(dds: dict) -> str:
    """One state's wall time, and the simulator thread's CPU time by part with each part's share of it."""
    budget = dict(dds['state_budget_ms'])
    wall_ms = 1000.0 * dds['wall_s'] / (dds['sim_s'] * STATE_RATE_HZ)
    cpu = budget.pop('cpu')
    parts = ', '.join(f'{part.replace("_", " ")} {ms:.2f} ({ms / cpu:.0%})' for part, ms in budget.items())
    return f'{wall_ms:.2f} ms wall; the simulator\'s thread {cpu:.2f} ms CPU: {parts}'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='simulated s of each crawl (default 20)')
    parser.add_argument('--no-crossing', action='store_true', help='skip the board8 crossing')
    parser.add_argument('--json', action='store_true', help='print the figures as one JSON object at the end')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    figures = {}

    def say(name, text):
        print(f'{name:16s} {text}', flush=True)

    figures['physics'] = bare_physics(args.seconds)
    base = figures['physics']['step_simulation_rtf']
    say('physics', f'stepSimulation {base:.2f}x real time, World.step {figures["physics"]["world_step_rtf"]:.2f}x '
        f'({figures["physics"]["world_step_rtf"] / base:.2f} of stepSimulation)')
    figures['physics+gait'] = physics_and_gait(args.seconds)
    say('physics + gait', f'{figures["physics+gait"]["rtf"]:.2f}x real time '
        f'({figures["physics+gait"]["rtf"] / base:.2f} of the bare physics)')
    for key, pipeline, name in (('dds', True, 'stack over DDS'), ('dds_plain', False, '  plain lockstep')):
        figures[key] = dds = stack_over_dds(args.seconds, pipeline)
        say(name, f'{dds["rtf"]:.2f}x real time ({dds["rtf"] / base:.2f} of the bare physics; '
            f'{dds["rtf"] / dds["physics_rtf"]:.2f} of its own run\'s stepSimulation, {dds["physics_rtf"]:.2f}x)')
        if pipeline and dds['state_budget_ms']:
            say('  per state', budget_text(dds))
    if not args.no_crossing:
        figures['crossing'] = crossing()
        c = figures['crossing']
        bare_wall = c['sim_s'] / base
        c['wall_over_bare_physics'] = round(c['wall_s'] / bare_wall, 2)
        say('board8 crossing', f'{c["outcome"]}: {c["sim_s"]:.1f} simulated s in {c["wall_s"]:.1f} wall s '
            f'({c["rtf"]:.2f}x, {c["rtf"] / base:.2f} of the bare physics; wall = {c["wall_over_bare_physics"]:.2f}x '
            f'the bare physics\' {bare_wall:.1f} s; start-up {c["startup_s"]:.1f} s)')
        total = sum(c['cpu_s'].values())
        say('  CPU s', ', '.join(f'{name} {seconds:.1f}' for name, seconds in c['cpu_s'].items())
            + f'; {total:.1f} in all, {total / (2 * c["wall_s"]):.2f} of two cores over the wall time')
    if args.json:
        print(json.dumps(figures))
    return 0


if __name__ == '__main__':
    sys.exit(main())
