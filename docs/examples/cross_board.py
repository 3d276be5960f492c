"""Cross a board with the iCub from a script: start the run, watch it, react to TRAPPED, read the summary.

    python docs/examples/cross_board.py board8
    python docs/examples/cross_board.py corner4x3 --scenario corner4x3_goal_walled --fallback-goal 1,0

The second walls the goal in at 2 s: steering finds no path and says TRAPPED,
and this script answers with a new goal. Exit status 0 when a goal was reached.
"""
import argparse
import sys

from aco_crawl.crossing import SUCCESS
from aco_crawl.locomotion.steering import State
from aco_crawl.orchestrate import CrossingRun


def cell(text: str):
    x, y = text.split(',')
    return int(x), int(y)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('board', help='a board file or a name in config/boards')
    parser.add_argument('--goal', type=cell, help='goal cell X,Y (default: the board\'s G)')
    parser.add_argument('--scenario', help='timed obstacle events (a file or a name in config/scenarios)')
    parser.add_argument('--fallback-goal', type=cell, help='the goal to go for when TRAPPED')
    parser.add_argument('--out', help='run folder: bag, node logs (default: a temporary one)')
    parser.add_argument('--timeout', type=float, default=300.0, help='wall seconds for the crossing')
    args = parser.parse_args()

    with CrossingRun(run_dir=args.out) as run:
        run.start(args.board, goal=args.goal, scenario=args.scenario, seed=1)
        print(f'every node up in {run.startup_s:.1f} s, ROS domain {run.domain_id}')
        state = None
        while run.poll() is None:                       # None while the crossing goes on
            p = run.progress()
            if p.state is not state:                    # steering's state changed
                state = p.state
                print(f't={p.sim_s:6.1f} s  cell {p.cell}  {state.value}  replans {p.replans}')
                if state is State.TRAPPED and args.fallback_goal:
                    print(f'trapped: going for {list(args.fallback_goal)} instead')
                    run.set_goal(args.fallback_goal)
                    args.fallback_goal = None           # once
            if p.wall_s > args.timeout:
                print(f'no end within {args.timeout:g} wall s')
                break
        run.shutdown()                                  # the recorder last: the bag is complete
    summary = run.summary()
    print(f'{summary.outcome.value if summary.outcome else "UNFINISHED"}: cell {summary.final_cell} '
          f'(goal {summary.goal_cell}), {summary.trajectory_length_m:.2f} m in {summary.sim_s:.1f} simulated s, '
          f'{summary.replans} replans, {summary.collisions} collisions; bag {summary.bag}')
    return 0 if summary.outcome in SUCCESS else 1


if __name__ == '__main__':
    sys.exit(main())
