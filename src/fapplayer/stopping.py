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

Nothing is recorded unless the handlers are installed (`watch`: the command line, and a batch
run from Python), so the rest of the Python API is unaffected.
"""
from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager

#: Signals that stop a run the way Ctrl-C does.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_stopped_by: list[int] = []  # the stop signal received during `watch`, if any
_watching: list[bool] = []  # [True] while a `watch` is installed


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
    raise Stopped(signum)


@contextmanager
def watch() -> Iterator[None]:
    """Within the block, stop signals raise `Stopped` and are remembered (main thread only; else nothing)."""
    import threading

    if threading.current_thread() is not threading.main_thread() or _watching:
        yield  # only the main thread gets signals; inside a watch (a batch run by the CLI), it holds
        return
    _watching.append(True)
    _stopped_by.clear()
    # A signal the run was started ignoring (`nohup`, a shell's background job) stays ignored.
    handlers = {s: signal.signal(s, _stop) for s in STOP_SIGNALS if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for s, handler in handlers.items():
            signal.signal(s, handler)
        _stopped_by.clear()
        _watching.clear()
