"""Regions of the skin that animation keeps apart, and how to find them on a face without any.

Vocabulary (FacePart.regions): upper_lip, lower_lip, jaw and the four eyelids. A loaded face
carries none; derive_regions splits its lips along the inner-lip contact line through 2.5,
2.7/2.9, 2.2/2.3, 2.6/2.8, 2.4 and its lids at the mid-height of 3.1/3.3 (3.2/3.4).
"""
from __future__ import annotations

import numpy as np

from ..face import FaceModel

LID_REGIONS = ("l_upper_eyelid", "l_lower_eyelid", "r_upper_eyelid", "r_lower_eyelid")
REGIONS = ("upper_lip", "lower_lip", "jaw") + LID_REGIONS

UPPER_LIP = {"2.2", "2.6", "2.7", "8.1", "8.5", "8.6", "8.9", "8.10"}
LOWER_LIP = {"2.3", "2.8", "2.9", "8.2", "8.7", "8.8"}
CORNERS = {"2.4", "2.5", "8.3", "8.4"}
JAW = {"2.1", "2.10", "2.11", "2.12", "2.13", "2.14"}
LEFT_EYE = {"3.1", "3.3", "3.5", "3.7", "3.9", "3.11", "3.13"}
RIGHT_EYE = {"3.2", "3.4", "3.6", "3.8", "3.10", "3.12", "3.14"}
L_UPPER_LID, L_LOWER_LID = {"3.1", "3.13"}, {"3.3", "3.9"}
R_UPPER_LID, R_LOWER_LID = {"3.2", "3.14"}, {"3.4", "3.10"}
L_BROW, R_BROW = {"4.1", "4.3", "4.5"}, {"4.2", "4.4", "4.6"}


def point_group(prefix: str) -> set[str]:
    """Ids "<prefix>.1" .. "<prefix>.15": a whole feature-point group (ids a face lacks never match)."""
    return {f"{prefix}.{i}" for i in range(1, 16)}


NOSE, CHEEKS, EARS = point_group("9"), point_group("5"), point_group("10")


def derive_regions(rest: np.ndarray, normals: np.ndarray, fp: dict[str, np.ndarray], face: FaceModel,
                   eyes: dict[str, tuple[np.ndarray, float]]) -> dict[str, np.ndarray]:
    """Lip, jaw and eyelid regions of a face that carries none, from its feature points.

    `eyes` maps "l"/"r" to the eyeball sphere (centre, radius). Returns only the regions whose
    defining points exist. Near the contact line the lips curl inwards and their inner surfaces
    cross it (a lower-lip vertex can sit higher than 2.2), so there the side is decided by the
    surface normal: the upper lip's underside faces down, the lower lip's top faces up.
    """
    out: dict[str, np.ndarray] = {}
    x, y, z = rest[:, 0], rest[:, 1], rest[:, 2]
    mw0 = face.fapu.MW * 1024.0
    irisd0 = face.fapu.IRISD * 1024.0
    es0 = face.fapu.ES * 1024.0
    # The inner-lip contact line, as y(x) through the mouth corners and the mid-contact points.
    stations = [("2.5",), ("2.7", "2.9"), ("2.2", "2.3"), ("2.6", "2.8"), ("2.4",)]
    line = [np.mean([fp[p] for p in s if p in fp], axis=0) for s in stations if any(p in fp for p in s)]
    corners = [fp[p] for p in ("2.4", "2.5", "8.3", "8.4") if p in fp]
    if len(line) >= 2 and len(corners) >= 2:
        line = np.array(sorted(line, key=lambda q: q[0]))
        cx = np.array([c[0] for c in corners])
        xm, hw = 0.5 * (cx.max() + cx.min()), 0.5 * (cx.max() - cx.min())
        z_front = np.mean([c[2] for c in corners]) - 0.6 * hw
        y_line = np.interp(x, line[:, 0], line[:, 1])
        near = (np.abs(x - xm) <= 1.15 * hw) & (z > z_front)
        lip_top = line[:, 1].max() + 0.8 * mw0 * 0.25
        if "9.15" in fp:
            lip_top = fp["9.15"][1] - 0.15 * (fp["9.15"][1] - line[:, 1].max())
        chins = [fp[p] for p in ("2.1", "2.10") if p in fp]
        chin_y = min(c[1] for c in chins) if chins else line[:, 1].min() - 0.5 * mw0
        outer = fp["8.2"][1] if "8.2" in fp else line[:, 1].min() - 0.3 * (line[:, 1].min() - chin_y)
        # The lower lip ends a little below its outer contour, where the chin begins.
        lip_bottom = outer - 0.25 * (outer - chin_y)
        gap = fp["8.1"][1] - fp["8.2"][1] if "8.1" in fp and "8.2" in fp else 0.25 * mw0
        band = np.abs(y - y_line) < 0.2 * gap
        upper = np.where(band, normals[:, 1] < 0.0, y >= y_line)
        out["upper_lip"] = np.flatnonzero(near & upper & (y < lip_top))
        out["lower_lip"] = np.flatnonzero(near & ~upper & (y >= lip_bottom))
        if chins:
            depth = np.mean([c[2] for c in chins])
            jaw_zone = (np.abs(x - xm) <= 1.3 * hw) & (z > depth - 1.2 * hw)
            out["jaw"] = np.flatnonzero(jaw_zone & (y < lip_bottom) & (y >= chin_y - 0.25 * (lip_bottom - chin_y)))
    for side, pupil, upper, lower, corner_pts in (
        ("l", "3.5", "3.1", "3.3", ("3.7", "3.11")),
        ("r", "3.6", "3.2", "3.4", ("3.8", "3.12")),
    ):
        if side not in eyes:
            continue
        centre, radius = eyes[side]
        p = fp.get(pupil, centre + np.array([0.0, 0.0, radius]))
        split = 0.5 * (fp[upper][1] + fp[lower][1]) if upper in fp and lower in fp else p[1]
        hx = 0.38 * es0
        if all(c in fp for c in corner_pts):
            hx = 0.65 * abs(fp[corner_pts[0]][0] - fp[corner_pts[1]][0])
        brows = [fp[b][1] for b in ((L_BROW if side == "l" else R_BROW)) if b in fp]
        # Up to half way to the brow: the lid skin above stretches with the brow.
        h_up = 0.5 * (min(brows) - split) if brows else 1.5 * irisd0
        zone = (np.abs(x - p[0]) < hx) & (z > centre[2]) & (np.linalg.norm(rest - centre, axis=1) < radius + 1.5 * irisd0)
        out[f"{side}_upper_eyelid"] = np.flatnonzero(zone & (y >= split) & (y < split + h_up))
        out[f"{side}_lower_eyelid"] = np.flatnonzero(zone & (y < split) & (y > split - 1.3 * irisd0))
    return {k: v for k, v in out.items() if len(v)}
