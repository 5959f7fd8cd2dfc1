"""The eyelids: closing FAPs stop where the two lids meet, lid vertices slide round the eyeball
(anatomy.lid_slide) and never sink into it."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..face import FaceModel
from . import kernels
from .anatomy import lid_slide
from .controls import control_root, is_derived
from .fap_numbers import CLOSE_B_L_EYELID, CLOSE_B_R_EYELID, CLOSE_T_L_EYELID, CLOSE_T_R_EYELID
from .rig import Rig

#: Lid vertices pushed out of the eyeball stay this fraction of its radius above its surface.
LID_GAP = 0.03
#: A sliding lid vertex keeps at least this share of its distance from the eyeball's axis in depth.
LID_MIN_DEPTH = 0.3


@dataclass(frozen=True)
class LidLimit:
    """The closing FAPs of one eye's two lids and the sum of values at which their margins meet
    (IRISD is measured on one eye; the other may differ)."""

    upper: int  # FAP number
    lower: int
    limit: float


@dataclass(frozen=True)
class LidShell:
    """An eye's lid vertices in front of its eyeball, and the distance from its centre each keeps."""

    side: str
    idx: np.ndarray
    keep: np.ndarray


@dataclass(frozen=True)
class LidSlide:
    """An eye's lid vertices that slide round its eyeball (anatomy.lid_slide)."""

    side: str
    idx: np.ndarray
    share: np.ndarray
    rho: np.ndarray
    depth: np.ndarray


class Lids:
    """Both eyes' lids, set up once per face."""

    def __init__(self, face: FaceModel, rig: Rig, eyes: dict[str, tuple[np.ndarray, float]]):
        self.eyes = eyes
        rest = rig.rest
        self.shells: list[LidShell] = []
        self.slides: list[LidSlide] = []
        for side, (centre, radius) in eyes.items():
            idx = np.concatenate([rig.regions.get(f"{side}_{w}_eyelid", np.zeros(0, int)) for w in ("upper", "lower")])
            idx = np.unique(idx)
            if not len(idx):
                continue
            rel = rest[idx] - centre
            idx = idx[rel[:, 2] > 0.0]  # in front of the eyeball's centre only
            r0 = np.linalg.norm(rest[idx] - centre, axis=1)
            # Never deeper than at rest, never closer than LID_GAP above the eyeball.
            keep = np.minimum(r0, radius * (1.0 + LID_GAP))
            self.shells.append(LidShell(side, idx, keep))
            self.slides.append(LidSlide(side, *lid_slide(rest, idx, centre, radius, LID_MIN_DEPTH)))
        # A lid's margin controls that, closing as the other lid opens (both move with the gaze),
        # move as evenly as they open (rig.opening_gains): per lid, its closing FAP, the other
        # lid's, its controls and their extra share (the upper lid closes downwards).
        self.gazing: list[tuple[int, int, np.ndarray, np.ndarray]] = []
        irisd = face.fapu.IRISD
        for root, (f_mine, f_other) in (("3.1", (CLOSE_T_L_EYELID, CLOSE_B_L_EYELID)), ("3.2", (CLOSE_T_R_EYELID, CLOSE_B_R_EYELID)),
                                        ("3.3", (CLOSE_B_L_EYELID, CLOSE_T_L_EYELID)), ("3.4", (CLOSE_B_R_EYELID, CLOSE_T_R_EYELID))):
            down = -1.0 if root in ("3.1", "3.2") else 1.0
            pairs = [(int(rig.control_of[j]), (rig.opening_gains or {}).get(cid, g) - g)
                     for j, cid in enumerate(rig.control_ids)
                     if control_root(cid) == root and is_derived(cid) for g in (rig.gains.get(cid, 1.0),)]
            pairs = [(c, d) for c, d in pairs if d != 0.0]
            if pairs:
                self.gazing.append((f_mine - 1, f_other - 1, np.array([c for c, _ in pairs], int),
                                    down * irisd * np.array([d for _, d in pairs])))
        # A lid closes as far as the other lid's margin, not through it.
        fp = face.positions()
        self.limits: list[LidLimit] = []
        for (up, lo), (f_up, f_lo) in ((("3.1", "3.3"), (CLOSE_T_L_EYELID, CLOSE_B_L_EYELID)),
                                       (("3.2", "3.4"), (CLOSE_T_R_EYELID, CLOSE_B_R_EYELID))):
            if up in fp and lo in fp and fp[up][1] > fp[lo][1]:
                self.limits.append(LidLimit(f_up, f_lo, (fp[up][1] - fp[lo][1]) / face.fapu.IRISD))

    def stop(self, v: np.ndarray) -> None:
        """Closing FAPs of both lids of an eye that would cross: each gives up its share of the
        excess (in place on the values `v`)."""
        for lim in self.limits:
            up, lo = lim.upper - 1, lim.lower - 1
            excess = v[up] + v[lo] - lim.limit
            if excess > 0:
                a, b = max(v[up], 0.0), max(v[lo], 0.0)
                v[up] -= excess * a / (a + b)
                v[lo] -= excess * b / (a + b)

    def follow_gaze(self, v: np.ndarray, dq: np.ndarray) -> None:
        """The part of a lid's closing that the other lid shares by opening (both go down or up
        with the gaze) moves its margin as evenly as an opening does (in place on the controls'
        own displacements dq)."""
        for mine, other, controls, extra in self.gazing:
            shared = min(v[mine], -v[other])  # closing values are > 0 for both lids
            if shared > 0.0:
                dq[controls, 1] += shared * extra

    def slide(self, buffer: np.ndarray) -> None:
        """Lid vertices slide round the eyeball: depth from their new height on their circle."""
        for s in self.slides:
            kernels.slide_on_circle(buffer, s.idx, s.share, s.rho, s.depth, self.eyes[s.side][0], LID_MIN_DEPTH)

    def keep_on_eyes(self, buffer: np.ndarray, centres: dict[str, np.ndarray]) -> None:
        """Lid vertices inside their eyeball come forward onto it (x and y kept, so a lid point
        still moves by exactly its FAP along y); neutral lids stay bit-exact."""
        for s in self.shells:
            kernels.out_of_ball(buffer, s.idx, s.keep, centres[s.side])
