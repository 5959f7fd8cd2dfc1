"""The lips: the depth the standard's in-plane corner FAPs lack, protrusion of the whole lip, and
the stops that keep the inner lips from crossing each other or sinking behind the teeth.

These act on the first-level control displacements (dq) before the DFFD moves the skin.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..face import FaceModel
from ..mpeg4 import FAPS
from .fap_numbers import CORNER_FAPS, PUSH_B_LIP, PUSH_T_LIP
from .jaw import JawMotion
from .rig import Rig

#: Share of lip protrusion (FAPs 16, 17) the lip's side points and its corners take.
LIP_PUSH_SIDE, LIP_PUSH_CORNER = 0.8, 0.3
#: How far apart (in MNS0, beyond their rest gap) two lips are no longer pressed together.
LIP_CONTACT = 0.1
#: How far (MNS0) below the upper incisors' edge a lip still meets the upper teeth.
TEETH_BAND = 0.1


def lip_depth(face: FaceModel, rest: np.ndarray, units: np.ndarray) -> dict[tuple[str, int], np.ndarray]:
    """Depth the standard's in-plane lip FAPs lack: {(point, FAP): displacement per unit value}.

    The corner FAPs (6, 7, 12, 13, 53, 54, 59, 60) slide their corner along the skin's tangent
    plane there (fitted to the deformed vertices within 0.2 MW0 in front of the corner), so a
    stretched corner goes back round the teeth and a raised one rides up the cheek.
    """
    fp = face.positions()
    out: dict[tuple[str, int], np.ndarray] = {}
    if not len(rest):
        return out
    reach = 0.2 * face.fapu.MW * 1024.0
    for k in CORNER_FAPS:
        point = FAPS[k - 1].feature_point
        if point not in fp:
            continue
        c = fp[point]
        near = rest[(np.linalg.norm(rest - c, axis=1) < reach) & (rest[:, 2] > c[2] - 0.3 * reach)]
        if len(near) < 6:
            continue
        a = np.column_stack([near[:, 0] - c[0], near[:, 1] - c[1], np.ones(len(near))])
        (gx, gy, _), *_ = np.linalg.lstsq(a, near[:, 2] - c[2], rcond=None)
        u = units[k - 1]
        out[(point, k)] = np.array([0.0, 0.0, gx * u[0] + gy * u[1]])
    return out


@dataclass(frozen=True)
class LipPush:
    """A protrusion FAP and the controls it pushes forward, each by its share."""

    fap: int
    idx: np.ndarray  # control indices
    push: np.ndarray  # (k, 3) displacement per unit value


@dataclass(frozen=True)
class LipPair:
    """An upper and a lower inner-lip control that may meet but not cross."""

    upper: int  # control index
    lower: int
    rest_upper: np.ndarray  # (3,) at rest
    rest_lower: np.ndarray
    share: float  # the jaw's share at the lower one


@dataclass(frozen=True)
class TeethStop:
    """The inner midpoints and the incisors' edges they stay in front of."""

    upper: int  # control of 2.2
    lower: int  # control of 2.3
    rest_upper: np.ndarray
    rest_lower: np.ndarray
    upper_teeth: np.ndarray  # 9.10
    lower_teeth: np.ndarray  # 9.11 (rides with the jaw)
    share: float  # the jaw's share at 2.3
    band: float  # TEETH_BAND in the face's units


class Lips:
    """The lips of one face, set up once per face; `share_at` gives the jaw's share at a point."""

    def __init__(self, face: FaceModel, rig: Rig, units: np.ndarray, share_at, turning_jaw: bool):
        fp = face.positions()
        index = {fid: int(rig.control_of[i]) for i, fid in enumerate(rig.control_ids)}
        self._turning_jaw = turning_jaw  # a hinge: the lower lip rides on the jaw by its share
        self._mns = face.fapu.MNS
        # Lip protrusion (16, 17) pushes the whole lip forward, not its inner midpoint alone: the
        # outer midpoint as much, the other lip points by LIP_PUSH_SIDE, the corners by
        # LIP_PUSH_CORNER. Forward only: a lip drawn back (f, v) is its inner edge tucked under
        # the teeth, the outer lip stays.
        self.pushes: list[LipPush] = []
        for k, mid, outer, sides in ((PUSH_B_LIP, "2.3", "8.2", ("2.8", "2.9", "8.7", "8.8")),
                                     (PUSH_T_LIP, "2.2", "8.1", ("2.6", "2.7", "8.5", "8.6", "8.9", "8.10"))):
            if mid not in fp:
                continue
            pairs = [(outer, 1.0)] + [(q, LIP_PUSH_SIDE) for q in sides] + [
                (q, LIP_PUSH_CORNER) for q in ("2.4", "2.5", "8.3", "8.4")]
            pairs = [(index[p], share) for p, share in pairs if p in index]
            if pairs:
                self.pushes.append(LipPush(k, np.array([i for i, _ in pairs]),
                                           np.outer([w for _, w in pairs], units[k - 1])))
        self._contact = LIP_CONTACT * face.fapu.MNS * 1024.0
        self.pairs: list[LipPair] = []
        for up, lo in (("2.2", "2.3"), ("2.7", "2.9"), ("2.6", "2.8")):
            if up in index and lo in index and index[up] != index[lo]:
                self.pairs.append(LipPair(index[up], index[lo], fp[up].copy(), fp[lo].copy(), share_at(lo)))
        # The inner midpoints stay in front of the teeth they face: the upper lip and a lower lip
        # raised to the upper incisors' edge (f, v) in front of the upper teeth (9.10), the lower
        # lip below the lower incisors' edge in front of the lower teeth (9.11, which ride with it).
        self.teeth: TeethStop | None = None
        if all(p in index for p in ("2.2", "2.3")) and all(p in fp for p in ("9.10", "9.11")):
            self.teeth = TeethStop(index["2.2"], index["2.3"], fp["2.2"].copy(), fp["2.3"].copy(), fp["9.10"].copy(),
                                   fp["9.11"].copy(), share_at("2.3"), TEETH_BAND * face.fapu.MNS * 1024.0)

    def push(self, v: np.ndarray, dq: np.ndarray) -> None:
        """Protrusion FAPs push their whole lip forward (in place on the controls' dq)."""
        for p in self.pushes:
            if v[p.fap - 1] > 0:
                dq[p.idx] += v[p.fap - 1] * p.push

    def stop(self, dq: np.ndarray, jaw: JawMotion, v_open: float) -> None:
        """Inner-lip controls that would cross meet and stop; lips pressed together stay together;
        lip midpoints stay in front of the teeth (in place on dq). `v_open` is open_jaw's value."""
        r_jaw, t_jaw, theta = jaw.rotation, jaw.translation, jaw.angle
        drop = max(float(v_open), 0.0) * self._mns
        turning = self._turning_jaw and (theta or t_jaw.any())
        for pair in self.pairs:
            self._stop_pair(dq, pair, r_jaw, t_jaw, theta, drop, turning)
        if self.teeth is not None:
            self._stop_at_teeth(dq, self.teeth, r_jaw, t_jaw, turning)

    def _stop_pair(self, dq, pair: LipPair, r_jaw, t_jaw, theta, drop, turning) -> None:
        up, lo, p_up, p_lo, share = pair.upper, pair.lower, pair.rest_upper, pair.rest_lower, pair.share
        y_up = p_up[1] + dq[up, 1]
        if theta:
            # Lips pressed together (p, b, m over a slightly open jaw) stay pressed together:
            # the lower one keeps the place under the upper one that its FAPs give relative
            # to the chin's drop, instead of going lower and back with the turn (a point
            # ahead of the chin drops more). Fading out as the lips part by LIP_CONTACT MNS0.
            p = p_lo + dq[lo]
            q = p + share * ((r_jaw @ p + t_jaw) - p)
            parted = (y_up - (p[1] - share * drop)) - (p_up[1] - p_lo[1])
            contact = 1.0 - min(max(parted / self._contact, 0.0), 1.0)
            if contact > 0:
                dq[lo, 1] += contact * ((p[1] - share * drop) - q[1]) / (share * r_jaw[1, 1] + (1.0 - share))
                dq[lo, 2] += contact * (p[2] - q[2]) / (share * r_jaw[2, 2] + (1.0 - share))
        q = p_lo + dq[lo]
        if turning:
            # The lower lip rides on the jaw by its share (without a hinge, dq holds the jaw).
            q = q + share * ((r_jaw @ q + t_jaw) - q)
        overlap = q[1] - y_up
        if overlap > 0:
            # Each lip gives back in proportion to how far it moved towards the other: a lip
            # moving into a still one stops at it.
            a, b = max(-dq[up, 1], 0.0), max(dq[lo, 1], 0.0)
            share_up = a / (a + b) if a + b > 0 else 0.5
            dq[up, 1] += share_up * overlap
            dq[lo, 1] -= (1.0 - share_up) * overlap

    @staticmethod
    def _stop_at_teeth(dq, stop: TeethStop, r_jaw, t_jaw, turning) -> None:
        up, lo, p_up, p_lo = stop.upper, stop.lower, stop.rest_upper, stop.rest_lower
        upper_teeth, lower_teeth, share, band = stop.upper_teeth, stop.lower_teeth, stop.share, stop.band
        if p_up[1] + dq[up, 1] > upper_teeth[1] - band:
            dq[up, 2] = max(dq[up, 2], upper_teeth[2] - p_up[2])
        if p_lo[1] + dq[lo, 1] < lower_teeth[1]:  # in the jaw's frame: the lower teeth ride with it
            dq[lo, 2] = max(dq[lo, 2], lower_teeth[2] - p_lo[2])
        q = p_lo + dq[lo]
        if turning:
            q = q + share * ((r_jaw @ q + t_jaw) - q)
        if q[1] > upper_teeth[1] - band and q[2] < upper_teeth[2]:
            dq[lo, 2] += (upper_teeth[2] - q[2]) / (share * r_jaw[2, 2] + (1.0 - share))
