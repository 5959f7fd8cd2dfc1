"""`render_many`: plan a batch (what is already done, what to render), run it, keep batch.json current."""
from __future__ import annotations

import os
import signal
import warnings
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from ..cores import usable_core_count
from ..errors import FapplayerError, read_input, write_failure
from ..partials import make_parents, remove_made, remove_stale_partials_of
from ..output.progress import Progress
from ..stopping import add_cleanup, remove_cleanup, stopped_by, watch
from .items import BatchItem, check_items
from .report import (FAILED, JOURNAL_NAME, OK, PENDING, REPORT_NAME, SKIPPED, BatchReport, BatchWarning, ItemStatus,
                     is_complete, item_settings, read_report)
from .worker import Job

LOCK_NAME = ".batch.lock"
#: Rasteriser threads per process in the default split (see `choose_split`).
DEFAULT_THREADS = 2
#: The most --jobs or --threads accepted.
MAX_SPLIT = 256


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
    for name, value in (("--jobs", jobs), ("--threads", threads)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_SPLIT):
            raise FapplayerError(f"{name} must be a whole number from 1 to {MAX_SPLIT}, found {value!r}")
    cores = max(1, cores or usable_core_count())
    if jobs and threads:
        return int(jobs), int(threads)
    if jobs:
        return int(jobs), max(1, cores // int(jobs))
    threads = min(int(threads or DEFAULT_THREADS), cores)
    return max(1, cores // threads), threads


#: Memory a local worker takes, face (the ICT head), DFFD matrices, GL context and ffmpeg (measured
#: on this machine: about 440 MB at 640x480).
WORKER_BYTES = 450 << 20


def split_warnings(processes: int, threads: int, cores: int | None = None, available: int | None = None) -> list[str]:
    """What is unwise about a split: more workers than memory holds, more threads than cores."""
    cores = cores or usable_core_count()
    available = _available_memory() if available is None else available
    notes = []
    need = processes * WORKER_BYTES
    if available is not None and need > available:
        notes.append(f"{processes} workers need about {need / (1 << 30):.1f} GiB ({WORKER_BYTES >> 20} MB each), more than "
                     f"the {available / (1 << 30):.1f} GiB available: expect swapping or workers killed; fewer --jobs")
    if processes * threads > 2 * cores:
        notes.append(f"{processes} workers x {threads} threads on {cores} cores: they will wait on each other; "
                     "the default split fits the cores")
    return notes


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


@contextmanager
def _outdir_lock(outdir: Path):
    """One batch at a time writes into a folder: resuming and sweeping partial files rely on it.

    The lock is an flock on the folder itself, so nothing is left in it (an empty .batch.lock was
    left in every output folder, and a dangling symbolic link of that name took the lock file
    elsewhere). Where a file system cannot lock a folder, a lock file is used and removed.
    """
    import fcntl

    try:
        fd = os.open(outdir, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError as exc:
        raise FapplayerError(f"cannot open the output folder ({exc.strerror or exc})", outdir) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise FapplayerError("another batch is writing into this folder", outdir) from None
    except OSError:  # no locks on folders here: a lock file of our own
        os.close(fd)
        with _lock_file(outdir / LOCK_NAME):
            yield
        return
    try:
        yield
    finally:
        os.close(fd)


@contextmanager
def _lock_file(path: Path):
    """An flock on a file made for it (never followed if it is a link), removed afterwards."""
    import fcntl

    for _ in range(8):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise FapplayerError(f"cannot lock the output folder ({exc.strerror or exc})", path) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            same = os.fstat(fd).st_ino == os.lstat(path).st_ino  # not a file another run removed meanwhile
        except BlockingIOError:
            os.close(fd)
            raise FapplayerError("another batch is writing into this folder", path.parent) from None
        except OSError as exc:
            os.close(fd)
            if isinstance(exc, FileNotFoundError):
                continue
            raise FapplayerError(f"cannot lock the output folder ({exc.strerror or exc})", path) from None
        if same:
            break
        os.close(fd)
    else:
        raise FapplayerError("cannot lock the output folder (its lock file keeps changing)", path)
    try:
        yield
    finally:
        path.unlink(missing_ok=True)
        os.close(fd)


def _plan(item: BatchItem, status: ItemStatus, previous: dict, force: bool) -> int | None:
    """Read the item's stream: its expected output frames, or None when it fails (status set) or is complete."""
    from ..errors import FapFormatError
    from ..stream import parse_fap
    from ..stream.timing import frame_plan

    try:
        data = read_input(item.stream, FapFormatError, "a .fap stream")  # once: the hash is of the bytes planned
        _, counts = frame_plan(parse_fap(data, source=str(item.stream)), item.fps)
        status.settings = item_settings(item, data)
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
        status.inputs, status.absent = list(record.get("inputs") or []), list(record.get("absent") or [])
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
    from .pool import starting_worker

    if starting_worker():
        # A script without `if __name__ == "__main__":` runs again in each spawned worker, and
        # reaches here: end that worker quietly with a code the pool explains (pool.UNGUARDED).
        from .pool import UNGUARDED

        raise SystemExit(UNGUARDED)
    outdir = Path(outdir)
    items = [_in_outdir(item, outdir) for item in items]
    processes, per_process = choose_split(jobs=jobs, threads=threads)
    report_path = outdir / REPORT_NAME
    check_items(items, outdir, [report_path, report_path.with_name(JOURNAL_NAME)])
    for note in split_warnings(processes, per_process) if scheduler is None else []:
        warnings.warn(note, BatchWarning, stacklevel=2)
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
    made = make_parents(outdir / "x")  # after the runner, which may still be refused (no distributed)
    try:
        with _outdir_lock(outdir), watch():  # SIGTERM and SIGHUP stop a batch as Ctrl-C does
            made = []
            return _run(items, outdir, report_path, runner, description, force, backend, progress)
    finally:
        remove_made(made)  # a batch refused before it began leaves no folder


def _in_outdir(item: BatchItem, outdir: Path) -> BatchItem:
    """The item with its output inside OUTDIR: a relative output is taken there (unless it already names OUTDIR)."""
    out = item.output
    if not out.is_absolute() and not outdir.is_absolute() and out.parts[: len(outdir.parts)] == outdir.parts:
        return item  # "out/a.mp4" for OUTDIR "out": already there
    if not out.is_absolute():
        return replace(item, output=outdir / out)
    return item


def _run(items: list[BatchItem], outdir: Path, report_path: Path, runner, description: dict, force: bool,
         backend: str | None, progress: bool | None) -> list[ItemStatus]:
    previous = read_report(report_path)
    statuses = [ItemStatus(str(item.stream), _relative(item.output, outdir)) for item in items]
    todo: list[Job] = []
    for index, (item, status) in enumerate(zip(items, statuses)):
        expected = _plan(item, status, previous, force)
        if expected is not None:
            todo.append(Job(index, item.stream, item.output, item.audio, item.face, item.fdp, tuple(item.size),
                            item.view, tuple(item.background), item.fps, backend=backend,
                            stream_sha256=status.settings["stream_sha256"]))
            status.frames = expected  # until done: what the progress line counts on
    report = BatchReport(report_path, description, statuses)
    report.start()

    def stopped_at_once() -> None:  # stopping.hard_stop: the report must not keep saying "running"
        report.write_state("interrupted")

    add_cleanup(stopped_at_once)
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
        status.inputs, status.absent = list(result.get("inputs") or []), list(result.get("absent") or [])
        status.seconds, status.worker, status.attempts = result.get("seconds"), result.get("worker"), job.attempts
        remove_stale_partials_of(job.output)  # left by an attempt whose worker died
        report.done(status)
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
        try:
            report.finish(state)
        except OSError as exc:  # a full disk: the state was written in place
            raise write_failure(exc, report_path) from None
        finally:
            remove_cleanup(stopped_at_once)
            bar.close()
    if state == "interrupted":
        raise BatchInterrupted(statuses, stopped_by() or signal.SIGINT) from None
    return statuses


def _relative(path: Path, outdir: Path) -> str:
    try:
        return str(path.relative_to(outdir))
    except ValueError:
        return str(path)
