"""FAP streams: the decoded stream (`FapStream`), `.fap` text read and written, its timeline.

- model.py: `FapStream` (fps, values (frames x 68), mask, frame numbers, FAP 1/2 fields, warnings).
- reader.py / writer.py: `.fap` text, every dialect met in the wild read, the standard form written.
- timing.py: which stream frame each output frame shows, and how long a video may last.
- demo.py: the project's own streams, which exercise the high-level FAPs.
"""
from .model import EXPRESSION_FIELDS, VISEME_FIELDS, FapStream
from .reader import as_stream, parse_fap, read_fap

#: Loaded on first use: the writer brings the atomic file writing (files.py, pathlib, shutil),
#: which `fapplayer info` never needs (its start-up is held to 1.3x numpy's, bench_startup.py).
_WRITER = ("format_fap", "write_fap")


def __getattr__(name: str):
    if name in _WRITER:
        from . import writer

        return getattr(writer, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["EXPRESSION_FIELDS", "FapStream", "VISEME_FIELDS", "as_stream", "format_fap", "parse_fap", "read_fap",
           "write_fap"]
