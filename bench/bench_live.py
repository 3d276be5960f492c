"""What the viewers cost a crossing: scene_publisher, and the live Foxglove server without and with a client.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=48 .venv/bin/python bench/bench_live.py
        [--board corner4x3] [--runs 2] [--json]

Crossings one after the other (never two at once), in turn: without the live
server (``none``), with it and no client (``server``), with one client watching
the topics of docs/foxglove_layout.json (``layout``: the 3D scene, the loads,
steering's state) and with one watching every channel (``all``); the client is
test/foxglove_client/client.mjs --watch on npm's @foxglove/ws-protocol (`make
foxglove-client` installs it). Each prints the wall s from the start of the
nodes to the outcome, the simulated s, and the CPU s of every node process
(read from /proc just before the shutdown), so the viewers' share of the CPU is
a figure of its own: wall time on this shared 2-core machine moves by tens of
per cent between runs.
"""
import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from aco_crawl.analysis.rerun_view import free_port
from aco_crawl.orchestrate import CrossingRun

ROOT = Path(__file__).resolve().parent.parent
CLIENT = ROOT / 'test' / 'foxglove_client' / 'client.mjs'
MODES = ('none', 'server', 'layout', 'all')
TICK = os.sysconf('SC_CLK_TCK')


def cpu_s(pid: int) -> float:
    """User + system CPU s of a process and its waited-for children (/proc/PID/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return sum(int(v) for v in fields[11:15]) / TICK


def listening(port: int) -> bool:
    with socket.socket() as probe:
        return probe.connect_ex(('127.0.0.1', port)) == 0


def layout_topics() -> list:
    """Return the topics the panels of docs/foxglove_layout.json show."""
    layout = json.loads((ROOT / 'docs' / 'foxglove_layout.json').read_text())
    topics = set()

    def walk(item):
        if isinstance(item, dict):
            for key, value in item.items():
                if key == 'topics' and isinstance(value, dict):
                    topics.update(value)
                elif key in ('topic', 'value') and isinstance(value, str) and value.startswith('/'):
                    topics.add(value.split('.')[0])
                else:
                    walk(value)
        elif isinstance(item, list):
            for value in item:
                walk(value)
    walk(layout)
    return sorted(topics)


def crossing(board: str, mode: str, out: Path) -> dict:
    """One crossing in ``mode`` (MODES); its wall s, simulated s and CPU s per node."""
    port = free_port() if mode != 'none' else None
    watcher = None
    with CrossingRun(run_dir=out, live_port=port) as run:
        run.start(board, seed=1)
        if mode in ('layout', 'all'):
            deadline = time.monotonic() + 30
            while not listening(port) and time.monotonic() < deadline:
                time.sleep(0.1)
            topics = [','.join(layout_topics())] if mode == 'layout' else []
            watcher = subprocess.Popen(['node', str(CLIENT), f'ws://127.0.0.1:{port}', '600', '--watch', *topics],
                                       cwd=CLIENT.parent, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                       text=True)
        outcome = run.wait_for_outcome(300)
        cpu = {name: cpu_s(node.proc.pid) for name, node in run.nodes.nodes.items() if node.alive}
        run.shutdown()
    summary = run.summary()
    row = {'mode': mode, 'outcome': outcome.value, 'wall_s': round(summary.wall_s, 2),
           'sim_s': round(summary.sim_s, 2), 'cpu_s': {k: round(v, 2) for k, v in cpu.items()},
           'cpu_total_s': round(sum(cpu.values()), 2)}
    if watcher is not None:
        watcher.terminate()
        out_text = watcher.communicate(timeout=20)[0].strip().splitlines()
        counts = json.loads(out_text[-1])['counts'] if out_text else {}
        row['client_messages'] = sum(counts.values())
        row['client_topics'] = len(counts)
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--board', default='corner4x3')
    parser.add_argument('--runs', type=int, default=2)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for run in range(args.runs):
            for mode in MODES:
                row = crossing(args.board, mode, Path(tmp) / f'{mode}_{run}')
                rows.append(row)
                print(json.dumps(row) if args.json else
                      f"{mode:7s} {row['outcome']:8s} wall {row['wall_s']:6.1f} s  sim {row['sim_s']:5.1f} s  "
                      f"CPU {row['cpu_total_s']:6.1f} s (scene_publisher {row['cpu_s'].get('scene_publisher', 0):.1f}"
                      f", foxglove_server {row['cpu_s'].get('foxglove_server', 0):.1f}, recorder "
                      f"{row['cpu_s'].get('recorder', 0):.1f})"
                      + (f"  client got {row['client_messages']} messages on {row['client_topics']} topics"
                         if 'client_messages' in row else ''), flush=True)
    for mode in MODES:
        mine = [r for r in rows if r['mode'] == mode]
        print(f"{mode:7s} median wall {statistics.median(r['wall_s'] for r in mine):.1f} s, CPU "
              f"{statistics.median(r['cpu_total_s'] for r in mine):.1f} s", file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
