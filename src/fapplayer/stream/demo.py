"""Demonstration streams that exercise the high-level FAPs (no public .fap file uses them).

`python -m fapplayer.stream.demo [DIR]` writes streams/expressions.fap, streams/visemes.fap and
streams/demo_face.fap (the one `make demo` plays).
"""
from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..mpeg4 import FULL, N_FAPS
from .model import FapStream
from .writer import write_fap


def _ramp(n: int, start: float, stop: float) -> np.ndarray:
    return np.linspace(start, stop, n, endpoint=False) if n > 0 else np.zeros(0)


def _frames(seconds: float, fps: float) -> int:
    return max(1, int(round(seconds * fps)))


def expression_stream(expressions: Sequence[int] = (1, 2, 3, 4, 5, 6), *, fps: float = 25.0, ramp: float = 0.5,
                      hold: float = 0.6, rest: float = 0.3) -> FapStream:
    """Each expression in turn: intensity 0 -> FULL (63) over `ramp` s, held, back to 0, a pause."""
    up, keep, pause = _frames(ramp, fps), _frames(hold, fps), _frames(rest, fps)
    select, intensity = [], []
    for e in expressions:
        shape = np.concatenate([_ramp(up, 0, FULL), np.full(keep, float(FULL)), _ramp(up, FULL, 0), np.zeros(pause)])
        intensity.append(np.round(shape))
        select.append(np.full(len(shape), e))
    n = sum(len(s) for s in select)
    mask = np.zeros((n, N_FAPS), bool)
    mask[:, 1] = True
    return FapStream.from_values(np.zeros((n, N_FAPS)), mask=mask, fps=fps, name="fapplayer_expressions",
                                 highlevel={"expression_select1": np.concatenate(select).astype(int),
                                            "expression_intensity1": np.concatenate(intensity).astype(int)})


def _viseme_fields(sequence: Sequence[int], fps: float, hold: float, blend: float) -> dict[str, np.ndarray]:
    """FAP 1 fields for visemes in turn, each blended in from the previous over `blend` s."""
    change, keep = _frames(blend, fps), _frames(hold, fps)
    s1, s2, b = [], [], []
    previous = 0
    for v in sequence:
        weights = np.concatenate([np.round(_ramp(change, 0, FULL)), np.full(keep, float(FULL))])
        s1.append(np.full(len(weights), v))
        s2.append(np.full(len(weights), previous))
        b.append(weights)
        previous = v
    return {"viseme_select1": np.concatenate(s1).astype(int), "viseme_select2": np.concatenate(s2).astype(int),
            "viseme_blend": np.concatenate(b).astype(int)}


def viseme_stream(visemes: Sequence[int] = tuple(range(15)) + (0,), *, fps: float = 25.0, hold: float = 0.36,
                  blend: float = 0.12) -> FapStream:
    """Each viseme in turn (sil first and last), blended from the previous one with viseme_blend."""
    fields = _viseme_fields(visemes, fps, hold, blend)
    n = len(fields["viseme_blend"])
    mask = np.zeros((n, N_FAPS), bool)
    mask[:, 0] = True
    return FapStream.from_values(np.zeros((n, N_FAPS)), mask=mask, fps=fps, name="fapplayer_visemes",
                                 highlevel=fields)


#: "hello, how are you" roughly, in visemes; the demo speaks it three times.
SPEECH = (0, 11, 8, 13, 14, 0, 10, 14, 10, 9, 12, 14, 0)


def demo_stream(*, fps: float = 25.0) -> FapStream:
    """Talking (visemes) under changing expressions, with blinks, gaze and head motion (low level).

    Joy, then surprise, then a cross-fade from sadness to anger through expression_select2 /
    intensity2; low-level blinks, eye and head turns are added on top of the profiles.
    """
    fields = _viseme_fields(SPEECH * 3, fps, hold=0.14, blend=0.1)
    n = len(fields["viseme_blend"])
    t = np.arange(n) / fps
    total = t[-1] if n > 1 else 1.0

    def envelope(a: float, b: float) -> np.ndarray:
        # 0 outside [a, b], a smooth rise and fall over the first and last fifth inside.
        s = np.clip((t - a) / (b - a), 0.0, 1.0)
        return np.clip(np.minimum(s, 1.0 - s) * 5.0, 0.0, 1.0) * ((t >= a) & (t <= b))

    third = total / 3.0
    joy, surprise = envelope(0.0, third), envelope(third, 2 * third)
    fade = np.clip((t - 2 * third) / third, 0.0, 1.0)
    last = envelope(2 * third, total)
    select1 = np.where(t < third, 1, np.where(t < 2 * third, 6, 2))
    intensity1 = np.where(t < third, joy, np.where(t < 2 * third, surprise, last * (1.0 - fade)))
    fields.update(
        expression_select1=select1.astype(int),
        expression_intensity1=np.round(FULL * intensity1).astype(int),
        expression_select2=np.where(t < 2 * third, 0, 3).astype(int),
        expression_intensity2=np.round(FULL * last * fade).astype(int),
    )

    values = np.zeros((n, N_FAPS))
    mask = np.zeros((n, N_FAPS), bool)
    mask[:, :2] = True
    blink = np.zeros(n)
    frame = np.arange(n)
    for at in (0.25, 0.55, 0.85):  # fractions of the stream where the eyes blink, 3 frames each way
        blink += np.clip(1.0 - np.abs(frame - round(at * n)) / 3.0, 0.0, 1.0)
    gaze = 12000.0 * np.sin(2 * np.pi * t / total)  # AU (1e-5 rad): +-7 degrees
    low = {
        19: 1024 * blink, 20: 1024 * blink,
        23: gaze, 24: gaze,
        48: 3000.0 * np.sin(2 * np.pi * t / 2.1),
        49: 9000.0 * np.sin(2 * np.pi * t / total),
        50: 2500.0 * np.sin(2 * np.pi * t / 3.3),
    }
    for k, col in low.items():
        values[:, k - 1] = np.round(col)
        mask[:, k - 1] = True
    return FapStream.from_values(values, mask=mask, fps=fps, name="fapplayer_demo", highlevel=fields)


STREAMS = {"expressions.fap": expression_stream, "visemes.fap": viseme_stream, "demo_face.fap": demo_stream}


def write_demo_streams(directory: str | Path = "streams") -> list[Path]:
    """Write the demonstration streams into `directory` (created if missing); their paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, make in STREAMS.items():
        write_fap(make(), directory / name)
        paths.append(directory / name)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: write the demonstration streams into DIR (default streams/)."""
    args = list(sys.argv[1:] if argv is None else argv)
    for p in write_demo_streams(args[0] if args else "streams"):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
