"""Eyelashes: each lash vertex rides the deformed skin vertex nearest it (where its strip grows),
on a lid margin if the rig found them, else in a lid region, and turns with that vertex round
its eyeball (kernels.ride_lid), so that lashes tip with their lid."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..face import FaceModel
from . import kernels
from .rig import Rig


@dataclass(frozen=True)
class LashStrip:
    """One lash part and the skin vertices it rides."""

    out: np.ndarray  # the part's view into the pose buffer
    neutral: np.ndarray
    anchor: np.ndarray  # per lash vertex: the deformed vertex it rides (index into the buffer)
    anchor_rest: np.ndarray  # (n, 3) those vertices at rest
    offset: np.ndarray  # (n, 3) each lash vertex from its anchor at rest
    centre: np.ndarray | None  # the eyeball whose lid it rides; None: the lashes only translate


class Lashes:
    """The face's lash parts, set up once per face."""

    def __init__(self, face: FaceModel, rig: Rig, eyes: dict[str, tuple[np.ndarray, float]],
                 parts: dict[str, np.ndarray]):
        from scipy.spatial import cKDTree

        self.strips: list[LashStrip] = []
        lashes = face.parts_with_role("lash")
        rest = rig.rest
        if not lashes or not len(rest):
            return
        lids = list((rig.margins or {}).values()) or [rig.regions[r] for r in rig.regions if r.endswith("eyelid")]
        among = np.unique(np.concatenate(lids)) if lids else np.arange(len(rest))
        tree = cKDTree(rest[among])
        centres = {side: centre for side, (centre, _) in eyes.items()}
        for p in lashes:
            _, k = tree.query(p.vertices)
            anchor = among[k]
            side = min(centres, key=lambda s: np.linalg.norm(p.vertices.mean(axis=0) - centres[s]), default=None)
            centre = None if side is None else np.asarray(centres[side], float)
            self.strips.append(LashStrip(parts[p.name], p.vertices, anchor, rest[anchor].copy(),
                                         p.vertices - rest[anchor], centre))

    def ride(self, buffer: np.ndarray) -> None:
        """Place every lash for the lid vertices now in `buffer`."""
        for s in self.strips:
            if s.centre is None:  # no eyeball to turn round: the lashes go as their anchors go
                np.add(s.neutral, buffer[s.anchor], out=s.out)
                np.subtract(s.out, s.anchor_rest, out=s.out)
            else:
                kernels.ride_lid(buffer, s.anchor, s.anchor_rest, s.offset, s.neutral, s.centre, s.out)
