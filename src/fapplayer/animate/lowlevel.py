"""Low-level FAPs -> feature-point displacements, and the fill rules players apply to streams.

A translation FAP moves its feature point by value x FAPU along the standard's direction. The
jaw FAPs (open_jaw, thrust_jaw, shift_jaw) move the jaw, and the standard's lower-lip and chin
FAPs are relative to it: every point the jaw carries (JAW_CARRIED) moves by the jaw's
displacement plus its own FAPs, while the upper lip, the nose and the lip corners do not.
That translation is the fallback for a face whose jaw hinge cannot be placed; otherwise the
Animator turns the jaw about its hinge (anatomy.py) and PointMotion leaves the jaw FAPs out
(`jaw_in_dffd=False`), so the lower-lip and chin FAPs move their points before the jaw turns them.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from ..mpeg4 import FAPS, N_FAPS
from ..mpeg4.fapu import Fapu
from .controls import control_root
from .fap_numbers import JAW_FAPS

#: Points the lower jaw carries: inner and outer lower lip, chin. The lip corners (2.4, 2.5,
#: 8.3, 8.4) belong to both lips and have their own FAPs, so they stay with the skull; so do the
#: jaw-bone corners (2.13, 2.14), which sit near the jaw's hinge and barely move in reality.
JAW_CARRIED = ("2.1", "2.3", "2.8", "2.9", "2.10", "2.11", "2.12", "8.2", "8.7", "8.8")

#: Feature points that are not on the deformable skin: pupils (eyeball parts), tongue, head
#: pivot, teeth. They are never DFFD controls.
NOT_SKIN = frozenset({"3.5", "3.6", "6.1", "6.2", "6.3", "6.4", "7.1", "9.8", "9.9", "9.10", "9.11"})

#: Left/right FAP pairs (left first). Same value on both sides is the symmetric motion, because
#: the standard gives each right-side FAP its mirrored direction (and both eyeball yaws "left").
LEFT_RIGHT = (
    (6, 7), (8, 9), (10, 11), (12, 13), (19, 20), (21, 22), (23, 24), (25, 26), (27, 28),
    (29, 30), (31, 32), (33, 34), (35, 36), (37, 38), (39, 40), (41, 42), (53, 54), (55, 56),
    (57, 58), (59, 60), (61, 62), (65, 66), (67, 68),
)
#: Inner-lip FAP -> its outer-lip counterpart (same motion of the outer contour).
INNER_OUTER = tuple((k, k + 47) for k in range(4, 14))


def skin_translation_faps() -> list[int]:
    """Translation FAPs whose point is on the skin (not eyeball or tongue)."""
    return [f.number for f in FAPS if f.kind == "translation" and f.feature_point not in NOT_SKIN]


def unit_vectors(fapu: Fapu) -> np.ndarray:
    """(68, 3): displacement of each translation FAP's point per unit value (zero for others)."""
    u = np.zeros((N_FAPS, 3))
    for f in FAPS:
        if f.kind == "translation":
            u[f.number - 1] = np.asarray(f.direction, float) * fapu.unit(f.fapu)
    return u


class PointMotion:
    """Map from the 68 FAP values to the displacements of a fixed list of feature points.

    `control_of` (optional) merges feature points into controls (points at one position): a
    control moves by the mean displacement of its points that move in the frame, so a FAP of
    either point alone moves it exactly, and equal values on both (lip coupling) too.
    """

    def __init__(self, point_ids: Sequence[str], fapu: Fapu, control_of: Sequence[int] | None = None,
                 gains: dict[str, float] | None = None, *, jaw_in_dffd: bool = True,
                 depth: dict[tuple[str, int], np.ndarray] | None = None,
                 opening_gains: dict[str, float] | None = None):
        """`jaw_in_dffd` False leaves the jaw FAPs out (the Animator turns the jaw about its hinge);
        `depth` adds, per (point, FAP), a displacement per unit value beyond the standard's axis;
        `opening_gains` gives derived points another gain for their point's values below 0 (a lid
        margin opens more evenly than it closes)."""
        self.point_ids = tuple(point_ids)
        if control_of is None:
            control_of = np.arange(len(self.point_ids))
        self._control_of = np.asarray(control_of, int)
        self.n_controls = int(self._control_of.max()) + 1 if len(self._control_of) else 0
        self._identity = np.array_equal(self._control_of, np.arange(len(self.point_ids)))
        self._merged = self.n_controls < len(self.point_ids)
        self._points = np.zeros((len(self.point_ids), 3))
        u = unit_vectors(fapu)
        index = {p: i for i, p in enumerate(self.point_ids)}
        # (k, 3, 68): point i moves by matrix[i] @ values.
        m = np.zeros((len(self.point_ids), 3, N_FAPS))
        for k in skin_translation_faps():
            p = FAPS[k - 1].feature_point
            if p in index and k not in JAW_FAPS:
                m[index[p], :, k - 1] += u[k - 1]
        for p in JAW_CARRIED if jaw_in_dffd else ():
            if p in index:
                for k in JAW_FAPS:
                    m[index[p], :, k - 1] += u[k - 1]
        # Derived points ("3.1~812": a lid-margin vertex, "2.3~40": a follower) move as their
        # point, jaw included, scaled by a gain.
        for p, gain in (gains or {}).items():
            root = control_root(p)
            faps = [k for k in skin_translation_faps() if FAPS[k - 1].feature_point == root and k not in JAW_FAPS]
            if root in JAW_CARRIED and jaw_in_dffd:
                faps += list(JAW_FAPS)
            for k in faps:
                m[index[p], :, k - 1] += gain * u[k - 1]
                m[index[p], :, k - 1] += gain * (depth or {}).get((root, k), 0.0)
        for (p, k), extra in (depth or {}).items():
            if p in index:
                m[index[p], :, k - 1] += extra
        # Values below 0 of a derived point's own FAPs: its opening gain instead (added on the
        # values' negative part, so the matrix stays one product per frame).
        below = np.zeros_like(m)
        for p, opening in (opening_gains or {}).items():
            root = control_root(p)
            if p not in index or p not in (gains or {}):
                continue
            for k in skin_translation_faps():
                if FAPS[k - 1].feature_point == root and k not in JAW_FAPS:
                    below[index[p], :, k - 1] += (opening - gains[p]) * u[k - 1]
        self._below = below.reshape(-1, N_FAPS) if below.any() else None
        self._negative = np.zeros(N_FAPS)
        self._matrix = m.reshape(-1, N_FAPS)
        self._jaw = u[[k - 1 for k in JAW_FAPS]].T.copy()  # (3, 3): jaw displacement per jaw FAP
        self._jaw_cols = np.array([k - 1 for k in JAW_FAPS])
        self.driven_faps = sorted(
            {k for k in skin_translation_faps() if FAPS[k - 1].feature_point in index}
        )

    def displacements(self, values: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(k, 3) displacement of each control for one frame of FAP values (68,)."""
        if out is None:
            out = np.empty((self.n_controls, 3))
        if self._identity:
            np.matmul(self._matrix, values, out=out.reshape(-1))
            self._add_below(values, out.reshape(-1))
            return out
        np.matmul(self._matrix, values, out=self._points.reshape(-1))
        self._add_below(values, self._points.reshape(-1))
        if not self._merged:  # a reordering only
            out[self._control_of] = self._points
            return out
        moving = np.any(self._points != 0.0, axis=1)
        out[:] = 0.0
        np.add.at(out, self._control_of, self._points)
        count = np.bincount(self._control_of, weights=moving, minlength=self.n_controls)
        out /= np.maximum(count, 1.0)[:, None]
        return out

    def _add_below(self, values: np.ndarray, flat: np.ndarray) -> None:
        if self._below is not None:
            np.minimum(values, 0.0, out=self._negative)
            flat += self._below @ self._negative

    def jaw(self, values: np.ndarray) -> np.ndarray:
        """(3,) displacement of the lower jaw (and what it carries: lower teeth, tongue)."""
        return self._jaw @ values[self._jaw_cols]


def fill_plan(sent: Iterable[bool], *, symmetric_fill: bool, lip_coupling: bool) -> list[tuple[int, int, str]]:
    """Which unsent FAPs copy which sent ones: [(target, source, rule)], FAP numbers, in order.

    `sent[k-1]` says whether FAP k was transmitted at all. Symmetric fill comes first, so that
    an inner-lip FAP sent for one side fills the other side and then both outer ones. Lip
    coupling goes both ways (an outer-lip FAP with no inner counterpart drives the inner one
    too), as the Xface player does, so that a stream of outer-lip FAPs does not tear the lips.
    """
    have = np.array(list(sent), dtype=bool)
    if have.shape != (N_FAPS,):
        raise ValueError(f"sent must have {N_FAPS} flags, found {have.shape}")
    have = have.copy()
    plan = []
    rules = []
    if symmetric_fill:
        rules += [(a, b, "symmetric fill") for a, b in LEFT_RIGHT]
    if lip_coupling:
        rules += [(a, b, "lip coupling") for a, b in INNER_OUTER]
    for a, b, rule in rules:
        if have[a - 1] and not have[b - 1]:
            plan.append((b, a, rule))
            have[b - 1] = True
        elif have[b - 1] and not have[a - 1]:
            plan.append((a, b, rule))
            have[a - 1] = True
    return plan


def describe_fill(target: int, source: int, rule: str) -> str:
    """The warning a fill gives, once."""
    t, s = FAPS[target - 1], FAPS[source - 1]
    return f"{rule}: FAP {t.number} {t.name} is not sent; it takes the value of FAP {s.number} {s.name}"
