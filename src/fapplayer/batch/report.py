"""`OUTDIR/batch.json`: one status per item, kept current at a constant cost per item.

The report is a JSON document, always whole (written to a partial name, then renamed). While a
batch runs, each finished item is appended as one line to a journal beside it
(`OUTDIR/.batch.journal`); the report is compacted (rewritten with every item, the journal
emptied) when the journal holds an eighth of the items, or a minute has passed, and when the
run ends. An item then costs one journal line and, on average, the rewriting of at most eight
records, whatever the batch's size (the report used to be rewritten whole after every item:
5.8 MB an item for a 10,000-row manifest, 58 GB over the batch). A reader takes the report and
replays the journal over it (`read_report`), so a batch killed between two compactions loses
nothing.

The report's first key is its state, padded with spaces: when the report cannot be rewritten at
the end (a full disk) or the run is ended at once (stopping.hard_stop), the state alone is
written in place, so that it never keeps saying "running".

An item's record keeps what it was rendered from (`settings`: the stream's SHA-256, the size
and time of its audio and face files, and play's options; `inputs`: every other file its face
was loaded from, its MTL, textures, FDP, with their size and time, and `absent`: the files the
loading looked for and did not find). A rerun skips an item only when its record says ok with
the same settings and inputs and its video, read to the end, has the frames, size and sound
that the item asks for.

A report that cannot be read (hand-edited, cut short, from another program) is set aside as
`batch.json.unreadable` with a warning, and every item is rendered again: it never blocks a
batch.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import FapplayerError, read_input, write_failure
from ..files import write_text
from ..output.probe import probe_video
from .items import BatchItem

REPORT_NAME = "batch.json"
JOURNAL_NAME = ".batch.journal"
FORMAT = 1
#: Item states in batch.json.
PENDING, OK, FAILED, SKIPPED = "pending", "ok", "failed", "skipped"
#: Run states; the report's state is padded to the longest, so any can be written in place.
STATES = ("running", "finished", "interrupted", "stopped")
_STATE_WIDTH = max(len(s) for s in STATES)
#: The report is compacted when the journal holds this share of the items...
COMPACT_SHARE = 8
#: ...or this many seconds after the last compaction.
COMPACT_SECONDS = 60.0


class BatchWarning(UserWarning):
    """Something about a batch's report that the user should know (the command line prints it as one line)."""


@dataclass
class ItemStatus:
    """What became of one item: ok, failed (with its one-line error), skipped (already complete) or pending."""

    stream: str
    output: str
    status: str = PENDING
    error: str | None = None
    frames: int | None = None  # output frames written (or found, when skipped)
    seconds: float | None = None  # the worker's time on it, face set-up included
    warnings: list[str] = field(default_factory=list)
    attempts: int = 0
    worker: str | None = None  # host:pid
    settings: dict = field(default_factory=dict)
    inputs: list = field(default_factory=list)  # [path, size, mtime_ns] of each other file the face was read from
    absent: list = field(default_factory=list)  # files its loading looked for and did not find

    def to_json(self) -> dict:
        """Plain JSON types."""
        return asdict(self)


def _stat(path: Path | None) -> list[int] | None:
    if path is None:
        return None
    try:
        st = os.stat(path)
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns]


def item_settings(item: BatchItem, stream_bytes: bytes) -> dict:
    """What an item's video depends on, as JSON (compared on rerun)."""
    return json.loads(json.dumps({
        "stream_sha256": hashlib.sha256(stream_bytes).hexdigest(),
        "audio": None if item.audio is None else str(item.audio), "audio_file": _stat(item.audio),
        "face": None if item.face is None else str(item.face), "face_file": _stat(item.face),
        "fdp": None if item.fdp is None else str(item.fdp), "fdp_file": _stat(item.fdp),
        "size": list(item.size), "view": item.view, "background": list(item.background), "fps": item.fps,
    }))


def face_source_stats(face) -> tuple[list, list]:
    """(inputs, absent) of a loaded face for its record: each file it was read from with its size and time,
    and the files its loading looked for and did not find."""
    inputs = []
    for _, path in getattr(face, "sources", []):
        st = _stat(Path(path))
        inputs.append([str(path), *(st or [None, None])])
    return inputs, [str(p) for p in getattr(face, "absent", [])]


def inputs_unchanged(record: dict) -> bool:
    """Whether every file a record's face was read from is as it was, and none it looked for has appeared."""
    for path, size, mtime in record.get("inputs") or []:
        if _stat(Path(path)) != [size, mtime]:
            return False
    return not any(os.path.lexists(p) for p in record.get("absent") or [])


# -- reading ----------------------------------------------------------------------------------
_RECORD_TYPES = {"stream": str, "output": str, "status": str, "error": (str, type(None)), "frames": (int, type(None)),
                 "seconds": (int, float, type(None)), "warnings": list, "attempts": int, "worker": (str, type(None)),
                 "settings": dict, "inputs": list, "absent": list}


def _valid_record(r) -> bool:
    if not isinstance(r, dict) or not isinstance(r.get("output"), str):
        return False
    for key, kind in _RECORD_TYPES.items():
        if key in r and not isinstance(r[key], kind):
            return False
    if not all(isinstance(w, str) for w in r.get("warnings", [])):
        return False
    if not all(isinstance(x, str) for x in r.get("absent", [])):
        return False
    return all(isinstance(x, list) and len(x) == 3 and isinstance(x[0], str) for x in r.get("inputs", []))


def _not_through_links(path: str, flags: int) -> int:
    # The journal is appended to in place: a symbolic link of its name must not take the records elsewhere.
    return os.open(path, flags | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)


def _set_aside(path: Path, why: str) -> None:
    aside = path.with_name(path.name + ".unreadable")
    try:
        os.replace(path, aside)
        where = f"set aside as {aside.name}"
    except OSError as exc:
        where = f"left as it is ({exc.strerror or exc})"
    warnings.warn(f"{path}: cannot be read ({why}): {where}; every item is rendered again", BatchWarning, stacklevel=3)


def read_report(path: Path) -> dict[str, dict]:
    """The records of an earlier run by output path (the journal replayed over the report); {} when there is none.

    A report that cannot be read is set aside with a warning (BatchWarning), and {} returned.
    """
    records: dict[str, dict] = {}
    if os.path.lexists(path):
        try:
            data = json.loads(read_input(path, FapplayerError, "a batch report", limit=1 << 30).decode("utf-8"))
            if not isinstance(data, dict) or not isinstance(data.get("items"), list):
                raise ValueError("expected an object with a list of items")
            for r in data["items"]:
                if not _valid_record(r):
                    raise ValueError(f"an item is not a record fapplayer writes: {json.dumps(r)[:60]}")
                records[r["output"]] = r
        except (FapplayerError, ValueError, UnicodeDecodeError, RecursionError) as exc:
            _set_aside(path, str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
            records = {}
    journal = path.with_name(JOURNAL_NAME)
    try:
        lines = read_input(journal, FapplayerError, "a batch journal", limit=1 << 30).splitlines()
    except FapplayerError:  # none (the batch ended, or never wrote one), or not a file we wrote
        lines = []
    for raw in lines:
        try:
            r = json.loads(raw)
        except (ValueError, RecursionError):
            continue  # a line cut short by a kill: that item was not recorded
        if _valid_record(r):
            records[r["output"]] = r
    return records


def is_complete(item: BatchItem, expected_frames: int, record: dict | None, settings: dict) -> bool:
    """Whether an earlier run's video of this item is whole and made from the same settings and face files."""
    if record is None or record.get("status") not in (OK, SKIPPED) or record.get("settings") != settings:
        return False
    if item.face is not None and "inputs" not in record:
        return False  # recorded before a face's other files were: they cannot be compared
    if not inputs_unchanged(record):
        return False
    found = probe_video(item.output)
    return (found is not None and not found.damaged and found.frames == expected_frames
            and (found.width, found.height) == tuple(item.size) and found.has_audio == (item.audio is not None))


# -- writing ----------------------------------------------------------------------------------
class BatchReport:
    """Keeps batch.json (and its journal) for one run: `start`, `done` after each item, `finish`."""

    def __init__(self, path: Path, runner: dict, statuses: list[ItemStatus]):
        self.path = path
        self.journal = path.with_name(JOURNAL_NAME)
        self.runner = runner
        self.statuses = statuses
        self.started = time.time()
        self.state = "running"
        self.pending_lines = 0  # journal lines since the last compaction
        self.compacted = 0.0  # time of the last compaction
        self.compactions = 0

    def _document(self) -> str:
        counts = {s: sum(1 for x in self.statuses if x.status == s) for s in (OK, FAILED, SKIPPED, PENDING)}
        head = json.dumps(self.state) + " " * (_STATE_WIDTH - len(self.state))
        rest = {
            "runner": self.runner, "started": _iso(self.started), "updated": _iso(time.time()),
            "seconds": round(time.time() - self.started, 3), "counts": counts,
            "frames": sum(x.frames or 0 for x in self.statuses if x.status == OK),
            "items": [x.to_json() for x in self.statuses],
        }
        body = json.dumps(rest, indent=1, ensure_ascii=False)
        return '{"state": ' + head + ', "format": ' + str(FORMAT) + ",\n" + body[1:] + "\n"

    def compact(self) -> None:
        """Rewrite the report with every item and empty the journal; never half-written."""
        # Also after a stop signal: the report then says what was done, for the rerun to resume.
        write_text(self.path, self._document(), after_stop=True)
        self.journal.unlink(missing_ok=True)
        self.pending_lines = 0
        self.compacted = time.monotonic()
        self.compactions += 1

    def start(self) -> None:
        """The run's first report: every item as planned."""
        self.state = "running"
        self.compact()

    def done(self, status: ItemStatus) -> None:
        """Record one finished item: a journal line, and a compaction when it is due."""
        line = json.dumps(status.to_json(), ensure_ascii=False) + "\n"
        try:
            with open(self.journal, "a", encoding="utf-8", opener=_not_through_links) as fh:
                fh.write(line)
        except OSError as exc:  # a full disk: one line naming the journal (the batch stops, its state written)
            raise write_failure(exc, self.journal) from None
        self.pending_lines += 1
        if (self.pending_lines >= max(1, len(self.statuses) // COMPACT_SHARE)
                or time.monotonic() - self.compacted >= COMPACT_SECONDS):
            self.compact()

    def finish(self, state: str) -> None:
        """The last report (`state`: finished, interrupted or stopped); if it cannot be written, the state in place."""
        self.state = state
        try:
            self.compact()
        except BaseException:
            # the journal is still there (it goes only after a compaction): nothing is lost
            self.write_state(state if state == "interrupted" else "stopped")
            raise

    def write_state(self, state: str) -> bool:
        """Write only the report's state, in place (no new block is needed: a full disk takes it); False if it cannot."""
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC)
        except OSError:
            return False
        try:
            if os.pread(fd, 11, 0) != b'{"state": "':
                return False
            os.pwrite(fd, (json.dumps(state) + " " * (_STATE_WIDTH - len(state))).encode(), 10)
            return True
        except OSError:
            return False
        finally:
            os.close(fd)


def _iso(t: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(t)) + f"{time.strftime('%z', time.localtime(t))}"
