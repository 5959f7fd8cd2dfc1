"""FapStream: a decoded FAP stream, what each frame transmitted, and the values a player holds."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..mpeg4.faps import FAPS, N_FAPS
from ..mpeg4.highlevel import HIGHLEVEL_FIELDS, HIGHLEVEL_NAMES
from .numbers import json_number, whole

#: The sub-fields of FAP 1 (viseme) and FAP 2 (expression), in stream order.
VISEME_FIELDS = tuple(f.name for f in HIGHLEVEL_FIELDS[1])
EXPRESSION_FIELDS = tuple(f.name for f in HIGHLEVEL_FIELDS[2])


@dataclass(eq=False)
class FapStream:
    """A decoded FAP stream: what each frame transmitted, in FAPU/AU units as written."""

    version: str
    name: str
    fps: float
    frame_numbers: np.ndarray  # (F,) int64
    values: np.ndarray  # (F, 68) float64; column k-1 is FAP k; columns 0/1 are 0
    mask: np.ndarray  # (F, 68) bool: what each frame transmitted
    highlevel: dict[str, np.ndarray]  # the ten FAP 1 / FAP 2 sub-fields, each (F,) int64
    warnings: list[str] = field(default_factory=list)
    source: str | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames in the body."""
        return int(self.frame_numbers.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the start of the first frame to the end of the last one."""
        if self.n_frames == 0:
            return 0.0
        return float(self.frame_numbers[-1] - self.frame_numbers[0] + 1) / self.fps

    def frame_times(self) -> np.ndarray:
        """Time of each frame in seconds from the first frame: (number - first number) / fps.

        The timeline starts at the first frame, whatever its number (a stream numbered 100..142
        lasts 43 frames, as `duration` and `fapplayer info` say), and skipped numbers keep their time.
        """
        if self.n_frames == 0:
            return np.zeros(0)
        return (self.frame_numbers - self.frame_numbers[0]) / self.fps

    def held_values(self) -> np.ndarray:
        """(F, 68) values a player animates: a FAP not sent keeps its last value, 0 before it is sent."""
        return hold(self.values, self.mask)

    def held_highlevel(self) -> dict[str, np.ndarray]:
        """The FAP 1 / FAP 2 sub-fields with the same holding rule as `held_values`."""
        held = {}
        for fap, names in ((1, VISEME_FIELDS), (2, EXPRESSION_FIELDS)):
            sent = self.mask[:, fap - 1 : fap]
            for name in names:
                held[name] = hold(self.highlevel[name][:, None], sent)[:, 0]
        return held

    def summary(self) -> dict:
        """What `fapplayer info --json` prints: header, timing, FAPs used with min/max, high-level
        use, warnings (plain JSON types only)."""
        sent_any = self.mask.any(axis=0)
        faps = []
        for j in np.flatnonzero(sent_any[2:]) + 2:
            sent = self.values[self.mask[:, j], j]
            faps.append({"number": int(j + 1), "name": FAPS[j].name, "fapu": FAPS[j].fapu,
                         "frames": int(sent.size), "min": json_number(sent.min()),
                         "max": json_number(sent.max())})
        highlevel = {}
        for fap, key, names in ((1, "viseme", VISEME_FIELDS), (2, "expression", EXPRESSION_FIELDS)):
            rows = self.mask[:, fap - 1]
            if rows.any():
                fields = {n: {"min": int(self.highlevel[n][rows].min()), "max": int(self.highlevel[n][rows].max())}
                          for n in names}
                # A set, not np.union1d: that loads numpy.ma, a tenth of `fapplayer info`'s start.
                selected = sorted(set(self.highlevel[names[0]][rows].tolist())
                                  | set(self.highlevel[names[2 if fap == 2 else 1]][rows].tolist()))
                highlevel[key] = {"frames": int(rows.sum()), "selected": [int(v) for v in selected], "fields": fields}
        first_last = [int(self.frame_numbers[0]), int(self.frame_numbers[-1])] if self.n_frames else []
        return {
            "source": self.source, "version": self.version, "name": self.name, "fps": self.fps,
            "frames": self.n_frames, "frame_numbers": first_last, "duration_s": self.duration,
            "faps_used": [int(k) + 1 for k in np.flatnonzero(sent_any)], "faps": faps,
            "highlevel": highlevel, "warnings": list(self.warnings),
        }

    @classmethod
    def from_values(cls, values, mask=None, fps: float = 25.0, name: str = "fapplayer",
                    highlevel: Mapping[str, object] | None = None, frame_numbers=None) -> FapStream:
        """A stream built in code. Without a mask every FAP 3..68 is sent in every frame, and FAP 1
        / FAP 2 are sent when `highlevel` has any of their fields."""
        values = np.array(values, dtype=float)
        if values.ndim != 2 or values.shape[1] != N_FAPS:
            raise ValueError(f"values must be (frames, {N_FAPS}), not {values.shape}")
        n = values.shape[0]
        given = dict(highlevel or {})
        unknown = set(given) - set(HIGHLEVEL_NAMES)
        if unknown:
            raise ValueError(f"unknown high-level fields {sorted(unknown)}; known: {list(HIGHLEVEL_NAMES)}")
        if mask is None:
            mask = np.ones((n, N_FAPS), dtype=bool)
            mask[:, 0] = any(k in given for k in VISEME_FIELDS)
            mask[:, 1] = any(k in given for k in EXPRESSION_FIELDS)
        mask = np.array(mask, dtype=bool)
        if mask.shape != values.shape:
            raise ValueError(f"mask must be {values.shape} like values, not {mask.shape}")
        if np.any(values[:, :2] != 0):
            raise ValueError("columns 0 and 1 (FAP 1, FAP 2) hold no values: give their fields in `highlevel`")
        if not np.isfinite(values[mask]).all():
            raise ValueError("values of sent FAPs must be finite")
        values[~mask] = 0.0
        fields = {}
        for names, sent in ((VISEME_FIELDS, mask[:, 0]), (EXPRESSION_FIELDS, mask[:, 1])):
            for key in names:
                raw = np.broadcast_to(np.asarray(given.get(key, 0), dtype=float), (n,))
                col, bad = whole(raw)
                if bad.any():
                    raise ValueError(f"high-level field {key} must hold integers")
                fields[key] = np.where(sent, col, 0)
        if frame_numbers is None:
            frame_numbers = np.arange(n, dtype=np.int64)
        frame_numbers = np.asarray(frame_numbers, dtype=np.int64)
        if frame_numbers.shape != (n,):
            raise ValueError(f"frame_numbers must be ({n},), not {frame_numbers.shape}")
        if (np.diff(frame_numbers) < 0).any():
            raise ValueError("frame_numbers must not decrease (a stream's timeline runs forward)")
        if not (np.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be positive, not {fps}")
        return cls(version="2.1", name=name, fps=float(fps), frame_numbers=frame_numbers,
                   values=values, mask=mask, highlevel=fields)


def hold(values: np.ndarray, sent: np.ndarray) -> np.ndarray:
    """values (F, n) with each column held from the last frame that sent it, 0 before the first."""
    rows = np.arange(values.shape[0])[:, None]
    last = np.maximum.accumulate(np.where(sent, rows, -1), axis=0)
    held = np.take_along_axis(values, np.maximum(last, 0), axis=0)
    return np.where(last >= 0, held, 0)
