"""The player: stream + face -> Animator -> Renderer -> writer.

Usable from Python (`play`) and behind `fapplayer play`. Three things overlap: the Animator and the
renderer's vertex shading run ahead in a thread (their compiled loops release the GIL), drawing
runs in the calling thread, and encoding in the writer's thread and ffmpeg's process. The helper
threads and ffmpeg share one core (cores.py), so that the software rasteriser keeps the others.
"""
from __future__ import annotations

import os
import queue
import re
import threading
import time
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cores import run_on_helper_core
from ..files import check_outputs
from ..output.progress import Progress
from ..output.video import open_writer
from ..heads import default_face
from ..options import DEFAULT_BACKGROUND
from ..render import Renderer
from ..stopping import raise_if_stopped
from ..stream import as_stream
from ..stream.timing import check_length, frame_plan, interpolated



@dataclass
class PlayResult:
    """What a run did and where its time went (seconds; encode overlaps the rest)."""

    output: Path
    frames_rendered: int
    frames_drawn: int  # of the frames rendered, those drawn by GL (the others repeat a picture: nothing moved)
    frames_written: int
    fps: float
    wall_seconds: float  # everything: reading, face set-up, frames, finishing the file
    loop_seconds: float  # from the first frame to the finished file
    deform_seconds: float  # Animator: FAP values -> vertices (in its own thread, overlapped)
    update_seconds: float  # normals, lighting and vertex buffers for the GPU (in the pose thread, overlapped)
    upload_seconds: float  # glBufferSubData of changed parts
    render_seconds: float  # drawing: pyrender's pass, without upload and read-back (Renderer.gl_seconds less those)
    readback_seconds: float  # pixels back from the GPU (the drawing, before it is shrunk)
    encode_seconds: float  # writer thread (shrinking the drawing, ffmpeg pipe, PNG/GIF compression), overlapped
    warnings: list[str] = field(default_factory=list)

    @property
    def frames_per_second(self) -> float:
        """Rendered frames per second of the frame loop (set-up excluded)."""
        return self.frames_rendered / self.loop_seconds if self.loop_seconds > 0 else 0.0


class PosesAhead:
    """Iterate (prepared frame, count) for the frames to show, posed and shaded ahead in a thread.

    The thread runs the Animator and the renderer's CPU half (`Renderer.prepare`: normals,
    lighting, vertex buffers), whose compiled loops release the GIL; the calling thread only
    draws. `deform_seconds` is the Animator's time, spent alongside the drawing.
    """

    def __init__(self, animator, renderer, stream, counts: np.ndarray, ahead: int = 2):
        self.deform_seconds = 0.0
        self._queue: queue.Queue = queue.Queue(maxsize=ahead)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(animator, renderer, stream, counts), name="poses",
                                        daemon=True)
        self._thread.start()

    def _put(self, item) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _run(self, animator, renderer, stream, counts) -> None:
        run_on_helper_core()  # see fapplayer/cores.py
        try:
            shown = np.flatnonzero(counts)  # frames that fall between two output frames are not posed
            frames = animator.frames(stream, only=shown)
            for count in counts[shown]:
                t0 = time.perf_counter()
                pose = next(frames)
                self.deform_seconds += time.perf_counter() - t0
                if not self._put((renderer.prepare(pose.parts), int(count))):
                    return
        except BaseException as exc:  # noqa: BLE001 - re-raised in the consuming thread
            self._put(exc)
            return
        self._put(None)

    def __iter__(self):
        while True:
            item = self._queue.get()
            if item is None:
                return
            if isinstance(item, BaseException):
                raise item
            yield item

    def close(self) -> None:
        """Stop the thread (also when the consumer gave up early)."""
        self._stop.set()
        self._thread.join()


def play(
    stream,
    output: str | os.PathLike,
    *,
    face=None,
    audio: str | os.PathLike | None = None,
    size: tuple[int, int] = (640, 480),
    view: str = "front",
    background: tuple[float, float, float] = DEFAULT_BACKGROUND,
    backend: str | None = None,
    fps: float | None = None,
    progress: bool | None = None,
    animator=None,
    renderer=None,
    max_seconds: float | None = None,
    interpolate: bool = False,
) -> PlayResult:
    """Render a FAP stream (path or FapStream) on a face to `output` (.mp4, .gif, %05d.png).

    `animator` (an Animator of `face`) is used instead of a new one, so that a caller playing
    many streams on one face builds its DFFD set-up once; `renderer` (a Renderer of that face,
    at this size, view and background) likewise keeps its GL context and scene, and is left
    open. `interpolate`: at an output rate other than the stream's, FAP values run linearly
    between the stream's frames (stream.timing.interpolated); by default each frame is held until
    the next. The video may last at most
    `max_seconds` (default `length_limit(stream)`): frame numbers that skip far ahead would
    otherwise make hours of one held picture.
    """
    from ..animate import Animator

    t_start = time.perf_counter()
    inputs = {"the stream": stream if isinstance(stream, (str, os.PathLike)) else None, "the audio": audio}
    check_outputs({"the output": output}, inputs)
    stream = as_stream(stream)
    if animator is not None:
        if face is not None and animator.face is not face:
            raise ValueError("the animator drives another face than `face`")
        face = animator.face
    if face is None:
        face = renderer.face if renderer is not None else default_face()
    check_outputs({"the output": output}, {**inputs, **face.input_files()})
    out_fps, counts = frame_plan(stream, fps)
    check_length(stream, int(counts.sum()) / out_fps, max_seconds)
    if interpolate:  # stream.timing: the values between frames, each output frame posed
        stream = interpolated(stream, out_fps)
        counts = np.ones(stream.n_frames, np.int64)
    size = (int(size[0]), int(size[1]))
    bar = Progress(int((counts > 0).sum()), label="rendering ", enabled=False if progress is False else None)
    # The writer first: a bad output path, size or audio file fails before the slow set-up.
    if renderer is not None:
        check_renderer(renderer, face, size, view, background, backend)
    with open_writer(output, size, out_fps, audio=audio) as writer:
        animator = animator if animator is not None else Animator(face)
        with nullcontext(renderer) if renderer is not None else Renderer(
                face, size, view=view, background=background, backend=backend) as renderer:
            before = renderer_counts(renderer)
            t_loop = time.perf_counter()
            poses = PosesAhead(animator, renderer, stream, counts)
            try:
                # Each drawing is shrunk into its picture in the writer's thread (Drawing.picture).
                for drawing, count in renderer.drawings(poses):
                    raise_if_stopped()  # a stop signal that a library swallowed ends the run here
                    writer.write(drawing.picture, count)
                    bar.update(renderer.frames_rendered)
            finally:
                poses.close()
                bar.close()
            deform = poses.deform_seconds
            counts_now = renderer_counts(renderer)
            stats = {name: counts_now[name] - before[name] for name in before}  # this stream's share
            stats["render_seconds"] = stats.pop("gl_seconds") - stats["upload_seconds"] - stats["readback_seconds"]
    return PlayResult(
        output=writer.path,
        frames_written=writer.frames_written,
        fps=out_fps,
        wall_seconds=time.perf_counter() - t_start,
        loop_seconds=time.perf_counter() - t_loop,
        deform_seconds=deform,
        encode_seconds=writer.encode_seconds,
        warnings=grouped_warnings(list(getattr(stream, "warnings", [])) + list(face.warnings) + list(animator.warnings)
                                  + writer.warnings),
        **stats,
    )


_FAP_NUMBER = re.compile(r"\bFAP (\d+)\b")


def grouped_warnings(messages: list[str], at_least: int = 3) -> list[str]:
    """The warnings with those of one kind about one FAP each (three or more) said once.

    A stream of outer-lip FAPs made ten lines "lip coupling: FAP 4 ... is not sent; it takes the
    value of FAP 51 ..."; they become the first one and the list of the other FAPs alike. The kind
    is the text before the first ': '; a message is about the first FAP it names.
    """
    kinds: dict[str, list[tuple[str, str]]] = {}
    for m in messages:
        kind, sep, rest = m.partition(": ")
        found = _FAP_NUMBER.search(rest)
        if sep and found:
            kinds.setdefault(kind, []).append((m, found.group(1)))
    out, said = [], set()
    for m in messages:
        kind = m.partition(": ")[0]
        group = kinds.get(kind, [])
        if len(group) < at_least or m not in {g for g, _ in group}:
            out.append(m)
        elif kind not in said:
            said.add(kind)
            others = ", ".join(n for _, n in group[1:])
            out.append(f"{group[0][0]} (and likewise for FAPs {others})")
    return out


def check_renderer(renderer, face, size: tuple[int, int], view: str, background, backend: str | None) -> None:
    """A kept Renderer given to `play` must draw what `play` was asked for: else a ValueError saying what differs."""
    if renderer.face is not face:
        raise ValueError("the renderer draws another face than asked for")
    for name, value in {"size": tuple(size), "view": view, "background": tuple(float(c) for c in background[:3])}.items():
        if getattr(renderer, name) != value:
            raise ValueError(f"the renderer draws another {name} than asked for")
    if backend is not None and renderer.backend != backend:
        raise ValueError(f"the renderer uses the {renderer.backend} backend, not {backend}")


def renderer_counts(renderer) -> dict[str, float]:
    """A Renderer's running totals (frames, seconds by stage), to take one stream's share of them."""
    return dict(frames_rendered=renderer.frames_rendered, frames_drawn=renderer.frames_drawn,
                update_seconds=renderer.update_seconds, upload_seconds=renderer.upload_seconds,
                gl_seconds=renderer.gl_seconds, readback_seconds=renderer.readback_seconds)
