"""The local pool: worker processes fed one job at a time, so that a death loses only that job.

Each worker is a spawned process (GL state does not survive a fork) in its own process group:
a Ctrl-C at the terminal reaches only the parent, which stops the workers itself, and a
worker's ffmpeg can be killed with it. A worker that dies (killed, out of memory, a crash in
GL) has its job given to a fresh worker once; a second death fails the job. A free worker takes
a job on the face it already holds when there is one, so that faces are loaded once per worker.
When the split fits the cores, each worker runs on cores of its own (cores.worker_cores).
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections import OrderedDict, deque
from collections.abc import Callable
from multiprocessing.connection import wait

from ..cores import run_on_cores, worker_cores
from ..errors import FapplayerError
from ..partials import remove_stale_partials_of
from ..stopping import add_cleanup, die_with_parent, remove_cleanup
from .worker import Job

#: The name of a worker process (multiprocessing gives it to the spawned process as it starts).
WORKER_NAME = "fapplayer-batch-worker"
#: The exit status of a worker whose start ran the user's script into render_many again.
UNGUARDED = 87
UNGUARDED_HINT = ("the batch's worker processes could not start: the script that calls render_many does so when it "
                  "is imported, and each worker imports it again (multiprocessing's spawn); call it under "
                  '`if __name__ == "__main__":`')
#: Times a job is started before a worker death fails it.
ATTEMPTS = 2
#: Seconds a stopped worker gets to clean up (its writer removes its partial file) before it is
#: signalled again, and then before it is killed: together well inside a batch's stop deadline
#: (cli.STOP_DEADLINES), so that the kill and the partials' removal still come before it.
STOP_AGAIN, STOP_GRACE = 1.0, 2.5
#: Seconds a worker told the batch is done gets to end before it is stopped.
END_WAIT = 10.0


def starting_worker() -> bool:
    """Whether this process is a pool worker (a worker never calls render_many: only the main script, imported
    again as the worker starts, can)."""
    return multiprocessing.current_process().name == WORKER_NAME


def _stop_now(signum, frame) -> None:
    """A stop in a worker: its partial files go and the process ends at once (stopping.hard_stop).

    Not unwound: an exception raised at a random point of the worker (inside a queue's lock, a
    C library's callback) could leave it hung, the parent waiting on it. Its ffmpeg dies with it
    (stopping.child_dying_with_parent); nothing else of a worker outlives a job.
    """
    from ..stopping import hard_stop

    hard_stop(signum)


def worker_main(conn, threads: int | None, cores: set[int] | None, parent: int | None = None) -> None:
    """A pool worker's life: jobs in, statuses out, until told to stop (None) or signalled."""
    die_with_parent(os.getppid() if parent is None else parent, signal.SIGKILL)  # whatever kills the parent
    run_on_cores(cores)  # before any thread starts: Mesa's and ffmpeg follow it
    os.setpgrp()
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        signal.signal(sig, _stop_now)
    from .worker import prepare_process, render_job

    prepare_process(threads)
    try:
        while True:
            job = conn.recv()
            if job is None:
                return
            conn.send((job.index, render_job(job)))
    except (EOFError, BrokenPipeError):
        return


class _Worker:
    def __init__(self, context, threads: int | None, cores: set[int] | None):
        self.cores = cores
        self.conn, child = context.Pipe()
        self.process = context.Process(target=worker_main, args=(child, threads, cores, os.getpid()),
                                       name=WORKER_NAME)
        self.process.start()
        child.close()
        self.job: Job | None = None
        self.face_key = None

    @property
    def pid(self) -> int:
        return self.process.pid

    def give(self, job: Job) -> None:
        job.attempts += 1
        self.job = job
        self.face_key = job.face_key
        self.conn.send(job)

    def kill_group(self) -> None:
        """Kill what is left of the worker's process group (its ffmpeg) and wait until it is gone."""
        try:
            os.killpg(self.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            return
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            try:
                os.killpg(self.pid, 0)
            except (ProcessLookupError, PermissionError):
                return
            time.sleep(0.02)

    def remove_partials(self) -> None:
        if self.job is not None:
            remove_stale_partials_of(self.job.output)  # the dead worker's lock is free, its PID gone


class LocalPool:
    """`processes` workers, each with `threads` rasteriser threads (None: Mesa's default)."""

    def __init__(self, processes: int, threads: int | None):
        self.processes = max(1, int(processes))
        self.threads = threads
        self._context = multiprocessing.get_context("spawn")

    def run(self, jobs: list[Job], done: Callable[[Job, dict], None]) -> None:
        """Render the jobs, calling `done(job, status)` as each finishes (in this thread)."""
        queues: OrderedDict = OrderedDict()
        for job in jobs:
            queues.setdefault(job.face_key, deque()).append(job)
        workers: list[_Worker] = []

        def at_hard_stop() -> None:  # the stop deadline passed first: the workers and their partials go still
            for w in workers:
                w.kill_group()
                w.remove_partials()

        add_cleanup(at_hard_stop)
        try:
            n = min(self.processes, len(jobs))
            cores = worker_cores(n, self.threads or 1) or [None] * n
            for k in range(n):
                workers.append(_Worker(self._context, self.threads, cores[k]))
            while queues or any(w.job for w in workers):
                for w in workers:
                    if w.job is None and queues:
                        w.give(self._next(queues, w.face_key))
                busy = [w for w in workers if w.job is not None]
                ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
                for w in busy:
                    if w.conn in ready or w.process.sentinel in ready:
                        replacement = self._collect(w, queues, done)
                        if replacement:
                            w.conn.close()
                            workers[workers.index(w)] = _Worker(self._context, self.threads, w.cores)
            for w in workers:
                w.conn.send(None)
            for w in workers:
                w.process.join(END_WAIT)
        finally:
            self._stop(workers)
            remove_cleanup(at_hard_stop)

    @staticmethod
    def _next(queues: OrderedDict, face_key) -> Job:
        key = face_key if face_key in queues else next(iter(queues))
        job = queues[key].popleft()
        if not queues[key]:
            del queues[key]
        return job

    @staticmethod
    def _collect(w: _Worker, queues: OrderedDict, done) -> bool:
        """Take a worker's status, or handle its death; True when it has to be replaced."""
        job = w.job
        try:
            received = w.conn.recv() if w.conn.poll() else None
        except (EOFError, OSError):  # the worker died: its pipe is closed
            received = None
        if received is not None:
            w.job = None
            done(job, received[1])  # outside the guard: a failure to record it (a full disk) is the batch's
            return False
        w.process.join(1.0)
        if w.process.exitcode is None:
            return False  # not dead: the pipe only woke us up
        w.kill_group()
        w.remove_partials()
        w.job = None
        code = w.process.exitcode
        if code == UNGUARDED:
            raise FapplayerError(UNGUARDED_HINT)
        how = f"signal {-code}" if code < 0 else f"exit code {code}"
        if job.attempts < ATTEMPTS:
            queues.setdefault(job.face_key, deque()).appendleft(job)
            queues.move_to_end(job.face_key, last=False)
        else:
            done(job, {"status": "failed", "error": f"the worker process died ({how}) on each of {job.attempts} attempts"})
        return True

    @staticmethod
    def _stop(workers: list[_Worker]) -> None:
        """Stop every worker still alive; each removes its partial file, or it is removed for it."""
        for wait_for in (STOP_AGAIN, STOP_GRACE):
            for w in workers:
                if w.process.is_alive():
                    try:
                        os.kill(w.pid, signal.SIGTERM)
                    except ProcessLookupError:
                        pass
            deadline = time.monotonic() + wait_for
            for w in workers:
                w.process.join(max(0.0, deadline - time.monotonic()))
        for w in workers:
            w.kill_group()
            w.remove_partials()
            w.conn.close()
