"""How fast each sub-command starts, against a bare Python that imports numpy (issue 23).

Each round runs, in turn: `python -c "import numpy"`, the baseline `python -c "import numpy;
open(STREAM).read()"`, `fapplayer info STREAM`, and `fapplayer COMMAND --help` for every
sub-command; medians over the rounds, ratios taken within each round. The goal: `fapplayer
info` at most 1.3 times the baseline (it reads and checks the stream, which needs numpy).

The package's bytecode is compiled first, as pip does when it installs a wheel (an editable
install under PYTHONDONTWRITEBYTECODE=1 would otherwise compile every module at every start).

    .venv/bin/python benchmarks/bench_startup.py [--rounds N] [--stream S.fap]
"""
from __future__ import annotations

import argparse
import compileall
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer.cli.parser import COMMANDS  # noqa: E402

FAPPLAYER = [sys.executable, "-m", "fapplayer"]


def seconds(argv: list[str]) -> float:
    """Wall time of one run of `argv`, output discarded."""
    t = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - t


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--stream", default=str(ROOT / "streams" / "demo_face.fap"))
    args = parser.parse_args()
    compileall.compile_dir(str(ROOT / "src" / "fapplayer"), quiet=1)
    runs = {
        "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
        "baseline: import numpy; read the stream": [sys.executable, "-c",
                                                    f"import numpy; open({args.stream!r}).read()"],
        "fapplayer info STREAM": [*FAPPLAYER, "info", args.stream],
        "fapplayer --help": [*FAPPLAYER, "--help"],
        **{f"fapplayer {name} --help": [*FAPPLAYER, name, "--help"] for name in COMMANDS},
    }
    env_note = " (PYTHONDONTWRITEBYTECODE set: bytecode compiled above)" if os.environ.get("PYTHONDONTWRITEBYTECODE") else ""
    times: dict[str, list[float]] = {name: [] for name in runs}
    for k in range(args.rounds):
        order = list(runs) if k % 2 == 0 else list(runs)[::-1]
        for name in order:
            times[name].append(seconds(runs[name]))
    base = times["baseline: import numpy; read the stream"]
    print(f"{args.rounds} rounds, medians; ratios to the baseline within each round{env_note}")
    for name, t in times.items():
        ratio = statistics.median(a / b for a, b in zip(t, base))
        mark = f"   {'<=' if ratio <= 1.3 else '>'} 1.3 (goal)" if name == "fapplayer info STREAM" else ""
        print(f"  {name:44s} {1000 * statistics.median(t):7.1f} ms   {ratio:5.2f}x baseline{mark}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
