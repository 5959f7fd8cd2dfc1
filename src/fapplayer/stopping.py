"""A run stopped by a signal (Ctrl-C's SIGINT, SIGTERM, SIGHUP): the stop is remembered, not only raised.

The command line's signal handler raises `Stopped` wherever the main thread is, so that the run
unwinds as for Ctrl-C: writers abort, partial files go, ffmpeg is ended. But the exception can
land inside a library that catches everything: trimesh wraps each optional import in
`except BaseException` (so that a missing package fails only when used), and a signal that
arrives while pyrender imports trimesh was swallowed there; the run went on and wrote its output
(seen for SIGTERM and SIGINT 1.6-2.1 s into `fapplayer play`). So the stop is also recorded, and
`raise_if_stopped` raises it again at the points that must not be passed after a stop: before
anything is moved into place (files.atomic_path, the frame writers' close) and at each
frame of `play`.

Unwinding is not always quick, nor always possible: the main thread may be inside a C call
that runs for minutes (eSpeak NG's synthesis of a long text calls back into Python only to hand
over samples, and an exception there is lost), in a library that swallowed the stop, or in
threading code that an exception raised at a random point leaves inconsistent. So the command
line also gives a deadline (`watch(deadline=...)`): if the run has not ended that long after the
signal, a watchdog thread ends it (`hard_stop`): the clean-ups registered with `add_cleanup` run
(partials.py removes this process's partial files and the folders made for them), the one
`error:` line is printed, and the process exits 128 + N; its children die with it
(`child_dying_with_parent`, `die_with_parent`). Within `deferred()` a signal is only recorded,
for code that polls `stopped_by()` where an exception cannot be raised (a C library's callback).

Nothing is recorded unless the handlers are installed (`watch`: the command line, and a batch
run from Python), so the rest of the Python API is unaffected.
"""
from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager

#: Signals that stop a run the way Ctrl-C does.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_stopped_by: list[int] = []  # the stop signal received during `watch`, if any
_watching: list[bool] = []  # [True] while a `watch` is installed
_deferring: list[bool] = []  # non-empty within `deferred()`: record, do not raise
_deadline: dict = {}  # the running watch's watchdog: the event that wakes it, when it has a deadline
_cleanups: list = []  # what a hard stop runs before the process exits


class Stopped(KeyboardInterrupt):
    """A stop signal, raised where the main thread was (a KeyboardInterrupt, so it unwinds as Ctrl-C does)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def stopped_by() -> int | None:
    """The stop signal received while the handlers were installed, or None."""
    return _stopped_by[0] if _stopped_by else None


def raise_if_stopped() -> None:
    """Raise `Stopped` again if a stop signal came (and something swallowed the first one)."""
    if _stopped_by:
        raise Stopped(_stopped_by[0])


def _stop(signum, frame) -> None:
    for s in STOP_SIGNALS:  # a second signal must not cut the clean-up short
        signal.signal(s, signal.SIG_IGN)
    _stopped_by.append(signum)
    if _deadline:
        _deadline["fired"].set()  # the watchdog runs already: starting a thread here could deadlock
    if not _deferring:
        raise Stopped(signum)


def _watchdog(fired, done, seconds: float, report) -> None:
    fired.wait()
    if not done.wait(seconds) and _stopped_by:
        hard_stop(_stopped_by[0], report)


def add_cleanup(cleanup: Callable[[], object]) -> None:
    """Have `hard_stop` call `cleanup()` (once registered, for the process's life)."""
    if cleanup not in _cleanups:
        _cleanups.append(cleanup)


def remove_cleanup(cleanup: Callable[[], object]) -> None:
    """Forget a clean-up `add_cleanup` registered."""
    if cleanup in _cleanups:
        _cleanups.remove(cleanup)


def hard_stop(signum: int, report: Callable[[int], object] | None = None) -> None:
    """End the process now, exit status 128 + `signum`: the registered clean-ups first, then `report(signum)`."""
    import os
    import sys

    for cleanup in reversed(_cleanups):  # the latest first: a batch's report before the partial files
        try:
            cleanup()
        except BaseException:  # noqa: BLE001 - the others still run, and the process still ends
            pass
    try:
        if report is not None:
            report(signum)
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
    except BaseException:  # noqa: BLE001 - a closed stream must not keep the process alive
        pass
    os._exit(128 + int(signum))


@contextmanager
def deferred() -> Iterator[None]:
    """Within the block a stop signal is only recorded (poll `stopped_by()`); it is raised when the block ends."""
    _deferring.append(True)
    try:
        yield
    finally:
        _deferring.pop()
    raise_if_stopped()


@contextmanager
def watch(deadline: float | None = None, report: Callable[[int], object] | None = None) -> Iterator[None]:
    """Within the block, stop signals raise `Stopped` and are remembered (main thread only; else nothing).

    `deadline`: seconds after a signal by which the run must have left the block; past it,
    `hard_stop(signum, report)` ends the process (the command line gives one; a library
    caller's process is never ended for it).
    """
    import threading

    if threading.current_thread() is not threading.main_thread() or _watching:
        yield  # only the main thread gets signals; inside a watch (a batch run by the CLI), it holds
        return
    _watching.append(True)
    _stopped_by.clear()
    done, fired = threading.Event(), threading.Event()
    if deadline is not None:
        _deadline.update(fired=fired)
        threading.Thread(target=_watchdog, args=(fired, done, float(deadline), report), name="stop-deadline",
                         daemon=True).start()
    # A signal the run was started ignoring (`nohup`, a shell's background job) stays ignored.
    handlers = {s: signal.signal(s, _stop) for s in STOP_SIGNALS if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield
    finally:
        done.set()
        fired.set()  # the watchdog, if any, sees `done` and ends
        for s, handler in handlers.items():
            signal.signal(s, handler)
        _stopped_by.clear()
        _watching.clear()
        _deadline.clear()


_prctl: list = []  # libc's prctl, looked up before any fork (a child must not load libraries)
_PR_SET_PDEATHSIG = 1


def _libc_prctl():
    if not _prctl:
        try:
            import ctypes

            _prctl.append(ctypes.CDLL(None, use_errno=True).prctl)
        except (OSError, AttributeError):
            _prctl.append(None)
    return _prctl[0]


def die_with_parent(parent: int, signum: int = signal.SIGKILL) -> None:
    """Have Linux send this process `signum` when its parent (process `parent`) dies; end now if it already has.

    The signal comes when the parent's thread that started this process ends, so whatever
    killed the parent (SIGKILL included). Nothing where Linux's prctl is not available.
    """
    import os

    prctl = _libc_prctl()
    if prctl is None:
        return
    prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the request was made
        os._exit(128 + int(signum))


def child_dying_with_parent(args: list[str], signum: int = signal.SIGKILL) -> tuple[list[str], dict]:
    """The command line and subprocess's keyword arguments (maybe `preexec_fn`) that start the
    command `args` so that it dies with this process.

    Through util-linux's `setpriv --pdeathsig` where it is installed (Debian has it): no Python
    runs between the fork and the exec, which in a parent with threads (the rasteriser's, the
    player's) could wait forever on a lock another thread held at the fork. Elsewhere a
    `preexec_fn` (`dies_with_parent`), the one way left.
    """
    import shutil

    setpriv = shutil.which("setpriv")
    if setpriv is not None:
        return [setpriv, "--pdeathsig", signal.Signals(signum).name[3:], "--", *args], {}
    return list(args), {"preexec_fn": dies_with_parent(signum)}


def dies_with_parent(signum: int = signal.SIGKILL) -> Callable[[], None] | None:
    """A `preexec_fn` for subprocess: the child dies with this process (`die_with_parent`); None where it cannot.

    ffmpeg starts this way where setpriv is missing (`child_dying_with_parent`): a SIGKILL of its
    parent leaves no process that lives on (the next run removes the partial files they leave,
    partials.remove_stale_partials).
    """
    import os

    if _libc_prctl() is None:
        return None
    parent = os.getpid()
    return lambda: die_with_parent(parent, signum)
