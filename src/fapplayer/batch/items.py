"""What a batch renders: one `BatchItem` per stream, from files, folders, globs or a manifest.

- A `.fap` file is one item; a folder is every `.fap` below it (its sub-folders become
  sub-folders of OUTDIR); a glob (`corpus/*/*.fap`, `**` allowed) is every stream it matches.
- A stream picks up the audio beside it with the same stem (`a.fap` -> `a.wav`).
- A manifest (`.csv` with a header line, or `.jsonl`: one JSON object a line) gives per row
  `stream` and optionally `audio`, `face`, `fdp`, `output` and `options` (play's options, e.g.
  `--size 320x240 --view left`, or in JSON an object `{"size": "320x240"}`). Relative paths
  are relative to the manifest; `output` is relative to OUTDIR. An empty `audio` picks up the
  stream's own `.wav` as above, `none` means no sound.
The options of a row are parsed by the command line (cli.py), which owns play's options; here
they stay the words the manifest gives.
"""
from __future__ import annotations

import csv
import glob
import json
import os
import shlex
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import FapplayerError, read_input
from ..files import file_identity
from ..options import DEFAULT_BACKGROUND

STREAM_SUFFIX = ".fap"
AUDIO_SUFFIXES = (".wav", ".WAV")
VIDEO_SUFFIX = ".mp4"
MANIFEST_SUFFIXES = (".csv", ".jsonl", ".ndjson")
MANIFEST_FIELDS = ("stream", "audio", "face", "fdp", "output", "options")
NO_AUDIO = "none"
#: A manifest of a million rows.
MAX_MANIFEST_BYTES = 512 << 20


@dataclass(frozen=True)
class BatchItem:
    """One stream to render: where it is, where its video goes, and how to play it."""

    stream: Path
    output: Path
    audio: Path | None = None
    face: Path | None = None  # None: the default face
    fdp: Path | None = None
    size: tuple[int, int] = (640, 480)
    view: str = "front"
    background: tuple[float, float, float] = DEFAULT_BACKGROUND
    fps: float | None = None
    origin: str | None = None  # "MANIFEST:LINE" for a manifest row, for messages
    manifest: Path | None = None  # the manifest it comes from (an input: no output may be it)

    def __post_init__(self) -> None:
        # Paths given as plain strings (as a script would) are taken as paths; a relative output
        # is inside OUTDIR (render_many).
        for name in ("stream", "output", "audio", "face", "fdp", "manifest"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Path):
                if not isinstance(value, (str, os.PathLike)):
                    raise TypeError(f"BatchItem.{name} must be a path, not {type(value).__name__}")
                object.__setattr__(self, name, Path(value))
        object.__setattr__(self, "size", tuple(int(v) for v in self.size))
        object.__setattr__(self, "background", tuple(float(v) for v in self.background))


@dataclass
class ManifestRow:
    """One row of a manifest, its paths resolved, its options still as words."""

    line: int
    stream: Path
    audio: Path | None | str = ""  # "" : pick up the stream's own .wav
    face: Path | None = None
    fdp: Path | None = None
    output: str | None = None  # relative to OUTDIR
    options: list[str] = field(default_factory=list)


def is_manifest(path: str | os.PathLike) -> bool:
    """Whether an input names a manifest (by its suffix)."""
    return Path(path).suffix.lower() in MANIFEST_SUFFIXES


def find_streams(inputs: list[str]) -> list[tuple[Path, Path]]:
    """(stream, output name relative to OUTDIR) for each `.fap` file, folder or glob in `inputs`."""
    found: list[tuple[Path, Path]] = []
    for text in inputs:
        p = Path(text)
        if p.is_dir():
            streams = sorted(q for q in p.rglob("*") if q.suffix.lower() == STREAM_SUFFIX and q.is_file())
            if not streams:
                raise FapplayerError(f"no {STREAM_SUFFIX} stream in this folder", p)
            found += [(q, q.relative_to(p).with_suffix(VIDEO_SUFFIX)) for q in streams]
        elif p.is_file():
            if p.suffix.lower() != STREAM_SUFFIX:
                raise FapplayerError(f"expected a {STREAM_SUFFIX} stream, a folder, a glob or a manifest "
                                     f"({', '.join(MANIFEST_SUFFIXES)}), found a {p.suffix or 'file without suffix'}", p)
            found.append((p, Path(p.stem + VIDEO_SUFFIX)))
        elif glob.has_magic(text):
            matches = sorted(Path(m) for m in glob.glob(text, recursive=True))
            streams = [m for m in matches if m.suffix.lower() == STREAM_SUFFIX and m.is_file()]
            if not streams:
                raise FapplayerError(f"no {STREAM_SUFFIX} stream matches this pattern", text)
            found += [(m, Path(m.stem + VIDEO_SUFFIX)) for m in streams]
        else:
            raise FapplayerError("no such file or folder", p)
    return found


def audio_beside(stream: Path) -> Path | None:
    """The `.wav` with the stream's stem in its folder, if there is one."""
    for suffix in AUDIO_SUFFIXES:
        candidate = stream.with_suffix(suffix)
        if candidate.is_file():
            return candidate
    return None


def read_manifest(path: str | os.PathLike) -> list[ManifestRow]:
    """The rows of a CSV (with a header line) or JSON-lines manifest."""
    path = Path(path)
    data = read_input(path, FapplayerError, "a manifest", limit=MAX_MANIFEST_BYTES)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FapplayerError(f"expected UTF-8 text, found byte 0x{data[exc.start]:02x}", path,
                             data.count(b"\n", 0, exc.start) + 1) from None
    if "\0" in text:
        raise FapplayerError("expected text, found a NUL byte (a binary file?)", path, text[: text.index("\0")].count("\n") + 1)
    records = _csv_records(text, path) if path.suffix.lower() == ".csv" else _json_records(text, path)
    rows = [_row(record, line, path) for line, record in records]
    if not rows:
        raise FapplayerError("expected at least one row with a stream, found none", path)
    return rows


def _csv_rows(text: str, path: Path):
    """(line, fields) of each CSV record; a quoted field must end on its own line (else: an unbalanced quote)."""
    lines = text.splitlines()
    reader = csv.reader(lines, strict=True)
    while True:
        first = reader.line_num + 1
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            found = "the end of the file" if "unexpected end of data" in str(exc) else str(exc)
            raise FapplayerError(f"expected a closing quote for a field of this line, found {found} (an unbalanced "
                                 "quote)", path, first) from None
        if reader.line_num != first:
            raise FapplayerError("expected a quoted field to end on its line, found an unbalanced quote (the field "
                                 f"runs on to line {reader.line_num})", path, first)
        yield first, row


def _csv_records(text: str, path: Path) -> list[tuple[int, dict]]:
    reader = _csv_rows(text, path)
    try:
        header = [h.strip().lower() for h in next(reader)[1]]
    except StopIteration:
        raise FapplayerError("expected a header line (stream,audio,face,fdp,output,options), found an empty file",
                             path, 1) from None
    unknown = [h for h in header if h not in MANIFEST_FIELDS]
    if "stream" not in header or unknown:
        found = f"unknown column {unknown[0]!r}" if unknown else "no 'stream' column"
        raise FapplayerError(f"expected a header of {', '.join(MANIFEST_FIELDS)} (stream required), found {found}",
                             path, 1)
    records = []
    for line, row in reader:
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        if len(row) > len(header):
            raise FapplayerError(f"expected at most {len(header)} fields, found {len(row)}", path, line)
        records.append((line, {h: c.strip() for h, c in zip(header, row)}))
    return records


def _json_records(text: str, path: Path) -> list[tuple[int, dict]]:
    records = []
    for line, raw in enumerate(text.splitlines(), 1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        try:
            record = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise FapplayerError(f"expected one JSON object a line, found invalid JSON ({exc.msg})", path, line) from None
        except RecursionError:
            raise FapplayerError("expected one JSON object a line, found JSON nested too deeply", path, line) from None
        except ValueError as exc:  # an integer of more digits than Python converts
            raise FapplayerError(f"expected one JSON object a line, found unusable JSON ({exc})", path, line) from None
        if not isinstance(record, dict):
            raise FapplayerError(f"expected a JSON object, found {type(record).__name__}", path, line)
        unknown = [k for k in record if k not in MANIFEST_FIELDS]
        if unknown:
            raise FapplayerError(f"expected keys among {', '.join(MANIFEST_FIELDS)}, found {unknown[0]!r}", path, line)
        records.append((line, record))
    return records


def _row(record: dict, line: int, path: Path) -> ManifestRow:
    base = path.parent

    def text(key: str) -> str:
        value = record.get(key)
        if value is None:
            return ""
        if not isinstance(value, str):
            raise FapplayerError(f"{key}: expected a string, found {type(value).__name__}", path, line)
        return value.strip()

    def local(key: str) -> Path | None:
        value = text(key)
        return None if not value else (base / value if not Path(value).is_absolute() else Path(value))

    stream = local("stream")
    if stream is None:
        raise FapplayerError("expected a stream, found an empty field", path, line)
    audio_text = text("audio")
    audio: Path | None | str = "" if not audio_text else (None if audio_text.lower() == NO_AUDIO else local("audio"))
    output = text("output") or None
    if output is not None:
        out = Path(output)
        if out.is_absolute() or ".." in out.parts or out.suffix.lower() != VIDEO_SUFFIX:
            raise FapplayerError(f"output: expected a {VIDEO_SUFFIX} name inside OUTDIR (relative, no '..'), "
                                 f"found {output!r}", path, line)
    options = record.get("options")
    if options is None or options == "":
        words: list[str] = []
    elif isinstance(options, str):
        try:
            words = shlex.split(options)
        except ValueError as exc:
            raise FapplayerError(f"options: {exc}", path, line) from None
    elif isinstance(options, dict):
        words = []
        for key, value in options.items():
            words += [f"--{str(key).replace('_', '-')}", str(value)]
    elif isinstance(options, list) and all(isinstance(w, str) for w in options):
        words = list(options)
    else:
        raise FapplayerError("options: expected a string, a list of strings or an object", path, line)
    return ManifestRow(line, stream, audio, local("face"), local("fdp"), output, words)


def item_from_row(row: ManifestRow, outdir: Path, manifest: Path, *, face: Path | None = None,
                  fdp: Path | None = None, **settings) -> BatchItem:
    """The item of a manifest row; `face`, `fdp` and `settings` (size, view, background, fps) are
    its parsed options, the row's own face and fdp columns winning."""
    output = outdir / (row.output or row.stream.stem + VIDEO_SUFFIX)
    audio = audio_beside(row.stream) if row.audio == "" else row.audio
    face, fdp = (row.face, row.fdp) if row.face is not None else (face, row.fdp or fdp)
    return BatchItem(row.stream, output, audio, face, fdp, origin=f"{manifest}:{row.line}", manifest=manifest, **settings)


def check_items(items: list[BatchItem], outdir: Path, extra_inputs: list[Path] = ()) -> None:
    """Refuse a batch where two items write one file, or an output would overwrite any input."""
    inputs: dict[str, str] = {}
    for item in items:
        for p in (item.stream, item.audio, item.face, item.fdp, item.manifest):
            if p is not None:
                inputs[file_identity(p)] = str(p)
    for p in extra_inputs:
        inputs[file_identity(p)] = str(p)
    seen: dict[str, BatchItem] = {}
    for item in items:
        key = file_identity(item.output)
        if key in inputs:
            raise FapplayerError(f"output would overwrite the input {inputs[key]}", item.output)
        if key in seen:
            first = seen[key]
            raise FapplayerError(f"two streams would write this file: {first.origin or first.stream} and "
                                 f"{item.origin or item.stream} (give them outputs in a manifest)", item.output)
        seen[key] = item
        if file_identity(outdir) == key:
            raise FapplayerError("output would replace OUTDIR itself", item.output)
        inside(item.output, outdir)


def inside(output: Path, outdir: Path) -> None:
    """Refuse an output whose folder is not inside OUTDIR once links are followed (a sub-folder that is a
    symbolic link took videos elsewhere); the output itself is replaced, never followed."""
    real_out, real_dir = os.path.realpath(output.parent), os.path.realpath(outdir)
    if os.path.commonpath([real_out, real_dir]) != real_dir:
        raise FapplayerError(f"would be written outside OUTDIR {outdir} (its folder is {real_out}: a symbolic link?); "
                             "outputs stay inside OUTDIR", output)
