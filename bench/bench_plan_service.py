"""Benchmark: the /plan service round trip (client -> aco_planner over DDS -> client).

Starts grid_publisher and aco_planner as real processes on a private domain on
loopback, calls /plan repeatedly and prints the median and 90th percentile of
the round trip beside the planner's own time (from its log), per board.

    .venv/bin/python bench/bench_plan_service.py [--calls 30]
"""
import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', '87')

from nav_msgs.msg import OccupancyGrid  # noqa: E402
from nav_msgs.srv import GetPlan  # noqa: E402

from aco_crawl.paths import board_path  # noqa: E402
from aco_crawl.planning.grid import load_map  # noqa: E402
from aco_crawl.orchestrate import RosClient  # noqa: E402
from aco_crawl.environment import ros_env  # noqa: E402
from aco_crawl.process import NodeProcess  # noqa: E402
from aco_crawl.topics import MAP, PLAN  # noqa: E402


def request(grid):
    req = GetPlan.Request()
    req.start.header.frame_id = req.goal.header.frame_id = 'map'
    (req.start.pose.position.x, req.start.pose.position.y) = grid.cell_center(grid.start)
    (req.goal.pose.position.x, req.goal.pose.position.y) = grid.cell_center(grid.goal)
    req.start.pose.orientation.w = 0.0
    return req


def bench_board(board: str, calls: int, logdir: Path):
    grid = load_map(board_path(board))
    env = ros_env()
    run_dir = logdir / board
    nodes = [NodeProcess('grid_publisher', {'map': board}, env=env, run_dir=run_dir).start(),
             NodeProcess('aco_planner', env=env, run_dir=run_dir).start()]
    log_path = nodes[1].log_path
    client = RosClient('bench_client')
    maps = client.subscribe(OccupancyGrid, MAP)
    try:
        if not client.spin_until(lambda: maps, 30):
            raise SystemExit('bench: no /map within 30 s')
        client.call(GetPlan, PLAN, request(grid))          # warm-up (discovery, first call)
        times, steps = [], []
        for _ in range(calls):
            t0 = time.perf_counter()
            response = client.call(GetPlan, PLAN, request(grid))
            times.append(time.perf_counter() - t0)
            steps.append(len(response.plan.poses) - 1)
    finally:
        client.close()
        for node in reversed(nodes):
            node.stop()
    planner_ms = [float(line.rsplit(', ', 1)[1].split(' ms')[0])
                  for line in log_path.read_text().splitlines() if line.endswith(' ms') and '->' in line]
    return times, steps, planner_ms[1:]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--calls', type=int, default=30)
    parser.add_argument('--boards', nargs='+', default=['board8', 'env1', 'env2', 'env3'])
    args = parser.parse_args()
    print(f'{"board":8} {"calls":>5} {"steps":>5} {"round trip median":>18} {"p90":>8} {"planner median":>15}')
    with tempfile.TemporaryDirectory() as logdir:
        for board in args.boards:
            times, steps, planner_ms = bench_board(board, args.calls, Path(logdir))
            times_ms = sorted(t * 1e3 for t in times)
            p90 = times_ms[int(0.9 * (len(times_ms) - 1))]
            print(f'{board:8} {len(times):5d} {statistics.median(steps):5.0f} {statistics.median(times_ms):15.1f} ms '
                  f'{p90:5.1f} ms {statistics.median(planner_ms):12.1f} ms')
    return 0


if __name__ == '__main__':
    sys.exit(main())
