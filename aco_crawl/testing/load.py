"""Load runs shared by bench/bench_load.py and test/test_load.py: /plan from many clients, toggles, the recorder.

1. ``plan_load``: grid_publisher (board8) and aco_planner as processes; N client
   processes (this module run as ``python -m aco_crawl.testing.load``) each send M
   GetPlan requests at once (call_async, all in flight together, the processes
   starting at the same instant). Every request must be answered with a legal path
   from its start cell to its goal cell (no lost answer, no crash). Returns the
   latency percentiles, the planner's own time per request (from its log) and
   whether the requests were served in parallel: the wall time from the first
   request to the last answer against the sum of the planner's times (aco_planner's
   executor runs one callback at a time: one request at a time).
2. ``toggle_load``: grid_publisher gets /clicked_point toggles at a given rate on
   random cells; it must stay up and its final /map must equal the initial board with
   every cell clicked an odd number of times toggled.
3. ``recorder_load``: the recorder as a process; a publisher sends known counts on
   several topics at once (an Odometry, a 32-joint JointState, a WrenchStamped
   and a UInt32 topic in turn, each message numbered, with the QoS of the real
   streams, ``topics.publisher_qos``: reliable, the newest 100 kept) at a given rate
   per topic; the bag must hold every message published, each number once.
4. ``crossing_counts``: a whole crossing of corner4x3 with every node; the bag's
   simulator streams (/clock, /odom, /joint_states, /load/*) must hold every state
   from t = 0 to the end (stamps 1/40 s apart, none missing) and /joint_commands
   one answer to each state.

Every run takes ``domain`` (None: ROS_DOMAIN_ID's) and keeps discovery on loopback.
"""
import argparse
import json
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import GetPlan

from aco_crawl.environment import ros_env
from aco_crawl.msgs.conversions import msg_to_grid
from aco_crawl.orchestrate import RosClient
from aco_crawl.paths import board_path
from aco_crawl.planning.grid import MoveRules, load_map
from aco_crawl.process import NodeProcess, new_run_dir
from aco_crawl.topics import CLICKED_POINT, MAP, PLAN, QOS, SERVICE_QOS, STREAM_HISTORY, STREAM_QOS, with_depth

BOARD_NAME = 'board8'
BOARD = load_map(board_path(BOARD_NAME))
#: The client side of a burst: every request and answer queued, as the planner queues them.
DEEP = SERVICE_QOS


def percentile(values: List[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float('nan')


def plan_request(start, goal) -> GetPlan.Request:
    req = GetPlan.Request()
    req.start.header.frame_id = req.goal.header.frame_id = 'map'
    req.start.pose.position.x, req.start.pose.position.y = BOARD.cell_center(start)
    req.goal.pose.position.x, req.goal.pose.position.y = BOARD.cell_center(goal)
    return req                          # an all-zero quaternion: any start heading


def request_pairs(seed: int, count: int):
    """(start, goal) free cells of the board, different, drawn with ``seed``."""
    free = [(x, y) for x in range(BOARD.width) for y in range(BOARD.height) if BOARD.is_free((x, y))]
    rng = random.Random(seed)
    return [tuple(rng.sample(free, 2)) for _ in range(count)]


def path_problem(response, start, goal) -> Optional[str]:
    """Why an answer is not a legal path from ``start`` to ``goal`` (None when it is)."""
    cells = [BOARD.cell_at(p.pose.position.x, p.pose.position.y) for p in response.plan.poses]
    if not cells:
        return 'empty path'
    if cells[0] != start or cells[-1] != goal:
        return f'path {cells[0]} -> {cells[-1]}, asked {start} -> {goal}'
    return MoveRules().path_problem(BOARD, cells)


# --- a client process ---------------------------------------------------------------------
def plan_client(index: int, requests: int, start_at: float, timeout: float) -> dict:
    """Send ``requests`` GetPlan requests at once at wall time ``start_at``; wait for every answer."""
    pairs = request_pairs(index, requests)
    with RosClient(f'load_client_{index}') as ros:
        client = ros.node.create_client(GetPlan, PLAN, qos_profile=DEEP)
        if not ros.spin_until(client.service_is_ready, 30.0):
            return {'index': index, 'error': 'service /plan not available within 30 s'}
        while time.time() < start_at:
            ros.spin_once(min(0.05, max(start_at - time.time(), 0.0)))
        sent, futures = [], []
        for start, goal in pairs:
            sent.append(time.time())
            futures.append(client.call_async(plan_request(start, goal)))
        answered: Dict[int, float] = {}

        def collect():
            for i, future in enumerate(futures):
                if i not in answered and future.done():
                    answered[i] = time.time()
            return len(answered) == len(futures)
        ros.spin_until(collect, timeout)
        results = []
        for i, ((start, goal), future) in enumerate(zip(pairs, futures)):
            if i not in answered:
                results.append({'lost': True})
                continue
            problem = path_problem(future.result(), start, goal)
            results.append({'lost': False, 'sent': sent[i], 'answered': answered[i], 'problem': problem})
        return {'index': index, 'results': results}


# --- 1. concurrent /plan ----------------------------------------------------------------------
def planner_times_ms(log_text: str) -> List[float]:
    """Return the planner's own time (ms) of every request it answered with a path, from its log."""
    times = []
    for line in log_text.splitlines():
        if '[aco_planner]' in line and line.rstrip().endswith(' ms') and '->' in line:
            times.append(float(line.rsplit(',', 1)[1].split()[0]))
    return times


def plan_load(clients: int = 4, requests: int = 25, run_dir: Optional[Path] = None, timeout: float = 120.0,
              domain: Optional[int] = None) -> dict:
    """Run ``clients`` processes x ``requests`` concurrent /plan requests against one planner; return the figures."""
    run_dir = Path(run_dir or new_run_dir('aco_crawl_load_'))
    env = ros_env(domain)
    grid = NodeProcess('grid_publisher', {'map': BOARD_NAME}, env=env, run_dir=run_dir).start()
    planner = NodeProcess('aco_planner', env=env, run_dir=run_dir).start()
    procs = []
    try:
        with RosClient('load_warm_up', int(env['ROS_DOMAIN_ID'])) as ros:        # the planner has its /map
            req = plan_request(BOARD.start, BOARD.goal)
            deadline = time.monotonic() + 60.0
            while not ros.call(GetPlan, PLAN, req, timeout=60.0).plan.poses:
                if time.monotonic() > deadline:
                    raise RuntimeError('the planner got no /map within 60 s')
                time.sleep(0.2)
        log_before = len(planner_times_ms(planner.log_text()))
        start_at = time.time() + 2.5 + 0.5 * clients        # every client discovered the service by then
        for index in range(clients):
            procs.append(subprocess.Popen(
                [sys.executable, '-m', __name__, str(index), '--requests', str(requests),
                 '--start-at', repr(start_at), '--timeout', repr(timeout)],
                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        outputs = []
        for proc in procs:
            out, err = proc.communicate(timeout=timeout + 60.0)
            lines = [line for line in out.splitlines() if line.startswith('{')]
            outputs.append(json.loads(lines[-1]) if lines else {'error': err.strip()[-500:] or 'no output'})
        alive = planner.alive and grid.alive
        time.sleep(0.3)
        service_ms = planner_times_ms(planner.log_text())[log_before:]
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
        codes = {node.name: node.stop() for node in (planner, grid)}
    results = [r for out in outputs for r in out.get('results', [])]
    answered = [r for r in results if not r['lost']]
    latencies = [r['answered'] - r['sent'] for r in answered]
    span = (max(r['answered'] for r in answered) - min(r['sent'] for r in answered)) if answered else 0.0
    busy = sum(service_ms) / 1e3
    return {
        'requests': clients * requests, 'clients': clients, 'answered': len(answered),
        'lost': clients * requests - len(answered),
        'bad_paths': sum(1 for r in answered if r['problem']),
        'client_errors': [out['error'] for out in outputs if 'error' in out],
        'planner_alive': alive, 'exit_codes': codes,
        'latency_ms': {q: percentile(latencies, q) * 1e3 for q in (50, 90, 99, 100)},
        'service_ms': {'median': percentile(service_ms, 50), 'sum': sum(service_ms)},
        'span_s': span, 'busy_s': busy,
        # one request at a time: the span is at least the sum of the service times
        'parallel': busy > span * 1.05 if span else False,
    }


# --- 2. /clicked_point storm --------------------------------------------------------------------
def toggle_load(rate: float = 1000.0, seconds: float = 3.0, run_dir: Optional[Path] = None,
                domain: Optional[int] = None, seed: int = 0) -> dict:
    """Toggle random cells of board8 at ``rate`` per second for ``seconds``; return the figures and the check."""
    run_dir = Path(run_dir or new_run_dir('aco_crawl_load_'))
    env = ros_env(domain)
    node = NodeProcess('grid_publisher', {'map': BOARD_NAME}, env=env, run_dir=run_dir).start()
    rng = random.Random(seed)
    counts = np.zeros((BOARD.height, BOARD.width), dtype=int)
    try:
        with RosClient('toggle_client', int(env['ROS_DOMAIN_ID'])) as ros:
            maps = ros.subscribe(OccupancyGrid, MAP)
            publisher = ros.publisher(PointStamped, CLICKED_POINT, QOS[CLICKED_POINT])
            if not ros.spin_until(lambda: maps, 30.0) or not ros.wait_for_subscribers(publisher, 30.0):
                raise RuntimeError('grid_publisher did not come up')
            initial = msg_to_grid(maps[0])
            total = int(rate * seconds)
            t0 = time.perf_counter()
            for i in range(total):
                x, y = rng.randrange(BOARD.width), rng.randrange(BOARD.height)
                counts[y, x] += 1
                msg = PointStamped()
                msg.header.frame_id = 'map'
                msg.point.x, msg.point.y = BOARD.cell_center((x, y))
                publisher.publish(msg)
                lag = t0 + (i + 1) / rate - time.perf_counter()
                if lag > 0:
                    time.sleep(lag)
                if i % 200 == 0:
                    ros.spin_once(0.0)
            sent_s = time.perf_counter() - t0
            expected = initial.occupied ^ (counts % 2 == 1)

            def settled():
                return maps and np.array_equal(msg_to_grid(maps[-1]).occupied, expected)
            consistent = ros.spin_until(settled, 30.0)
            final = msg_to_grid(maps[-1])
            alive = node.alive
    finally:
        code = node.stop()
    processed = node.log_text().count('[grid_publisher]: cell [')
    return {'toggles': total, 'sent_s': sent_s, 'rate': total / sent_s, 'processed': processed,
            'consistent': bool(consistent), 'wrong_cells': int((final.occupied != expected).sum()),
            'odd_cells': int((counts % 2 == 1).sum()), 'alive': alive, 'exit_code': code}


# --- 3. the recorder under load ------------------------------------------------------------------
def numbered_message(kind: str, number: int):
    """Return a message of ``kind`` carrying ``number`` (in its stamp, or as its data)."""
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import UInt32
    if kind == 'uint32':
        return UInt32(data=number)
    msg = {'odom': Odometry, 'joints': JointState, 'wrench': WrenchStamped}[kind]()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(number, 1000)
    if kind == 'joints':
        msg.name = [f'joint_{i}' for i in range(32)]
        msg.position = msg.velocity = msg.effort = [0.1 * i for i in range(32)]
    return msg


def message_number(kind: str, message) -> int:
    """Return the number numbered_message put in (rosbags' deserialized message)."""
    if kind == 'uint32':
        return int(message.data)
    return message.header.stamp.sec * 1000 + message.header.stamp.nanosec


RECORDER_KINDS = ('odom', 'joints', 'wrench', 'uint32')


def recorder_load(rate: float = 1000.0, seconds: float = 3.0, topics: int = 8, run_dir: Optional[Path] = None,
                  domain: Optional[int] = None, depth: int = STREAM_HISTORY) -> dict:
    """Publish ``rate`` messages/s on each of ``topics`` topics for ``seconds``; count them in the recorder's bag.

    The publishers keep the newest ``depth`` messages (the real streams: STREAM_HISTORY's 100).
    """
    from aco_crawl.bag import bag_info, read_bag
    run_dir = Path(run_dir or new_run_dir('aco_crawl_load_'))
    env = ros_env(domain)
    bag = Path(tempfile.mkdtemp(prefix=f'bag_{int(rate)}_', dir=run_dir)) / 'bag'
    names = [f'/load_test/{RECORDER_KINDS[i % len(RECORDER_KINDS)]}_{i}' for i in range(topics)]
    node = NodeProcess('recorder', {'output': str(bag), 'topics': names}, env=env, run_dir=bag.parent)
    qos = with_depth(STREAM_QOS, depth)
    node.start()
    count = int(rate * seconds)
    try:
        with RosClient('recorder_load', int(env['ROS_DOMAIN_ID'])) as ros:
            pubs = [ros.publisher(type(numbered_message(name.rsplit('/', 1)[1].split('_')[0], 0)), name, qos)
                    for name in names]
            if not ros.spin_until(lambda: all(p.get_subscription_count() for p in pubs) or not node.alive, 30.0) \
                    or not node.alive:
                raise RuntimeError(f'the recorder did not subscribe within 30 s: {node.error_line()}')
            kinds = [name.rsplit('/', 1)[1].split('_')[0] for name in names]
            batches = [[numbered_message(kind, i) for i in range(count)] for kind in kinds]
            t0 = time.perf_counter()
            for i in range(count):
                for pub, batch in zip(pubs, batches):
                    pub.publish(batch[i])
                lag = t0 + (i + 1) / rate - time.perf_counter()
                if lag > 0:
                    time.sleep(lag)
            sent_s = time.perf_counter() - t0
            ros.spin_until(lambda: False, 1.0)            # let the last messages arrive
    finally:
        code = node.stop()
    counts = bag_info(bag)['topics']
    missing, duplicated = {}, {}
    for name, kind in zip(names, kinds):
        numbers = [message_number(kind, m.message) for m in read_bag(bag, [name])]
        missing[name] = count - len(set(numbers))
        duplicated[name] = len(numbers) - len(set(numbers))
    recorded = sum(counts[name]['count'] for name in names if name in counts)
    return {'topics': topics, 'rate_per_topic': rate, 'published': count * topics, 'sent_s': sent_s,
            'achieved_rate': count * topics / sent_s, 'recorded': recorded, 'missing': sum(missing.values()),
            'duplicated': sum(duplicated.values()), 'missing_by_topic': missing, 'exit_code': code}


#: The simulator's streams, one message per state (40 Hz of simulated time): the bag must hold each state.
STATE_TOPICS = ('/clock', '/odom', '/joint_states', '/load/l_hand', '/load/r_hand', '/load/l_knee', '/load/r_knee')


def _stamp_s(topic: str, message) -> float:
    stamp = message.clock if topic == '/clock' else message.header.stamp
    return stamp.sec + stamp.nanosec * 1e-9


def crossing_counts(board: str = 'corner4x3', run_dir: Optional[Path] = None, domain: Optional[int] = None,
                    timeout: float = 120.0) -> dict:
    """Cross ``board`` with every node; count each simulator stream's states in the bag against what was sent."""
    from aco_crawl.bag import bag_info, read_bag
    from aco_crawl.orchestrate import CrossingRun
    run_dir = Path(run_dir or new_run_dir('aco_crawl_load_')) / 'crossing'
    t0 = time.monotonic()
    with CrossingRun(domain_id=domain, run_dir=run_dir) as run:
        run.start(board)
        outcome = run.wait_for_outcome(timeout)
        codes = run.shutdown()
    wall_s = time.monotonic() - t0
    info = bag_info(run.bag_path)
    period = 1.0 / 40.0
    streams = {}
    for topic in STATE_TOPICS:
        stamps = sorted({round(_stamp_s(topic, m.message) / period) for m in read_bag(run.bag_path, [topic])})
        # the states sent: every one from t = 0 to the last (numbered by their stamp)
        sent = stamps[-1] + 1 if stamps else 0
        streams[topic] = {'sent': sent, 'recorded': info['topics'][topic]['count'], 'distinct': len(stamps),
                          'missing': sent - len(stamps)}
    states = {round(_stamp_s('/odom', m.message) / period) for m in read_bag(run.bag_path, ['/odom'])}
    answered = {round(_stamp_s('/joint_commands', m.message) / period)
                for m in read_bag(run.bag_path, ['/joint_commands'])}
    return {'board': board, 'outcome': outcome.value, 'wall_s': wall_s, 'sim_s': run.sim_s,
            'messages': info['message_count'], 'rate': info['message_count'] / max(run.sim_s, 1e-9),
            'streams': streams, 'commands_missing': len(states - answered), 'exit_codes': codes,
            'topics': {name: t['count'] for name, t in info['topics'].items()}}


def main(argv=None) -> int:
    """One client process of ``plan_load``: its requests, then its results as one JSON line."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument('index', type=int)
    parser.add_argument('--requests', type=int, required=True)
    parser.add_argument('--start-at', type=float, required=True)
    parser.add_argument('--timeout', type=float, required=True)
    args = parser.parse_args(argv)
    print(json.dumps(plan_client(args.index, args.requests, args.start_at, args.timeout)), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
