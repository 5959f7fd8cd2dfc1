"""`fapplayer visemes` on 1 MB phoneme files: the cost is linear in the file's size (issue 28, group 6).

Run: .venv/bin/python benchmarks/bench_visemes.py [--size BYTES]

Three shapes of file, each at a tenth of the size and at the full size, timed in this run:
- "lines": an ordinary MBROLA .pho, one phone a line (40-120 ms, a pitch target each);
- "one label": one line whose phoneme label is the whole file (SAMPA letters);
- "one IPA label": the same with IPA symbols, matched piece by piece against the table.
A 10,000-character IPA label took 148 s before (the pieces were tried up to the label's end, and
the time grew with the cube of its length). The goal: 1 MB within 10 s for each shape, and the full
size costing about 10 times the tenth (linear); the ratio is what the machine does not change.
"""
from __future__ import annotations

import argparse
import random
import tempfile
import time
from pathlib import Path

from fapplayer import speech
from fapplayer.speech.coarticulation import check_length

PHONES = ["a", "e", "i", "o", "u", "p", "b", "m", "t", "d", "s", "z", "k", "g", "n", "l", "r", "f", "v", "_"]


def pho_lines(size: int) -> str:
    rng = random.Random(1)
    out, n = [], 0
    while n < size:
        line = f"{rng.choice(PHONES)} {rng.randint(40, 120)} 50 {rng.randint(90, 140)}\n"
        out.append(line)
        n += len(line)
    return "".join(out)


def one_label(size: int, symbols: str) -> str:
    return (symbols * (size // len(symbols) + 1))[: size - 5] + " 100\n"


def visemes(path: Path, out: Path) -> float:
    """What `fapplayer visemes PATH -o OUT --max-seconds 1e6` does, timed (seconds)."""
    t0 = time.perf_counter()
    phones = speech.read_phones(path)
    check_length(phones, max_seconds=1e6)
    stream = speech.phones_stream(phones, 25.0, max_seconds=1e6)
    from fapplayer.stream import write_fap

    write_fap(stream, out)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1_000_000, help="bytes of the full-size file (default 1 MB)")
    size = parser.parse_args().size
    shapes = {"lines": pho_lines, "one label": lambda n: one_label(n, "aeiou"), "one IPA label": lambda n: one_label(n, "ʃtʁaɪ")}
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        warm = Path(tmp) / "warm.pho"  # imports and first calls out of the timings
        warm.write_text(pho_lines(2000), encoding="utf-8")
        visemes(warm, warm.with_suffix(".fap"))
        for name, make in shapes.items():
            times = []
            for n in (size // 10, size):
                path = Path(tmp) / f"{name.replace(' ', '_')}_{n}.pho"
                path.write_text(make(n), encoding="utf-8")
                times.append(visemes(path, path.with_suffix(".fap")))
            worst = max(worst, times[1])
            print(f"{name:14s} {size // 10:>9,} bytes {times[0]:7.2f} s   {size:>9,} bytes {times[1]:7.2f} s   "
                  f"ratio {times[1] / times[0]:5.1f} (linear: 10)")
    print(f"slowest full-size file: {worst:.2f} s (goal: within 10 s) -> {'met' if worst <= 10 else 'NOT met'}")


if __name__ == "__main__":
    main()
