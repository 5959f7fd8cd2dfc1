"""Errors a user sees: each names the file, the line or item, what was expected and what was found.

Every class is a `FapplayerError` (the CLI prints it as one `error:` line, exit 2) and also the
built-in it matches, so that callers who know only Python's exceptions can catch it as such.
"""
from __future__ import annotations

import os
from os import PathLike


class FapplayerError(Exception):
    """Bad input or an unusable environment, reported to the user as one line (no traceback)."""

    def __init__(self, reason: str, path: str | PathLike | None = None, line: int | None = None):
        self.reason = reason
        self.path = None if path is None else str(path)
        self.line = line
        super().__init__(self.user_message())

    def user_message(self) -> str:
        """The one line the CLI prints after 'error: '."""
        where = ""
        if self.path is not None:
            where = self.path + (f":{self.line}" if self.line is not None else "") + ": "
        return where + self.reason

    def __str__(self) -> str:
        return self.user_message()

    def __reduce__(self):
        # Process pools and Dask send errors between processes: keep the fields, not just the text.
        return type(self), (self.reason, self.path, self.line)


class FapFormatError(FapplayerError, ValueError):
    """A .fap stream (or another animation input: phoneme timings) that cannot be read."""


class FaceFormatError(FapplayerError, ValueError):
    """A face model or FDP file that cannot be read."""


class MissingFeaturePointsError(FapplayerError, LookupError):
    """A computation needs feature points that the face does not define."""


class BackendError(FapplayerError, RuntimeError):
    """The offscreen GL backend cannot be started (missing system library, no device)."""


class OutputError(FapplayerError, OSError):
    """A video or image file could not be written (or its audio track read)."""


class DffdError(FapplayerError, ValueError):
    """Input that DFFD cannot use (no volume, bad shapes, ambiguous grouping)."""


class OutsideHullError(DffdError):
    """Query points on or outside the convex hull of the controls with outside="raise"."""


class SpeechError(FapplayerError, RuntimeError):
    """Speech cannot be made: no text, no such voice, eSpeak NG missing or failing."""


class PhoneFormatError(FapplayerError, ValueError):
    """A phoneme timing file (MBROLA .pho, Praat TextGrid) that cannot be read."""


#: The largest input file a reader takes unless it says otherwise (bytes): past it, refused unread.
MAX_INPUT_BYTES = 1 << 30


def _size_text(n: int) -> str:
    return f"{n / (1 << 20):.0f} MiB" if n >= 1 << 20 else f"{n:,} bytes"


def _refuse_unusual(st: os.stat_result, path, error: type[FapplayerError], kind: str, limit: int) -> None:
    import stat

    if stat.S_ISDIR(st.st_mode):
        raise error(f"is a directory, not {kind}", path)
    if not stat.S_ISREG(st.st_mode):
        raise error(f"is not a regular file (a device, a pipe or a socket), not {kind}", path)
    if st.st_size > limit:
        raise error(f"too large for {kind}: {_size_text(st.st_size)} (at most {_size_text(limit)})", path)


def check_input(path: str | PathLike, error: type[FapplayerError], kind: str, limit: int = MAX_INPUT_BYTES) -> int:
    """Refuse an input that is missing, not a regular file (a device, a pipe: /dev/zero never ends) or
    larger than `limit` bytes, before anything reads it; its size."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error("no such file", path) from None
    except OSError as exc:
        raise error(f"cannot read the file: {exc.strerror or exc}", path) from None
    _refuse_unusual(st, path, error, kind, limit)
    return st.st_size


def read_input(path: str | PathLike, error: type[FapplayerError], kind: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of an input file, the one bounded reader: a missing file, a folder, anything but a
    regular file, a file over `limit` bytes or a failed read raised as `error` (`kind`: what the file should be)."""
    try:
        # Non-blocking: opening a FIFO for reading would wait for a writer; it is refused below.
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC | os.O_NONBLOCK)
    except FileNotFoundError:
        raise error("no such file", path) from None
    except IsADirectoryError:
        raise error(f"is a directory, not {kind}", path) from None
    except OSError as exc:
        raise error(f"cannot read the file: {exc.strerror or exc}", path) from None
    try:
        st = os.fstat(fd)
        _refuse_unusual(st, path, error, kind, limit)
        # Read what fstat says and one byte more, then on in pieces if it grew meanwhile (still
        # bounded): a read of `limit` bytes at once would allocate them all first, a GiB each input.
        asked = min(st.st_size + 1, limit + 1)
        pieces = [os.read(fd, asked)]
        total = len(pieces[0])
        while len(pieces[-1]) == asked and total <= limit:  # a full piece: there may be more
            asked = min(1 << 20, limit + 1 - total)
            pieces.append(os.read(fd, asked))
            total += len(pieces[-1])
        data = b"".join(pieces)
        if len(data) > limit:
            raise error(f"too large for {kind}: over {_size_text(limit)}", path)
        return data
    except OSError as exc:
        if isinstance(exc, FapplayerError):
            raise
        raise error(f"cannot read the file: {exc.strerror or exc}", path) from None
    finally:
        os.close(fd)


def write_failure(exc: BaseException, path: str | PathLike) -> FapplayerError:
    """The one-line error for a failure while writing `path` (a full disk, a vanished folder...)."""
    if isinstance(exc, FapplayerError):
        return exc
    if isinstance(exc, OSError):
        return OutputError(f"cannot write the file: {exc.strerror or exc}", path)
    return OutputError(f"writing failed: {type(exc).__name__}: {exc}".splitlines()[0], path)
