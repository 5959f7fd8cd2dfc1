"""A stream's timeline at an output frame rate: which stream frame each output frame shows, and how long a video may last.

Two ways to play a stream at another rate (`fapplayer play --fps`): by default each stream
frame is held until the next one begins (`frame_plan`), so that the video shows only the values
the stream sent; `interpolated` instead makes a stream at the output rate whose low-level FAP
values run linearly between the stream's frames (`--interpolate`), smoother when the output rate
is higher (25 fps shown at 30 repeats every fifth frame).
"""
from __future__ import annotations

import numpy as np

from ..errors import FapplayerError
from ..options import check_fps


def frame_plan(stream, fps: float | None = None) -> tuple[float, np.ndarray]:
    """The output frame rate (`fps`, else the stream's) and the output frames each stream frame is shown for."""
    stream_fps = check_fps(stream.fps, "the stream's frame rate", getattr(stream, "source", None))
    out_fps = check_fps(fps, "--fps") if fps is not None else stream_fps
    if stream.n_frames == 0:
        raise FapplayerError("the stream has no frames", getattr(stream, "source", None))
    return out_fps, hold_counts(stream.frame_times(), out_fps, 1.0 / float(stream.fps))


LIMIT_FACTOR = 10.0  # the video may last this many times the stream's frames played back to back...
LIMIT_FLOOR = 60.0  # ...and at least this many seconds


def length_limit(stream) -> float:
    """The longest video (seconds) a stream plays to unless told otherwise: 10 times its frames'
    own length (frame count / fps), and at least a minute."""
    return max(LIMIT_FLOOR, LIMIT_FACTOR * stream.n_frames / float(stream.fps))


def check_length(stream, seconds: float, max_seconds: float | None = None) -> None:
    """Refuse a video of `seconds` beyond `max_seconds` (default `length_limit(stream)`)."""
    limit = length_limit(stream) if max_seconds is None else float(max_seconds)
    if not limit > 0:
        raise FapplayerError(f"--max-seconds must be a positive number of seconds, found {max_seconds!r}")
    if not seconds <= limit:
        first, last = int(stream.frame_numbers[0]), int(stream.frame_numbers[-1])
        raise FapplayerError(
            f"the video would last {seconds:.6g} s ({stream.n_frames} frames numbered {first}..{last} at "
            f"{float(stream.fps):g} fps), beyond the limit of {limit:g} s; allow it with --max-seconds",
            getattr(stream, "source", None))


def hold_counts(frame_times: np.ndarray, fps: float, frame_duration: float | None = None) -> np.ndarray:
    """Output frames each stream frame is shown for, at `fps`, so skipped numbers keep their time.

    Frame i covers [t_i, t_{i+1}) (the first from 0, the last for `frame_duration`, default one
    output frame); an output frame k at time k/fps shows the latest stream frame that has begun.
    0 means never shown.
    """
    t = np.asarray(frame_times, float)
    if len(t) == 0:
        return np.zeros(0, dtype=np.int64)
    starts = np.round(t * fps).astype(np.int64)
    starts[0] = 0
    starts = np.maximum.accumulate(starts)
    last_end = np.round((t[-1] + (frame_duration if frame_duration else 1.0 / fps)) * fps).astype(np.int64)
    ends = np.append(starts[1:], max(int(last_end), int(starts[-1]) + 1))
    return ends - starts


def interpolated(stream, fps: float | None = None):
    """The stream at the output rate (`fps`, else its own), its FAP values linear in time between its frames.

    Output frame k, at k / fps, lies between the stream frame `frame_plan` would show and the
    next one; FAPs 3-68 (held as a player holds them: a FAP not sent keeps its last value, 0 before
    it is first sent) are interpolated by time, across skipped frame numbers too; FAP 1 and FAP 2
    (viseme and expression choices, not quantities) are held. The last frame is held for its
    length. As many frames as `frame_plan` gives, each shown once.
    """
    from .model import FapStream

    out_fps, counts = frame_plan(stream, fps)
    n = stream.n_frames
    shown = np.repeat(np.arange(n), counts)
    after = np.minimum(shown + 1, n - 1)
    t = stream.frame_times()
    t_out = np.arange(len(shown)) / out_fps
    span = t[after] - t[shown]
    moving = (after > shown) & (span > 0)
    w = np.where(moving, np.clip((t_out - t[shown]) / np.where(moving, span, 1.0), 0.0, 1.0), 0.0)
    held = stream.held_values()
    values = held[shown] + w[:, None] * (held[after] - held[shown])
    values[:, :2] = 0.0
    sent = np.maximum.accumulate(np.asarray(stream.mask, bool), axis=0)
    mask = np.where((w > 0)[:, None], sent[after], sent[shown])
    mask[:, :2] = sent[shown, :2]  # FAP 1 and FAP 2 held
    highlevel = {name: column[shown] for name, column in stream.held_highlevel().items()}
    out = FapStream.from_values(values, mask=mask, fps=out_fps, name=stream.name, highlevel=highlevel)
    out.version, out.source = stream.version, getattr(stream, "source", None)
    out.warnings = list(getattr(stream, "warnings", []))
    return out
