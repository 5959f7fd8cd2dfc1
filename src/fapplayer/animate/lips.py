"""The lips: the stops that keep the inner lips from crossing each other or sinking behind the
teeth, and a coarse mouth cavity's rim beside a corner kept inside the skin (a lip's depth as a
body, pushed out or rolled in, is openaxes.py's, as is the depth the corner FAPs lack).

The stops act on where the controls end (exact.ExactAxes.resolve), before the DFFD moves the skin.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..face import FaceModel
from .jaw import JawMotion
from .rig import Rig

#: How far apart (in MNS0, beyond their rest gap) two lips are no longer pressed together.
LIP_CONTACT = 0.1
#: How far (MNS0) below the upper incisors' edge a lip still meets the upper teeth.
TEETH_BAND = 0.1


@dataclass(frozen=True)
class LipPair:
    """An upper and a lower inner-lip control that may meet but not cross."""

    upper: int  # control index
    lower: int
    rest_upper: np.ndarray  # (3,) at rest
    rest_lower: np.ndarray
    lower_share: float = 0.0  # the jaw's share at the lower one (its thrust and shift carry it that far)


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

    def __init__(self, face: FaceModel, rig: Rig, units: np.ndarray, jaw_share: np.ndarray | None = None):
        """`jaw_share`: the jaw's share of each deformed vertex (jaw.Jaw.share), None without a hinge."""
        fp = face.positions()
        index = {fid: int(rig.control_of[i]) for i, fid in enumerate(rig.control_ids)}
        self._contact = LIP_CONTACT * face.fapu.MNS * 1024.0
        self.pairs: list[LipPair] = []
        for up, lo in (("2.2", "2.3"), ("2.7", "2.9"), ("2.6", "2.8")):
            if up in index and lo in index and index[up] != index[lo]:
                vertex = rig.control_vertex.get(lo)
                share = float(jaw_share[vertex]) if jaw_share is not None and vertex is not None else 0.0
                self.pairs.append(LipPair(index[up], index[lo], fp[up].copy(), fp[lo].copy(), share))
        # A coarse cavity's rim beside a corner (Song's) must stay inside the skin around it.
        # Following the corner it came out through the cheek when the corner went up and out
        # (joy); left where it was, it came through when the corner went in (/u/). So it moves
        # as the outer skin at its place does, but goes in and back as far as the corner when
        # the corner goes further that way. The skin's motion is one row of the DFFD over the
        # controls; a cavity control drives no outer skin, so the rim is not in its own row
        # (were it, the rim would keep following its corner).
        self._rims: list[tuple[int, np.ndarray, float]] = []
        mid = 0.5 * (fp["2.4"][0] + fp["2.5"][0]) if "2.4" in fp and "2.5" in fp else 0.0
        for cid, skin in (rig.rim_anchors or {}).items():
            row = rig.deformer.vertex_matrix[skin] @ rig.deformer.second_matrix
            rim = int(rig.control_of[rig.control_ids.index(cid)])
            weights = np.asarray(row.todense()).reshape(-1)
            if abs(weights[rim]) < 1e-9:
                self._rims.append((rim, weights, float(np.sign(rig.controls[rim][0] - mid))))
        # The inner midpoints stay in front of the teeth they face: the upper lip and a lower lip
        # raised to the upper incisors' edge (f, v) in front of the upper teeth (9.10), the lower
        # lip below the lower incisors' edge in front of the lower teeth (9.11, which ride with it).
        self.teeth: TeethStop | None = None
        if all(p in index for p in ("2.2", "2.3")) and all(p in fp for p in ("9.10", "9.11")):
            self.teeth = TeethStop(index["2.2"], index["2.3"], fp["2.2"].copy(), fp["2.3"].copy(), fp["9.10"].copy(),
                                   fp["9.11"].copy(), TEETH_BAND * face.fapu.MNS * 1024.0)

    def follow_skin(self, dq: np.ndarray) -> None:
        """Move each cavity rim beside a corner with the outer skin at its place (in place on the
        controls' displacements, before the DFFD)."""
        for rim, weights, outward in self._rims:
            skin, corner = weights @ dq, dq[rim].copy()  # dq[rim]: its corner's motion (gain 1)
            dq[rim] = skin
            if outward * corner[0] < outward * skin[0]:
                dq[rim, 0] = corner[0]
            dq[rim, 2] = min(corner[2], skin[2])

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
            # LIP_CONTACT MNS0 beyond their rest gap. Only the turn's swing is undone: the jaw's
            # thrust still carries it (the sculpted jawForward moves 2.8 0.90 cm with 2.3's 0.92).
            parted = (final[up, 1] - final[lo, 1]) - (pair.rest_upper[1] - pair.rest_lower[1])
            contact = 1.0 - min(max(parted / self._contact, 0.0), 1.0)
            if contact > 0:
                unturned = pair.rest_lower[2] + dq[lo, 2] + pair.lower_share * jaw.shift[2]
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
