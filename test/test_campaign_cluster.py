"""aco-crawl campaign on real Dask workers, on loopback: a local cluster with a worker killed, and a cluster by hand.

The tests run the command as a process (``python -m aco_crawl.cli campaign``) on
corner4x3 (the short board, about 25 wall s a crossing here), in repeatable mode.
The local campaign crosses with two seeds on two workers and the worker of one
crossing is killed while its robot crawls; a cluster started as a user would
(``dask scheduler`` and ``dask worker`` on 127.0.0.1) then crosses with seed 0
through ``--address`` and must give the local run's row. Both watch their process
trees: every TCP connection and listener stays on 127.0.0.1/::1 (``ss -tnp``,
``ss -tlnp``), and once a campaign has ended none of its crossings' processes is left.
"""
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from aco_crawl.environment import LOCALHOST_ENV
from aco_crawl.testing.repeat import differences, odom_track

# The tiers know the command-line campaign only from a process started here: a whole crossing runs.
pytestmark = [pytest.mark.crossing, pytest.mark.timeout(420)]

ROOT = Path(__file__).resolve().parent.parent
LOOPBACK = re.compile(r'^(127\.\d+\.\d+\.\d+|\[::1\]|\[::ffff:127\.\d+\.\d+\.\d+\]|::1):\d+$')


class Watched:
    """A campaign started as a process, its process tree and its TCP sockets sampled while it runs."""

    def __init__(self, out: Path, *extra: str):
        self.out = out
        env = {**os.environ, **LOCALHOST_ENV}
        self.proc = subprocess.Popen([sys.executable, '-m', 'aco_crawl.cli', 'campaign', 'corner4x3',
                                      '--out', str(out), '--json', *extra], cwd=ROOT, env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.seen = {self.proc.pid}
        self.sockets = []                     # (state, local, peer, pid) of the tree's TCP sockets

    def sample(self) -> None:
        try:
            tree = psutil.Process(self.proc.pid).children(recursive=True)
        except psutil.Error:
            return
        self.seen |= {p.pid for p in tree}
        for flags in ('-tnpH', '-tlnpH'):
            text = subprocess.run(['ss', flags], capture_output=True, text=True).stdout
            for line in text.splitlines():
                fields = line.split()
                pids = {int(p) for p in re.findall(r'pid=(\d+)', line)}
                if pids & self.seen and len(fields) >= 5:
                    self.sockets.append((fields[0], fields[3], fields[4], sorted(pids & self.seen)))

    def wait(self, timeout: float, until=None):
        """Sample every 0.5 s until the campaign ends (or ``until()`` is true); return (status, stdout, stderr)."""
        deadline = time.monotonic() + timeout
        while self.proc.poll() is None and time.monotonic() < deadline:
            self.sample()
            if until is not None and until():
                return None
            time.sleep(0.5)
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        out, err = self.proc.communicate(timeout=60)
        return self.proc.returncode, out, err

    def left_behind(self, grace: float = 15.0):
        """Return the processes of the campaign's tree still alive ``grace`` s after it ended."""
        deadline = time.monotonic() + grace
        alive = []
        while time.monotonic() < deadline:
            alive = [pid for pid in self.seen if psutil.pid_exists(pid) and _not_zombie(pid)]
            if not alive:
                return []
            time.sleep(0.5)
        return [' '.join(psutil.Process(pid).cmdline())[:200] for pid in alive if psutil.pid_exists(pid)]


def _not_zombie(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def _cmdline(pid: int):
    try:
        return psutil.Process(pid).cmdline()
    except psutil.Error:
        return []


def _off_loopback(sockets):
    """Return the sockets with an address other than loopback (a listener's peer is '*:*' or '0.0.0.0:*')."""
    bad = []
    for state, local, peer, pids in sockets:
        if not LOOPBACK.match(local) or (state != 'LISTEN' and not LOOPBACK.match(peer)):
            bad.append((state, local, peer, pids))
    return bad


def _runs(stdout: str):
    return json.loads(stdout.strip().splitlines()[-1])


def _crossing_child(out: Path):
    """Return (the process of a crossing of the campaign in ``out``, its run's name), or (None, None)."""
    for proc in psutil.process_iter(['cmdline']):
        cmdline = ' '.join(proc.info['cmdline'] or [])
        if 'aco_crawl.campaign.run' in cmdline and str(out) in cmdline:
            return proc, re.search(r'/runs/([^/ ]+)/task\.json', cmdline).group(1)
    return None, None


NAMES = ['corner4x3-trot-c1.2-s0', 'corner4x3-trot-c1.2-s1']


@pytest.fixture(scope='module')
def local(tmp_path_factory):
    """Run the local campaign: two seeds on two workers, the worker of one crossing killed mid-crossing."""
    out = tmp_path_factory.mktemp('local') / 'campaign'
    watched = Watched(out, '--seeds', '2', '--workers', '2', '--repeatable')
    logs = [out / 'runs' / name / 'simulator.log' for name in NAMES]
    assert watched.wait(180, until=lambda: all(log.is_file() for log in logs)) is None, 'no two crossings started'
    time.sleep(8.0)                                  # their nodes up, the robots crawling
    child, killed = _crossing_child(out)
    assert child is not None
    child.parent().send_signal(signal.SIGKILL)       # the Dask worker that runs this crossing
    status, stdout, stderr = watched.wait(360)
    return out, watched, killed, status, stdout, stderr


def test_two_crossings_on_two_workers_one_killed_mid_crossing_stay_on_loopback_retry_and_leave_nothing(local):
    out, watched, killed, status, stdout, stderr = local
    names = NAMES
    assert status == 0, stderr[-2000:]
    result = _runs(stdout)
    assert [run['name'] for run in result['runs']] == names
    # the killed worker's crossing ran again (its first attempt's folder kept); the other once
    attempts = {run['name']: run['attempts'] for run in result['runs']}
    assert attempts == {name: 2 if name == killed else 1 for name in names}
    assert (out / 'runs' / f'{killed}.attempt1').is_dir()
    assert all(run['outcome'] != 'ERROR' for run in result['runs']), stderr[-2000:]
    assert result['summary']['crossings'] == 2
    assert 'ETA' in stderr and '[2/2]' in stderr
    rows = (out / 'results.csv').read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith('name,board,seed')
    for run in result['runs']:
        folder = out / 'runs' / run['name']
        assert Path(run['dir']) == folder
        files = {p.name for p in folder.iterdir()}
        assert {'summary.json', 'task.json', 'steering.log', 'simulator.log', 'bag'} <= files
        summary = json.loads((folder / 'summary.json').read_text())
        assert summary['outcome'] == run['outcome'] and summary['seed'] == run['seed']
    domains = {json.loads((out / 'runs' / n / 'result.json').read_text())['domain_id'] for n in names}
    assert len(domains) == 2                       # two crossings at once: two domains
    report = (out / 'report.md').read_text()
    successes = sum(run['outcome'] == 'REACHED' for run in result['runs'])
    assert f'{successes}/2 = {50.0 * successes:.1f} %' in report
    assert (out / 'plots' / 'success_by_group.png').is_file()
    assert watched.sockets, 'no TCP socket of the campaign seen (scheduler, workers)'
    assert _off_loopback(watched.sockets) == []
    assert watched.left_behind() == []


class HandStartedCluster:
    """``dask scheduler`` and a ``dask worker`` (one process, one thread) on 127.0.0.1, as docs/campaign.md has it."""

    def __init__(self, folder: Path):
        dask = str(Path(sys.executable).with_name('dask'))
        env = {**os.environ, **LOCALHOST_ENV}
        file = folder / 'scheduler.json'
        loopback = ['--host', '127.0.0.1', '--dashboard-address', '127.0.0.1:0']
        self.logs = [open(folder / 'scheduler.log', 'w'), open(folder / 'worker.log', 'w')]
        self.scheduler = subprocess.Popen([dask, 'scheduler', '--port', '0', '--scheduler-file', str(file), *loopback],
                                          env=env, stdout=subprocess.DEVNULL, stderr=self.logs[0])
        deadline = time.monotonic() + 60
        while not file.is_file() and time.monotonic() < deadline and self.scheduler.poll() is None:
            time.sleep(0.2)
        assert file.is_file(), (folder / 'scheduler.log').read_text()[-2000:]
        time.sleep(0.2)                                    # the file written whole
        self.address = json.loads(file.read_text())['address']
        self.worker = subprocess.Popen([dask, 'worker', self.address, '--nworkers', '1', '--nthreads', '1', *loopback],
                                       env=env, stdout=subprocess.DEVNULL, stderr=self.logs[1])
        self.processes = [self.scheduler, self.worker]

    def pids(self):
        """Return the scheduler's and the worker's processes (the nanny and its worker) now."""
        pids = set()
        for proc in self.processes:
            try:
                pids |= {proc.pid} | {p.pid for p in psutil.Process(proc.pid).children(recursive=True)}
            except psutil.Error:
                pass
        return pids

    def stop(self):
        for proc in reversed(self.processes):
            proc.send_signal(signal.SIGINT)
        for proc in reversed(self.processes):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for log in self.logs:
            log.close()


def test_a_hand_started_cluster_gives_the_local_campaigns_row_and_stays_on_loopback(local, tmp_path):
    out, _, _, status, stdout, stderr = local
    assert status == 0, stderr[-2000:]
    expected = next(run for run in _runs(stdout)['runs'] if run['name'] == NAMES[0])
    cluster = HandStartedCluster(tmp_path)
    try:
        assert cluster.address.startswith('tcp://127.0.0.1:'), cluster.address
        watched = Watched(tmp_path / 'campaign', '--address', cluster.address, '--repeatable')
        crossings = set()

        def sample():                                  # the cluster's sockets, and the crossing run on its worker
            pids = cluster.pids()
            watched.seen |= pids
            crossings.update(pid for pid in pids if 'aco_crawl' in ' '.join(_cmdline(pid)))
            return False
        status, stdout, stderr = watched.wait(300, until=sample)
        assert status == 0, stderr[-2000:]
        (run,) = _runs(stdout)['runs']
        for key in ('name', 'outcome', 'reached_goal', 'collisions', 'replans', 'sim_s'):
            assert run[key] == expected[key], (key, run, expected)
        folder = tmp_path / 'campaign' / 'runs' / NAMES[0]        # the worker's artefacts, copied back
        assert {'summary.json', 'steering.log', 'bag'} <= {p.name for p in folder.iterdir()}
        # the same crossing: its summary's figures and its bag's /odom, state for state
        here, there = (out / 'runs' / NAMES[0], folder)
        assert differences(*[(json.loads((d / 'summary.json').read_text()), odom_track(d / 'bag'))
                             for d in (here, there)]) == []
        assert _off_loopback(watched.sockets) == []
        assert crossings, 'no crossing process seen on the worker'    # the worker lives on, its crossing not
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and any(psutil.pid_exists(p) and _not_zombie(p) for p in crossings):
            time.sleep(0.5)
        assert [pid for pid in crossings if psutil.pid_exists(pid) and _not_zombie(pid)] == []
    finally:
        cluster.stop()
