"""End-to-end `play` against a bare pyrender loop, in the same run (run by hand).

    .venv/bin/python benchmarks/bench_play.py [--size 640x480] [--frames N] [--face MESH --fdp FDP] [--rounds 15]

The bare loop renders the same meshes (same vertices, vertex colours, textures, blending,
camera) at the same size with the same flags (FLAT: the Renderer lights vertices itself, see
fapplayer/render/lighting.py) through pyrender's Renderer, with nothing deformed, lit, uploaded
or encoded. It is timed three ways, each round:
- "same read-back": the Renderer's own GL work (the picture drawn at 1.5 times its size,
  colour read back as RGBA, the framebuffer's layout, and shrunk; see fapplayer/render/gpu.py),
  all in the drawing thread (play shrinks in its writer's thread: render.Drawing). The ratio is
  then play's overhead alone, against an in-house line of 0.9 (below: on 2 cores without a GPU,
  play's helpers cost about that much CPU).
- "pyrender colour": pyrender's own framebuffers (4x multisampled at the picture's size), colour
  only, read the way pyrender reads it (RGB, which makes Mesa repack every pixel).
- "pyrender as shipped": pyrender's own read-back, what its OffscreenRenderer returns: it also
  resolves, reads and linearises the depth buffer. This is the bare pyrender loop a user would
  write, which issue 12 asks play to keep up with (>= 0.9).

`play` reads a .fap file and writes an mp4 with everything (parse -> FAP values -> DFFD ->
normals and light -> upload -> render -> read-back -> H.264); its frame rate is taken over the
frame loop, from the first frame to the finished file (set-up, that is the DFFD weights and the
GL context, is printed apart). The stream is the project's expression demonstration stream with
its held frames cut out, so that every frame moves and is drawn: the ratio is the per-frame
overhead. The demo stream as it is (whose frames that hold still `play` does not draw again)
is timed too. On a shared machine the speed of both drifts by ±15 % within seconds, so rounds
pair the two back to back in alternating order (ABBA) and the ratio reported is the median of
the rounds' ratios. Prints frames/s of play and of the three bare loops, play's ratio to each
(>= 0.9 against pyrender as shipped; the in-house 0.9 against the same read-back), and the
per-stage split of `play` (median round).

Where the rest of play's time goes on 2 cores without a GPU: CPU, not waiting. Per frame of
the ICT head at 640x480, measured by thread: posing and shading about 5 ms, shrinking and YUV
3.3 ms, x264 3.9 ms, beside the drawing thread's 17-20 ms and the rasteriser's threads; the
drawing thread never waits for the helpers. Tried, paired against play as it is, and left out:
- a second GL context reading back in its own thread, so that the rasteriser draws one frame
  while the drawing thread sends the next (llvmpipe makes any read-back wait for everything sent
  so far, in every context): 1.1-1.27x the bare loop's frames/s, but 0.95-1.00x for play, whose
  helpers already fill the cores that this frees;
- holding the helpers back while the rasteriser's threads run: 0.95x;
- a 1 MB pipe to ffmpeg instead of 64 KB: no change.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer.cli.args import face_from_args  # noqa: E402
from fapplayer.options import parse_size  # noqa: E402
from fapplayer.play.player import play  # noqa: E402
from fapplayer.render import select_backend  # noqa: E402
from fapplayer.stream import write_fap  # noqa: E402


def bare_scene(face, size):
    """The Renderer's scene built with plain pyrender calls: static meshes, same batches, look and camera."""
    import pyrender

    from fapplayer.render.backend import backend_module
    from fapplayer.render.camera import FIELD_OF_VIEW, frame_points
    from fapplayer.render.gpu import draw_batches, draw_key, part_material, texture_of
    from fapplayer.options import DEFAULT_BACKGROUND
    from fapplayer.render.renderer import framing_points
    from fapplayer.render.shading import is_textured, part_alpha

    scene = pyrender.Scene(bg_color=(*DEFAULT_BACKGROUND, 1.0))
    drawn = {name: part for name, part in face.parts.items() if part.role != "hidden"}  # as the Renderer
    keys = {name: draw_key(part, is_textured(part), part_alpha(part)) for name, part in drawn.items()}
    drawing_side = int(max(size) * backend_module("egl").SUPERSAMPLING)
    for names in draw_batches(keys):
        parts, key = [drawn[name] for name in names], keys[names[0]]
        arrays = [part.render_arrays() for part in parts]
        offsets = np.cumsum([0] + [len(a.vertex_index) for a in arrays])
        texture = texture_of(parts[0], drawing_side)[0] if key.texture is not None else None
        prim = pyrender.Primitive(
            positions=np.concatenate([p.vertices[a.vertex_index] for p, a in zip(parts, arrays)]),
            texcoord_0=np.concatenate([a.uv for a in arrays]) if texture is not None else None,
            color_0=np.concatenate([np.tile(np.asarray(p.color, float)[:4], (len(a.vertex_index), 1))
                                    for p, a in zip(parts, arrays)]),
            indices=np.concatenate([np.asarray(a.faces) + k for a, k in zip(arrays, offsets)]),
            material=part_material(texture, key.blend, key.culled),
        )
        scene.add(pyrender.Mesh([prim]))
    w, h = size
    pose, distance = frame_points(framing_points(face), "front", w / h)
    scene.add(pyrender.PerspectiveCamera(yfov=FIELD_OF_VIEW, aspectRatio=w / h, znear=distance * 0.05, zfar=distance * 20), pose=pose)
    return scene


BASELINES = ("same read-back", "pyrender colour", "pyrender as shipped")


def bare_loop(face, size, frames: int, baseline: str = BASELINES[0]) -> float:
    """Frames per second of pyrender alone rendering the face's scene `frames` times (see BASELINES)."""
    import pyrender
    from OpenGL.GL import (GL_COLOR_BUFFER_BIT, GL_DRAW_FRAMEBUFFER, GL_LINEAR, GL_READ_FRAMEBUFFER, GL_RGB,
                           GL_UNSIGNED_BYTE, glBindFramebuffer, glBlitFramebuffer, glReadPixels)

    from fapplayer.render.backend import backend_module
    from fapplayer.render.gpu import TimedRenderer

    class PyrenderColour(pyrender.Renderer):
        """pyrender's framebuffers; colour only, read as pyrender reads it: RGB, rows flipped."""

        def _read_main_framebuffer(self, scene, flags):
            width, height = self._main_fb_dims
            glBindFramebuffer(GL_READ_FRAMEBUFFER, self._main_fb_ms)
            glBindFramebuffer(GL_DRAW_FRAMEBUFFER, self._main_fb)
            glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL_COLOR_BUFFER_BIT, GL_LINEAR)
            glBindFramebuffer(GL_READ_FRAMEBUFFER, self._main_fb)
            pixels = glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE)
            return np.flip(np.frombuffer(pixels, dtype=np.uint8).reshape(height, width, 3), axis=0), None

    # What fapplayer.render.Renderer draws with: vertex-lit colours, into pyrender's offscreen framebuffers.
    flags = pyrender.RenderFlags.FLAT | pyrender.RenderFlags.OFFSCREEN
    scene = bare_scene(face, size)
    platform = backend_module("egl").create_platform(*size)
    platform.init_context()
    platform.make_current()
    if baseline == BASELINES[0]:
        renderer = TimedRenderer(*size, backend_module("egl").SUPERSAMPLING)
    else:
        renderer = {BASELINES[1]: PyrenderColour, BASELINES[2]: pyrender.Renderer}[baseline](*size)
    try:
        for _ in range(3):  # shaders compiled, buffers and textures resident
            renderer.render(scene, flags)
        t0 = time.perf_counter()
        for _ in range(frames):
            renderer.render(scene, flags)
        return frames / (time.perf_counter() - t0)
    finally:
        renderer.delete()
        platform.delete_context()


def demo_stream(frames: int | None, moving_only: bool = False):
    """The demonstration stream of the six expressions (optionally cut or looped to `frames`).

    `moving_only` keeps only the frames whose values differ from the frame before (the stream
    holds each expression for a while), so that every frame has to be drawn anew.
    """
    from fapplayer.stream.demo import expression_stream
    from fapplayer.stream import FapStream

    s = expression_stream()
    values, high = s.held_values(), s.held_highlevel()
    keep = np.arange(s.n_frames)
    if moving_only:
        key = np.column_stack([values, *high.values()])
        keep = np.flatnonzero(np.r_[True, np.any(key[1:] != key[:-1], axis=1)])
    idx = keep[np.arange(frames if frames else len(keep)) % len(keep)]
    sent = np.broadcast_to(s.mask.any(axis=0), (len(idx), s.mask.shape[1]))
    return FapStream.from_values(values[idx], mask=sent, fps=s.fps, name=s.name,
                                 highlevel={k: v[idx] for k, v in high.items()})


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--frames", type=int, default=150, help="stream frames per round (default 150)")
    ap.add_argument("--face")
    ap.add_argument("--fdp")
    ap.add_argument("--rounds", type=int, default=15,
                    help="rounds (default 15: on a shared machine a 9-round median still moved by about 0.03)")
    args = ap.parse_args()
    size = parse_size(args.size)
    select_backend("egl")
    t0 = time.perf_counter()
    face = face_from_args(args.face, args.fdp)
    n_vertices = sum(len(p.vertices) for p in face.parts.values())
    n_triangles = sum(len(p.faces) for p in face.parts.values())
    stream = demo_stream(args.frames, moving_only=True)
    demo = demo_stream(args.frames)
    print(f"face {face.name!r}: {len(face.parts)} parts, {n_vertices} vertices, {n_triangles} triangles "
          f"(loaded in {time.perf_counter() - t0:.1f} s); streams of {stream.n_frames} frames at {stream.fps:g} fps; "
          f"{size[0]}x{size[1]}, EGL")
    bare = {b: [] for b in BASELINES}
    runs, demo_runs = [], []
    with tempfile.TemporaryDirectory() as tmp:
        moving_path, demo_path = Path(tmp) / "moving.fap", Path(tmp) / "expressions.fap"
        write_fap(stream, moving_path)
        write_fap(demo, demo_path)
        order = [BASELINES[0], "moving", BASELINES[1], "demo", BASELINES[2]]
        for k in range(args.rounds):
            for what in order if k % 2 == 0 else order[::-1]:
                if what in bare:
                    bare[what].append(bare_loop(face, size, stream.n_frames, what))
                elif what == "moving":
                    runs.append(play(moving_path, Path(tmp) / f"moving{k}.mp4", face=face, size=size, progress=False))
                else:
                    demo_runs.append(play(demo_path, Path(tmp) / f"demo{k}.mp4", face=face, size=size, progress=False))
            r, d = runs[-1], demo_runs[-1]
            print(f"round {k + 1}: bare " + "  ".join(f"{b} {bare[b][-1]:5.1f}" for b in BASELINES)
                  + f"   play {r.frames_per_second:5.1f} (with set-up {r.frames_rendered / r.wall_seconds:5.1f})"
                  f"   demo stream {d.frames_per_second:5.1f} frames/s", flush=True)
    fps = [r.frames_per_second for r in runs]
    ratios = {b: np.array(fps) / np.array(bare[b]) for b in BASELINES}
    same = ratios[BASELINES[0]]
    k = int(np.argsort(same)[len(same) // 2])  # the median round, by play's overhead
    best, n = runs[k], runs[k].frames_drawn
    demo_ratio = float(np.median([d.frames_per_second / b for d, b in zip(demo_runs, bare[BASELINES[0]])]))
    print()
    print("Every frame of the benchmark stream moves (the demonstration stream's held frames cut out),")
    print("so each is drawn. Medians over the rounds; ratios are taken within each round.")
    print(f"fapplayer play : {np.median(fps):6.1f} frames/s  (mp4, H.264; {best.fps:g} fps stream: "
          f"{np.median(fps) / best.fps:.2f}x real time)")
    for b in BASELINES:
        note = {BASELINES[0]: "  (in-house line 0.9: play's overhead)",
                BASELINES[2]: "  (the bare pyrender loop: >= 0.9)"}.get(b, "")
        print(f"bare, {b:20s}: {np.median(bare[b]):6.1f} frames/s   play / bare {np.median(ratios[b]):6.3f}{note}")
    q1, q3 = np.percentile(same, [25, 75])
    print(f"ratios of the rounds (same read-back): {', '.join(f'{x:.2f}' for x in same)}; "
          f"middle half {q1:.3f} to {q3:.3f}")
    print(f"demo stream as is: {demo_ratio:.3f} of the bare loop (same read-back); "
          f"{demo_runs[0].frames_rendered - demo_runs[0].frames_drawn} of its {demo_runs[0].frames_rendered} frames "
          f"hold still and are not drawn again")
    print(f"play's set-up: {best.wall_seconds - best.loop_seconds:.2f} s  (parse, DFFD weights, GL context; "
          f"the face was loaded once)")
    print()
    print(f"play, per frame (ms), round {k + 1}:")
    print(f"  {'deform (Animator, in the pose thread)':46s} {1000 * best.deform_seconds / n:7.2f}")
    print(f"  {'shade (normals, light, buffers; pose thread)':46s} {1000 * best.update_seconds / n:7.2f}")
    stages = [
        ("upload (glBufferSubData)", best.upload_seconds),
        ("draw (pyrender; triangles to the rasteriser)", best.render_seconds),
        ("read-back (rasteriser's finish, read)", best.readback_seconds),
    ]
    for name, seconds in stages:
        print(f"  {name:46s} {1000 * seconds / n:7.2f}")
    print(f"  {'sum in the render thread':46s} {1000 * sum(s for _, s in stages) / n:7.2f}")
    print(f"  {'shrink + encode (writer thread, ffmpeg)':46s} {1000 * best.encode_seconds / n:7.2f}")
    print(f"  {'wall clock per frame (loop)':46s} {1000 * best.loop_seconds / n:7.2f}")
    print(f"  {'bare loop per frame (same read-back)':46s} {1000 / bare[BASELINES[0]][k]:7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
