"""The options every command shares, as plain Python: picture sizes, views, colours, backends, frame rates.

The command line parses these before any work, and the library checks the same values with the
same functions, so one answer holds for both. This module imports no numpy (nor anything of
the project but its errors), so that `fapplayer --help` and `fapplayer info` stay light.
"""
from __future__ import annotations

import os

from .errors import FapplayerError

#: View name -> camera yaw in degrees (positive: the camera moves towards the face's left, +x).
VIEWS = {"front": 0.0, "three-quarter": 35.0, "profile": 90.0}
DEFAULT_BACKGROUND = (0.93, 0.93, 0.92)  # a light studio grey
COLOR_NAMES = {"white": (1.0, 1.0, 1.0), "black": (0.0, 0.0, 0.0), "grey": (0.5, 0.5, 0.5), "gray": (0.5, 0.5, 0.5),
               "studio": DEFAULT_BACKGROUND, "blue": (0.16, 0.22, 0.32), "green": (0.0, 0.69, 0.25)}
SIZE_RANGE = (16, 8192)  # pixels a side
#: Offscreen GL backends (render/backend.py holds their modules), the default and its variable.
BACKEND_NAMES = ("egl", "osmesa")
DEFAULT_BACKEND = "egl"
BACKEND_ENV = "FAPPLAYER_BACKEND"
FPS_RANGE = (0.1, 1000.0)  # frame rates a video is written at: ffmpeg's rational rates and GIF delays hold them
MAX_FAP_VALUE = 1e6  # beyond any FAP's range (rotations in 1e-5 rad reach about 3e5)


def parse_size(text: str) -> tuple[int, int]:
    """"640x480" -> (640, 480)."""
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = None
    lo, hi = SIZE_RANGE
    if not sep or size is None or min(size) < lo or max(size) > hi:
        raise FapplayerError(f"bad size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480 ({lo} to {hi} pixels)")
    return size


def parse_color(text: str) -> tuple[float, float, float]:
    """"#rrggbb", "r,g,b" (0-255, or 0-1 when all are ≤ 1 with a decimal point) or a name -> floats 0..1."""
    t = text.strip().lower()
    if t in COLOR_NAMES:
        return COLOR_NAMES[t]
    try:
        if t.startswith("#") and len(t) == 7:
            return tuple(int(t[k:k + 2], 16) / 255.0 for k in (1, 3, 5))
        parts = [float(p) for p in t.split(",")]
        if len(parts) == 3:
            unit = "." in t and all(0 <= p <= 1 for p in parts)
            rgb = tuple(p if unit else p / 255.0 for p in parts)
            if all(0 <= c <= 1 for c in rgb):
                return rgb
    except ValueError:
        pass
    raise FapplayerError(f"bad colour {text!r}: expected #rrggbb, R,G,B (0-255) or one of {', '.join(COLOR_NAMES)}")


def parse_values(text: str) -> list[float]:
    """"0,256,512" -> [0.0, 256.0, 512.0] (finite, within ±MAX_FAP_VALUE)."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values or not all(abs(v) <= MAX_FAP_VALUE for v in values):
        raise FapplayerError(f"bad --values {text!r}: expected numbers within ±{MAX_FAP_VALUE:g} separated by "
                             "commas, e.g. 0,256,512,1024")
    return values


def backend_name(name: str | None = None) -> str:
    """The backend to use: `name`, else $FAPPLAYER_BACKEND, else "egl"."""
    from .errors import BackendError

    chosen = (name or os.environ.get(BACKEND_ENV) or DEFAULT_BACKEND).strip().lower()
    if chosen not in BACKEND_NAMES:
        raise BackendError(f"unknown backend {chosen!r}: expected one of {', '.join(BACKEND_NAMES)}")
    return chosen


def check_fps(fps: float, what: str = "the frame rate", path: str | os.PathLike | None = None) -> float:
    """`fps` as a float when it is a usable frame rate, else a one-line error saying what it was."""
    try:
        value = float(fps)
    except (TypeError, ValueError):
        value = float("nan")
    lo, hi = FPS_RANGE
    if not lo <= value <= hi:  # NaN fails too
        raise FapplayerError(f"{what} must be {lo:g} to {hi:g} fps, found {fps:g}" if isinstance(fps, (int, float))
                             else f"{what} must be {lo:g} to {hi:g} fps, found {fps!r}", path)
    return value
