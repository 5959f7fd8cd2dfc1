"""The built-in head's skin texture: lips, eyebrows, lash lines and nostrils painted on the grid.

The texture is laid out like the skin grid itself: texture column = grid column ordered by
angle from the back (-pi) round the front to the back (+pi), texture row = grid row (with
the crown above and the bottom of the neck below), `SUPERSAMPLE` texels per grid cell. Each
texel's colour is computed at its own point on the skin (bilinear between the cell's corners),
so the painting follows the shape, not the grid.
"""
from __future__ import annotations

import numpy as np
from PIL import Image

from ...geometry import smoothstep
from . import shape as S
from .skin import SkinGrid

SUPERSAMPLE = 4
SKIN_RGB = np.array([0.87, 0.68, 0.57])
LIP_RGB = np.array([0.72, 0.38, 0.38])
BROW_RGB = np.array([0.30, 0.21, 0.15])
LASH_RGB = np.array([0.16, 0.11, 0.09])
NOSTRIL_RGB = np.array([0.35, 0.20, 0.17])
BLUSH_RGB = np.array([0.86, 0.58, 0.52])
HAIR_RGB = np.array([0.21, 0.15, 0.11])
CORNER_RGB = np.array([0.55, 0.36, 0.32])
CREASE_RGB = np.array([0.62, 0.44, 0.38])


def _ramp(edge0, edge1, x):
    """0 at edge0, 1 at edge1, smoothstep between."""
    return smoothstep((x - edge0) / (edge1 - edge0))


def _column_order(theta: np.ndarray) -> np.ndarray:
    # Grid columns sorted by angle from -pi to pi; the back seam is between the ends.
    return np.argsort(np.where(theta >= np.pi, -np.pi, theta), kind="stable")


def _grain(p: np.ndarray, scale: float) -> np.ndarray:
    # Deterministic fine-grained noise in [-1, 1] from the position: hair and brow texture.
    h = np.sin(p @ np.array([12.9898, 78.233, 37.719]) * scale) * 43758.5453
    return 2.0 * (h - np.floor(h)) - 1.0


def skin_colour(p: np.ndarray, lash: np.ndarray) -> np.ndarray:
    """sRGB colour of skin points p (n, 3); `lash` (n,) in [0, 1] is the lash-line weight."""
    x, y, z = p.T
    ax = np.abs(x)
    rgb = np.tile(SKIN_RGB, (len(p), 1))
    front = _ramp(20.0, 50.0, z)
    # A little warmth on the cheeks, nose tip and ears' side of the face.
    blush = np.exp(-(((ax - 38.0) / 15.0) ** 2 + ((y + 30.0) / 15.0) ** 2)) * 0.22 \
        + np.exp(-((ax / 9.0) ** 2 + ((y + 30.0) / 8.0) ** 2)) * 0.25 * _ramp(95.0, 105.0, z)
    rgb += (BLUSH_RGB - SKIN_RGB) * (blush * front)[:, None]
    # Lips: between the vermilion borders, soft-edged (0.6 mm).
    up = S.lip_border(x, True)
    lo = S.lip_border(x, False)
    lip = _ramp(-0.6, 0.6, up - y) * _ramp(-0.6, 0.6, y - lo)
    lip *= _ramp(S.MOUTH_CORNER_X + 2.0, S.MOUTH_CORNER_X + 0.5, ax) * _ramp(60.0, 75.0, z)
    rgb += (LIP_RGB - rgb) * lip[:, None]
    # Eyebrows: a band over each eye, dense at the inner end, thinning toward the tail.
    centre, half = S.brow_line(ax)
    inside = _ramp(BROW_X_SOFT, 0.0, np.abs(y - centre) - half)
    along = _ramp(S.BROW_X[0] - 1.0, S.BROW_X[0] + 3.0, ax) * _ramp(S.BROW_X[1] + 1.0, S.BROW_X[1] - 4.0, ax)
    brow = (0.8 + 0.15 * _grain(p, 1.0)) * inside * along * _ramp(55.0, 70.0, z)
    rgb += (BROW_RGB - rgb) * brow[:, None]
    # Mouth corners: a little shadow where the lips tuck in.
    corner = np.exp(-(((ax - S.MOUTH_CORNER_X - 0.5) / 2.2) ** 2 + ((y - S.MOUTH_Y) / 1.8) ** 2))
    rgb += (CORNER_RGB - rgb) * (0.6 * corner)[:, None]
    # Short-cropped hair above the hairline (its edge a little irregular).
    azimuth = np.arctan2(ax, z)
    edge = S.hairline(azimuth) + 1.2 * np.sin(9.0 * azimuth) + 0.8 * np.sin(23.0 * azimuth + 1.0)
    hair = _ramp(-2.5, 2.5, y - edge) * (0.86 + 0.1 * _grain(p, 1.7))
    rgb += (HAIR_RGB - rgb) * np.clip(hair, 0.0, 1.0)[:, None]
    # Nostrils: dark inside the carved openings under the nose.
    pa = np.column_stack([ax, y, z])
    nostril = S.nostril_depth(pa)
    rgb += (NOSTRIL_RGB - rgb) * 0.7 * _ramp(-0.3, 1.0, nostril)[:, None]
    rgb += (LASH_RGB - rgb) * lash[:, None]
    return np.clip(rgb, 0.0, 1.0)


BROW_X_SOFT = 1.2


def skin_texture(g: SkinGrid, vertices: np.ndarray) -> tuple[Image.Image, np.ndarray, np.ndarray]:
    """(texture, uv (u, 2), uv_faces) for the grid part of the skin (faces as in g.faces)."""
    m, n = g.grid.shape
    s = SUPERSAMPLE
    order = _column_order(g.theta)
    tex_col = np.empty(n, int)
    tex_col[order] = np.arange(n)
    # Node positions on the (m + 2) x (n + 1) texture lattice, seen from below / from above.
    wrap = np.concatenate([order, order[:1]])
    crown, neck = vertices[g.poles[0]], vertices[g.poles[1]]
    below = np.concatenate([np.tile(crown, (1, n + 1, 1)), vertices[g.grid[:, wrap]],
                            np.tile(neck, (1, n + 1, 1))])
    above = np.concatenate([np.tile(crown, (1, n + 1, 1)), vertices[g.grid_up[:, wrap]],
                            np.tile(neck, (1, n + 1, 1))])
    ht, wt = (m + 1) * s + 1, n * s + 1
    py, px = np.mgrid[0:ht, 0:wt]
    v, u = py / s, px / s
    i0 = np.minimum(v.astype(int), m)
    j0 = np.minimum(u.astype(int), n - 1)
    fv, fu = (v - i0)[..., None], (u - j0)[..., None]
    i1 = np.minimum(i0 + 1, m + 1)
    top = below[i0, j0] * (1 - fu) + below[i0, j0 + 1] * fu
    bottom = above[i1, j0] * (1 - fu) + above[i1, j0 + 1] * fu
    pos = (top * (1 - fv) + bottom * fv).reshape(-1, 3)
    # Lash lines: darkest on the upper lid margin, fading over 1.2 mm; lighter below.
    lash = np.zeros(ht * wt)
    er = g.eye_row + 1
    eye_cols = np.concatenate([g.eye_cols["l"], g.eye_cols["r"]])
    in_eye = np.isin(wrap[np.minimum(j0, n)], eye_cols).ravel() | np.isin(wrap[np.minimum(j0 + 1, n)], eye_cols).ravel()
    margin_up = (above[er, j0] * (1 - fu) + above[er, j0 + 1] * fu).reshape(-1, 3)
    margin_lo = (below[er, j0] * (1 - fu) + below[er, j0 + 1] * fu).reshape(-1, 3)
    vv = v.ravel()
    d_up = np.linalg.norm(pos - margin_up, axis=1)
    d_lo = np.linalg.norm(pos - margin_lo, axis=1)
    lash = np.where(in_eye & (vv <= er), 0.9 * _ramp(1.3, 0.2, d_up), 0.0)
    lash = np.maximum(lash, np.where(in_eye & (vv >= er), 0.45 * _ramp(0.8, 0.1, d_lo), 0.0))
    rgb = skin_colour(pos, lash)
    # The upper lid's crease, a soft shadow a few millimetres above the margin.
    across = np.exp(-(((np.abs(pos[:, 0]) - S.EYE_CENTER[0]) / 8.0) ** 4))  # fades at the corners
    crease = np.where(in_eye & (vv <= er), np.exp(-(((d_up - 5.5) / 1.6) ** 2)) * across, 0.0)
    rgb = (rgb + (CREASE_RGB - rgb) * (0.45 * crease)[:, None]).reshape(ht, wt, 3)
    # Rows a multiple of 4 bytes wide: OpenGL's default unpack alignment then reads it as is.
    pad = (-wt) % 4
    rgb = np.concatenate([rgb, np.repeat(rgb[:, -1:], pad, axis=1)], axis=1)
    image = Image.fromarray(np.round(rgb * 255).astype(np.uint8), "RGB")

    # uv per texture-lattice node; faces index them, with the seam column (n) for wrap-around.
    def uv_of(vi, vj):
        return np.column_stack([(vj * s + 0.5) / (wt + pad), 1.0 - (vi * s + 0.5) / ht])

    lattice_i, lattice_j = np.mgrid[0:m + 2, 0:n + 1]
    uv = uv_of(lattice_i.ravel(), lattice_j.ravel())
    node = lambda i, j: i * (n + 1) + j  # noqa: E731
    # For each face corner: its vertex's lattice node; the seam side takes column n.
    f = g.faces
    row_of = np.where(g.row[f] == -1, 0, np.where(g.row[f] == m, m + 1, g.row[f] + 1))
    colf = tex_col[np.where(g.row[f] >= 0, g.col[f], 0)]
    # Pole corners take the column of the face's other corners (no smearing across the fan).
    pole = (g.row[f] == -1) | (g.row[f] == m)
    others = np.where(pole, -1, colf)
    colf = np.where(pole, others.max(axis=1, keepdims=True), colf)
    spans_seam = (colf.max(axis=1) - colf.min(axis=1)) > n // 2
    colf = np.where(spans_seam[:, None] & (colf == 0), n, colf)
    return image, uv, node(row_of, colf)
