"""Phones with their times, and the table that turns them into MPEG-4 visemes.

The table is data, `data/phoneme_visemes.csv`: one row per (alphabet, phoneme) with the viseme
and the source of the choice. Four alphabets: eSpeak NG's English mnemonics ("espeak-en"), IPA
(eSpeak NG's other languages, aligners), SAMPA (MBROLA .pho) and ARPAbet (English aligners).
A row's viseme is a number (0 sil .. 14 ou), "A+B" for a diphthong (its first half shows A,
its second half B) or "-" for a sound with no mouth shape of its own (h, the glottal stop):
that phone is left to its neighbours by the coarticulation. A phoneme the table lacks is shown
as FALLBACK_VISEME, with one warning naming every such phoneme.
"""
from __future__ import annotations

import unicodedata
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import FapplayerError
from ..mpeg4 import VISEMES
from ..mpeg4.profiles import read_data_table

DATA = Path(__file__).parent / "data"
ALPHABETS = ("espeak-en", "ipa", "sampa", "arpabet")
#: A phoneme the table does not know is shown as this viseme (11 E: a mid, unrounded opening,
#: the least wrong guess for an unknown speech sound).
FALLBACK_VISEME = 11
#: The viseme of a phone with no shape of its own ("-" in the table).
NO_SHAPE = -1
SILENCE = 0

# IPA marks that do not change the viseme: length, stress, syllabicity, aspiration, ties...
_IPA_MARKS = set("ːˑˈˌʰʲʷˠˤ˞ʼ-‿͜͡.")


@dataclass(frozen=True)
class Phone:
    """One phone: its label in some alphabet and its time span in seconds."""

    label: str
    start: float
    end: float


@dataclass(frozen=True)
class Segment:
    """A phone as a mouth shape: viseme number (or NO_SHAPE) over a time span in seconds."""

    viseme: int
    start: float
    end: float
    label: str

    @property
    def centre(self) -> float:
        """The middle of the segment."""
        return 0.5 * (self.start + self.end)


@dataclass(frozen=True)
class TableRow:
    """One row of the phoneme table."""

    alphabet: str
    phoneme: str
    visemes: tuple[int, ...]  # one, two for a diphthong; (NO_SHAPE,) for "-"
    source: str


def _parse_visemes(text: str, path: Path, line: int) -> tuple[int, ...]:
    if text.strip() == "-":
        return (NO_SHAPE,)
    try:
        numbers = tuple(int(t) for t in text.split("+"))
    except ValueError:
        numbers = ()
    if not 1 <= len(numbers) <= 2 or not all(0 <= n < len(VISEMES) for n in numbers):
        raise FapplayerError(f"expected a viseme 0-14, A+B or -, found {text!r}", path, line)
    return numbers


def load_table(path: str | Path = DATA / "phoneme_visemes.csv") -> dict[tuple[str, str], TableRow]:
    """Read a phoneme table (alphabet,phoneme,viseme,source; '#' comment lines)."""
    path = Path(path)
    table: dict[tuple[str, str], TableRow] = {}
    for line, row in read_data_table(path, ["alphabet", "phoneme", "viseme", "source"]):
        if len(row) != 4:
            raise FapplayerError(f"expected 4 fields alphabet,phoneme,viseme,source, found {row!r}", path, line)
        alphabet, phoneme, viseme, source = row
        if alphabet not in ALPHABETS:
            raise FapplayerError(f"expected an alphabet of {', '.join(ALPHABETS)}, found {alphabet!r}", path, line)
        if not source.strip():
            raise FapplayerError(f"phoneme {phoneme!r} has no source", path, line)
        if (alphabet, phoneme) in table:
            raise FapplayerError(f"{alphabet} phoneme {phoneme!r} is given twice", path, line)
        table[(alphabet, phoneme)] = TableRow(alphabet, phoneme, _parse_visemes(viseme, path, line), source.strip())
    return table


TABLE = load_table()
#: The longest IPA phoneme of the table, in characters: a label is matched piece by piece, each
#: piece at most this long, so that the cost stays linear in the label (a 10,000-character label
#: took 148 s when every piece was tried up to the label's end).
_LONGEST_IPA = max(len(p) for a, p in TABLE if a == "ipa")


def _strip_ipa(label: str) -> str:
    decomposed = unicodedata.normalize("NFD", label)
    return "".join(c for c in decomposed if not unicodedata.combining(c) and c not in _IPA_MARKS)


def lookup(label: str, alphabet: str) -> tuple[int, ...] | None:
    """The viseme(s) of one phoneme label, or None when the table does not know it."""
    row = TABLE.get((alphabet, label))
    if row is not None:
        return row.visemes
    if not label.strip():  # an unlabelled interval, in any alphabet
        return (SILENCE,)
    if alphabet == "arpabet":
        row = TABLE.get((alphabet, label.upper().rstrip("012")))
        return row.visemes if row else None
    if alphabet == "sampa":
        bare = label.replace('"', "").replace("%", "")
        row = TABLE.get((alphabet, bare)) or TABLE.get((alphabet, bare.rstrip(":")))
        return row.visemes if row else None
    if alphabet == "ipa":
        return _lookup_ipa(label)
    return None


def _lookup_ipa(label: str) -> tuple[int, ...] | None:
    bare = _strip_ipa(label)
    if not bare:  # a mark alone (eSpeak NG reports Russian palatalisation "ʲ" so): no shape
        return (NO_SHAPE,)
    row = TABLE.get(("ipa", bare))
    if row is not None:
        return row.visemes
    # A sequence of symbols (eSpeak NG's diphthongs "aɪ", "oʊ", clusters): longest matches first;
    # a sequence shows its first and its last shape.
    parts, i = [], 0
    while i < len(bare):
        for j in range(min(len(bare), i + _LONGEST_IPA), i, -1):
            row = TABLE.get(("ipa", bare[i:j]))
            if row is not None:
                parts.extend(row.visemes)
                i = j
                break
        else:
            return None
    shaped = [v for v in parts if v != NO_SHAPE] or [NO_SHAPE]
    return (shaped[0],) if len(shaped) == 1 or shaped[0] == shaped[-1] else (shaped[0], shaped[-1])


def guess_alphabet(labels: Iterable[str]) -> str:
    """The alphabet under which the fewest of `labels` are unknown (SAMPA, ARPAbet, IPA, eSpeak)."""
    distinct = set(labels)
    order = ("sampa", "arpabet", "ipa", "espeak-en")
    return min(order, key=lambda a: (sum(lookup(x, a) is None for x in distinct), order.index(a)))


def to_segments(phones: Sequence[Phone], alphabet: str, warnings: list[str] | None = None) -> list[Segment]:
    """Visemes of phones: diphthongs split in two halves, unknown phonemes as FALLBACK_VISEME (one warning)."""
    if alphabet not in ALPHABETS:
        raise FapplayerError(f"unknown phoneme alphabet {alphabet!r}: expected one of {', '.join(ALPHABETS)}")
    segments: list[Segment] = []
    unknown: dict[str, None] = {}  # in order of appearance (a list's `in` made many unknowns quadratic)
    known: dict[str, tuple[int, ...] | None] = {}
    for p in phones:
        if p.label not in known:
            known[p.label] = lookup(p.label, alphabet)
        visemes = known[p.label]
        if visemes is None:
            unknown.setdefault(p.label)
            visemes = (FALLBACK_VISEME,)
        if len(visemes) == 2:
            middle = 0.5 * (p.start + p.end)
            segments.append(Segment(visemes[0], p.start, middle, p.label))
            segments.append(Segment(visemes[1], middle, p.end, p.label))
        else:
            segments.append(Segment(visemes[0], p.start, p.end, p.label))
    if unknown and warnings is not None:
        fallback = VISEMES[FALLBACK_VISEME]
        warnings.append(f"{len(unknown)} phoneme(s) not in the {alphabet} viseme table, shown as viseme "
                        f"{fallback.number} {fallback.name}: {' '.join(repr(u[:40]) for u in list(unknown)[:12])}"
                        + (" ..." if len(unknown) > 12 else ""))
    return segments
