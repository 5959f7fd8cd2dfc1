"""The brows: the inner ends (4.1, 4.2) never meet, and drawn together they fold the skin between
them into two vertical furrows (the corrugators' "frown lines").

A squeeze (FAPs 37, 38) sent in full may ask more than the face has room for (the MPEG-4 anger
profile draws each inner end 0.21 ES in; on the ICT head they are 0.17 ES from the midline): like
lips, brows stop where tissue stops them. Up to half the room they have (their rest gap less
BROW_MIN_GAP of it) they come together exactly as asked; beyond, the approach saturates smoothly
(tanh) at the whole room, each giving up its own share. The furrows are a displacement
into the face of the skin between the inner ends, fixed per face: two grooves at FURROW_AT of the
half gap either side of the midline, FURROW_WIDTH of the half gap wide (Gaussian), fading in
height from the nose's bridge (9.6/9.7) to just above the brows; their depth per frame is
FURROW_DEPTH x how far the inner ends came together.
"""
from __future__ import annotations

import numpy as np

from ..face import FaceModel
from ..geometry import smoothstep
from .rig import Rig

BROW_MIN_GAP = 0.45  # share of the inner brows' rest gap they keep at the most squeezed
FURROW_AT, FURROW_WIDTH = 0.45, 0.16  # shares of the half gap: the grooves' place and width
FURROW_DEPTH = 0.25  # groove depth per unit of the inner ends' approach
X, Z = 0, 2


class Brows:
    """The inner brows' stop and the furrows between them, set up once per face."""

    def __init__(self, face: FaceModel, rig: Rig):
        fp = face.positions()
        index = {fid: int(rig.control_of[i]) for i, fid in enumerate(rig.control_ids)}
        self.inner = None
        self.furrow_idx = np.zeros(0, int)
        self.furrow_weight = np.zeros(0)
        if not all(p in index for p in ("4.1", "4.2")) or fp["4.1"][0] <= fp["4.2"][0]:
            return
        left, right = index["4.1"], index["4.2"]
        gap = float(fp["4.1"][0] - fp["4.2"][0])
        self.inner = (left, right, gap, float(fp["4.1"][0]), float(fp["4.2"][0]))
        mid = 0.5 * (fp["4.1"][0] + fp["4.2"][0])
        half = 0.5 * gap
        bridge = [fp[p][1] for p in ("9.6", "9.7") if p in fp]
        low = min(bridge) if bridge else fp["4.1"][1] - gap
        brow = 0.5 * (fp["4.1"][1] + fp["4.2"][1])
        high = brow + 0.4 * (brow - low)
        rest = rig.rest
        x, y = np.abs(rest[:, 0] - mid), rest[:, 1]
        front = rest[:, 2] > 0.5 * (fp["4.1"][2] + fp["4.2"][2]) - gap
        across = np.exp(-(((x - FURROW_AT * half) / (FURROW_WIDTH * half)) ** 2))
        along = smoothstep((y - low) / max(0.3 * (brow - low), 1e-9)) * (1.0 - smoothstep((y - brow) / max(high - brow, 1e-9)))
        weight = np.where(front & (x < half), across * along, 0.0)
        self.furrow_idx = np.flatnonzero(weight > 1e-3)
        self.furrow_weight = weight[self.furrow_idx]
        self._approach = 0.0

    def stop(self, final: np.ndarray) -> None:
        """The inner brows' final positions (controls): drawn together no closer than
        BROW_MIN_GAP of their rest gap, smoothly (in place); remembers the approach."""
        self._approach = 0.0
        if self.inner is None:
            return
        left, right, gap, x_left, x_right = self.inner
        in_left, in_right = x_left - final[left, X], final[right, X] - x_right
        approach = in_left + in_right
        if approach <= 0:
            return
        self._approach = approach
        most = (1.0 - BROW_MIN_GAP) * gap
        free = 0.5 * most  # exact up to here
        if approach <= free:
            return
        kept = free + (most - free) * np.tanh((approach - free) / (most - free))
        final[left, X] = x_left - in_left * kept / approach
        final[right, X] = x_right + in_right * kept / approach
        self._approach = kept

    def furrow(self, buffer: np.ndarray) -> None:
        """Fold the skin between the brows by how far they came together (in place)."""
        if self._approach > 0 and len(self.furrow_idx):
            buffer[self.furrow_idx, Z] -= FURROW_DEPTH * self._approach * self.furrow_weight
