"""Phoneme timings from other TTS systems and aligners: MBROLA .pho and Praat TextGrid.

- `.pho` (MBROLA's input, written by MaryTTS, Festival, eSpeak with an MBROLA voice): one phone a
  line, `phoneme duration_ms [position_% pitch_Hz]...`; `;` starts a comment; a lone `#` is
  MBROLA's flush command (ignored). Phones follow each other from time 0.
- TextGrid (Praat; the Montreal Forced Aligner and most aligners write it), in both of Praat's
  text formats: the long one (`xmin = 0`, `intervals [1]:` ...) and the short one (the bare
  values in the same order). Both are read the way Praat reads them: a sequence of numbers,
  "strings" and <flags>, everything else being labels. UTF-8 or UTF-16 (Praat's choice when a
  label is not ASCII). The phone tier is the interval tier named phones/phone/phonemes/segments
  (or the one asked for), else the only interval tier.

Each reader returns `Phone`s in seconds; a bad file raises `PhoneFormatError` naming the file,
the line, what was expected and what was found.
"""
from __future__ import annotations

import math
import os
import re
from pathlib import Path

from ..errors import PhoneFormatError, read_input
from .phones import Phone

PHONE_TIERS = ("phones", "phone", "phonemes", "phoneme", "segments", "segment")


def _read_text(path: Path) -> str:
    data = read_input(path, PhoneFormatError, "a phoneme timing file")
    if data.startswith((b"\xfe\xff", b"\xff\xfe")):
        encoding = "utf-16"
    else:
        encoding = "utf-8-sig"
    try:
        text = data.decode(encoding)
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise PhoneFormatError(f"expected UTF-8 or UTF-16 text, found byte 0x{data[exc.start]:02x}", path, line) from None
    if "\0" in text:
        raise PhoneFormatError("binary data, not a text file", path, text[: text.index("\0")].count("\n") + 1)
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _number(token: str) -> float | None:
    try:
        value = float(token)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


# ------------------------------------------------------------------------------------------ .pho
def read_pho(path: str | os.PathLike) -> list[Phone]:
    """Phones of an MBROLA .pho file."""
    path = Path(path)
    phones: list[Phone] = []
    t = 0.0
    expected = "expected 'phoneme duration_ms [position pitch]...'"
    for line, raw in enumerate(_read_text(path).split("\n"), start=1):
        text = raw.split(";", 1)[0].strip()
        if not text or text == "#":
            continue
        tokens = text.split()
        if len(tokens) < 2:
            raise PhoneFormatError(f"{expected}, found {text[:40]!r} (no duration)", path, line)
        duration = _number(tokens[1])
        if duration is None or duration < 0:
            raise PhoneFormatError(f"{expected}: the duration should be a number of ms >= 0, found {tokens[1]!r}",
                                   path, line)
        pitch = tokens[2:]
        if len(pitch) % 2:
            raise PhoneFormatError(f"{expected}: pitch targets come in pairs (position %, Hz), found {len(pitch)} "
                                   "number(s)", path, line)
        for k in range(0, len(pitch), 2):
            position, hz = _number(pitch[k]), _number(pitch[k + 1])
            if position is None or hz is None or not 0 <= position <= 100 or hz < 0:
                raise PhoneFormatError(f"{expected}: a pitch target is a position 0-100 % and a frequency in Hz, "
                                       f"found {pitch[k]!r} {pitch[k + 1]!r}", path, line)
        end = t + duration / 1000.0
        if duration > 0:
            phones.append(Phone(tokens[0], t, end))
        t = end
    if not phones:
        raise PhoneFormatError("no phones: expected lines 'phoneme duration_ms [position pitch]...'", path)
    return phones


# ------------------------------------------------------------------------------------- TextGrid
_TOKEN = re.compile(r'"(?:[^"]|"")*"|<[a-z]+>|\[[^\]\n]*\]|[^\s"\[]+')


class _Tokens:
    """Praat's text-format values in order: numbers, strings and flags, each with its line."""

    def __init__(self, text: str, path: Path):
        self.path = path
        self.items: list[tuple[str, object, int]] = []
        line_starts = [0] + [m.end() for m in re.finditer("\n", text)]
        line, k = 1, 0
        for m in _TOKEN.finditer(text):
            while k + 1 < len(line_starts) and line_starts[k + 1] <= m.start():
                k += 1
                line = k + 1
            tok = m.group()
            if tok.startswith('"'):
                self.items.append(("string", tok[1:-1].replace('""', '"'), line))
            elif tok.startswith("<"):
                self.items.append(("flag", tok, line))
            elif tok.startswith("[") or tok.endswith(":") or tok == "=":
                continue  # long-format labels: "item [1]:", "intervals:", "="
            else:
                value = _number(tok)
                if value is not None:
                    self.items.append(("number", value, line))
                # other words are long-format labels (xmin, class, size, tiers?)
        self.pos = 0

    def _take(self, kind: str, what: str):
        if self.pos >= len(self.items):
            last = self.items[-1][2] if self.items else 1
            raise PhoneFormatError(f"expected {what}, found the end of the file (truncated?)", self.path, last)
        k, value, line = self.items[self.pos]
        if k != kind:
            shown = f'"{value}"' if k == "string" else (f"{value:g}" if k == "number" else str(value))
            raise PhoneFormatError(f"expected {what}, found {shown}", self.path, line)
        self.pos += 1
        return value, line

    def number(self, what: str) -> tuple[float, int]:
        return self._take("number", what)

    def string(self, what: str) -> tuple[str, int]:
        return self._take("string", what)

    def count(self, what: str) -> int:
        value, line = self.number(what)
        if value < 0 or value != int(value):
            raise PhoneFormatError(f"expected {what} (a whole number), found {value:g}", self.path, line)
        return int(value)

    def flag(self) -> None:
        if self.pos < len(self.items) and self.items[self.pos][0] == "flag":
            self.pos += 1


def read_textgrid(path: str | os.PathLike, tier: str | None = None) -> list[Phone]:
    """Phones of the phone tier of a Praat TextGrid (long or short text format)."""
    path = Path(path)
    tokens = _Tokens(_read_text(path), path)
    file_type, line = tokens.string('the header File type = "ooTextFile"')
    if file_type not in ("ooTextFile", "ooTextFile short"):
        raise PhoneFormatError(f'expected File type = "ooTextFile", found "{file_type}"', path, line)
    object_class, line = tokens.string('Object class = "TextGrid"')
    if object_class != "TextGrid":
        raise PhoneFormatError(f'expected Object class = "TextGrid", found "{object_class}"', path, line)
    tokens.number("the TextGrid's xmin")
    tokens.number("the TextGrid's xmax")
    tokens.flag()
    n_tiers = tokens.count("the number of tiers")
    tiers: list[tuple[str, str, int, list[Phone]]] = []
    for _ in range(n_tiers):
        kind, line = tokens.string('a tier class "IntervalTier" or "TextTier"')
        name, _ = tokens.string("the tier's name")
        tokens.number("the tier's xmin")
        tokens.number("the tier's xmax")
        n = tokens.count("the number of intervals or points")
        if kind == "IntervalTier":
            tiers.append((kind, name, line, _intervals(tokens, n, path)))
        elif kind == "TextTier":
            for _ in range(n):
                tokens.number("a point's time")
                tokens.string("a point's mark")
            tiers.append((kind, name, line, []))
        else:
            raise PhoneFormatError(f'expected a tier class "IntervalTier" or "TextTier", found "{kind}"', path, line)
    intervals = [t for t in tiers if t[0] == "IntervalTier"]
    if tier is not None:
        chosen = [t for t in intervals if t[1] == tier]
        if not chosen:
            names = ", ".join(repr(t[1]) for t in intervals) or "none"
            raise PhoneFormatError(f"no interval tier named {tier!r} (interval tiers: {names})", path)
    else:
        chosen = [t for t in intervals if t[1].strip().lower() in PHONE_TIERS] or (intervals if len(intervals) == 1 else [])
        if not chosen:
            names = ", ".join(repr(t[1]) for t in intervals) or "none"
            raise PhoneFormatError(f"expected an interval tier named {'/'.join(PHONE_TIERS[:4])} (or say which with "
                                   f"--tier), found interval tiers {names}", path)
    phones = chosen[0][3]
    if not phones:
        raise PhoneFormatError(f"the tier {chosen[0][1]!r} has no intervals", path, chosen[0][2])
    return phones


def _intervals(tokens: _Tokens, n: int, path: Path) -> list[Phone]:
    phones: list[Phone] = []
    last = -math.inf
    for _ in range(n):
        start, line = tokens.number("an interval's xmin")
        end, _ = tokens.number("an interval's xmax")
        text, _ = tokens.string("an interval's text")
        if end < start:
            raise PhoneFormatError(f"expected an interval's xmax >= its xmin, found {start:g} .. {end:g}", path, line)
        if start < 0:  # the stream, and its sound, start at 0
            raise PhoneFormatError(f"expected times from 0 on (the stream starts at 0 s), found an interval at "
                                   f"{start:g} .. {end:g}", path, line)
        if start < last - 1e-9:
            raise PhoneFormatError(f"expected intervals in time order, found one starting at {start:g} before the "
                                   f"previous end {last:g}", path, line)
        last = end
        if end > start:
            phones.append(Phone(text.strip(), start, end))
    return phones


READERS = {".pho": read_pho, ".textgrid": read_textgrid}


def read_phones(path: str | os.PathLike, tier: str | None = None) -> list[Phone]:
    """Phones of a .pho or .TextGrid file (chosen by suffix)."""
    suffix = Path(path).suffix.lower()
    reader = READERS.get(suffix)
    if reader is None:
        raise PhoneFormatError(f"expected a .pho or .TextGrid file, found suffix {suffix or 'none'!r}", path)
    if reader is read_textgrid:
        return read_textgrid(path, tier)
    if tier is not None:
        raise PhoneFormatError("--tier is for TextGrid files", path)
    return reader(path)
