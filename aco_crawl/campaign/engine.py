"""A campaign's crossings on Dask distributed: a LocalCluster on loopback, or a running cluster; retries, progress.

:class:`Campaign` submits one task per crossing (:func:`campaign.run.run_task`) to

- a ``LocalCluster(n_workers=N, threads_per_worker=1, processes=True,
  host='127.0.0.1', dashboard_address=None)`` by default: the scheduler and every
  worker on loopback, no dashboard, one crossing per worker process at a time;
- or the scheduler at ``address`` (``dask scheduler`` on one machine, ``dask worker
  tcp://HOST:PORT`` on each machine that crosses): a cluster that listens beyond
  loopback is the user's explicit choice.

Faults: the tasks of a worker that dies (killed, out of memory) are rescheduled by
the scheduler, up to its ``distributed.scheduler.allowed-failures`` (3 by default),
then their futures raise KilledWorker and the crossing is recorded WORKER_DIED;
a crossing that could not run (CrossingFailed: no result, a dead node) is run again
up to ``retries`` times (``client.submit(..., retries=)``) and then recorded with its
last failure; any other exception is recorded ERROR. Never lost, never a success.
Each crossing's attempts are counted from the events its tasks log when they start.

Ctrl-C (KeyboardInterrupt): the campaign's stop Event is set, so every running task
SIGTERMs its crossing (which stops its nodes), the futures are cancelled, and the
driver waits until no crossing process is left on any worker before it closes the
cluster; the rows written so far stay in results.csv for ``--resume``.
"""
import io
import logging
import math
import sys
import tarfile
import threading
import time
import uuid
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, TextIO

from aco_crawl.campaign.results import ERROR, WORKER_DIED, ResultsFile, is_success, row_of
from aco_crawl.campaign.run import DEFAULT_FUNCTION, EVENT_TOPIC, STOP_POLL_S, STOP_TIMEOUT_S, CrossingFailed

#: Wall s for the driver to connect to a running scheduler.
CONNECT_TIMEOUT_S = 10.0
#: Ahead of a LocalCluster's first task: its workers' start (measured about 3 s here).
LOCAL_START_TIMEOUT_S = 60.0


class ClusterError(Exception):
    """The cluster could not be started or reached; the message is one line."""


def _crossings_running() -> int:
    """Return the crossing processes this worker has started that still run (looked at through client.run)."""
    import psutil
    count = 0
    for child in psutil.Process().children(recursive=False):
        try:
            if 'aco_crawl.campaign.run' in ' '.join(child.cmdline()):
                count += 1
        except psutil.Error:
            pass
    return count


def _extract(archive: bytes, runs_dir: Path, name: str) -> Path:
    """Unpack a run folder sent back by a worker into runs_dir/NAME (an earlier one moved aside); return it."""
    from aco_crawl.campaign.run import _move_aside
    folder = runs_dir / name
    _move_aside(folder)
    runs_dir.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(archive), mode='r:gz') as tar:
        members = [m for m in tar.getmembers() if m.name == name or m.name.startswith(name + '/')]
        tar.extractall(runs_dir, members=members, filter='data')
    return folder


def format_duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return '?'
    seconds = int(round(seconds))
    if seconds < 60:
        return f'{seconds} s'
    if seconds < 3600:
        return f'{seconds // 60} min {seconds % 60:02d} s'
    return f'{seconds // 3600} h {seconds % 3600 // 60:02d} min'


class Campaign:
    """Run tasks (spec.Task) on Dask and write each row to results.csv as it finishes.

    ``out`` is the campaign's folder (results.csv, runs/NAME/). ``shared_out``: the
    workers reach ``out`` at the same path (a shared file system) and write there;
    a LocalCluster always does. Otherwise every run folder comes back as an archive.
    ``function`` is the task function (``module:name``, run in each crossing's child
    process; ``task_path`` is added to its sys.path). ``on_row`` gets each row (and the
    task's full result) as it is written; ``progress`` the progress lines (stderr).
    """

    def __init__(self, tasks: Sequence, out: Path, *, workers: int = 2, address: Optional[str] = None,
                 retries: int = 2, shared_out: bool = False, function: str = DEFAULT_FUNCTION, task_path: str = '',
                 on_row: Optional[Callable[[Dict[str, Any], Dict[str, Any]], None]] = None,
                 progress: Optional[TextIO] = sys.stderr, done_rows: Sequence[Mapping[str, Any]] = ()):
        self.tasks = list(tasks)
        self.out = Path(out).resolve()
        self.workers, self.address, self.retries = int(workers), address, int(retries)
        self.shared_out = bool(shared_out) or address is None
        self.function, self.task_path = function, task_path
        self.on_row, self.progress = on_row, progress
        self.results = ResultsFile(self.out / 'results.csv')
        self.runs_dir = self.out / 'runs'
        self.rows: List[Dict[str, Any]] = []
        self.full: Dict[str, Dict[str, Any]] = {}
        self.done_before = list(done_rows)
        self.attempts: Dict[str, int] = {}
        self.hosts: Dict[str, str] = {}
        self.stop_event = f'aco-crawl-campaign-stop-{uuid.uuid4().hex[:12]}'
        self.scheduler_address: Optional[str] = None
        self.interrupted = False
        self._lock = threading.Lock()

    # -- the cluster -------------------------------------------------------------------------
    def _connect(self):
        """Return (client, cluster or None): a LocalCluster on loopback, or a client of ``address``."""
        from distributed import Client, LocalCluster
        if self.address is None:
            try:
                cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                       host='127.0.0.1', dashboard_address=None, silence_logs=logging.CRITICAL)
            except Exception as error:            # noqa: B902 - whatever stops the cluster, said in one line
                raise ClusterError(f'cannot start a local Dask cluster: {error}') from None
            client = Client(cluster)
            client.wait_for_workers(self.workers, timeout=LOCAL_START_TIMEOUT_S)
            return client, cluster
        address = self.address if '://' in self.address else f'tcp://{self.address}'
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except Exception as error:                # noqa: B902 - OSError, TimeoutError, a bad scheme ...
            raise ClusterError(f'cannot reach the Dask scheduler at {address}: {error}'.splitlines()[0]) from None
        return client, None

    def _on_event(self, event) -> None:
        _, message = event
        if isinstance(message, dict) and message.get('event') == 'start':
            with self._lock:
                self.attempts[message['name']] = self.attempts.get(message['name'], 0) + 1
                self.hosts[message['name']] = message.get('host', '')

    # -- running -----------------------------------------------------------------------------------
    def run(self) -> List[Dict[str, Any]]:
        """Cross every task; return the rows of this campaign (results.csv holds those and the earlier ones)."""
        from distributed import Event, as_completed
        from distributed.client import FutureCancelledError
        from distributed.scheduler import KilledWorker
        client, cluster = self._connect()
        self.scheduler_address = client.scheduler.address
        try:
            if self.address is not None:
                self.workers = max(len(client.scheduler_info().get('workers', {})), 1)
            client.subscribe_topic(EVENT_TOPIC, self._on_event)
            Event(self.stop_event, client=client).clear()
            runs_dir = str(self.runs_dir) if self.shared_out else None
            self.runs_dir.mkdir(parents=True, exist_ok=True)
            token = uuid.uuid4().hex[:8]
            futures = {}
            for task in self.tasks:
                future = client.submit(_task, task.to_dict(), runs_dir, self.function, self.stop_event,
                                       self.task_path, key=f'crossing-{task.name}-{token}', retries=self.retries,
                                       pure=False)
                futures[future] = task
            self._t0 = time.monotonic()
            self._say(f'{len(self.tasks)} crossings on {len(client.scheduler_info().get("workers", {}))} workers '
                      f'({self.scheduler_address}); folder {self.out}'
                      + (f'; {len(self.done_before)} done before' if self.done_before else ''))
            try:
                for future in as_completed(futures):
                    task = futures[future]
                    try:
                        result = future.result()
                    except CrossingFailed as error:
                        result = dict(error.row)
                    except KilledWorker as error:
                        result = {'outcome': WORKER_DIED, 'reason': f'its worker died: {error}'.splitlines()[0]}
                    except FutureCancelledError:
                        continue
                    except Exception as error:    # noqa: B902 - any failure of a task is its row's reason
                        result = {'outcome': ERROR, 'reason': f'{error.__class__.__name__}: {error}'.splitlines()[0]}
                    self._record(task, result)
            except KeyboardInterrupt:
                self.interrupted = True
                self._stop(client, list(futures))
                raise
        finally:
            with _quiet():
                client.close()
            if cluster is not None:
                with _quiet():
                    cluster.close()
        return self.rows

    def _record(self, task, result: Dict[str, Any]) -> None:
        archive = result.pop('archive', None)
        if archive is not None:
            result['dir'] = str(_extract(archive, self.runs_dir, task.name))
        elif not result.get('dir'):
            result['dir'] = str(self.runs_dir / task.name)
        with self._lock:
            attempts = max(self.attempts.get(task.name, 0), 1)
            result.setdefault('host', self.hosts.get(task.name))
        row = row_of(task, result, attempts)
        self.results.append(row)
        self.rows.append(row)
        self.full[task.name] = result
        if self.on_row is not None:
            self.on_row(row, result)
        self._progress(row)

    def _progress(self, row: Dict[str, Any]) -> None:
        done, total = len(self.rows), len(self.tasks)
        successes = sum(1 for r in self.rows if is_success(r['outcome']))
        elapsed = time.monotonic() - self._t0
        eta = elapsed / done * (total - done) if done else math.inf
        figures = ', '.join(f for f in (
            f'{row["sim_s"]:.1f} sim s' if row.get('sim_s') is not None else '',
            f'{row["wall_s"]:.1f} wall s' if row.get('wall_s') is not None else '',
            f'attempt {row["attempts"]}' if row['attempts'] > 1 else '') if f)
        self._say(f'[{done}/{total}] {row["name"]} {row["outcome"]}' + (f' ({figures})' if figures else '')
                  + f' | success {successes}/{done} | ETA {format_duration(eta) if done < total else "0 s"}')

    def _say(self, text: str) -> None:
        if self.progress is not None:
            print(f'aco-crawl campaign: {text}', file=self.progress, flush=True)

    def _stop(self, client, futures) -> None:
        """Ctrl-C: every running crossing stops its nodes (the stop Event), then the futures are cancelled."""
        from distributed import Event
        self._say('stopping every crossing (Ctrl-C) ...')
        with _quiet():
            Event(self.stop_event, client=client).set()
            client.cancel(futures)
            deadline = time.monotonic() + STOP_POLL_S + STOP_TIMEOUT_S + 5.0
            while time.monotonic() < deadline:
                running = client.run(_crossings_running)
                if not any(running.values()):
                    break
                time.sleep(0.5)
        self._say(f'stopped: {len(self.rows)} of {len(self.tasks)} crossings recorded in {self.results.path}')


def _task(task_dict, runs_dir, function, stop_event, task_path):
    """Run campaign.run.run_task: the Dask task, a module-level function the worker imports by name."""
    from aco_crawl.campaign.run import run_task
    return run_task(task_dict, runs_dir, function, stop_event, task_path)


class _quiet:
    """Swallow the errors and log noise of closing a cluster whose workers are going away."""

    def __enter__(self):
        self._level = logging.getLogger('distributed').level
        logging.getLogger('distributed').setLevel(logging.CRITICAL)
        return self

    def __exit__(self, kind, value, tb):
        logging.getLogger('distributed').setLevel(self._level)
        return kind is not None and not issubclass(kind, KeyboardInterrupt)
