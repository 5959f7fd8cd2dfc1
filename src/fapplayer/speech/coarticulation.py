"""Visemes over time -> a FAP stream: FAP 1 blends, a dominance model on the mouth FAPs, constraints.

Every frame (time t = frame / fps) carries
- FAP 1: the two visemes nearest in time at t (viseme_select1/2: the largest dominance
  fall-offs, without the class magnitudes, which say how much a segment pulls on a FAP group,
  not which sound is being made) and their share (viseme_blend = 63 x D1 / (D1 + D2)); a player
  that reads FAP 1 alone blends successive visemes through it;
- the low-level mouth FAPs (jaw 3/14, inner lips 4-13, lip depth 16/17, chin 18, tongue 43-47,
  outer lips 51-60): what the mouth should show, less what FAP 1 (and FAP 2, when an
  expression is held) already give through the profiles, since this player adds a frame's
  low-level values to its FAP 1/FAP 2 profiles (fapplayer.animate). The sum is the mouth of
  the model below;
- FAP 2, when an expression is held under the speech: the same selection and intensity in
  every frame.

The mouth model (Cohen & Massaro 1993, "Modeling coarticulation in synthetic visual speech"):
each segment s (a phone, or half of a diphthong) has a target T_s (the viseme's profile,
fapplayer.mpeg4.profiles) and, per group g of FAPs, a dominance that falls off with the time
from the segment:
    D_sg(t) = alpha_cg * exp(-theta_c * tau),   tau = distance from t to the segment's core
(theta_c before the segment, the anticipation, and after it, the carry-over, may differ). The
core is the segment's middle, widened to its whole span less CORE_MARGIN at each end for long
segments, so that a held vowel or a pause keeps its shape. A FAP of group g shows
    F(t) = sum_s D_sg(t) T_s / sum_s D_sg(t).
Dominances are cut off smoothly at WINDOW seconds from a segment (a factor
(1 - (tau/WINDOW)^2)^2), so each frame looks at a few segments and a long text costs time
and memory in proportion to its frames, computed CHUNK frames at a time. CLASSES gives alpha
and theta per class of segment: vowels (and the approximants w, j) shape everything; other
consonants have a strong tongue and weak lips, so the lips take the shape of the vowels
around them (lip rounding spreads over "t" in "two"); bilabials and labiodentals have strong
lips; a phone with no shape of its own (h, glottal stop) has no dominance at all.

Then three rules no weighting can guarantee:
- bilabials (viseme 1 PP: p, b, m) close the lips, however short: over the middle of the
  segment (CLOSURE_SHARE of it, but never less than 0.6 frame each side of its middle, so the
  frame nearest the middle is always closed) the inner lips meet: lower_t_midlip +
  raise_b_midlip = open_jaw (the jaw carries the lower lip), the bottom lip doing
  LOWER_LIP_SHARE of the work, the same for the lip's side points (8/10, 9/11) and the same
  shift for the outer lip points, and the two lips level in depth (push_t_lip = thrust_jaw +
  push_b_lip). Ramps of RAMP seconds lead in and out;
- labiodentals (viseme 2 FF: f, v) put the lower lip against the upper teeth the same way:
  the lower inner lip raised to LABIODENTAL_DROP below the lip line and drawn back by
  LABIODENTAL_TUCK (MNS units: on a neutral face with the lips in contact, the upper incisors'
  edge sits there), the upper lip raised by at least LABIODENTAL_UPPER;
- silence returns to the neutral mouth: beyond SILENCE_RAMP seconds from any speech sound every
  mouth FAP is 0 and FAP 1 shows viseme 0 (with an expression held, the mouth is the
  expression's); nearer, the mouth fades out with a smooth step.

All lengths are FAP values in MNS units of the face, so the stream does not depend on the face
(the standard's neutral face has its lips in contact, so lips that meet in FAP terms meet on it).
Values are written as whole numbers within the standard's ranges, uni-directional FAPs never
negative.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..geometry import smoothstep
from ..mpeg4 import FAPS, FULL, N_FAPS, VISEMES
from ..mpeg4.profiles import EXPRESSION_TABLE, VISEME_TABLE, blend_visemes
from ..stream import FapStream
from .phones import NO_SHAPE, SILENCE, Segment

N_VISEMES = len(VISEMES)

#: The FAP groups a dominance is given for.
GROUPS: dict[str, tuple[int, ...]] = {
    "jaw": (3, 14),
    "opening": (4, 5, 8, 9, 10, 11, 51, 52, 55, 56, 57, 58),
    "shape": (6, 7, 12, 13, 16, 17, 18, 53, 54, 59, 60),
    "tongue": (43, 44, 45, 46, 47),
}
GROUP_NAMES = tuple(GROUPS)
#: Every mouth FAP the stream sends in every frame.
MOUTH_FAPS: tuple[int, ...] = tuple(sorted(k for faps in GROUPS.values() for k in faps))


@dataclass(frozen=True)
class DominanceClass:
    """Dominance magnitude per FAP group (jaw, opening, shape, tongue) and decay rates (1/s)."""

    alpha: tuple[float, float, float, float]
    theta_before: float  # anticipation: how fast the dominance falls off before the segment
    theta_after: float  # carry-over: after it


#: Cohen-Massaro parameters per class of segment. Chosen by eye on the built-in head and the
#: Song head at 25 fps and eSpeak NG's normal rate (175 words/min): the rates give a vowel's
#: influence about 100 ms each way (a little more ahead: lip rounding is anticipated), a
#: consonant's 60-70 ms, a bilabial's 50 ms.
CLASSES: dict[str, DominanceClass] = {
    "silence": DominanceClass((1.0, 1.0, 1.0, 1.0), 10.0, 10.0),
    "vowel": DominanceClass((1.0, 1.0, 1.0, 1.0), 9.0, 11.0),
    "consonant": DominanceClass((0.7, 0.6, 0.3, 2.0), 15.0, 15.0),
    "bilabial": DominanceClass((1.5, 4.0, 1.0, 0.2), 20.0, 20.0),
    "labiodental": DominanceClass((1.2, 4.0, 1.0, 0.2), 20.0, 20.0),
    "none": DominanceClass((0.0, 0.0, 0.0, 0.0), 20.0, 20.0),
}
CORE_MARGIN = 0.04  # s: a segment's core is its span less this at each end (at least its middle)
WINDOW = 0.40  # s: dominance cut-off
CHUNK = 256  # frames computed at a time
CLOSURE_SHARE = 0.6  # of a bilabial or labiodental, the middle part held closed / touching
RAMP = 0.03  # s: lead-in and lead-out of the closure and of the lip-teeth contact
LOWER_LIP_SHARE = 0.6  # of a bilabial closure, the bottom lip's part (the top lip does the rest)
LABIODENTAL_DROP = 80.0  # MNS units below the lip line: the lower lip's height against the upper teeth
LABIODENTAL_TUCK = 320.0  # MNS units the lower lip is drawn back under the upper incisors
LABIODENTAL_UPPER = 120.0  # MNS units the upper lip is raised at least, baring the teeth' edge
SILENCE_RAMP = 0.12  # s: the mouth is neutral this far from any speech sound

# Inner lip point pairs that meet on a closed mouth: (top FAP, bottom FAP), and the outer lip
# counterparts that move with them (inner FAP k <-> outer FAP k + 47).
_LIP_PAIRS = ((4, 5), (8, 10), (9, 11))
_OUTER = 47


def segment_class(viseme: int) -> str:
    """The dominance class of a viseme number."""
    if viseme == NO_SHAPE:
        return "none"
    if viseme == SILENCE:
        return "silence"
    if viseme == 1:
        return "bilabial"
    if viseme == 2:
        return "labiodental"
    return "vowel" if viseme >= 10 else "consonant"


def _group_of_faps() -> np.ndarray:
    """(len(MOUTH_FAPS),) index of each mouth FAP's group."""
    where = {k: g for g, name in enumerate(GROUP_NAMES) for k in GROUPS[name]}
    return np.array([where[k] for k in MOUTH_FAPS])


def _cover(segments: Sequence[Segment], duration: float) -> list[Segment]:
    """Segments in time order covering [0, duration]: silence fills the gaps."""
    out: list[Segment] = []
    t = 0.0
    for s in sorted(segments, key=lambda s: s.start):
        if s.end <= t:
            continue
        start = max(s.start, t)
        if start > t + 1e-9:
            out.append(Segment(SILENCE, t, start, "_"))
        out.append(Segment(s.viseme, start, s.end, s.label))
        t = s.end
    if duration > t + 1e-9:
        out.append(Segment(SILENCE, t, duration, "_"))
    return out


def speech_stream(segments: Sequence[Segment], fps: float = 25.0, *, duration: float | None = None,
                  expression: tuple[int, float] | None = None, name: str = "fapplayer_speech") -> FapStream:
    """The FAP stream of visemes over time (see the module docstring); `expression` = (number, 0..1)."""
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, not {fps}")
    end = max((s.end for s in segments), default=0.0)
    duration = end if duration is None else float(duration)
    if duration <= 0:
        raise ValueError("the speech has no length")
    segs = _cover(segments, duration)
    n = max(1, math.ceil(duration * fps - 1e-9))
    times = np.arange(n) / fps

    expr_values = np.zeros(N_FAPS)
    expr_fields = None
    if expression is not None:
        number, weight = expression
        intensity = int(round(FULL * float(weight)))
        expr_fields = {"expression_select1": number, "expression_intensity1": intensity,
                       "expression_select2": 0, "expression_intensity2": 0}
        expr_values = EXPRESSION_TABLE[number] * (intensity / FULL)

    values = np.zeros((n, N_FAPS))
    select1 = np.zeros(n, np.int64)
    select2 = np.zeros(n, np.int64)
    blend = np.full(n, FULL, np.int64)
    model = _Model(segs, fps)
    for lo in range(0, n, CHUNK):
        hi = min(n, lo + CHUNK)
        values[lo:hi], select1[lo:hi], select2[lo:hi], blend[lo:hi] = model.frames(times[lo:hi], expr_values)

    mask = np.zeros((n, N_FAPS), bool)
    mask[:, 0] = True
    mask[:, [k - 1 for k in MOUTH_FAPS]] = True
    highlevel = {"viseme_select1": select1, "viseme_select2": select2, "viseme_blend": blend}
    if expr_fields is not None:
        mask[:, 1] = True
        highlevel.update(expr_fields)
    return FapStream.from_values(values, mask=mask, fps=fps, name=name, highlevel=highlevel)


class _Model:
    """The dominance model and the constraints over the segments of one utterance."""

    def __init__(self, segs: list[Segment], fps: float):
        self.fps = fps
        self.starts = np.array([s.start for s in segs])
        self.ends = np.array([s.end for s in segs])
        self.visemes = np.array([s.viseme for s in segs])
        mid = 0.5 * (self.starts + self.ends)
        self.core_lo = np.minimum(self.starts + CORE_MARGIN, mid)
        self.core_hi = np.maximum(self.ends - CORE_MARGIN, mid)
        classes = [CLASSES[segment_class(int(v))] for v in self.visemes]
        self.alpha = np.array([c.alpha for c in classes])  # (S, 4)
        self.theta_before = np.array([c.theta_before for c in classes])
        self.theta_after = np.array([c.theta_after for c in classes])
        # Targets of the mouth FAPs per segment (a shapeless segment has no dominance, target 0).
        self.targets = VISEME_TABLE[np.maximum(self.visemes, 0)][:, [k - 1 for k in MOUTH_FAPS]]
        self.fap_group = _group_of_faps()
        speech = self.visemes != SILENCE
        self.speech_lo, self.speech_hi = self.starts[speech], self.ends[speech]
        self.closures = self._holds(1)
        self.contacts = self._holds(2)

    def _holds(self, viseme: int) -> tuple[np.ndarray, np.ndarray]:
        """Centres and half-widths of the held part of every segment showing `viseme`."""
        pick = self.visemes == viseme
        centre = 0.5 * (self.starts[pick] + self.ends[pick])
        half = np.maximum(0.5 * CLOSURE_SHARE * (self.ends[pick] - self.starts[pick]), 0.6 / self.fps)
        return centre, half

    def frames(self, t: np.ndarray, expr: np.ndarray):
        """Values (F, 68) and FAP 1 fields (select1, select2, blend) of the frames at times t."""
        f = len(t)
        lo = np.searchsorted(self.ends, t - WINDOW, side="right")
        hi = np.searchsorted(self.starts, t + WINDOW, side="left")
        width = int(max(1, (hi - lo).max()))
        idx = lo[:, None] + np.arange(width)[None, :]
        valid = idx < hi[:, None]
        idx = np.minimum(idx, len(self.starts) - 1)
        before = self.core_lo[idx] - t[:, None]  # > 0: the segment is still to come
        after = t[:, None] - self.core_hi[idx]  # > 0: the segment is past
        tau = np.maximum(np.maximum(before, after), 0.0)
        theta = np.where(before > 0, self.theta_before[idx], self.theta_after[idx])
        fall = np.exp(-theta * tau) * np.square(np.clip(1.0 - np.square(tau / WINDOW), 0.0, None))
        fall *= valid
        dom = fall[:, :, None] * self.alpha[idx]  # (F, W, 4)

        # The mouth the model shows (speech part only, the expression comes on top).
        weights = dom[:, :, self.fap_group]  # (F, W, K)
        total = weights.sum(axis=1)
        mouth = np.einsum("fwk,fwk->fk", weights, self.targets[idx]) / np.where(total > 0, total, 1.0)
        fade = self._fade(t)
        mouth *= fade[:, None]

        # FAP 1: the two visemes nearest in time (their dominances' fall-off without the class
        # magnitudes, which say how much a segment pulls on a FAP group, not which sound it is).
        per_viseme = np.zeros((f, N_VISEMES))
        shaped = self.visemes[idx] >= 0
        np.add.at(per_viseme, (np.repeat(np.arange(f), width), np.maximum(self.visemes[idx], 0).ravel()),
                  (fall * shaped).ravel())
        order = np.argsort(-per_viseme, axis=1, kind="stable")
        v1, v2 = order[:, 0], order[:, 1]
        d1 = per_viseme[np.arange(f), v1]
        d2 = per_viseme[np.arange(f), v2]
        share = np.where(d1 + d2 > 0, d1 / np.where(d1 + d2 > 0, d1 + d2, 1.0), 1.0)
        blend = np.rint(FULL * share).astype(np.int64)
        v2 = np.where(d2 > 0, v2, v1)
        silent = fade <= 0.0
        v1, v2, blend = np.where(silent, SILENCE, v1), np.where(silent, SILENCE, v2), np.where(silent, FULL, blend)

        # What the viewer sees: FAP 1's blend + expression + low-level values. Uni-directional
        # FAPs cannot be pulled below what FAP 1 and FAP 2 give.
        base = blend_visemes(v1, v2, blend)
        shown = np.tile(expr, (f, 1))
        cols = [k - 1 for k in MOUTH_FAPS]
        shown[:, cols] += mouth
        for k in MOUTH_FAPS:
            if FAPS[k - 1].bidirectional is False:
                shown[:, k - 1] = np.maximum(shown[:, k - 1], base[:, k - 1] + expr[k - 1])
        self._close_lips(t, shown)
        self._touch_teeth(t, shown)
        low = np.zeros((f, N_FAPS))
        low[:, cols] = shown[:, cols] - base[:, cols] - expr[cols]
        return _standard_values(low), v1, v2, blend

    def _fade(self, t: np.ndarray) -> np.ndarray:
        """1 in speech, a smooth step down to 0 at SILENCE_RAMP from the nearest speech sound."""
        if not len(self.speech_lo):
            return np.zeros_like(t)
        k = np.searchsorted(self.speech_lo, t, side="right")
        prev_end = np.where(k > 0, self.speech_hi[np.maximum(k - 1, 0)], -np.inf)
        next_start = np.where(k < len(self.speech_lo), self.speech_lo[np.minimum(k, len(self.speech_lo) - 1)], np.inf)
        distance = np.maximum(np.minimum(t - prev_end, next_start - t), 0.0)
        return 1.0 - smoothstep(distance / SILENCE_RAMP)

    @staticmethod
    def _hold_weight(t: np.ndarray, holds: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        centre, half = holds
        if not len(centre):
            return np.zeros_like(t)
        k = np.searchsorted(centre, t)
        weight = np.zeros_like(t)
        for j in (k - 1, k):
            ok = (j >= 0) & (j < len(centre))
            jj = np.clip(j, 0, len(centre) - 1)
            d = np.abs(t - centre[jj]) - half[jj]
            weight = np.maximum(weight, np.where(ok, np.clip(1.0 - d / RAMP, 0.0, 1.0), 0.0))
        return weight

    def _close_lips(self, t: np.ndarray, v: np.ndarray) -> None:
        k = self._hold_weight(t, self.closures)
        if not k.any():
            return
        jaw = v[:, 2]
        for top, bottom in _LIP_PAIRS:
            gap = (jaw - v[:, top - 1] - v[:, bottom - 1]) * k  # > 0: lips apart
            up, down = LOWER_LIP_SHARE * gap, (1.0 - LOWER_LIP_SHARE) * gap
            v[:, bottom - 1] += up
            v[:, top - 1] += down
            v[:, bottom - 1 + _OUTER] += up
            v[:, top - 1 + _OUTER] += down
        depth = (v[:, 13] + v[:, 15] - v[:, 16]) * k  # > 0: lower lip ahead of the upper one
        v[:, 15] -= 0.5 * depth
        v[:, 16] += 0.5 * depth

    def _touch_teeth(self, t: np.ndarray, v: np.ndarray) -> None:
        k = self._hold_weight(t, self.contacts)
        if not k.any():
            return
        jaw = v[:, 2]
        for top, bottom in _LIP_PAIRS:
            lift = (jaw - LABIODENTAL_DROP - v[:, bottom - 1]) * k
            v[:, bottom - 1] += lift
            v[:, bottom - 1 + _OUTER] += lift
            raise_top = (np.minimum(v[:, top - 1], -LABIODENTAL_UPPER) - v[:, top - 1]) * k
            v[:, top - 1] += raise_top
            v[:, top - 1 + _OUTER] += raise_top
        back = (-LABIODENTAL_TUCK - v[:, 13] - v[:, 15]) * k
        v[:, 15] += back


_LOW = np.array([f.value_range[0] if f.kind != "highlevel" else 0 for f in FAPS], float)
_HIGH = np.array([f.value_range[1] if f.kind != "highlevel" else 0 for f in FAPS], float)
_UNI = np.array([f.bidirectional is False for f in FAPS])


def _standard_values(values: np.ndarray) -> np.ndarray:
    """Whole numbers within the standard's ranges, uni-directional FAPs >= 0."""
    low = np.where(_UNI, np.maximum(_LOW, 0.0), _LOW)
    return np.clip(np.rint(values), low, _HIGH) + 0.0  # + 0.0: no negative zeros
