"""The viewer's frame rate in headless Chromium on software WebGL (run by hand; not a test).

    .venv/bin/python benchmarks/bench_web.py [--size 640x480] [--seconds 6] [--rounds 2]

The page plays the built-in head driven by the project's demonstration stream (visemes,
expressions, blinks, gaze, head turns: every frame moves), at --size, on SwiftShader (Chromium's
CPU WebGL, as on a machine without a GPU). Measured in the same run, per round:
- "idle": the page's draw loop with nothing moving, the bare three.js cost of the scene: the
  baseline the others are ratios of;
- "playing": the stream played on the page's clock, morph targets applied in JavaScript (the
  page's way) and normals recomputed;
- "playing, shader morph": the same with three's own morphing in the vertex shader (`?morph=shader`);
- "playing, antialias": the page's way with WebGL's multisampling (`?aa=1`; the page leaves it
  off on a software rasteriser, on with a GPU).
Draws per second are the page's requestAnimationFrame draws over --seconds; "pose ms" is the
mean time the page spends posing a frame (mixer, morphs, normals). The machine is shared: the
load average is printed with the figures.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer.stream.demo import demo_stream  # noqa: E402
from fapplayer.web.headless import Chromium, find_chromium  # noqa: E402
from fapplayer.web.server import Viewer, ViewServer  # noqa: E402

CASES = {"idle": "", "playing": "", "playing, shader morph": "&morph=shader", "playing, antialias": "&aa=1"}


def measure(browser: Chromium, url: str, seconds: float, play: bool) -> dict:
    """Open the page and measure its draws per second over `seconds` (playing the stream, or idle)."""
    browser.open(url)
    if play:
        browser.evaluate("window.fapplayer.setTime(0), window.fapplayer.play()")
    browser.evaluate("window.fapplayer.measure(1)")  # warm up: shaders compiled, buffers sent
    result = browser.evaluate(f"window.fapplayer.measure({seconds})")
    browser.evaluate("window.fapplayer.pause()")
    return result


def main() -> int:
    """Print the draws per second of each case, and their ratio to idle."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    if find_chromium() is None:
        print("Chromium is not installed (Debian: apt-get install chromium)", file=sys.stderr)
        return 1
    width, height = (int(x) for x in args.size.split("x"))
    stream = demo_stream()
    print(f"stream: the demonstration stream, {stream.n_frames} frames at {stream.fps:g} fps; page {width}x{height}; "
          f"load average {os.getloadavg()[0]:.2f}")
    server = ViewServer(Viewer(stream=stream))
    server.start()
    runs: dict[str, list[dict]] = {case: [] for case in CASES}
    try:
        with Chromium((width, height)) as browser:
            for _ in range(args.rounds):
                for case, extra in CASES.items():
                    url = f"{server.url}?size={width}x{height}{extra}"
                    runs[case].append(measure(browser, url, args.seconds, play=case != "idle"))
    finally:
        server.shutdown()
    idle = statistics.median(r["fps"] for r in runs["idle"])
    print(f"{'case':26s} {'draws/s':>8s} {'x idle':>7s} {'pose ms':>8s}")
    for case, results in runs.items():
        fps = statistics.median(r["fps"] for r in results)
        pose = statistics.median(r["poseMs"] for r in results)
        print(f"{case:26s} {fps:8.1f} {fps / idle:7.2f} {pose:8.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
