"""Jobs on a Dask distributed cluster: `--scheduler tcp://host:8786`, or `local` for a LocalCluster.

Dask schedules, moves the jobs and notices dead workers; this module submits one task per item,
no more at a time than the cluster has threads, and hands each status back as it completes, with
its attempts (1 + the workers that died running it). Where the videos go:

- When every worker sees OUTDIR (shared storage: NFS, a cluster file system, or one machine),
  workers write the videos there themselves, through a partial name renamed into place. This
  is found out by writing a token file into OUTDIR and asking every worker to read it back.
- Otherwise the stream (and its audio) travels with the task, the worker renders into its own
  temporary folder, and the video comes back to the client, which writes it into OUTDIR.
  Faces (`--face`, manifest `face`/`fdp`) are read by the workers and must be at the same
  path on each of them.

A worker that dies loses only its task, which Dask gives to another worker. A LocalCluster
retries it once (`distributed.scheduler.allowed-failures` = 1); an existing cluster retries it
as its scheduler is configured (Dask's default: 3 times). Workers render one task at a time:
start them with `--nthreads 1` and as many `--nworkers` as the split wants, with
LP_NUM_THREADS in their environment or `--threads` given to the batch.
"""
from __future__ import annotations

import secrets
import signal
import tempfile
import threading
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from ..errors import FapplayerError
from .worker import Job, render_job

#: A LocalCluster's task is retried once when its worker dies.
LOCAL_ALLOWED_FAILURES = 1
INSTALL_HINT = "pip install 'fapplayer[cluster]'"


def import_distributed():
    """The `distributed` module, or the error that says which extra installs it."""
    try:
        import distributed
    except ImportError:
        raise FapplayerError(f"--scheduler needs Dask distributed, which is not installed (install it with: "
                             f"{INSTALL_HINT})") from None
    return distributed


def _sees_token(path: str, token: str) -> bool:
    try:
        return Path(path).read_text() == token
    except OSError:
        return False


class DaskRunner:
    """Submit jobs to a scheduler address, or to a LocalCluster of `processes` x `threads`."""

    def __init__(self, scheduler: str, processes: int, threads: int | None, outdir: Path,
                 shared: bool | None = None):
        self.scheduler = scheduler
        self.processes = processes
        self.threads = threads
        self.outdir = outdir
        self.shared = shared
        self.description: dict = {}  # filled in when the cluster is reached; batch.json shows it

    def _client(self):
        import dask

        distributed = import_distributed()
        if self.scheduler == "local":
            env = {"LP_NUM_THREADS": str(self.threads)} if self.threads else {}
            # A Ctrl-C at the terminal reaches the whole process group: the workers, started
            # while SIGINT is ignored, keep ignoring it (Python does not install its handler
            # then) and are stopped by the client instead of each printing a traceback.
            in_main = threading.current_thread() is threading.main_thread()
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if in_main else None
            # Dask's workers keep their scratch files in a folder of ours, removed with the cluster
            # (left to themselves, they leave dask-scratch-space in the temporary folder).
            self._scratch = tempfile.TemporaryDirectory(prefix="fapplayer-dask-")
            try:
                with dask.config.set({"distributed.scheduler.allowed-failures": LOCAL_ALLOWED_FAILURES,
                                      "temporary-directory": self._scratch.name}):
                    cluster = distributed.LocalCluster(n_workers=self.processes, threads_per_worker=1,
                                                       processes=True, dashboard_address=None, env=env,
                                                       silence_logs=40, local_directory=self._scratch.name)
            except BaseException:
                self._scratch.cleanup()
                raise
            finally:
                if in_main:
                    signal.signal(signal.SIGINT, previous)
            return distributed.Client(cluster), cluster
        try:
            return distributed.Client(self.scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise FapplayerError(f"cannot reach the Dask scheduler ({exc})".splitlines()[0], self.scheduler) from None

    def _workers_see_outdir(self, client) -> bool:
        token = secrets.token_hex(16)
        marker = self.outdir / f".batch-shared-{token}"
        marker.write_text(token)
        try:
            seen = client.run(_sees_token, str(marker), token)
        finally:
            marker.unlink(missing_ok=True)
        return bool(seen) and all(seen.values())

    def run(self, jobs: list[Job], done: Callable[[Job, dict], None]) -> None:
        """Render the jobs on the cluster, calling `done(job, status)` as each completes."""
        distributed = import_distributed()
        client, cluster = self._client()
        futures = []
        try:
            shared = self._workers_see_outdir(client) if self.shared is None else self.shared
            self.description.update(workers=len(client.scheduler_info(n_workers=-1).get("workers", {})),
                                    outputs="written by the workers into OUTDIR" if shared else "sent back to the client")
            by_future = {}
            waiting = list(jobs)
            completed = distributed.as_completed()

            def submit_more() -> None:
                # No more items in flight than the cluster has threads (read again each time: an
                # adaptive cluster grows). Given all at once, Dask queues small batches on the
                # workers (its own queue holds back only large groups of tasks): an item then
                # waits behind a long one while another worker idles, and a worker that dies
                # counts every item it held as attempted.
                slots = max(1, sum(client.nthreads().values()))
                while waiting and len(futures) < slots:
                    job = waiting.pop(0)
                    task = replace(job, threads=job.threads or self.threads)
                    if not shared:
                        task.stream_data = _read(job.stream)
                        task.audio_data = None if job.audio is None else _read(job.audio)
                    future = client.submit(render_job, task, key=f"fapplayer-batch-{job.index}-{secrets.token_hex(4)}",
                                           pure=False)
                    by_future[future] = job
                    futures.append(future)
                    completed.add(future)

            submit_more()
            for future in completed:
                job = by_future.pop(future)
                deaths = _deaths(client, future.key)
                job.attempts = 1 + deaths
                try:
                    status = future.result()
                except distributed.KilledWorker:  # every attempt died
                    job.attempts = max(1, deaths)
                    status = {"status": "failed", "error": f"the worker rendering it died on each of {job.attempts} attempts"}
                except Exception as exc:  # noqa: BLE001 - the cluster failed this one task
                    status = {"status": "failed", "error": f"dask: {type(exc).__name__}: {exc}".splitlines()[0]}
                if status.get("status") == "ok" and "video" in status:
                    _write_back(job.output, status.pop("video"))
                futures.remove(future)
                done(job, status)
                submit_more()
        finally:
            if futures:
                client.cancel(futures)
            client.close()
            if cluster is not None:
                cluster.close()
            if getattr(self, "_scratch", None) is not None:
                self._scratch.cleanup()


def _deaths(client, key: str) -> int:
    """How many workers died running task `key` (the scheduler's `suspicious` count; 0 where it cannot tell).

    Asked while the client still holds the future, so the scheduler still has the task. The
    function is defined here, nested, so that it travels by value: the scheduler of a cluster
    need not have fapplayer installed, only its workers.
    """
    def suspicious(dask_scheduler=None, key: str = "") -> int:
        task = dask_scheduler.tasks.get(key)
        return 0 if task is None else int(task.suspicious)

    try:
        return int(client.run_on_scheduler(suspicious, key=key))
    except Exception:  # noqa: BLE001 - a scheduler that refuses to run functions: attempts stay 1
        return 0


def _read(path: Path) -> bytes | None:
    try:
        return path.read_bytes()
    except OSError:
        return None  # the worker reports it, as for any missing input


def _write_back(path: Path, data: bytes) -> None:
    """A video that came back from a worker, written atomically into OUTDIR."""
    from ..files import write_bytes

    write_bytes(path, data)  # it makes the folders it needs, and removes them if the write fails
