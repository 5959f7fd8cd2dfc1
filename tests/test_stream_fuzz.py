"""Mutated real streams either read or raise FapFormatError, nothing else (no numpy warnings either)."""
from __future__ import annotations

import random
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED

from fapplayer import FapFormatError
from fapplayer.mpeg4 import N_FAPS
from fapplayer.stream import FapStream, parse_fap

OWN = Path(__file__).resolve().parents[1] / "streams"
TOKENS = ["", "0", "1", "-", "--1", "1-2", "x", "1e999", "-1e-999", "nan", "inf", "1.5", "-0", "+3",
          "99999999999999999999999", "9007199254740993", "#", "# c", "\t", "\r\n", "\n", "\r", "0x1f",
          "\x00", "\xff", "\u00e9", "1_0", "2.1", ".", "e5", " "]


def sources() -> list[bytes]:
    paths = sorted(SHARED.glob("streams/*.fap")) + sorted(OWN.glob("*.fap"))
    if not paths:
        pytest.skip("no streams to mutate")
    # keep it quick: the header and at most 30 frames of each
    return [b"\n".join(p.read_bytes().split(b"\n")[:61]) + b"\n" for p in paths]


def mutate_bytes(rng: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.choice([0, 0, 1, 1, 2, 3])
        i = rng.randrange(len(b) + 1)
        if op == 0 and b:
            b[min(i, len(b) - 1)] = rng.randrange(256)
        elif op == 1:
            b[i:i] = bytes([rng.randrange(256)])
        elif op == 2:
            del b[i : i + rng.randint(1, 8)]
        else:
            b = b[:i]  # truncated
    return bytes(b)


def mutate_tokens(rng: random.Random, data: bytes, *, values_only: bool = False) -> bytes:
    lines = data.decode("latin-1").split("\n")
    for _ in range(rng.randint(1, 3)):
        op = rng.choice([0, 0, 0, 1, 2] if values_only else [0, 0, 0, 1, 2, 3, 4])
        # value lines are 2, 4, ...: mutating only them reaches deeper than the mask checks
        k = 2 * rng.randrange(1, max(2, len(lines) // 2)) if values_only else rng.randrange(len(lines))
        k = min(k, len(lines) - 1)
        tokens = lines[k].split(" ")
        if op == 0:
            tokens[rng.randrange(len(tokens))] = rng.choice(TOKENS)
        elif op == 1:
            tokens.insert(rng.randrange(len(tokens) + 1), rng.choice(TOKENS))
        elif op == 2 and len(tokens) > 1:
            del tokens[rng.randrange(len(tokens))]
        elif op == 3:
            lines.insert(k, lines[rng.randrange(len(lines))])  # a line repeated
            continue
        else:
            del lines[k]
            continue
        lines[k] = " ".join(tokens)
    return "\n".join(lines).encode("latin-1")


def check(data: bytes) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy warning would be a bug of ours too
        try:
            s = parse_fap(data, source="fuzz.fap")
        except FapFormatError as e:
            assert e.path == "fuzz.fap" and e.line is not None and e.line >= 1 and e.reason
            assert "\n" not in e.user_message()
            return
    assert isinstance(s, FapStream)
    n = s.n_frames
    assert s.values.shape == (n, N_FAPS) and s.mask.shape == (n, N_FAPS) and s.frame_numbers.shape == (n,)
    assert np.isfinite(s.values).all() and not s.values[~s.mask].any()
    assert all(v.shape == (n,) and v.dtype == np.int64 for v in s.highlevel.values())


MUTATIONS = {
    "bytes": mutate_bytes,
    "tokens": mutate_tokens,
    "value tokens": lambda rng, data: mutate_tokens(rng, data, values_only=True),
}


@pytest.mark.parametrize("kind", sorted(MUTATIONS))
def test_fuzzed_streams_read_or_raise_fap_format_error(kind):
    rng = random.Random(20261212)
    originals = sources()
    for _ in range(1500):
        check(MUTATIONS[kind](rng, rng.choice(originals)))


def test_fuzz_mutations_do_reach_errors_and_successes():
    """The mutations are not all caught by the first check (or all harmless)."""
    rng = random.Random(7)
    originals = sources()
    reasons, read = set(), 0
    for _ in range(300):
        try:
            parse_fap(mutate_tokens(rng, rng.choice(originals)))
            read += 1
        except FapFormatError as e:
            reasons.add(e.reason.split(":")[0].split(",")[0][:25])
    # Without ../shared only the project's own, densely masked streams are mutated, and few of
    # their mutations still read: the bar is "some", not "many".
    assert read >= 3 and len(reasons) >= 5, (read, reasons)
