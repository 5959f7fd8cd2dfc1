"""Video writers: mp4 (H.264, optional AAC audio), PNG sequences and animated GIFs.

Every writer works into a temporary name beside the target and renames at the end, so a run that
fails or is interrupted leaves nothing partial behind. Frames are handed to a writer thread
through a small queue: ffmpeg (a subprocess) and PNG/GIF compression run while the next frame
renders.
"""
from __future__ import annotations

import os
import queue
import re
import subprocess
import tempfile
import threading
import time
import wave
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..cores import helper_core, run_on_helper_core, start_as_helper, usable_core_count
from ..errors import FapplayerError, OutputError, write_failure
from ..files import check_writable, is_pattern, pattern_number
from ..options import check_fps
from ..partials import claim_partial, commit_partial, drop_partial, make_parents, remove_made
from ..stopping import child_dying_with_parent, raise_if_stopped

QUEUE_FRAMES = 4  # enough to ride over an encoder hiccup, small enough to stay in cache
# veryfast with the cheapest sub-pixel refinement and diamond motion search: encoding shares the
# cores with the software rasteriser, and these two settings took 16 % of x264's CPU off a frame
# (2.53 -> 2.12 ms at 640x480, inside `play`) for a file 4 % larger at crf 18 (PSNR against
# the frames 53.4 dB instead of 54.3: both far past visible loss).
H264_OPTIONS = ["-preset", "veryfast", "-x264-params", "subme=1:me=dia", "-crf", "18", "-movflags", "+faststart"]


def x264_threads() -> int:
    """Encoder threads: one when ffmpeg shares the helpers' single core (cores.py), else half the cores.

    x264's default (1.5 per core) on 2 cores wakes three frame threads that keep preempting the
    rasteriser's; at these sizes one thread encodes many times faster than frames are drawn.
    """
    if helper_core() is not None:
        return 1
    return max(1, usable_core_count() // 2)


def output_kind(path: str | os.PathLike) -> str:
    """"mp4", "gif" or "png-sequence" (a path with a %d pattern), from the output path."""
    text = str(path)
    if is_pattern(text):
        if not text.lower().endswith(".png"):
            raise OutputError("a frame sequence must be PNG files (e.g. frames/%05d.png)", text)
        return "png-sequence"
    suffix = Path(text).suffix.lower()
    if suffix in (".mp4", ".m4v", ".mov"):
        return "mp4"
    if suffix == ".gif":
        return "gif"
    raise OutputError(f"unknown output type {suffix or '(none)'!r}: expected .mp4, .gif or a PNG pattern like frames/%05d.png", text)


def audio_duration(path: str | os.PathLike) -> float:
    """Length in seconds of an audio file (WAV read directly, anything else through ffmpeg)."""
    p = Path(path)
    if not p.is_file():
        raise OutputError("audio file not found", p)
    try:
        with wave.open(str(p), "rb") as w:
            rate, frames = w.getframerate(), w.getnframes()
    except (wave.Error, EOFError):
        pass  # e.g. float WAV, which the wave module does not read: ask ffmpeg
    else:
        if rate <= 0:
            raise OutputError(f"the WAV header gives a sample rate of {rate} Hz: not a playable sound track", p)
        return frames / float(rate)
    from imageio_ffmpeg import get_ffmpeg_exe

    cmd, dying = child_dying_with_parent([get_ffmpeg_exe(), "-hide_banner", "-i", str(p)])
    proc = subprocess.run(cmd, capture_output=True, text=True, **dying)
    m = re.search(r"Duration: (\d+):(\d+):(\d+(?:\.\d+)?)", proc.stderr)
    if not m or "Audio:" not in proc.stderr:
        raise OutputError("not a readable audio file (expected a WAV with an audio stream)", p)
    h, mnt, s = m.groups()
    return int(h) * 3600 + int(mnt) * 60 + float(s)


def audio_warning(audio_seconds: float, video_seconds: float, fps: float) -> str | None:
    """The reconciliation message when audio and video lengths differ by more than a frame."""
    if abs(audio_seconds - video_seconds) <= 1.0 / fps:
        return None
    if audio_seconds < video_seconds:
        return (f"audio is shorter than the video ({audio_seconds:.2f} s < {video_seconds:.2f} s): "
                "silence fills the rest")
    return (f"video is shorter than the audio ({video_seconds:.2f} s < {audio_seconds:.2f} s): "
            f"the audio is cut at {video_seconds:.2f} s")


class _Abort(BaseException):
    """Marks a writer stopped on purpose, so that its thread drops what is still queued."""


class FrameWriter:
    """Base: a writer thread fed through a queue; `write(frame, repeat)`, `close()`, `abort()`."""

    def __init__(self, path: str | os.PathLike, size: tuple[int, int], fps: float):
        self.path = Path(path)
        self.size = (int(size[0]), int(size[1]))
        self.fps = check_fps(fps)
        self.frames_written = 0  # output frames (repeats counted)
        self.encode_seconds = 0.0  # time the writer thread spent making (callable frames), encoding and writing
        self.warnings: list[str] = []
        self._queue: queue.Queue = queue.Queue(maxsize=QUEUE_FRAMES)
        self._error: BaseException | None = None
        self._closed = False
        self._aborted = threading.Event()
        check_writable(self.path)  # before any frame is made: a GIF would otherwise fail at the very end
        self._made = make_parents(self.path)  # removed again if the writer fails
        try:
            self._start()
        except BaseException:
            self._discard()
            remove_made(self._made)
            raise
        self._thread = threading.Thread(target=self._run, name=f"writer:{self.path.name}", daemon=True)
        self._thread.start()

    @property
    def thread_id(self) -> int | None:
        """The native id of the writer's thread (where encoding runs: cores.py pins it)."""
        return self._thread.native_id

    @property
    def encoder_pid(self) -> int | None:
        """The process id of the encoder (ffmpeg) this writer feeds, if it has one."""
        return None

    # -- to implement -----------------------------------------------------------------------
    def _start(self) -> None:
        """Open the temporary output."""

    def _encode(self, frame: np.ndarray, repeat: int) -> None:
        """Write one frame `repeat` times (in the writer thread)."""
        raise NotImplementedError

    def _finish(self) -> None:
        """Complete the temporary output and move it into place."""

    def _discard(self) -> None:
        """Remove everything temporary."""

    def _end_encoder(self) -> None:
        """Kill the encoder process, if any, so that nothing waits on it (abort)."""

    # -- common -------------------------------------------------------------------------------
    def _run(self) -> None:
        run_on_helper_core()  # see fapplayer/cores.py
        while True:
            try:
                # Polled, not only signalled: `abort` must end this thread even when a stop
                # signal, raised at a random point of the producer, lost a queue notification.
                item = self._queue.get(timeout=0.1)
            except queue.Empty:
                if self._aborted.is_set():
                    return
                continue
            if item is None or self._aborted.is_set():
                return
            if self._error is not None:
                continue  # drain so the producer never blocks after a failure
            frame, repeat = item
            t0 = time.perf_counter()
            try:
                if callable(frame):
                    frame = frame()
                    self._check_frame(frame)
                self._encode(frame, repeat)
            except BaseException as exc:  # noqa: BLE001 - handed to the producer thread
                self._error = exc
            self.encode_seconds += time.perf_counter() - t0

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            raise write_failure(self._error, self.path)

    def write(self, frame: np.ndarray | Callable[[], np.ndarray], repeat: int = 1) -> None:
        """Queue an (h, w, 3) uint8 frame shown for `repeat` output frames (0: dropped); do not change it afterwards.

        `frame` may also be a function that makes the frame, called once in the writer's thread
        (`play` passes render.Drawing.picture: the shrink of a supersampled drawing then runs
        there, off the thread that draws).
        """
        if self._closed:
            raise OutputError("writer is closed", self.path)
        self._raise_if_failed()
        if not callable(frame):
            self._check_frame(frame)
        if repeat <= 0:
            return
        # Neither copied nor made contiguous here, in the drawing thread: Renderer.render returns
        # a read-only view of each frame's own read-back buffer, and the writer's thread reads it.
        self._queue.put((frame, int(repeat)))
        self.frames_written += int(repeat)

    def _check_frame(self, frame: np.ndarray) -> None:
        h, w = frame.shape[:2]
        if (w, h) != self.size or frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise OutputError(f"frame must be {self.size[1]}x{self.size[0]}x3 uint8, got {frame.shape} {frame.dtype}", self.path)

    def _stop_thread(self) -> None:
        self._queue.put(None)
        self._thread.join()

    def close(self) -> Path:
        """Finish writing and rename the output into place; returns its path."""
        if self._closed:
            return self.path
        self._closed = True
        self._stop_thread()
        try:
            self._raise_if_failed()
            if self.frames_written == 0:
                raise OutputError("no frames to write", self.path)
            raise_if_stopped()  # stopping.py: nothing moves into place after a stop signal
            self._finish()
        except BaseException as exc:
            self._discard()
            remove_made(self._made)
            if isinstance(exc, OSError) and not isinstance(exc, FapplayerError):
                raise write_failure(exc, self.path) from None
            raise
        return self.path

    def abort(self) -> None:
        """Stop and leave nothing behind (without waiting on the queue or on the encoder: see `_run`)."""
        if self._closed:
            return
        self._closed = True
        self._error = self._error or _Abort()
        self._aborted.set()
        self._end_encoder()  # a write blocked on ffmpeg's pipe fails at once
        self._thread.join(timeout=5.0)
        self._discard()
        remove_made(self._made)

    def __enter__(self) -> "FrameWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class Mp4Writer(FrameWriter):
    """H.264 yuv420p mp4 with +faststart through imageio-ffmpeg's bundled ffmpeg; AAC audio."""

    def __init__(self, path, size, fps, audio: str | os.PathLike | None = None):
        self.audio = None if audio is None else Path(audio)
        if size[0] % 2 or size[1] % 2:
            raise OutputError(f"H.264 yuv420p needs an even width and height, got {size[0]}x{size[1]}", path)
        if self.audio is not None:
            self.audio_seconds = audio_duration(self.audio)
        super().__init__(path, size, fps)

    @property
    def encoder_pid(self) -> int | None:
        """The process id of this writer's ffmpeg."""
        return self._ffmpeg.pid

    def _start(self) -> None:
        from fractions import Fraction

        from imageio_ffmpeg import get_ffmpeg_exe

        from .yuv import COLOR_TAGS, Yuv420  # compiled code (numba): loaded when a video is written

        self._tmp = claim_partial(self.path, exclusive=True)
        self._muxed = None
        rate = Fraction(self.fps).limit_denominator(1001)
        # Frames arrive as yuv420p (converted in the writer's thread, see yuv.py): ffmpeg only encodes.
        self._yuv = Yuv420(self.size)
        # The colour tags go on the input: given only to the encoder, primaries and transfer are dropped.
        cmd = [get_ffmpeg_exe(), "-y", "-v", "error", "-f", "rawvideo", "-pix_fmt", "yuv420p", *COLOR_TAGS,
               "-s", f"{self.size[0]}x{self.size[1]}", "-r", str(rate), "-i", "-", "-an",
               "-c:v", "libx264", "-pix_fmt", "yuv420p", *H264_OPTIONS, "-threads", str(x264_threads()),
               str(self._tmp)]
        self._stderr = tempfile.TemporaryFile()
        # ffmpeg runs niced and on the helpers' core (cores.py): on a CPU-only machine it shares
        # the cores with the software rasteriser, and should fill the gaps in its work rather
        # than slow it down.
        cmd, dying = child_dying_with_parent(cmd)
        self._ffmpeg = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._stderr,
                                        **dying)
        start_as_helper(self._ffmpeg.pid)

    def _encode(self, frame, repeat) -> None:
        data = self._yuv.convert(frame)
        try:
            for _ in range(repeat):
                self._ffmpeg.stdin.write(data)
        except (BrokenPipeError, OSError):
            raise OutputError(f"ffmpeg stopped: {self._ffmpeg_message()}", self.path) from None

    def _ffmpeg_message(self) -> str:
        """The last line ffmpeg wrote to its error stream."""
        self._stderr.seek(0)
        lines = self._stderr.read().decode("utf-8", "replace").strip().splitlines()
        return lines[-1] if lines else f"exit code {self._ffmpeg.poll()}"

    def _finish(self) -> None:
        self._ffmpeg.stdin.close()
        code = self._ffmpeg.wait()
        if code != 0 or not self._tmp.is_file() or self._tmp.stat().st_size == 0:
            raise OutputError(f"ffmpeg could not write the video: {self._ffmpeg_message()}", self.path)
        self._stderr.close()
        if self.audio is not None:
            self._mux_audio()
        else:
            commit_partial(self._tmp, self.path)

    def _mux_audio(self) -> None:
        """Add the sound track as AAC, cut or padded with silence to the video's exact length.

        Done after encoding, when the length is known: ffmpeg's -shortest while the video still
        streams in through a pipe stops at a length that varies from run to run.
        """
        from imageio_ffmpeg import get_ffmpeg_exe

        video_seconds = self.frames_written / self.fps
        message = audio_warning(self.audio_seconds, video_seconds, self.fps)
        if message:
            self.warnings.append(message)
        self._muxed = muxed = claim_partial(self.path)
        cmd = [get_ffmpeg_exe(), "-y", "-v", "error", "-i", str(self._tmp), "-i", str(self.audio),
               "-map", "0:v:0", "-map", "1:a:0", "-c:v", "copy", "-c:a", "aac", "-b:a", "160k",
               "-af", "apad", "-t", f"{video_seconds:.6f}", "-movflags", "+faststart", str(muxed)]
        cmd, dying = child_dying_with_parent(cmd)
        proc = subprocess.run(cmd, capture_output=True, text=True, **dying)
        if proc.returncode != 0 or not muxed.is_file() or muxed.stat().st_size == 0:
            last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
            # The output is what failed to be written (a full disk, most often); ffmpeg's own
            # line says which file it could not use.
            raise OutputError(f"ffmpeg could not add the sound track {self.audio}: {last}", self.path)
        commit_partial(muxed, self.path)
        drop_partial(self._tmp)

    def _end_encoder(self) -> None:
        proc = getattr(self, "_ffmpeg", None)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()

    def _discard(self) -> None:
        self._end_encoder()
        if getattr(self, "_stderr", None) is not None:
            self._stderr.close()
        for tmp in (getattr(self, "_tmp", None), getattr(self, "_muxed", None)):
            if tmp is not None:
                drop_partial(tmp)


class PngSequenceWriter(FrameWriter):
    """PNG files named by a %d pattern (numbered from 0), moved into place at the end.

    The sequence replaces the whole of an earlier one: files of the same pattern numbered past
    the new last frame (left by a longer earlier run) are removed once the new frames are in
    place, with a warning, so the folder never mixes two runs. Other files are left alone.
    """

    def _start(self) -> None:
        self.pattern = self.path.name
        try:
            self.pattern % 0
        except (TypeError, ValueError):
            raise OutputError("the PNG pattern must contain one %d field (e.g. %05d.png)", self.path) from None
        self._tmpdir = claim_partial(self.path.parent / "frames", folder=True)  # .frames.partial-...
        self._index = 0

    def _encode(self, frame, repeat) -> None:
        from PIL import Image

        first = self._tmpdir / (self.pattern % self._index)
        Image.fromarray(np.ascontiguousarray(frame)).save(first, compress_level=1)  # fast: sequences are intermediate files
        for k in range(1, repeat):
            os.link(first, self._tmpdir / (self.pattern % (self._index + k)))
        self._index += repeat

    def _finish(self) -> None:
        for k in range(self._index):
            # Once the first frame is in place the rest follow even after a stop: never half a sequence.
            name = self.pattern % k
            commit_partial(self._tmpdir / name, self.path.parent / name, after_stop=k > 0)
        drop_partial(self._tmpdir)
        numbers = ((e, pattern_number(self.pattern, e.name)) for e in os.scandir(self.path.parent))
        stale = [e for e, k in numbers if k is not None and k >= self._index and e.is_file(follow_symlinks=False)]
        for entry in stale:
            os.unlink(entry.path)
        if stale:
            self.warnings.append(f"removed {len(stale)} frame(s) of an earlier, longer sequence "
                                 f"{self.path} (numbered {self._index} and up)")

    def _discard(self) -> None:
        if getattr(self, "_tmpdir", None) is not None:
            drop_partial(self._tmpdir)


class GifWriter(FrameWriter):
    """Animated GIF through Pillow; held frames become one longer GIF frame."""

    def _start(self) -> None:
        self._frames: list = []
        self._durations: list[int] = []
        self._tmp = claim_partial(self.path, exclusive=True)

    def _encode(self, frame, repeat) -> None:
        from PIL import Image

        # Quantised as they arrive: one byte per pixel kept instead of three.
        self._frames.append(Image.fromarray(np.ascontiguousarray(frame)).quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE))
        self._durations.append(repeat)

    def _finish(self) -> None:
        # GIF delays are in hundredths of a second: round the running time, not each frame.
        ends = np.round(np.cumsum(self._durations) * 100.0 / self.fps).astype(int) * 10
        durations = np.diff(np.concatenate([[0], ends])).clip(min=10).tolist()
        first, rest = self._frames[0], self._frames[1:]
        first.save(self._tmp, format="GIF", save_all=True, append_images=rest, duration=durations, loop=0, disposal=1)
        commit_partial(self._tmp, self.path)

    def _discard(self) -> None:
        if getattr(self, "_tmp", None) is not None:
            drop_partial(self._tmp)


def open_writer(path, size: tuple[int, int], fps: float, *, audio=None) -> FrameWriter:
    """The writer for an output path: .mp4 (with optional audio), .gif, or frames/%05d.png."""
    kind = output_kind(path)
    if audio is not None and kind != "mp4":
        raise OutputError("--audio needs an .mp4 output", path)
    if kind == "mp4":
        return Mp4Writer(path, size, fps, audio=audio)
    if kind == "gif":
        return GifWriter(path, size, fps)
    return PngSequenceWriter(path, size, fps)
