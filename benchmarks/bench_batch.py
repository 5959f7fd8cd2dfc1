"""`fapplayer batch` against sequential `play` of the same streams, in the same run (run by hand).

    .venv/bin/python benchmarks/bench_batch.py [--streams 12] [--frames 50] [--size 640x480]
                                               [--jobs 1,2,3,4] [--threads 1,2] [--rounds 1]

The streams are windows of the project's demonstration stream (visemes, expressions, blinks,
gaze and head motion), each `--frames` long and different. Throughput is output frames over
the wall time of the whole command, set-up included, as a user sees it. Timed, each round:
- "play loop": one `fapplayer play` process per stream, one after the other: what a shell loop
  does today (every run loads the face and starts GL again). The target applies to this one.
- "play in one process": `player.play` on each stream in one Python process, the face loaded
  once: sequential playing with no start-up cost at all, a harder yardstick.
- "batch": `fapplayer batch` with its own split of the cores (`choose_split`).
- the table: `fapplayer batch --jobs J --threads T` for each J x T, to justify the split.
Every batch run renders everything (--force into a fresh folder). The DFFD cache is warmed
first, so that no run pays for building the face's matrices. On a machine shared with other
work the figures drift by tens of per cent within a minute: rounds (--rounds) alternate the
order, and the medians are printed with the load average before and after.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer.batch import choose_split  # noqa: E402
from fapplayer.cores import usable_core_count  # noqa: E402
from fapplayer.stream.demo import demo_stream  # noqa: E402
from fapplayer.stream import FapStream, write_fap  # noqa: E402


def write_streams(folder: Path, count: int, frames: int) -> int:
    """`count` different windows of the demo stream as .fap files; their total frames."""
    demo = demo_stream()
    step = max(1, (demo.n_frames - frames) // max(1, count - 1))
    for k in range(count):
        start = min(k * step, demo.n_frames - frames)
        window = slice(start, start + frames)
        stream = FapStream.from_values(demo.values[window], mask=demo.mask[window], fps=demo.fps, name=f"bench{k}",
                                       highlevel={n: v[window] for n, v in demo.highlevel.items()})
        write_fap(stream, folder / f"utt{k:02d}.fap")
    return count * frames


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + e.get("PYTHONPATH", "")
    return e


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env(), capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{proc.stderr}")
    return time.perf_counter() - t0


def play_loop(streams: list[Path], out: Path, size: str) -> float:
    t0 = time.perf_counter()
    for s in streams:
        timed([sys.executable, "-m", "fapplayer", "play", str(s), "-o", str(out / (s.stem + ".mp4")), "--size", size,
               "--quiet"])
    return time.perf_counter() - t0


def play_in_process(streams: list[Path], out: Path, size: str) -> float:
    code = ("import sys, time; from fapplayer.heads import default_face; from fapplayer.play import play; "
            "t0 = time.perf_counter(); face = default_face(); size = tuple(map(int, sys.argv[2].split('x'))); "
            "[play(s, sys.argv[1] + '/' + s.rsplit('/', 1)[1][:-4] + '.mp4', face=face, size=size, "
            "progress=False) for s in sys.argv[3:]]; print(time.perf_counter() - t0)")
    proc = subprocess.run([sys.executable, "-c", code, str(out), size, *map(str, streams)], env=env(),
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    return float(proc.stdout.strip().splitlines()[-1])


def batch(folder: Path, out: Path, size: str, jobs: int | None = None, threads: int | None = None) -> float:
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "fapplayer", "batch", str(folder), "-o", str(out), "--size", size, "--quiet",
           "--force"]
    if jobs:
        cmd += ["--jobs", str(jobs)]
    if threads:
        cmd += ["--threads", str(threads)]
    return timed(cmd)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--streams", type=int, default=12)
    ap.add_argument("--frames", type=int, default=50, help="frames a stream (default 50: 2 s at 25 fps)")
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--jobs", default="1,2,3,4", help="processes of the table (default 1,2,3,4)")
    ap.add_argument("--threads", default="1,2", help="rasteriser threads of the table (default 1,2)")
    ap.add_argument("--rounds", type=int, default=1)
    args = ap.parse_args()

    cores = usable_core_count()
    split = choose_split(cores)
    table = [(int(j), int(t)) for j in args.jobs.split(",") for t in args.threads.split(",")]
    with tempfile.TemporaryDirectory(prefix="bench_batch-") as tmp:
        tmp = Path(tmp)
        folder = tmp / "streams"
        folder.mkdir()
        frames = write_streams(folder, args.streams, args.frames)
        streams = sorted(folder.glob("*.fap"))
        (tmp / "loop").mkdir()
        (tmp / "inproc").mkdir()
        timed([sys.executable, "-m", "fapplayer", "play", str(streams[0]), "-o", str(tmp / "warm.mp4"), "--size",
               "160x120", "--quiet"])  # the DFFD cache, numba's cache
        load = [os.getloadavg()[0]]
        runs: dict[str, list[float]] = {}
        for r in range(args.rounds):
            plan = [("play loop", lambda: play_loop(streams, tmp / "loop", args.size)),
                    ("play in one process", lambda: play_in_process(streams, tmp / "inproc", args.size)),
                    (f"batch (its split: {split[0]} x {split[1]})", lambda: batch(folder, tmp / "b", args.size))]
            plan += [(f"batch --jobs {j} --threads {t}", lambda j=j, t=t: batch(folder, tmp / "b", args.size, j, t))
                     for j, t in table]
            for name, run in (plan if r % 2 == 0 else plan[::-1]):
                seconds = run()
                runs.setdefault(name, []).append(seconds)
                print(f"  round {r + 1}: {name:34s} {seconds:7.1f} s  {frames / seconds:6.1f} frames/s", flush=True)
        load.append(os.getloadavg()[0])

    rate = {name: frames / statistics.median(s) for name, s in runs.items()}
    base, inproc = rate["play loop"], rate["play in one process"]
    chosen = next(name for name in rate if name.startswith("batch (its split"))
    print(f"\n{args.streams} streams x {args.frames} frames at {args.size}, {cores} cores, "
          f"{args.rounds} round(s), load average {load[0]:.1f} -> {load[1]:.1f}")
    print(f"{'':36s} {'frames/s':>9s} {'x play loop':>12s} {'x in-process':>13s}")
    for name, value in rate.items():
        print(f"{name:36s} {value:9.1f} {value / base:12.2f} {value / inproc:13.2f}")
    print(f"\nbatch with its split: {rate[chosen] / base:.2f}x the play loop (target >= 1.2), "
          f"{rate[chosen] / inproc:.2f}x sequential play in one process")
    return 0


if __name__ == "__main__":
    sys.exit(main())
