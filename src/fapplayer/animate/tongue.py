"""The tongue: it bends (rigid.TongueBend) by its FAPs and rides on the jaw."""
from __future__ import annotations

import numpy as np

from ..face import FaceModel
from . import kernels
from .fap_numbers import RAISE_TONGUE, RAISE_TONGUE_TIP, SHIFT_TONGUE_TIP, THRUST_TONGUE_TIP, TONGUE_FAPS, TONGUE_ROLL
from .jaw import JawMotion
from .lowlevel import unit_vectors
from .rigid import TongueBend


class Tongue:
    """The face's tongue parts, set up once per face.

    Its tip (6.1) and body (6.2) points are the face's, else the tongue's foremost vertex and the
    top of the tongue above its centre; `points` maps those the face lacked to (part, vertex).
    """

    def __init__(self, face: FaceModel, parts: dict[str, np.ndarray]):
        self.bends: list[tuple[np.ndarray, TongueBend]] = []  # (the part's view into the buffer, its bend)
        self.points: dict[str, tuple[str, int]] = {}
        self._units = unit_vectors(face.fapu)
        self._au = face.fapu.AU
        tongues = face.parts_with_role("tongue")
        if not tongues:
            return
        allv = np.concatenate([p.vertices for p in tongues])
        fps = face.feature_points
        if "6.1" in fps:
            tip = np.asarray(fps["6.1"].position, float)
        else:
            tip = allv[np.argmax(allv[:, 2])]
            self.points["6.1"] = _nearest_vertex(tongues, tip)
        if "6.2" in fps:
            body = np.asarray(fps["6.2"].position, float)
        else:
            c = allv.mean(axis=0)
            ring = np.linalg.norm((allv - c)[:, [0, 2]], axis=1)
            close = ring <= np.quantile(ring, 0.1)
            body = allv[close][np.argmax(allv[close][:, 1])]  # top of the tongue above its centre
            self.points["6.2"] = _nearest_vertex(tongues, body)
        for p in tongues:
            self.bends.append((parts[p.name], TongueBend(p.vertices, tip, body)))

    def faps(self) -> set[int]:
        """The tongue FAPs this face can show (all five with a tongue, else none)."""
        return set(TONGUE_FAPS) if self.bends else set()

    def bend(self, v: np.ndarray, jaw: JawMotion) -> None:
        """Bend the tongue for FAP values `v` and carry it on the jaw."""
        if not self.bends:
            return
        u = self._units
        tip = (u[SHIFT_TONGUE_TIP - 1] * v[SHIFT_TONGUE_TIP - 1] + u[RAISE_TONGUE_TIP - 1] * v[RAISE_TONGUE_TIP - 1]
               + u[THRUST_TONGUE_TIP - 1] * v[THRUST_TONGUE_TIP - 1])
        body = u[RAISE_TONGUE - 1] * v[RAISE_TONGUE - 1]
        for out, bend in self.bends:
            bend.apply(tip, body, v[TONGUE_ROLL - 1] * self._au, out)
            kernels.affine(out, jaw.rotation, jaw.translation)


def _nearest_vertex(parts, point) -> tuple[str, int]:
    best = min(((float(np.linalg.norm(p.vertices - point, axis=1).min()), p) for p in parts), key=lambda t: t[0])[1]
    return best.name, int(np.argmin(np.linalg.norm(best.vertices - point, axis=1)))
