"""The lips: protrusion of the whole lip, and the stops that keep the inner lips from crossing
each other or sinking behind the teeth (the depth the corner FAPs lack is openaxes.py's).

The push acts on the first-level control displacements (dq); the stops on where the controls end
(exact.ExactAxes.resolve), before the DFFD moves the skin.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..face import FaceModel
from .fap_numbers import PUSH_B_LIP, PUSH_T_LIP
from .jaw import JawMotion
from .rig import Rig

#: Share of lip protrusion (FAPs 16, 17) the lip's side points and its corners take.
LIP_PUSH_SIDE, LIP_PUSH_CORNER = 0.8, 0.3
#: How far apart (in MNS0, beyond their rest gap) two lips are no longer pressed together.
LIP_CONTACT = 0.1
#: How far (MNS0) below the upper incisors' edge a lip still meets the upper teeth.
TEETH_BAND = 0.1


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


@dataclass(frozen=True)
class TeethStop:
    """The inner midpoints and the incisors' edges they stay in front of."""

    upper: int  # control of 2.2
    lower: int  # control of 2.3
    rest_upper: np.ndarray
    rest_lower: np.ndarray
    upper_teeth: np.ndarray  # 9.10
    lower_teeth: np.ndarray  # 9.11 (rides with the jaw)
    band: float  # TEETH_BAND in the face's units


class Lips:
    """The lips of one face, set up once per face."""

    def __init__(self, face: FaceModel, rig: Rig, units: np.ndarray):
        fp = face.positions()
        index = {fid: int(rig.control_of[i]) for i, fid in enumerate(rig.control_ids)}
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
                self.pairs.append(LipPair(index[up], index[lo], fp[up].copy(), fp[lo].copy()))
        # The inner midpoints stay in front of the teeth they face: the upper lip and a lower lip
        # raised to the upper incisors' edge (f, v) in front of the upper teeth (9.10), the lower
        # lip below the lower incisors' edge in front of the lower teeth (9.11, which ride with it).
        self.teeth: TeethStop | None = None
        if all(p in index for p in ("2.2", "2.3")) and all(p in fp for p in ("9.10", "9.11")):
            self.teeth = TeethStop(index["2.2"], index["2.3"], fp["2.2"].copy(), fp["2.3"].copy(), fp["9.10"].copy(),
                                   fp["9.11"].copy(), TEETH_BAND * face.fapu.MNS * 1024.0)

    def push(self, v: np.ndarray, dq: np.ndarray) -> None:
        """Protrusion FAPs push their whole lip forward (in place on the controls' dq)."""
        for p in self.pushes:
            if v[p.fap - 1] > 0:
                dq[p.idx] += v[p.fap - 1] * p.push

    def stop(self, final: np.ndarray, jaw: JawMotion, dq: np.ndarray, exact: np.ndarray) -> None:
        """On the controls' final positions (after the jaw's turn, sent axes exact): inner lips
        that would cross meet and stop; lips pressed together stay together in depth instead of
        the lower one going back with the turn; lip midpoints stay in front of the teeth.
        `dq` the displacements before the turn, `exact` the sent axes (controls, 3)."""
        for pair in self.pairs:
            self._stop_pair(final, pair, jaw, dq, exact)
        if self.teeth is not None:
            self._stop_at_teeth(final, self.teeth, jaw)

    def _stop_pair(self, final, pair: LipPair, jaw: JawMotion, dq, exact) -> None:
        up, lo = pair.upper, pair.lower
        if jaw.angle and not exact[lo, 2]:
            # Lips pressed together (p, b, m over a slightly open jaw) stay pressed together: the
            # lower one keeps its depth before the turn, fading out as the lips part by
            # LIP_CONTACT MNS0 beyond their rest gap.
            parted = (final[up, 1] - final[lo, 1]) - (pair.rest_upper[1] - pair.rest_lower[1])
            contact = 1.0 - min(max(parted / self._contact, 0.0), 1.0)
            if contact > 0:
                unturned = pair.rest_lower[2] + dq[lo, 2]
                final[lo, 2] += contact * (unturned - final[lo, 2])
        overlap = final[lo, 1] - final[up, 1]
        if overlap > 0:
            # Each lip gives back in proportion to how far it moved towards the other: a lip
            # moving into a still one stops at it.
            a = max(pair.rest_upper[1] - final[up, 1], 0.0)
            b = max(final[lo, 1] - pair.rest_lower[1], 0.0)
            share_up = a / (a + b) if a + b > 0 else 0.5
            final[up, 1] += share_up * overlap
            final[lo, 1] -= (1.0 - share_up) * overlap

    @staticmethod
    def _stop_at_teeth(final, stop: TeethStop, jaw: JawMotion) -> None:
        up, lo = stop.upper, stop.lower
        upper_teeth, band = stop.upper_teeth, stop.band
        lower_teeth = jaw.rotation @ stop.lower_teeth + jaw.translation  # the lower teeth ride the jaw
        if final[up, 1] > upper_teeth[1] - band:
            final[up, 2] = max(final[up, 2], upper_teeth[2])
        if final[lo, 1] < lower_teeth[1]:
            final[lo, 2] = max(final[lo, 2], lower_teeth[2])
        if final[lo, 1] > upper_teeth[1] - band:
            final[lo, 2] = max(final[lo, 2], upper_teeth[2])
