"""The worker's side: render one job with `player.play`, the faces kept loaded between jobs.

The same function runs in a local pool process and in a Dask worker. A face and its Animator
(its DFFD matrices) are built the first time a process plays on that face and kept, keyed by
the face's files, so that the next streams on that face only play. The Renderer (GL context,
scene, textures: about 0.75 s to start on the ICT head at 640x480, more than a short clip takes
to draw) is kept too, for the last face, size, view and background asked for. Importing this module does
not load GL: the rasteriser's thread count (LP_NUM_THREADS) is read by Mesa when GL starts, so
it is set before the first job plays (`prepare_process`).
"""
from __future__ import annotations

import atexit
import os
import sys
import tempfile
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

from ..errors import BackendError, FapplayerError
from ..files import file_identity

#: Faces (with their Animators) a process keeps; a corpus usually has one or a few.
FACES_KEPT = 4

_animators: OrderedDict = OrderedDict()
_renderer: list = []  # [Renderer]: the one kept, for jobs that draw the same as the last
# A Dask worker may run several tasks in threads: GL contexts and the kept Animators are used
# by one job at a time.
_lock = threading.Lock()


@dataclass
class Job:
    """What a worker needs to render one item (picklable; paths as the worker sees them)."""

    index: int
    stream: Path
    output: Path
    audio: Path | None
    face: Path | None
    fdp: Path | None
    size: tuple[int, int]
    view: str
    background: tuple[float, float, float]
    fps: float | None
    backend: str | None = None
    threads: int | None = None  # LP_NUM_THREADS for this process; None: Mesa's default (every core)
    # Set when the worker does not see the client's files: the inputs travel with the job and
    # the video comes back in the result instead of being written to `output`.
    stream_data: bytes | None = None
    audio_data: bytes | None = None
    attempts: int = 0
    # The SHA-256 of the stream's bytes the batch planned and records: the worker renders those
    # bytes or none (a stream rewritten since is refused, not recorded under the old hash).
    stream_sha256: str | None = None

    @property
    def face_key(self) -> tuple[str | None, str | None]:
        """Jobs with the same key share a kept face."""
        return (None if self.face is None else str(self.face), None if self.fdp is None else str(self.fdp))


def gl_started() -> bool:
    """Whether this process has loaded OpenGL (LP_NUM_THREADS can no longer change)."""
    return "OpenGL" in sys.modules or "pyrender" in sys.modules


def prepare_process(threads: int | None) -> None:
    """Give Mesa's rasteriser `threads` threads, if GL has not started in this process yet."""
    if threads and not gl_started():
        os.environ["LP_NUM_THREADS"] = str(int(threads))


def _animator(face: Path | None, fdp: Path | None):
    """The kept Animator of a face, built (face loaded, DFFD matrices made or read) on first use."""
    from ..animate import Animator
    from ..heads import default_face
    from ..face.io import load_face

    key = (None if face is None else file_identity(face), None if fdp is None else file_identity(fdp))
    animator = _animators.get(key)
    if animator is None:
        if face is None and fdp is not None:
            raise FapplayerError("an FDP file needs its face mesh (--face)", fdp)
        animator = Animator(default_face() if face is None else load_face(face, fdp))
        _animators[key] = animator
        while len(_animators) > FACES_KEPT:
            _animators.popitem(last=False)
    _animators.move_to_end(key)
    animator.clear_warnings()
    return animator


def _kept_renderer(face, job: Job):
    """The kept Renderer if it draws `face` as the job asks (player.check_renderer), else a new one kept in its place."""
    from ..play.player import check_renderer
    from ..render import Renderer

    if _renderer:
        try:
            check_renderer(_renderer[0], face, job.size, job.view, job.background, job.backend)
            return _renderer[0]
        except ValueError:
            drop_renderer()
    renderer = Renderer(face, job.size, view=job.view, background=job.background, backend=job.backend)
    _renderer.append(renderer)
    return renderer


def drop_renderer() -> None:
    """Close the kept Renderer, if any (also when the process ends: before the interpreter tears GL down)."""
    while _renderer:
        renderer = _renderer.pop()
        try:
            renderer.close()
        except Exception:  # noqa: BLE001 - a broken context is dropped all the same
            pass


atexit.register(drop_renderer)


def render_job(job: Job) -> dict:
    """Play one job; returns its status as plain data ("ok" with frames, or "failed" with one line)."""
    with _lock:
        prepare_process(job.threads)
        t0 = time.perf_counter()
        try:
            result = _play(job)
        except FapplayerError as exc:
            result = {"status": "failed", "error": exc.user_message()}
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:  # a bug of ours: the other items go on, its message is kept
            message = f"{type(exc).__name__}: {exc}".splitlines()[0]
            result = {"status": "failed", "error": f"internal error: {message}"}
        result.update(seconds=round(time.perf_counter() - t0, 3), worker=f"{os.uname().nodename}:{os.getpid()}")
        return result


def _planned_stream(job: Job):
    """The job's stream, parsed from the bytes the batch planned (read here when they did not travel with the job)."""
    import hashlib

    from ..errors import FapFormatError, read_input
    from ..stream import parse_fap

    data = job.stream_data
    if data is None:
        data = read_input(job.stream, FapFormatError, "a .fap stream")
    if job.stream_sha256 is not None and hashlib.sha256(data).hexdigest() != job.stream_sha256:
        raise FapplayerError("changed since the batch read it: run the batch again to render what it holds now",
                             job.stream)
    return parse_fap(data, source=str(job.stream))


def _play(job: Job) -> dict:
    from ..play.player import play
    from .report import face_source_stats

    animator = _animator(job.face, job.fdp)
    renderer = _kept_renderer(animator.face, job)
    options = dict(size=job.size, view=job.view, background=job.background, backend=job.backend, fps=job.fps,
                   progress=False, animator=animator, renderer=renderer)
    try:
        stream = _planned_stream(job)
        if job.stream_data is None:
            result = play(stream, job.output, audio=job.audio, **options)
            video = None
        else:
            with tempfile.TemporaryDirectory(prefix="fapplayer-batch-") as tmp:
                audio = None
                if job.audio_data is not None:
                    audio = Path(tmp) / ("audio" + (job.audio.suffix if job.audio else ".wav"))
                    audio.write_bytes(job.audio_data)
                out = Path(tmp) / job.output.name
                result = play(stream, out, audio=audio, **options)
                video = out.read_bytes()
    except FapplayerError as exc:
        if isinstance(exc, BackendError):  # GL failed: the context may be broken
            drop_renderer()
        raise  # a bad input or output leaves the renderer as good as any frame does
    except BaseException:
        drop_renderer()  # a bug of ours, or a stop, half-way through a frame
        raise
    finally:
        if _renderer and _renderer[0] is renderer:
            renderer.release()  # the next job may run in another thread (Dask)
    inputs, absent = face_source_stats(animator.face)
    status = {"status": "ok", "frames": result.frames_written, "frames_rendered": result.frames_rendered,
              "warnings": result.warnings, "inputs": inputs, "absent": absent}
    if video is not None:
        status["video"] = video
    return status
