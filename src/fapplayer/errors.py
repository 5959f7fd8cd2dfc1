"""Errors a user sees: each names the file, the line or item, what was expected and what was found.

Every class is a `FapplayerError` (the CLI prints it as one `error:` line, exit 2) and also the
built-in it matches, so that callers who know only Python's exceptions can catch it as such.
"""
from __future__ import annotations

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


def read_input(path: str | PathLike, error: type[FapplayerError], kind: str) -> bytes:
    """The bytes of an input file; a missing file, a folder or a failed read raised as `error` (`kind`: what the file should be)."""
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except FileNotFoundError:
        raise error("no such file", path) from None
    except IsADirectoryError:
        raise error(f"is a directory, not {kind}", path) from None
    except OSError as exc:
        raise error(f"cannot read the file: {exc.strerror or exc}", path) from None
