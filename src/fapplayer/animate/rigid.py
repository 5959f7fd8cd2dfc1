"""Rigid and special parts: the rows of a "teeth" part at the bite, the tongue's bend."""
from __future__ import annotations

import numpy as np

from ..geometry import smoothstep
from ..meshgraph import components


class TongueBend:
    """The tongue as a rigid body that bends: tip and body move, the root stays, edges roll.

    Along the tongue's length (z, back to front) each vertex has a tip weight (0 at the body
    point 6.2 or behind it, 1 at the tip 6.1, smooth in between) and a body weight (1 at the body
    point, falling to 0 at the root and at the tip). A vertex moves by
    tip_weight * tip displacement + body_weight * body displacement; tongue_roll (FAP 47) turns
    each half of the tongue up about the midline by the FAP's angle ("concave upward"), which
    is exact for the border points 6.3 / 6.4 lying on the midline's level.
    """

    def __init__(self, vertices: np.ndarray, tip: np.ndarray, body: np.ndarray):
        v = np.asarray(vertices, float)
        z_tip, z_body = float(tip[2]), float(body[2])
        z_root = float(v[:, 2].min())
        if not z_root < z_body < z_tip:
            # A tongue without a clear root/body/tip order: the tip point drives it all.
            z_body = z_root + 0.5 * (z_tip - z_root) if z_tip > z_root else z_root
        s = np.clip((v[:, 2] - z_body) / max(z_tip - z_body, 1e-12), 0.0, 1.0)
        self.tip_weight = smoothstep(s)
        behind = np.clip((v[:, 2] - z_root) / max(z_body - z_root, 1e-12), 0.0, 1.0)
        self.body_weight = np.where(v[:, 2] <= z_body, behind, 1.0 - self.tip_weight)
        self.mid_x = float(body[0])
        self._offset = v[:, 0] - self.mid_x  # signed distance from the midline
        self._rest = v

    def apply(self, tip_d: np.ndarray, body_d: np.ndarray, roll: float, out: np.ndarray) -> np.ndarray:
        """Write the bent tongue into out (n, 3), neutral + displacements (before the jaw)."""
        np.copyto(out, self._rest)
        out += self.tip_weight[:, None] * tip_d
        out += self.body_weight[:, None] * body_d
        if roll:
            # Each half turns about the midline: |offset| -> |offset| cos, height + |offset| sin.
            a = np.abs(self._offset)
            out[:, 0] -= self._offset * (1.0 - np.cos(roll))
            out[:, 1] += a * np.sin(roll)
        return out


def bite_height(face) -> float:
    """The height (y) between the upper and lower teeth of a face.

    From the teeth feature points (9.10 bottom of the upper teeth, 9.11 top of the lower) when
    the face has them; else from parts of roles upper_teeth / lower_teeth; else, in parts of
    role "teeth", at the widest gap between the heights of their connected pieces (each tooth a
    piece); else at the middle of those parts.
    """
    fps = face.feature_points
    if "9.10" in fps and "9.11" in fps:
        return float(0.5 * (fps["9.10"].position[1] + fps["9.11"].position[1]))
    up, lo = face.parts_with_role("upper_teeth"), face.parts_with_role("lower_teeth")
    if up and lo:
        return float(0.5 * (min(p.vertices[:, 1].min() for p in up) + max(p.vertices[:, 1].max() for p in lo)))
    heights = []
    for p in face.parts_with_role("teeth"):
        label = components(p.faces, len(p.vertices))
        heights.extend(np.bincount(label, p.vertices[:, 1]) / np.maximum(np.bincount(label), 1))
    heights = np.sort(heights)
    if len(heights) >= 2:
        k = int(np.argmax(np.diff(heights)))
        return float(0.5 * (heights[k] + heights[k + 1]))
    allv = np.concatenate([p.vertices for p in face.parts_with_role("teeth")])
    return float(np.median(allv[:, 1]))


def lower_row(part, bite: float) -> np.ndarray:
    """Mask of the vertices of a "teeth" part that ride with the jaw: the pieces (connected
    components) whose mean height is below the bite; a piece spanning it is cut vertex by vertex."""
    label = components(part.faces, len(part.vertices))
    y = part.vertices[:, 1]
    mean = np.bincount(label, y) / np.maximum(np.bincount(label), 1)
    lo, hi = (np.full(label.max() + 1, np.inf), np.full(label.max() + 1, -np.inf))
    np.minimum.at(lo, label, y)
    np.maximum.at(hi, label, y)
    spans = (lo < bite) & (hi > bite) & (np.bincount(label) > 0.5 * len(y))  # one big piece: a gums mesh
    lower = mean[label] < bite
    lower[spans[label]] = y[spans[label]] < bite
    return lower
