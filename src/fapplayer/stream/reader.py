"""Reading MPEG-4 `.fap` streams (the text form of FAP data).

A stream is a header `version name fps frames`, then per frame a mask line (one 0/1 flag per
FAP) and a value line (frame number, then the values of the masked FAPs in FAP order; FAP 1
carries 4 fields and FAP 2 carries 6). Real files differ from that in many small ways; the reader
takes them all, records each kind of difference once in `FapStream.warnings`, and rejects what
cannot be read with a `FapFormatError` naming the file, the line, and what it expected.

Parsing works on whole columns at once: distinct mask lines are parsed once, line lengths are
counted in bulk, and all numbers of all value lines go through numpy's C parser in one call, so a
100,000-frame stream reads faster than `numpy.loadtxt` reads the same numbers
(benchmarks/bench_stream.py).
"""
from __future__ import annotations

import re
from itertools import repeat
from os import PathLike

import numpy as np

from ..errors import FapFormatError, read_input
from ..mpeg4.faps import FAPS, N_FAPS
from ..mpeg4.highlevel import HIGHLEVEL_FIELDS, SELECTION_DEFAULTS
from .model import EXPRESSION_FIELDS, VISEME_FIELDS, FapStream
from .numbers import EXACT_INT, format_number, whole

# Standard widths of FAP 1 and FAP 2 in a value line, and the one-token form Greta writes.
_WIDTHS = {1: (len(VISEME_FIELDS), 1), 2: (len(EXPRESSION_FIELDS), 1)}
_KNOWN_VERSIONS = ("2.0", "2.1", "2.2")

# Low-level FAPs 3..68 (columns 2..67): the standard's value range and direction.
_LOW = FAPS[2:]
_LO = np.array([f.value_range[0] for f in _LOW], dtype=float)
_HI = np.array([f.value_range[1] for f in _LOW], dtype=float)
_UNI = np.array([f.bidirectional is False for f in _LOW])

# Bytes that never occur in a text stream: a file holding one is binary (audio, an image...).
_CONTROL = bytes(range(0, 9)) + bytes(range(14, 32)) + b"\x7f"
_TEXT_BYTES = bytes(b for b in range(256) if b not in _CONTROL)
_COMMENT = re.compile(r"(?:^|(?<=\s))#.*")
_HEADER = re.compile(r"\s*(\S+)\s+(?:(.*?)\s+)?(\S+)\s+(\S+)\s*")


def read_fap(path: str | PathLike, *, clamp: bool = False) -> FapStream:
    """Read a .fap stream; `clamp` brings out-of-range values into the standard range."""
    data = read_input(path, FapFormatError, "a .fap stream")
    return parse_fap(data, source=str(path), clamp=clamp)


def as_stream(stream: FapStream | str | PathLike) -> FapStream:
    """A FapStream given itself or a path to read."""
    return read_fap(stream) if isinstance(stream, (str, PathLike)) else stream


def parse_fap(data: bytes | str, *, source: str | None = None, clamp: bool = False) -> FapStream:
    """Parse the text of a .fap stream (`source` names it in errors)."""
    return _Parser(data, source).parse(clamp)


class _Parser:
    def __init__(self, data: bytes | str, source: str | None):
        self.source = source
        self.warnings: list[str] = []
        self.text = self._decode(data)

    def fail(self, reason: str, line: int | None) -> FapFormatError:
        return FapFormatError(reason, self.source if self.source is not None else "<text>", line)

    def _decode(self, data: bytes | str) -> str:
        raw = data.encode("utf-8", "surrogateescape") if isinstance(data, str) else bytes(data)
        stray = raw.translate(None, _TEXT_BYTES)
        if stray:
            offset = min(raw.find(bytes([b])) for b in set(stray))
            raise self.fail(f"binary data, not a FAP text stream: byte 0x{raw[offset]:02x} at offset {offset}",
                            raw.count(b"\n", 0, offset) + 1)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:  # a name written in a Windows code page
            text = raw.decode("latin-1")
        if text.startswith("\ufeff"):
            text = text[1:]
            self.warnings.append("starts with a byte-order mark (ignored)")
        if "\r" in text:
            crlf = text.count("\r\n")
            text = text.replace("\r\n", "\n")
            if crlf:
                self.warnings.append("CRLF (Windows) line ends")
            if "\r" in text:
                text = text.replace("\r", "\n")
                self.warnings.append("CR (old Macintosh) line ends")
        if "\t" in text or "\f" in text or "\v" in text:
            text = text.replace("\t", " ").replace("\f", " ").replace("\v", " ")
            self.warnings.append("tab-separated fields")
        return text

    def parse(self, clamp: bool) -> FapStream:
        lines = self.text.split("\n")
        comment_only = self._strip_comments(lines)
        content = [i for i, s in enumerate(lines) if s and not s.isspace()]
        if not content:
            raise self.fail("empty stream: expected a header 'version name fps frames'", 1)
        inside = content[-1] - content[0] + 1 - len(content)
        inside -= sum(content[0] < i < content[-1] for i in comment_only)
        if inside:
            self.warnings.append(f"{inside} blank line(s) between frames (ignored)")
        version, name, fps, declared = self._header(lines[content[0]], content[0] + 1)
        body = content[1:]
        numbers = np.array(body, dtype=np.int64) + 1  # line numbers, for errors
        self.mask_lines, self.value_lines = numbers[0::2], numbers[1::2]
        # Masks first: a lost or extra line shows up as a value line where a mask should be.
        mask = self._masks([lines[i] for i in body[0::2]])
        if len(body) % 2:
            raise self.fail(f"the stream ends after this mask line of frame {len(body) // 2 + 1}: expected "
                            "a value line after it (truncated file?)", body[-1] + 1)
        frames, values, highlevel = self._values([lines[i] for i in body[1::2]], mask)
        n = len(frames)
        if declared != n:
            if n == 0:
                raise self.fail(f"the header announces {declared} frames, the stream has none (truncated file?)",
                                content[0] + 1)
            self.warnings.append(f"the header announces {declared} frames, the stream has {n}")
        frames, values, mask, highlevel = self._in_order(frames, values, mask, highlevel)
        self._check_frame_numbers(frames)
        self._check_ranges(values, mask, highlevel, clamp)
        return FapStream(version=version, name=name, fps=fps, frame_numbers=frames, values=values,
                         mask=mask, highlevel=highlevel, warnings=self.warnings, source=self.source)

    def _strip_comments(self, lines: list[str]) -> list[int]:
        """Remove '#' comments in place; returns the indices of lines that were only a comment."""
        if "#" not in self.text:
            return []
        count, comment_only = 0, []
        for i, s in enumerate(lines):
            if "#" in s:
                stripped = _COMMENT.sub("", s)
                if stripped != s:
                    count += 1
                    if not stripped.strip():
                        comment_only.append(i)
                lines[i] = stripped
        if count:
            self.warnings.append(f"'#' comments on {count} line(s) (ignored)")
        return comment_only

    def _header(self, text: str, line: int) -> tuple[str, str, float, int]:
        expected = "expected a header 'version name fps frames'"
        tokens = text.split()
        if len(tokens) in (N_FAPS, N_FAPS + 1) and set(tokens) <= {"0", "1"}:
            raise self.fail(f"no header: {expected}, found a mask line", line)
        m = _HEADER.fullmatch(text)
        if m is None:
            raise self.fail(f"{expected}, found {_show(text)}", line)
        version, name, fps_text, frames_text = m.groups()
        name = name or ""
        if not _is_number(version):
            raise self.fail(f"{expected}: the version should be a number such as 2.1, found {_show(version)}", line)
        try:
            fps = float(fps_text)
        except ValueError:
            fps = float("nan")
        if not (np.isfinite(fps) and fps > 0):
            raise self.fail(f"{expected}: fps should be a positive number, found {_show(fps_text)}", line)
        frames = _as_int(frames_text)
        if frames is None or frames < 0:
            raise self.fail(f"{expected}: the frame count should be a whole number, found {_show(frames_text)}",
                            line)
        if version not in _KNOWN_VERSIONS:
            self.warnings.append(f"version {version} is none of {', '.join(_KNOWN_VERSIONS)} (read as 2.1)")
        elif version == "2.0":
            self.warnings.append("version 2.0 (older; values read as written, though VREng divides them by 20)")
        if not name:
            self.warnings.append("the header has no stream name")
        return version, name, fps, frames

    def _masks(self, texts: list[str]) -> np.ndarray:
        """(F, 68) bool. Mask lines repeat, so each distinct one is parsed once."""
        parsed: dict[str, int] = {}
        rows: list[np.ndarray] = []
        which = np.empty(len(texts), dtype=np.intp)
        for k, text in enumerate(texts):
            j = parsed.get(text)
            if j is None:
                j = parsed[text] = len(rows)
                rows.append(self._mask(text, int(self.mask_lines[k])))
            which[k] = j
        if not rows:
            return np.zeros((0, N_FAPS), dtype=bool)
        return np.array(rows)[which]

    def _mask(self, text: str, line: int) -> np.ndarray:
        tokens = text.split()
        if len(tokens) not in (N_FAPS, N_FAPS + 1) or not set(tokens) <= {"0", "1"}:
            bad = [t for t in tokens if t not in ("0", "1")]
            found = f"{len(tokens)} tokens" + (f", {_show(bad[0])} among them" if bad else "")
            raise self.fail(f"expected a mask line of {N_FAPS} flags 0/1, found {found}", line)
        flags = np.array(tokens) == "1"
        if len(tokens) == N_FAPS:
            return flags
        # 69 flags: Greta writes an unused slot after FAP 68 (its frames only make sense that way:
        # read so, left and right FAPs pair up; read with a leading slot they do not). A file with
        # the unused slot first is read so when only that reading leaves the unused slot empty.
        if not flags[-1]:
            self._warn_once("69 mask flags (an unused slot after FAP 68, as Greta writes; ignored)")
            return flags[:-1]
        if not flags[0]:
            self._warn_once("69 mask flags (an unused slot before FAP 1; ignored)")
            return flags[1:]
        raise self.fail("a mask line of 69 flags needs its unused first or last slot to be 0, found both 1", line)

    def _warn_once(self, message: str) -> None:
        if message not in self.warnings:
            self.warnings.append(message)

    def _values(self, texts: list[str], mask: np.ndarray):
        n = len(texts)
        joined = "\n".join(texts)
        counts = _token_counts(texts, joined)
        low = mask[:, 2:].sum(axis=1)
        widths = self._highlevel_widths(counts, low, mask)
        flat = self._numbers(joined, counts)
        starts = np.cumsum(counts) - counts
        frames = self._frame_numbers(flat[starts])
        head = np.zeros(n, dtype=np.int64)  # tokens before the low-level values: FAP 1 / FAP 2
        highlevel = {}
        for fap, names in ((1, VISEME_FIELDS), (2, EXPRESSION_FIELDS)):
            highlevel.update(self._fields(flat, starts + 1 + head, widths[fap], names))
            head += widths[fap]
        keep = np.ones(flat.shape[0], dtype=bool)
        keep[starts] = False
        if head.any():
            heads = np.repeat(starts + 1 - np.cumsum(head) + head, head) + np.arange(head.sum())
            keep[heads] = False
        values = np.zeros((n, N_FAPS))
        values[:, 2:][mask[:, 2:]] = flat[keep]
        return frames, values, highlevel

    def _highlevel_widths(self, counts, low, mask) -> dict[int, np.ndarray]:
        """Tokens FAP 1 and FAP 2 take in each frame: 4 and 6 in the standard form, 1 as Greta
        writes. The four combinations give four different line lengths, so each frame's is sure."""
        sent1, sent2 = mask[:, 0], mask[:, 1]
        (full1, one1), (full2, one2) = _WIDTHS[1], _WIDTHS[2]
        w1, w2 = np.where(sent1, full1, 0), np.where(sent2, full2, 0)
        fits = counts == 1 + low + w1 + w2
        for a, b in ((one1, full2), (full1, one2), (one1, one2)):
            c1, c2 = np.where(sent1, a, 0), np.where(sent2, b, 0)
            alt = ~fits & (counts == 1 + low + c1 + c2)
            w1, w2 = np.where(alt, c1, w1), np.where(alt, c2, w2)
            fits |= alt
        if not fits.all():
            k = int(np.argmax(~fits))
            parts = [f"{low[k]} masked FAP value(s)"]
            if sent2[k]:
                parts.insert(0, "FAP 2 as 6 fields")
            if sent1[k]:
                parts.insert(0, "FAP 1 as 4 fields")
            raise self.fail(f"expected {1 + low[k] + w1[k] + w2[k]} numbers (the frame number, "
                            f"{', '.join(parts)}), found {counts[k]}", int(self.value_lines[k]))
        for fap, width, sent, full, what in ((1, w1, sent1, full1, "viseme_select1"),
                                             (2, w2, sent2, full2, "expression_select1")):
            ones = int((sent & (width == 1)).sum())
            if ones:
                self.warnings.append(f"FAP {fap} as one token ({what} at full weight, as Greta writes) in "
                                     f"{ones} frame(s) instead of {full} fields")
        return {1: w1, 2: w2}

    def _numbers(self, text: str, counts: np.ndarray) -> np.ndarray:
        """Every number of every value line, in order, as float64."""
        expected = int(counts.sum())
        if not text.isascii():
            k = next(i for i, s in enumerate(text.split("\n")) if not s.isascii())
            raise self.fail("expected numbers, found non-ASCII text", int(self.value_lines[k]))
        raw = text.encode("ascii")
        # numpy's parsers refuse any token they cannot read, except that a lone "-" swallows the
        # next number: the count check catches that. The integer one is six times faster (and
        # stops at the first non-integer); the float one rounds exactly as float() does.
        ints = _fromstring(raw, np.int64)
        if ints is not None and ints.shape[0] == expected and (np.abs(ints) < EXACT_INT).all():
            return ints.astype(np.float64)
        flat = _fromstring(raw, np.float64)
        if flat is None or flat.shape[0] != expected or not np.isfinite(flat).all():
            self._raise_bad_number(text)
            flat = np.array(text.split(), dtype=np.float64)  # what float() reads, no bad token left
        return flat

    def _raise_bad_number(self, text: str) -> None:
        for k, s in enumerate(text.split("\n")):
            for token in s.split():
                try:
                    ok = "_" not in token and np.isfinite(float(token))  # float() reads "1_000"
                except ValueError:
                    ok = False
                if not ok:
                    raise self.fail(f"expected a number, found {_show(token)}", int(self.value_lines[k]))

    def _frame_numbers(self, first: np.ndarray) -> np.ndarray:
        frames, bad = whole(first)
        if bad.any():
            k = int(np.argmax(bad))
            raise self.fail(f"expected a whole frame number first, found {format_number(first[k])}", int(self.value_lines[k]))
        return frames

    def _fields(self, flat, at, width, names) -> dict[str, np.ndarray]:
        n = width.shape[0]
        out = {name: np.zeros(n, dtype=np.int64) for name in names}
        for j, name in enumerate(names):
            rows = width > j
            if not rows.any():
                continue
            raw = flat[at[rows] + j]
            col, bad = whole(raw)
            if bad.any():
                k = int(np.flatnonzero(rows)[np.argmax(bad)])
                raise self.fail(f"expected a whole number for {name} (FAP {1 if name in VISEME_FIELDS else 2}), "
                                f"found {format_number(flat[at[k] + j])}", int(self.value_lines[k]))
            out[name][rows] = col
        one = width == 1
        for name, default in SELECTION_DEFAULTS.items():
            if name in out:
                out[name][one] = default
        return out

    def _in_order(self, frames, values, mask, highlevel):
        """The frames in frame-number order (a stable sort: repeated numbers keep file order).

        A stream whose numbers go back is played in the order of its numbers, not of its
        lines, so that its timeline never runs backwards; the hold rule (a FAP not sent keeps
        its last value) then follows that order.
        """
        back = np.diff(frames) < 0
        if not back.any():
            return frames, values, mask, highlevel
        k = int(np.argmax(back))
        self.warnings.append(f"frame numbers go back ({frames[k]} then {frames[k + 1]} at line "
                             f"{self.value_lines[k + 1]}): the frames are played in frame-number order")
        order = np.argsort(frames, kind="stable")
        self.value_lines, self.mask_lines = self.value_lines[order], self.mask_lines[order]
        return frames[order], values[order], mask[order], {k: v[order] for k, v in highlevel.items()}

    def _check_frame_numbers(self, frames: np.ndarray) -> None:
        if len(frames) and frames[0] not in (0, 1):
            self.warnings.append(f"frame numbers start at {frames[0]}: the timeline starts at the first frame")
        step = np.diff(frames)
        if (step == 0).any():
            k = int(np.argmax(step == 0))
            self.warnings.append(f"frame numbers repeat ({frames[k]} again at line {self.value_lines[k + 1]}): "
                                 "the later frame is shown")
        if (step > 1).any():
            k = int(np.argmax(step > 1))
            self.warnings.append(f"frame numbers skip ({frames[k]} then {frames[k + 1]} at line "
                                 f"{self.value_lines[k + 1]}; each frame keeps its own time)")

    def _check_ranges(self, values, mask, highlevel, clamp: bool) -> None:
        low, sent = values[:, 2:], mask[:, 2:]
        action = "clamped" if clamp else "kept as written"
        # A negative value of a uni-directional FAP gets its own warning, not this one too.
        outside = sent & ((low > _HI) | (low < np.where(_UNI, -np.inf, _LO)))
        if outside.any():
            k, j = np.argwhere(outside)[0]
            f = _LOW[j]
            lo, hi = f.value_range
            self.warnings.append(
                f"{int(outside.sum())} value(s) outside the standard range ({action}), e.g. FAP {f.number} "
                f"{f.name} = {format_number(low[k, j])} at line {self.value_lines[k]} (range {lo}..{hi})")
        negative = sent & _UNI & (low < 0)
        if negative.any():
            k, j = np.argwhere(negative)[0]
            f = _LOW[j]
            self.warnings.append(
                f"{int(negative.sum())} negative value(s) of uni-directional FAPs ({action}), e.g. FAP "
                f"{f.number} {f.name} = {format_number(low[k, j])} at line {self.value_lines[k]}")
        if clamp:
            clipped = np.clip(low, np.where(_UNI, np.maximum(_LO, 0), _LO), _HI)
            low[...] = np.where(sent, clipped, low)
        for fap in (1, 2):
            for spec in HIGHLEVEL_FIELDS[fap]:
                col, rows = highlevel[spec.name], mask[:, fap - 1]
                bad = rows & ((col < spec.minimum) | (col > spec.maximum))
                if bad.any():
                    k = int(np.argmax(bad))
                    self.warnings.append(
                        f"{int(bad.sum())} {spec.name} value(s) outside {spec.minimum}..{spec.maximum} "
                        f"({action}), e.g. {col[k]} at line {self.value_lines[k]}")
                    if clamp:
                        col[rows] = np.clip(col[rows], spec.minimum, spec.maximum)


def _token_counts(texts: list[str], joined: str) -> np.ndarray:
    """Tokens on each of `texts` (`joined` is them joined by line ends). Lines spaced the usual
    way (single blanks, maybe one at the end) are counted by their blanks, four times faster
    than splitting them."""
    if "  " in joined or "\n " in joined or joined.startswith(" "):
        return np.fromiter(map(len, map(str.split, texts)), dtype=np.int64, count=len(texts))
    blanks = np.fromiter(map(str.count, texts, repeat(" ")), dtype=np.int64, count=len(texts))
    trailing = np.fromiter(map(str.endswith, texts, repeat(" ")), dtype=np.int64, count=len(texts))
    return blanks + 1 - trailing


def _fromstring(raw: bytes, dtype) -> np.ndarray | None:
    """Every blank-separated number of raw, or None if one does not parse."""
    try:
        return np.fromstring(raw, dtype=dtype, sep=" ")
    except ValueError:
        return None


def _is_number(text: str) -> bool:
    try:
        return bool(np.isfinite(float(text)))
    except ValueError:
        return False


def _as_int(text: str) -> int | None:
    try:
        return int(text)
    except ValueError:
        return None


def _show(text: str, limit: int = 40) -> str:
    return repr(text if len(text) <= limit else text[:limit] + "...")
