"""`render_many`: plan a batch (what is already done, what to render), run it, keep batch.json current."""
from __future__ import annotations

import os
import signal
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

from ..cores import usable_core_count
from ..errors import FapplayerError
from ..files import remove_stale_partials_of
from ..output.progress import Progress
from ..stopping import stopped_by, watch
from .items import BatchItem, check_items
from .report import FAILED, OK, PENDING, REPORT_NAME, SKIPPED, BatchReport, ItemStatus, is_complete, item_settings, read_report
from .worker import Job

LOCK_NAME = ".batch.lock"
#: Rasteriser threads per process in the default split (see `choose_split`).
DEFAULT_THREADS = 2


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM/SIGHUP) stopped a batch; `statuses` says what was done, `signum` which signal."""

    def __init__(self, statuses: list[ItemStatus], signum: int = signal.SIGINT):
        super().__init__("interrupted")
        self.statuses = statuses
        self.signum = signum


def choose_split(cores: int | None = None, jobs: int | None = None, threads: int | None = None) -> tuple[int, int]:
    """(processes, rasteriser threads each) for `cores` cores (default: those this process may use).

    By default one process for every two cores, each with two rasteriser threads: a worker is
    then the 2-core player that `play` was tuned on (cores.py: helpers on one core, the
    rasteriser on both), and workers scale with the cores as items are independent. On this
    2-core machine, benchmarks/bench_batch.py (12 streams x 40 frames at 640x480, one round,
    machine shared, load 4-6) gave 1 x 2: 9.0 frames/s, 2 x 1: 6.0-7.1, 1 x 1: 6.9, against 2.6
    for a loop of `play` processes and 4.8 for `play` in one process: two single-threaded
    processes pay the start-up twice and gain no overlap that the player does not already have.
    `jobs` or `threads` given alone take the cores that are left.
    """
    cores = max(1, cores or usable_core_count())
    if jobs and threads:
        return int(jobs), int(threads)
    if jobs:
        return int(jobs), max(1, cores // int(jobs))
    threads = min(int(threads or DEFAULT_THREADS), cores)
    return max(1, cores // threads), threads


@contextmanager
def _outdir_lock(outdir: Path):
    """One batch at a time writes into a folder: resuming and sweeping partial files rely on it."""
    import fcntl

    fd = os.open(outdir / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FapplayerError("another batch is writing into this folder", outdir) from None
        yield
    finally:
        os.close(fd)


def _plan(item: BatchItem, status: ItemStatus, previous: dict, force: bool) -> int | None:
    """Read the item's stream: its expected output frames, or None when it fails (status set) or is complete."""
    from ..stream.timing import frame_plan
    from ..stream import read_fap

    try:
        stream = read_fap(item.stream)
        _, counts = frame_plan(stream, item.fps)
        status.settings = item_settings(item, item.stream.read_bytes())
    except FapplayerError as exc:
        status.status, status.error = FAILED, exc.user_message()
        return None
    except OSError as exc:
        status.status, status.error = FAILED, f"{item.stream}: cannot read the file: {exc.strerror or exc}"
        return None
    expected = int(counts.sum())
    record = previous.get(status.output)
    if not force and is_complete(item, expected, record, status.settings):
        status.status, status.frames = SKIPPED, expected
        status.warnings = list(record.get("warnings") or [])
        return None
    return expected


def render_many(
    items: Sequence[BatchItem],
    outdir: str | os.PathLike,
    *,
    jobs: int | None = None,
    threads: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    backend: str | None = None,
    progress: bool | None = None,
    shared: bool | None = None,
) -> list[ItemStatus]:
    """Render every item (skipping complete ones unless `force`); statuses in item order.

    Local process pool by default (`jobs` processes x `threads` rasteriser threads, see
    `choose_split`); `scheduler` "local" or "tcp://host:port" runs on Dask instead (`shared`:
    whether workers see `outdir`; None finds out). A bad item fails alone; OUTDIR/batch.json
    is rewritten after every item. On Ctrl-C/SIGTERM/SIGHUP the workers stop, no partial file
    is left, and BatchInterrupted is raised.
    """
    outdir = Path(outdir)
    items = list(items)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FapplayerError(f"cannot create the output folder ({exc.strerror or exc})", outdir) from None
    report_path = outdir / REPORT_NAME
    check_items(items, outdir, [report_path, outdir / LOCK_NAME])
    processes, per_process = choose_split(jobs=jobs, threads=threads)
    if scheduler is not None:
        from .cluster import DaskRunner, import_distributed

        import_distributed()
        runner = DaskRunner(scheduler, processes, threads if scheduler != "local" else per_process, outdir, shared)
        description = runner.description
        description.update(scheduler=scheduler, processes=processes if scheduler == "local" else None,
                           threads=per_process if scheduler == "local" else threads)
    else:
        from .pool import LocalPool

        runner = LocalPool(processes, per_process)
        description = {"scheduler": "local pool", "processes": processes, "threads": per_process}

    with _outdir_lock(outdir), watch():  # SIGTERM and SIGHUP stop a batch as Ctrl-C does
        previous = read_report(report_path)
        statuses = [ItemStatus(str(item.stream), _relative(item.output, outdir)) for item in items]
        todo: list[Job] = []
        for index, (item, status) in enumerate(zip(items, statuses)):
            expected = _plan(item, status, previous, force)
            if expected is not None:
                todo.append(Job(index, item.stream, item.output, item.audio, item.face, item.fdp, tuple(item.size),
                                item.view, tuple(item.background), item.fps, backend=backend))
                status.frames = expected  # until done: what the progress line counts on
        report = BatchReport(report_path, description)
        report.write(statuses, "running")
        bar = Progress(sum(statuses[j.index].frames for j in todo), label="batch ",
                       enabled=False if progress is False else None)
        done_frames = 0

        def note() -> str:
            finished = sum(1 for j in todo if statuses[j.index].status != PENDING)
            failed = sum(1 for s in statuses if s.status == FAILED)
            skipped = sum(1 for s in statuses if s.status == SKIPPED)
            return (f"{finished}/{len(todo)} streams" + (f", {failed} failed" if failed else "")
                    + (f", {skipped} skipped (complete)" if skipped else ""))

        def finished(job: Job, result: dict) -> None:
            nonlocal done_frames
            status = statuses[job.index]
            done_frames += status.frames or 0
            status.status = OK if result.get("status") == "ok" else FAILED
            status.error = result.get("error")
            status.frames = result.get("frames") if status.status == OK else None
            status.warnings = list(result.get("warnings") or [])
            status.seconds, status.worker, status.attempts = result.get("seconds"), result.get("worker"), job.attempts
            remove_stale_partials_of(job.output)  # left by an attempt whose worker died
            report.write(statuses, "running")
            bar.update(done_frames, note())

        bar.update(0, note())
        state = "stopped"  # by an error of ours: reported as it stands
        try:
            if todo:
                runner.run(todo, finished)
            state = "finished"
        except KeyboardInterrupt:
            state = "interrupted"
        finally:
            for job in todo:
                if statuses[job.index].status == PENDING:
                    statuses[job.index].frames = None
                    remove_stale_partials_of(job.output)
            report.write(statuses, state)
            bar.close()
        if state == "interrupted":
            raise BatchInterrupted(statuses, stopped_by() or signal.SIGINT) from None
    return statuses


def _relative(path: Path, outdir: Path) -> str:
    try:
        return str(path.relative_to(outdir))
    except ValueError:
        return str(path)
