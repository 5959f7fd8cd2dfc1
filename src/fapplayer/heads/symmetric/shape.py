"""The built-in head's shape: a signed distance field sculpted from smooth blends of primitives.

The skin mesh is not stored anywhere: symmetric_skin casts rays from a point inside the head
through this field. Everything here is a pure function of the point, mirror-symmetric by
construction (the field is evaluated at |x|), so mirrored rays hit mirrored points exactly.
Millimetres; x to the face's left, y up, z forward; y = 0 is the eye line.
"""
from __future__ import annotations

import numpy as np

# Eyeball (left eye; the right one is its mirror image). The pupil's front point is 3.5.
EYE_CENTER = np.array([32.0, 0.0, 65.5])
EYE_RADIUS = 12.5
IRIS_RADIUS = 5.6  # iris diameter 11.2 mm; the lids are tangent to it at neutral
PUPIL_RADIUS = 2.1
LID_THICKNESS = 1.0  # the lid skin lies this far outside the eyeball

MOUTH_Y = -67.0  # lip contact line at the midline
MOUTH_CORNER_X = 24.5  # inner lip corners (2.4 / 2.5)


def _ellipsoid(p: np.ndarray, c, r) -> np.ndarray:
    # A bound of the ellipsoid distance that is exact on the surface and smooth: what blends need.
    inv = 1.0 / np.asarray(r, float)
    q = (p - np.asarray(c, float)) * inv
    q *= q
    k0 = np.sqrt(q @ np.ones(3))
    k1 = np.sqrt(q @ (inv * inv))
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def _capsule(p: np.ndarray, a, b, ra: float, rb: float) -> np.ndarray:
    a = np.asarray(a, float)
    ba = np.asarray(b, float) - a
    pa = p - a
    h = np.clip(pa @ ba / (ba @ ba), 0.0, 1.0)
    d = pa - h[:, None] * ba
    return np.sqrt(np.einsum("ij,ij->i", d, d)) - (ra + (rb - ra) * h)


def _sphere(p: np.ndarray, c, r: float) -> np.ndarray:
    d = p - np.asarray(c)
    return np.sqrt(np.einsum("ij,ij->i", d, d)) - r


def _smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    # Polynomial smooth minimum: a union whose seam is rounded over a width k.
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * k * 0.25


def _smax(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    return -_smin(-a, -b, k)


def _neck(p: np.ndarray) -> np.ndarray:
    # An elliptic column leaning slightly forward, cut flat at the bottom.
    y = p[:, 1]
    zc = -8.0 + 0.06 * (y + 120.0)
    flare = 1.0 + 0.25 * np.clip((-150.0 - y) / 55.0, 0.0, 1.0) ** 2  # toward the shoulders
    q = np.stack([p[:, 0] / (60.0 * flare), (p[:, 2] - zc) / (53.0 * flare)], axis=1)
    col = (np.sqrt(np.einsum("ij,ij->i", q, q)) - 1.0) * 53.0
    col = _smax(col, y - (-45.0), 30.0)  # the column fades out inside the head
    return _smax(col, -(y + 205.0), 6.0)


def nostril_depth(p: np.ndarray) -> np.ndarray:
    """Positive inside the (painted, not carved) left nostril, a flat oval under the nose."""
    return -_ellipsoid(p, (6.0, -42.5, 100.5), (2.6, 2.5, 5.5))


def face_without_eyes(p: np.ndarray) -> np.ndarray:
    """Signed distance (negative inside) of the head before the eye sockets and lips are cut."""
    p = np.column_stack([np.abs(p[:, 0]), p[:, 1], p[:, 2]])
    cranium = _ellipsoid(p, (0.0, 22.0, -6.0), (75.0, 96.0, 98.0))
    # The vault is broad, not an egg: the parietal bulges round out the top of the head.
    parietal = _ellipsoid(p, (0.0, 52.0, -14.0), (72.0, 64.0, 84.0))
    cranium = _smin(cranium, parietal, 20.0)
    # The face hangs below and in front of the cranium; flatter in front than the skull.
    midface = _ellipsoid(p, (0.0, -32.0, 22.0), (60.0, 62.0, 68.0))
    d = _smin(cranium, midface, 30.0)
    # The muzzle: the dental arches under the lips, so the mouth region is solid flesh.
    muzzle = _ellipsoid(p, (0.0, -70.0, 40.0), (40.0, 30.0, 50.0))
    d = _smin(d, muzzle, 20.0)
    forehead = _ellipsoid(p, (0.0, 45.0, 30.0), (62.0, 50.0, 62.0))
    d = _smin(d, forehead, 12.0)
    # Cheekbones (zygomatic prominence) and the zygomatic arch running back to the ear.
    cheek = _ellipsoid(p, (44.0, -16.0, 58.0), (20.0, 14.0, 18.0))
    d = _smin(d, cheek, 14.0)
    # Cheek pads below the cheekbones, so the face is not gaunt.
    pad = _ellipsoid(p, (36.0, -46.0, 58.0), (20.0, 22.0, 18.0))
    d = _smin(d, pad, 16.0)
    arch = _capsule(p, (50.0, -12.0, 50.0), (64.0, -8.0, 5.0), 8.0, 6.0)
    d = _smin(d, arch, 12.0)
    # Mandible: two bodies from the jaw corners to the chin, and the chin itself.
    jaw = _capsule(p, (49.0, -80.0, -4.0), (17.0, -102.0, 70.0), 9.0, 8.0)
    d = _smin(d, jaw, 24.0)
    chin = _ellipsoid(p, (0.0, -102.0, 76.0), (23.0, 13.0, 15.0))
    d = _smin(d, chin, 18.0)
    # Under the chin: the floor of the mouth, from the chin back to the throat.
    submental = _ellipsoid(p, (0.0, -106.0, 40.0), (42.0, 11.0, 38.0))
    d = _smin(d, submental, 16.0)
    # Brow ridge: a central glabella and two arches over the eyes.
    glabella = _ellipsoid(p, (0.0, 20.0, 86.0), (14.0, 9.0, 10.0))
    d = _smin(d, glabella, 10.0)
    brow = _capsule(p, (10.0, 20.0, 87.0), (48.0, 17.0, 71.0), 6.5, 5.0)
    d = _smin(d, brow, 12.0)
    # Nose: a pyramid widening from the nasion to the cheeks (so that, seen from the vertical
    # axis, no part of it overhangs another), the bridge, the tip, columella and alae.
    pyramid = _capsule(p, (0.0, 2.0, 84.0), (0.0, -33.0, 94.0), 5.0, 12.0)
    d = _smin(d, pyramid, 10.0)
    bridge = _capsule(p, (0.0, 8.0, 87.0), (0.0, -26.0, 106.0), 5.0, 7.0)
    d = _smin(d, bridge, 8.0)
    tip = _ellipsoid(p, (0.0, -30.0, 108.0), (8.5, 7.5, 8.0))
    d = _smin(d, tip, 6.0)
    columella = _capsule(p, (0.0, -35.0, 108.0), (0.0, -45.0, 93.0), 3.5, 4.5)
    d = _smin(d, columella, 5.0)
    ala = _ellipsoid(p, (12.5, -37.5, 96.0), (6.5, 6.0, 7.5))
    d = _smin(d, ala, 8.0)
    # Lips: upper and lower vermilion rolls wrapping around the dental arch, the skin of the
    # upper lip (philtrum) from the nose down to the upper roll.
    philtrum = _ellipsoid(p, (0.0, -53.0, 73.0), (17.0, 9.0, 23.5))
    d = _smin(d, philtrum, 8.0)
    upper = _ellipsoid(p, (0.0, -63.0, 75.0), (26.0, 5.0, 24.5))
    d = _smin(d, upper, 5.0)
    lower = _ellipsoid(p, (0.0, -71.5, 73.0), (24.0, 5.5, 24.0))
    d = _smin(d, lower, 5.0)
    d = _smin(d, _neck(p), 26.0)
    return d


def head_sdf(p: np.ndarray) -> np.ndarray:
    """Signed distance of the skin surface (negative inside), eye sockets and mouth line cut."""
    d = face_without_eyes(p)
    pa = np.column_stack([np.abs(p[:, 0]), p[:, 1], p[:, 2]])
    socket = _ellipsoid(pa, (EYE_CENTER[0] + 1.0, 0.5, 82.0), (17.0, 12.5, 15.0))
    d = _smax(d, -socket, 8.0)
    lids = _sphere(pa, EYE_CENTER, EYE_RADIUS + LID_THICKNESS)
    d = _smin(d, lids, 5.0)
    # The lips meet along a shallow groove; the mesh slit runs along its bottom.
    groove = _ellipsoid(pa, (0.0, MOUTH_Y, 106.0), (MOUTH_CORNER_X + 2.0, 0.9, 12.0))
    d = _smax(d, -groove, 1.5)
    return d


def cast_rays(origin: np.ndarray, dirs: np.ndarray, sdf=head_sdf, t_max: float = 230.0,
              iterations: int = 10, t_min: float = 20.0) -> np.ndarray:
    """Distance along each unit ray from `origin` to where `sdf` turns positive.

    The ray's first t_min millimetres must be inside and t_max outside (true for rays from the
    head's vertical axis between the eye and mouth lines, which is where the grid casts from).
    """
    lo = np.full(len(dirs), t_min)
    hi = np.full(len(dirs), t_max)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        inside = sdf(origin + mid[:, None] * dirs) < 0.0
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    # The bracket is now ~0.2 mm wide, where the field is all but linear: three false-position
    # steps land on the zero crossing to well under a micrometre.
    f_lo = sdf(origin + lo[:, None] * dirs)
    f_hi = sdf(origin + hi[:, None] * dirs)
    for _ in range(3):
        t = lo + np.clip(f_lo / np.minimum(f_lo - f_hi, -1e-300), 0.0, 1.0) * (hi - lo)
        f = sdf(origin + t[:, None] * dirs)
        inside = f < 0.0
        lo, f_lo = np.where(inside, t, lo), np.where(inside, f, f_lo)
        hi, f_hi = np.where(inside, hi, t), np.where(inside, f_hi, f)
    return t


def front_depth(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """z of the skin seen straight from the front at (x, y) (rays along -z from z = 160)."""
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    origin = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    dirs = np.tile([0.0, 0.0, 1.0], (x.size, 1))
    # Cast from the inside out: from z = 0 (inside the head) toward +z.
    return cast_rays(origin, dirs, t_max=160.0).reshape(x.shape)


def lip_border(x: np.ndarray, upper: bool) -> np.ndarray:
    """Height of the vermilion border (the outer lip contour) above/below the mouth line at x."""
    ax = np.abs(np.asarray(x, float))
    t = np.clip(ax / (MOUTH_CORNER_X + 1.0), 0.0, 1.0)
    if upper:
        # Cupid's bow: two peaks either side of a shallow dip at the philtrum.
        h = 8.0 + 1.2 * np.exp(-(((ax - 5.5) / 2.8) ** 2)) - 0.6 * np.exp(-((ax / 2.2) ** 2))
        return MOUTH_Y + h * (1.0 - t * t) ** 0.6
    return MOUTH_Y - 9.5 * (1.0 - t * t) ** 0.5


BROW_X = (13.0, 50.0)  # inner and outer end of the left eyebrow


def brow_line(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre height and half-thickness of the left eyebrow at x (mirror for the right)."""
    s = np.clip((np.asarray(x, float) - BROW_X[0]) / (BROW_X[1] - BROW_X[0]), 0.0, 1.0)
    return 15.0 + 7.0 * np.sin(np.pi * s ** 0.85) - 2.0 * s, 3.0 - 1.7 * s


# Hairline height (y) against the azimuth |theta| = atan2(|x|, z) round the head: forehead,
# temples, sideburn in front of the ear, over and behind the ear, down to the nape.
_HAIRLINE = np.array([
    (0.0, 76.0), (0.35, 74.0), (0.6, 66.0), (0.9, 58.0), (1.2, 45.0), (1.36, 30.0),
    (1.42, 2.0), (1.50, -4.0), (1.56, 26.0), (1.75, 30.0), (1.98, 26.0), (2.1, 5.0),
    (2.4, -30.0), (2.8, -48.0), (np.pi, -52.0)])


def hairline(azimuth: np.ndarray) -> np.ndarray:
    """Height of the hairline at azimuth |theta| (radians from the front midline)."""
    return np.interp(np.abs(azimuth), _HAIRLINE[:, 0], _HAIRLINE[:, 1])
