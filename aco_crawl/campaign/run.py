"""One crossing of a campaign as a task: its own ROS domain id on its machine, a child process, its artefacts.

:func:`run_task` is what a Dask worker runs for a :class:`~aco_crawl.campaign.spec.Task`:

1. it tells the scheduler it started (``log_event``: the driver counts attempts, a
   worker's death included);
2. it makes the attempt's run folder: DIR/runs/NAME when the campaign's folder is
   reachable from the worker (a LocalCluster, or ``--shared-out``), an earlier
   attempt's folder moved aside to NAME.attemptK first; else a temporary folder;
3. it runs the crossing in a child process, ``python -m aco_crawl.campaign.run``,
   which takes a ROS domain id (:func:`domain_id`: a lock file per id, unique on the
   machine while the crossing lives), runs the task function (:func:`cross` by
   default: ``orchestrate.CrossingRun``) and writes result.json. The child follows
   the worker's death (PR_SET_PDEATHSIG) and stops its nodes on SIGTERM; the nodes
   follow the child's (ros_common._follow_parent). A stop asked by the driver (a
   Dask Event: Ctrl-C) SIGTERMs the child;
4. it returns the row (the result, the domain id, the host, the folder) with the
   folder as a tar.gz archive when the driver cannot reach it.

A crossing that could not run (the child ended without a result, a node died,
the nodes did not come up) raises :class:`CrossingFailed` carrying its row: the
task's ``retries=`` runs it again, and past them the driver records that row as it is.
"""
import argparse
import contextlib
import fcntl
import io
import json
import os
import signal
import socket
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, Optional

from aco_crawl.environment import LOCALHOST_ENV, with_fastdds_profile

#: ROS domain ids a crossing may take (with discovery on loopback, 0-101 are safe on every machine),
#: those outside default_domain_id's 30-89 (tests, demos) first.
DOMAIN_IDS = tuple(range(90, 102)) + tuple(range(0, 30)) + tuple(range(30, 90))
#: The folder of the domain ids' lock files (one per machine: the temporary folder).
LOCK_DIR_NAME = 'aco_crawl_domains'
#: The topic of the tasks' events (the driver counts each crossing's attempts from them).
EVENT_TOPIC = 'aco-crawl-campaign'
#: Outcomes of a crossing that could not run as a crossing: retried (``retries=``), then recorded.
RETRIED_OUTCOMES = ('NODE_DIED',)
#: Wall s between two looks at the driver's stop Event while a crossing runs.
STOP_POLL_S = 2.0
#: Wall s a stopped crossing has to stop its nodes before it is killed.
STOP_TIMEOUT_S = 30.0
#: The task function of a campaign: cross(task, run_dir, domain_id) -> the row's fields.
DEFAULT_FUNCTION = 'aco_crawl.campaign.run:cross'
#: The row fields a task function returns (others it returns are kept in result.json and the run's dict).
ROW_FIELDS = ('outcome', 'reached_goal', 'collisions', 'replans', 'sim_s', 'wall_s', 'startup_s', 'reason')


class CrossingFailed(Exception):
    """A crossing that could not run as one (no result, a dead node, no start): ``row`` says how it ended."""

    def __init__(self, message: str, row: Dict[str, Any]):
        super().__init__(message)
        self.row = row

    def __reduce__(self):
        return (CrossingFailed, (str(self), self.row))


class CampaignStopped(Exception):
    """The driver asked every crossing to stop (Ctrl-C)."""


# --- ROS domain ids, unique per machine ------------------------------------------------------
def lock_dir() -> Path:
    return Path(tempfile.gettempdir()) / LOCK_DIR_NAME


@contextlib.contextmanager
def domain_id(ids=DOMAIN_IDS, folder: Optional[Path] = None) -> Iterator[int]:
    """Hold a ROS domain id no other crossing of this machine holds (an flock on FOLDER/ID.lock).

    The id used longest ago is taken first (the lock files' times), so the nodes of a
    crossing that has just ended have left its domain before another crossing takes
    it. RuntimeError when every id is held.
    """
    folder = lock_dir() if folder is None else folder
    folder.mkdir(parents=True, exist_ok=True)

    def last_used(i):
        try:
            return (folder / f'{i}.lock').stat().st_mtime
        except FileNotFoundError:
            return -1.0
    for i in sorted(ids, key=lambda i: (last_used(i), ids.index(i))):
        fd = os.open(folder / f'{i}.lock', os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        try:
            os.utime(fd)
            os.ftruncate(fd, 0)
            os.write(fd, f'{os.getpid()}\n'.encode())
            yield i
        finally:
            with contextlib.suppress(OSError):
                os.utime(fd)
            os.close(fd)
        return
    raise RuntimeError(f'every ROS domain id of {ids[0]}-{ids[-1]} is held by a crossing on this machine '
                       f'(lock files in {folder})')


# --- the default task function: one crossing --------------------------------------------------
def cross(task, run_dir: Path, domain: int) -> Dict[str, Any]:
    """Run one crossing with orchestrate.CrossingRun in ``run_dir`` on ``domain``; write summary.json; return it.

    The task's gait goes to cpg_gait, its seed to aco_planner, its cell size and
    scenario to the board; ``repeatable`` makes it CrossingRun(repeatable=True) (the same
    seed, the same run). ``retry`` in the result asks for another attempt: a node died
    or the nodes did not come up.
    """
    from aco_crawl.crossing import Outcome
    from aco_crawl.orchestrate import CrossingRun, RunFailed
    node_params = {'cpg_gait': {'gait': task.gait}} if task.gait else None
    options = {'repeatable': True} if task.repeatable else {}
    started = False
    run = CrossingRun(domain_id=domain, run_dir=run_dir, node_params=node_params, **options)
    with run:
        try:
            run.start(task.board, scenario=task.scenario, seed=task.seed, cell=task.cell)
            started = True
            outcome = run.wait_for_outcome(task.timeout_s)
        except RunFailed as error:
            outcome = run.outcome or Outcome.NODE_DIED
            run.reason = run.reason or str(error)
        run.shutdown()
    summary = run.summary().to_dict()
    (run_dir / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    result = {key: summary.get(key) for key in ROW_FIELDS}
    result['outcome'] = outcome.value
    result['retry'] = outcome.value in RETRIED_OUTCOMES or not started
    return result


# --- the child process ---------------------------------------------------------------------------
def _follow_parent(parent: int) -> None:
    """SIGTERM this process when the worker that started it dies (Linux PR_SET_PDEATHSIG)."""
    if sys.platform.startswith('linux'):
        with contextlib.suppress(OSError, AttributeError):
            import ctypes
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)     # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGTERM)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def load_function(reference: str) -> Callable:
    """Return the function ``module:name`` names (a module importable here, e.g. bench_crossing on sys.path)."""
    import importlib
    module, _, name = reference.partition(':')
    return getattr(importlib.import_module(module), name)


def materialise(task, folder: Path):
    """Return the task with a board or scenario path missing on this machine written from its text into ``folder``."""
    from dataclasses import replace
    changes = {}
    for key in ('board', 'scenario'):
        ref, text = getattr(task, key), getattr(task, f'{key}_text')
        if ref and text is not None and not Path(ref).is_file():
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / Path(ref).name
            path.write_text(text)
            changes[key] = str(path)
    return replace(task, **changes) if changes else task


def child_main(argv=None) -> int:
    """``python -m aco_crawl.campaign.run --task FILE --run-dir DIR --result FILE``: one crossing, its result."""
    from aco_crawl.campaign.spec import Task
    parser = argparse.ArgumentParser(description=child_main.__doc__.splitlines()[0])
    parser.add_argument('--task', required=True)
    parser.add_argument('--run-dir', required=True)
    parser.add_argument('--result', required=True)
    parser.add_argument('--function', default=DEFAULT_FUNCTION)
    parser.add_argument('--parent', type=int, default=None)
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, _interrupt)
    if args.parent is not None:
        _follow_parent(args.parent)
    os.environ.update(LOCALHOST_ENV)
    with_fastdds_profile(os.environ)
    for path in os.environ.get('ACO_CRAWL_TASK_PATH', '').split(os.pathsep):
        if path and path not in sys.path:
            sys.path.insert(0, path)
    run_dir = Path(args.run_dir)
    task = materialise(Task.from_dict(json.loads(Path(args.task).read_text())), run_dir / 'board')
    function = load_function(args.function)
    try:
        with domain_id() as domain:
            print(f'{task.name}: ROS domain {domain}, pid {os.getpid()}', file=sys.stderr, flush=True)
            result = dict(function(task, run_dir, domain))
            result['domain_id'] = domain
    except KeyboardInterrupt:
        print(f'{task.name}: stopped', file=sys.stderr, flush=True)
        return 130
    tmp = Path(args.result + '.tmp')
    tmp.write_text(json.dumps(result, default=str) + '\n')
    tmp.replace(args.result)
    return 0


# --- the task a Dask worker runs ---------------------------------------------------------------
def _log_event(message: Dict[str, Any]) -> None:
    try:
        from distributed import get_worker
        get_worker().log_event(EVENT_TOPIC, message)
    except (ImportError, ValueError):                  # not on a Dask worker: nobody counts
        pass


def _stop_asked(event_name: Optional[str], state: Dict[str, Any]) -> bool:
    """Whether the driver set the campaign's stop Event (looked at every STOP_POLL_S s)."""
    if not event_name or time.monotonic() - state.get('polled', -1e9) < STOP_POLL_S:
        return False
    state['polled'] = time.monotonic()
    try:
        if 'event' not in state:
            from distributed import Event
            state['event'] = Event(event_name)
        return bool(state['event'].is_set())
    except Exception:                 # noqa: B902 - a scheduler that went away: the worker ends with it
        return False


def _wait_for_earlier(folder: Path, timeout: float = STOP_TIMEOUT_S + 10.0) -> None:
    """Wait until the crossing process of an earlier attempt in ``folder`` (child.json) has ended on this machine.

    A worker that died leaves its crossing stopping its nodes (PR_SET_PDEATHSIG): its
    folder moves aside only once that process wrote its last file there.
    """
    import psutil
    try:
        child = json.loads((folder / 'child.json').read_text())
    except (OSError, ValueError):
        return
    if child.get('host') != socket.gethostname():
        return
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if 'aco_crawl.campaign.run' not in ' '.join(psutil.Process(int(child['pid'])).cmdline()):
                return
        except (psutil.Error, KeyError, ValueError):
            return
        time.sleep(0.5)


def _move_aside(folder: Path) -> None:
    """Move an earlier attempt's run folder to NAME.attemptK (the first K free): nothing is overwritten."""
    if not folder.exists():
        return
    _wait_for_earlier(folder)
    k = 1
    while folder.with_name(f'{folder.name}.attempt{k}').exists():
        k += 1
    folder.rename(folder.with_name(f'{folder.name}.attempt{k}'))


def _archive(folder: Path) -> bytes:
    """Return the folder as tar.gz bytes (its content under NAME/)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode='w:gz') as tar:
        tar.add(folder, arcname=folder.name)
    return buffer.getvalue()


def _last_line(path: Path) -> str:
    try:
        lines = [line for line in path.read_text(errors='replace').splitlines() if line.strip()]
    except OSError:
        return ''
    return lines[-1].strip()[:300] if lines else ''


def run_task(task_dict: Dict[str, Any], runs_dir: Optional[str] = None, function: str = DEFAULT_FUNCTION,
             stop_event: Optional[str] = None, task_path: str = '') -> Dict[str, Any]:
    """Run one crossing (a Task's dict) in a child process; return its row (CrossingFailed when it could not run).

    ``runs_dir`` is the campaign's DIR/runs when this machine reaches it (the run
    folder is DIR/runs/NAME), None to work in a temporary folder returned as
    ``row['archive']`` (tar.gz bytes). ``function`` is the task function
    (``module:name``, importable in the child, ``task_path`` added to its sys.path);
    ``stop_event`` the name of the driver's stop Event.
    """
    from aco_crawl.campaign.spec import Task
    task = Task.from_dict(task_dict)
    host = socket.gethostname()
    _log_event({'name': task.name, 'event': 'start', 'host': host, 'pid': os.getpid()})
    if runs_dir is not None:
        run_dir = Path(runs_dir) / task.name
        _move_aside(run_dir)
        run_dir.mkdir(parents=True)
    else:
        run_dir = Path(tempfile.mkdtemp(prefix='aco_crawl_campaign_')) / task.name
        run_dir.mkdir()
    (run_dir / 'task.json').write_text(json.dumps(task_dict, indent=2) + '\n')
    result_file = run_dir / 'result.json'
    env = {**os.environ, **LOCALHOST_ENV, 'PYTHONUNBUFFERED': '1', 'ACO_CRAWL_TASK_PATH': task_path}
    cmd = [sys.executable, '-m', 'aco_crawl.campaign.run', '--task', str(run_dir / 'task.json'),
           '--run-dir', str(run_dir), '--result', str(result_file), '--function', function,
           '--parent', str(os.getpid())]
    started = time.monotonic()
    state: Dict[str, Any] = {}
    with open(run_dir / 'crossing.log', 'ab') as log:
        child = subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                 start_new_session=True)
        (run_dir / 'child.json').write_text(json.dumps({'host': host, 'pid': child.pid}) + '\n')
        try:
            while child.poll() is None:
                try:
                    child.wait(timeout=0.5)
                except subprocess.TimeoutExpired:
                    pass
                if child.poll() is None and _stop_asked(stop_event, state):
                    _stop(child)
                    raise CampaignStopped(f'{task.name}: stopped by the campaign')
        finally:
            if child.poll() is None:              # the worker thread is leaving: the crossing goes with it
                _stop(child)
    row: Dict[str, Any] = {'name': task.name, 'host': host, 'worker_pid': os.getpid(),
                           'task_s': round(time.monotonic() - started, 2), 'dir': str(run_dir)}
    if result_file.is_file():
        result = json.loads(result_file.read_text())
        row.update(result)
    else:
        row.update(outcome='ERROR', reached_goal=False, retry=True,
                   reason=f'the crossing process ended with {child.returncode} and no result: '
                          f'{_last_line(run_dir / "crossing.log")}')
    if runs_dir is None:
        row['archive'] = _archive(run_dir)
        import shutil
        shutil.rmtree(run_dir.parent, ignore_errors=True)
    if row.pop('retry', False):
        raise CrossingFailed(f'{task.name}: {row["outcome"]}: {row.get("reason") or ""}', row)
    return row


def _stop(child: subprocess.Popen) -> None:
    """SIGTERM the crossing (it stops its nodes), SIGKILL after STOP_TIMEOUT_S s."""
    with contextlib.suppress(ProcessLookupError):
        child.send_signal(signal.SIGTERM)
    try:
        child.wait(STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


if __name__ == '__main__':
    sys.exit(child_main())
