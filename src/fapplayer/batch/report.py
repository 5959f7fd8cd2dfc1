"""`OUTDIR/batch.json`: one status per item, rewritten whole (partial name, then rename) as items finish.

An item's record keeps what it was rendered from (`settings`: the stream's SHA-256, the size
and time of its audio and face files, and play's options). A rerun skips an item only when its
record says ok with the same settings and its video, read to the end, has the frames, size and
sound that the item asks for.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..files import write_text
from ..output.probe import probe_video
from .items import BatchItem

REPORT_NAME = "batch.json"
FORMAT = 1
#: Item states in batch.json.
PENDING, OK, FAILED, SKIPPED = "pending", "ok", "failed", "skipped"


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


def read_report(path: Path) -> dict[str, dict]:
    """The records of an earlier run by output path, or {} when there is none (or it is unreadable)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return {str(r["output"]): r for r in data["items"] if isinstance(r, dict) and "output" in r}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def is_complete(item: BatchItem, expected_frames: int, record: dict | None, settings: dict) -> bool:
    """Whether an earlier run's video of this item is whole and made from the same settings."""
    if record is None or record.get("status") not in (OK, SKIPPED) or record.get("settings") != settings:
        return False
    found = probe_video(item.output)
    return (found is not None and not found.damaged and found.frames == expected_frames
            and (found.width, found.height) == tuple(item.size) and found.has_audio == (item.audio is not None))


class BatchReport:
    """Writes batch.json: the run's description, counts and every item's status."""

    def __init__(self, path: Path, runner: dict):
        self.path = path
        self.runner = runner
        self.started = time.time()

    def write(self, statuses: list[ItemStatus], state: str) -> None:
        """Rewrite the report (`state`: running, finished or interrupted); never half-written."""
        counts = {s: sum(1 for x in statuses if x.status == s) for s in (OK, FAILED, SKIPPED, PENDING)}
        data = {
            "format": FORMAT, "state": state, "runner": self.runner,
            "started": _iso(self.started), "updated": _iso(time.time()),
            "seconds": round(time.time() - self.started, 3), "counts": counts,
            "frames": sum(x.frames or 0 for x in statuses if x.status == OK),
            "items": [x.to_json() for x in statuses],
        }
        # Also after a stop signal: the report then says what was done, for the rerun to resume.
        write_text(self.path, json.dumps(data, indent=1, ensure_ascii=False) + "\n", after_stop=True)


def _iso(t: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(t)) + f"{time.strftime('%z', time.localtime(t))}"
