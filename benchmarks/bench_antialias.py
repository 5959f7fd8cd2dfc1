"""What antialiasing costs on this machine: the Renderer's drawing sizes against pyrender's 4x MSAA (run by hand).

    .venv/bin/python benchmarks/bench_antialias.py [--size 640x480] [--rounds 10] [--face MESH --fdp FDP]

One process holds a Renderer per way of drawing the same face at the same picture size, and
times them in alternating order (ABC CBA ...), so that the machine's drift (tens of per cent
between minutes on a shared machine) falls on all alike:
- "1x": drawn at the picture's size, no antialiasing;
- "1.5x (default)": drawn at 1.5 times the width and height, each 3x3 block averaged to 2x2;
- "2x": drawn at twice the size, each 2x2 block averaged;
- "msaa 4x": pyrender's own way, a 4x multisampled framebuffer resolved by GL.
Each Renderer draws its neutral face again and again (nothing is deformed or uploaded): this
is the GL work alone, read-back included. Prints the CPU time of all threads and the wall time
per frame, each as a ratio to 2x within the same round, and the PSNR of each picture against 2x.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer.cli.args import face_from_args  # noqa: E402
from fapplayer.options import parse_size  # noqa: E402
from fapplayer.output.compare import compare_images  # noqa: E402
from fapplayer.render import Renderer, select_backend  # noqa: E402


def msaa_renderer_class():
    """A TimedRenderer whose drawing is pyrender's 4x multisampled framebuffer, resolved by a GL blit."""
    import pyrender
    from OpenGL.GL import (GL_COLOR_BUFFER_BIT, GL_DRAW_FRAMEBUFFER, GL_LINEAR, GL_READ_FRAMEBUFFER,
                           glBindFramebuffer, glBlitFramebuffer)

    from fapplayer.render.gpu import TimedRenderer, read_rgba

    class Multisampled(TimedRenderer):
        _configure_main_framebuffer = pyrender.Renderer._configure_main_framebuffer

        def read_drawing(self, slot=None):  # one drawing: pyrender's own framebuffers
            width, height = self._main_fb_dims
            glBindFramebuffer(GL_READ_FRAMEBUFFER, self._main_fb_ms)
            glBindFramebuffer(GL_DRAW_FRAMEBUFFER, self._main_fb)
            glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL_COLOR_BUFFER_BIT, GL_LINEAR)
            glBindFramebuffer(GL_READ_FRAMEBUFFER, self._main_fb)
            return read_rgba(width, height)

    return Multisampled


def renderer_drawing(face, size, factor: float | str) -> Renderer:
    """A Renderer of `face` whose GL side draws at `factor` times the size (or 'msaa')."""
    from fapplayer.render.gpu import TimedRenderer

    if factor == "msaa":
        drawing = lambda w, h, _: msaa_renderer_class()(w, h)  # noqa: E731
    else:
        drawing = lambda w, h, _: TimedRenderer(w, h, factor)  # noqa: E731
    renderer = Renderer(face, size, backend="egl", drawing=drawing)
    renderer.render()
    return renderer


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--frames", type=int, default=6, help="frames per way and round (default 6)")
    parser.add_argument("--face")
    parser.add_argument("--fdp")
    args = parser.parse_args()
    size = parse_size(args.size)
    select_backend("egl")
    face = face_from_args(args.face, args.fdp)
    ways = {"1x": 1, "1.5x (default)": 1.5, "2x": 2, "msaa 4x": "msaa"}
    renderers = {name: renderer_drawing(face, size, factor) for name, factor in ways.items()}
    times = {name: [] for name in ways}
    pictures = {}
    for k in range(args.rounds):
        for name in list(ways) if k % 2 == 0 else list(ways)[::-1]:
            r = renderers[name]
            r.make_current()
            cpu, wall = time.process_time(), time.perf_counter()
            for _ in range(args.frames):
                r.redraw()  # draw again, though nothing moved
                pictures[name] = r.render()
            times[name].append(((time.process_time() - cpu) / args.frames, (time.perf_counter() - wall) / args.frames))
    base = np.array(times["2x"])
    print(f"face {face.name!r} at {size[0]}x{size[1]}, EGL, {args.rounds} rounds of {args.frames} frames; "
          "medians, ratios taken within each round")
    for name in ways:
        t = np.array(times[name])
        cpu, wall = 1000 * np.median(t, axis=0)
        print(f"  {name:15s} CPU {cpu:6.1f} ms  wall {wall:6.1f} ms per frame   "
              f"CPU / 2x {np.median(t[:, 0] / base[:, 0]):.3f}  wall / 2x {np.median(t[:, 1] / base[:, 1]):.3f}   "
              f"PSNR against 2x {compare_images(pictures[name], pictures['2x']).psnr:5.1f} dB")
    for r in renderers.values():
        r.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
