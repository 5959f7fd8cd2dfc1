"""The ICT head's look: a skin albedo painted on ICT's uvs, lashes, an iris, materials.

ICT ships no texture. The skin's albedo is painted here, procedurally and deterministically, in
ICT's own uv layout (the face in uv tile 0, the back of the head, ears and neck in tile 1; the
skin part's atlas holds both side by side, u halved): every texel is traced back to its point on
the neutral mesh (its triangle and barycentric coordinates), and its colour is a function of
that 3D point and the feature points:
  - skin: a warm base with low-frequency blotches (3D value noise), a little lighter on the
    forehead and nose bridge, redder on the cheeks (around 5.1 / 5.3), the nose tip and the ears,
    a cooler, darker tone on the lids and under the eyes;
  - lips: inside the outer lip contour (landmarks 48-59) seen from the front, and on their inner
    sides, a muted rose, fading out over 0.12 cm at the vermilion border;
  - brows: brown strokes along landmarks 17-21 / 22-26, 0.6 cm thick at the inner end
    tapering to 0.2 cm at the tail, soft-edged and broken into hairs by anisotropic noise;
  - hair: short-cropped dark brown hair above a hairline through 11.1 and the temple corners
    11.2 / 11.3, over the ears' tops, down close behind them and on to the nape, 2 cm under the
    lobes (the height a piecewise-linear function of the azimuth about the vertical axis); a soft
    0.4 cm edge and fine strand noise.
Texels no triangle covers take their nearest painted neighbour's colour, so that filtering at
uv seams never pulls in black. The lashes get strands on their cards (three layered cards a lid,
uv islands with u along the lid and v from root to tip): thin, tapering and fading to the tip,
with clear gaps between them, long and dense above, short and sparse below. The iris gets a
radial pattern on a planar projection about the eye's axis.
"""
from __future__ import annotations

import numpy as np

from ...face.model import FaceModel
from ...geometry import smoothstep
from ...meshgraph import components
from .mesh import ICT_PIECES, eye_axis

ATLAS = (1024, 512)  # skin atlas: tile 0 (face) left, tile 1 (head and neck) right
LASH_TEXTURE = (512, 384)  # the lash strips' uvs: six cards stacked in v, u along the lid
#: Strands per card (each lid has three cards, layered), their reach (share of the card, root to
#: tip) and their alpha at the root: upper lashes long and dense, lower ones short and sparse.
LASH_STRANDS = {"upper": (75, (0.6, 1.0), 0.95), "lower": (22, (0.35, 0.7), 0.7)}
IRIS_TEXTURE = 256

# sRGB colours (the renderer multiplies its encoded lighting by the texture).
SKIN = np.array([0.86, 0.64, 0.53])
LIP = np.array([0.70, 0.38, 0.36])
BROW = np.array([0.30, 0.21, 0.15])
HAIR = np.array([0.20, 0.14, 0.10])
CHEEK = np.array([0.86, 0.54, 0.48])
LID = np.array([0.74, 0.54, 0.50])


def _noise_table(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).random(4096)


def value_noise(points: np.ndarray, scale: float, seed: int = 0) -> np.ndarray:
    """Smooth 3D value noise in [0, 1] at `points` (features about `scale` apart)."""
    table = _noise_table(seed)
    p = np.asarray(points, float) / scale
    i = np.floor(p).astype(np.int64)
    f = p - i
    f = smoothstep(f)
    out = np.zeros(len(p))
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                h = ((i[:, 0] + dx) * 73856093 ^ (i[:, 1] + dy) * 19349663 ^ (i[:, 2] + dz) * 83492791) & 4095
                w = ((f[:, 0] if dx else 1 - f[:, 0]) * (f[:, 1] if dy else 1 - f[:, 1])
                     * (f[:, 2] if dz else 1 - f[:, 2]))
                out += w * table[h]
    return out


def texel_points(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, uv_faces: np.ndarray,
                 size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, cols, points): the texels some triangle covers and their 3D points on the mesh.

    uv in [0, 1]^2 with the origin at the image's bottom-left (FacePart's convention).
    """
    from PIL import Image, ImageDraw

    w, h = size
    ids = Image.new("I", (w, h), 0)
    draw = ImageDraw.Draw(ids)
    pix = np.column_stack([uv[:, 0] * w, (1.0 - uv[:, 1]) * h])
    for t, corners in enumerate(uv_faces):
        draw.polygon([tuple(pix[c]) for c in corners], fill=t + 1)
    tid = np.asarray(ids, dtype=np.int64) - 1
    rows, cols = np.nonzero(tid >= 0)
    t = tid[rows, cols]
    q = np.column_stack([cols + 0.5, rows + 0.5])
    a, b, c = (pix[uv_faces[t, k]] for k in range(3))
    v0, v1, v2 = b - a, c - a, q - a
    den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
    den = np.where(np.abs(den) < 1e-12, 1e-12, den)
    l1 = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
    l2 = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
    # A texel at a triangle's edge may have its centre outside it (the fill covers every texel the
    # triangle touches): clipped, its weights must be scaled back to a sum of 1, or its point leaves
    # the surface by up to a third of its distance from the origin, and takes the colour of some
    # other place (the specks of lip colour on the skin and of skin on the lips).
    bary = np.clip(np.column_stack([1.0 - l1 - l2, l1, l2]), 0.0, 1.0)
    l0, l1, l2 = (bary / bary.sum(axis=1, keepdims=True)).T
    p = vertices[faces[t]]
    points = l0[:, None] * p[:, 0] + l1[:, None] * p[:, 1] + l2[:, None] * p[:, 2]
    return rows, cols, points


def fill_empty(image: np.ndarray, filled: np.ndarray) -> np.ndarray:
    """Every texel outside `filled` takes the colour of the nearest filled one."""
    from scipy.ndimage import distance_transform_edt

    _, (r, c) = distance_transform_edt(~filled, return_indices=True)
    return image[r, c]


def _polygon_inside(points_xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule: which points lie inside the closed polygon."""
    x, y = points_xy[:, 0], points_xy[:, 1]
    inside = np.zeros(len(points_xy), bool)
    j = len(poly) - 1
    for i in range(len(poly)):
        xi, yi, xj, yj = poly[i, 0], poly[i, 1], poly[j, 0], poly[j, 1]
        cross = ((yi > y) != (yj > y)) & (x < (xj - xi) * (y - yi) / np.where(yj == yi, 1e-12, yj - yi) + xi)
        inside ^= cross
        j = i
    return inside


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance, position along the line in [0, 1]) of each point to a 3D polyline."""
    best = np.full(len(points), np.inf)
    along = np.zeros(len(points))
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    start = np.concatenate([[0.0], np.cumsum(seg)])
    for k in range(len(line) - 1):
        a, b = line[k], line[k + 1]
        ab = b - a
        t = np.clip((points - a) @ ab / (ab @ ab), 0.0, 1.0)
        d = np.linalg.norm(points - (a + t[:, None] * ab), axis=1)
        closer = d < best
        best[closer] = d[closer]
        along[closer] = (start[k] + t[closer] * seg[k]) / start[-1]
    return best, along


def hairline_height(points: np.ndarray, fp: dict[str, np.ndarray]) -> np.ndarray:
    """The hairline's height above each point's azimuth about the head's vertical axis."""
    centre_z = 0.5 * (fp["11.6"][2] + fp["11.1"][2])
    az = np.degrees(np.arctan2(np.abs(points[:, 0]), points[:, 2] - centre_z))  # 0 front, 180 back
    corner = np.degrees(np.arctan2(abs(fp["11.3"][0]), fp["11.3"][2] - centre_z))
    ear = np.degrees(np.arctan2(abs(fp["10.1"][0]), fp["10.1"][2] - centre_z))
    top_of_ear = fp["10.1"][1]
    lobe = fp["10.5"][1]
    # Round the temple, over the ear, then down close behind it to the nape.
    heights = [fp["11.1"][1], fp["11.3"][1], 0.5 * (fp["11.3"][1] + top_of_ear) + 0.6, top_of_ear + 0.5,
               lobe + 0.8, lobe - 1.0, lobe - 2.0]
    angles = [0.0, corner, 0.5 * (corner + ear), ear, ear + 12.0, ear + 35.0, 180.0]
    return np.interp(az, angles, heights)


def skin_albedo(points: np.ndarray, normals: np.ndarray, face: FaceModel, lm: np.ndarray) -> np.ndarray:
    """sRGB (0..1) of the skin at `points` (module docstring)."""
    fp = face.positions()
    x, y, z = points.T
    n1 = value_noise(points, 1.2, 1)
    n2 = value_noise(points, 0.35, 2)
    colour = SKIN * (0.94 + 0.08 * n1[:, None] + 0.04 * n2[:, None])
    # Warm blood in the cheeks, nose tip, ears; cooler lids.
    def blob(centre, radius):
        return np.exp(-np.sum((points - centre) ** 2, axis=1) / (2 * radius * radius))
    red = 0.55 * (blob(fp["5.1"], 1.3) + blob(fp["5.2"], 1.3)) + 0.35 * (blob(fp["5.3"], 1.0) + blob(fp["5.4"], 1.0))
    red += 0.45 * blob(fp["9.3"], 0.7) + 0.25 * (blob(fp["10.3"], 1.5) + blob(fp["10.4"], 1.5))
    red = np.clip(red, 0, 1) * (0.8 + 0.4 * n2)
    colour = colour * (1 - red[:, None]) + CHEEK * red[:, None]
    lids = np.clip(0.8 * (blob(0.5 * (fp["3.1"] + fp["3.3"]), 0.9) + blob(0.5 * (fp["3.2"] + fp["3.4"]), 0.9)), 0, 0.6)
    colour = colour * (1 - lids[:, None]) + LID * lids[:, None]
    # Lips: inside the outer contour seen from the front, in front of the corners' depth.
    outer = lm[[48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59]]
    inside = _polygon_inside(points[:, :2], outer[:, :2]) & (z > outer[:, 2].min() - 1.5)
    d, _ = _distance_to_polyline(np.column_stack([x, y, np.zeros_like(x)]),
                                 np.vstack([outer, outer[:1]]) * np.array([1.0, 1.0, 0.0]))
    lip = np.where(inside, smoothstep(d / 0.12), 0.0)
    colour = colour * (1 - lip[:, None]) + (LIP * (0.95 + 0.1 * n2[:, None])) * lip[:, None]
    # Brows.
    for side in (lm[17:22], lm[22:27][::-1]):
        dist, along = _distance_to_polyline(points, side[::-1])  # inner end first
        thick = 0.6 - 0.4 * along
        hairs = value_noise(points * np.array([1.0, 4.0, 1.0]), 0.05, 3)
        brow = smoothstep((thick / 2 - dist) / (0.5 * thick) + 0.5) * (0.45 + 0.45 * hairs) * (normals[:, 2] > -0.2)
        colour = colour * (1 - brow[:, None]) + BROW * brow[:, None]
    # Hair.
    edge = y - hairline_height(points, fp)
    strands = value_noise(points * np.array([3.0, 1.0, 3.0]), 0.04, 4)
    hair = smoothstep(edge / 0.4 + 0.5 + 0.3 * (strands - 0.5))
    hair_colour = HAIR * (0.75 + 0.4 * strands[:, None]) * (0.9 + 0.2 * n1[:, None])
    colour = colour * (1 - hair[:, None]) + hair_colour * hair[:, None]
    return np.clip(colour, 0.0, 1.0)


def _skin_texture(face: FaceModel, mesh, numbers, triangles) -> None:
    from PIL import Image

    part = face.parts["skin"]
    tris = triangles["skin"]
    uv_faces_ict = mesh.uv_triangles[tris]
    used = np.unique(uv_faces_ict)
    remap = np.full(len(mesh.uv), -1, np.int64)
    remap[used] = np.arange(len(used))
    uv = mesh.uv[used].copy()
    uv[:, 0] *= 0.5  # tiles 0 and 1 side by side in one atlas
    uv_faces = remap[uv_faces_ict]
    rows, cols, points = texel_points(part.vertices, part.faces, uv, uv_faces, ATLAS)
    normals = part.vertex_normals()
    # Texel normals: the nearest vertex's (enough to tell front from back for the brows).
    from scipy.spatial import cKDTree
    _, k = cKDTree(part.vertices).query(points)
    lm = part.vertices[np.array([int(n) for n in mesh.landmarks])]  # skin numbers are ICT numbers
    colour = skin_albedo(points, normals[k], face, lm)
    w, h = ATLAS
    image = np.zeros((h, w, 3))
    filled = np.zeros((h, w), bool)
    image[rows, cols] = colour
    filled[rows, cols] = True
    image = fill_empty(image, filled)
    part.texture = Image.fromarray(np.round(np.clip(image, 0, 1) * 255.0).astype(np.uint8), "RGB")
    part.uv, part.uv_faces = uv, uv_faces


def _lash_cards(face: FaceModel, uv: np.ndarray, uv_faces: np.ndarray, name: str
                ) -> list[tuple[float, float, float, float, str]]:
    """The strip's cards in uv: (v at the root, v at the tips, u from, u to, "upper" or "lower") each.

    The cards are the uv islands (bands of v); a card's root is the edge nearer the skin it grows
    from, and it is an upper lash when it lies above the part's middle.
    """
    from scipy.spatial import cKDTree

    part = face.parts[name]
    position = np.zeros((len(uv), 3))  # uv triangles and the part's triangles come in the same order
    position[uv_faces.ravel()] = part.vertices[np.asarray(part.faces).ravel()]
    depth = cKDTree(face.parts["skin"].vertices).query(position)[0]  # 0 at the root
    island = components(uv_faces, len(uv))
    cards = []
    middle = np.median(position[:, 1])
    for k in np.unique(island):
        band = np.flatnonzero(island == k)
        v, d = uv[band, 1], depth[band]
        near, far = d <= np.median(d), d > np.median(d)
        root_high = v[near].mean() > v[far].mean() if far.any() else True
        lo, hi = float(v.min()), float(v.max())
        kind = "upper" if position[band, 1].mean() > middle else "lower"
        ends = (hi, lo) if root_high else (lo, hi)
        cards.append((*ends, float(uv[band, 0].min()), float(uv[band, 0].max()), kind))
    return cards


def _lash_texture(face: FaceModel, mesh, triangles) -> None:
    """Strands on the lash cards: each a thin line from the root, tapering and fading to its tip,
    with clear gaps between them (a card of uniform alpha reads as a painted band)."""
    from PIL import Image

    w, h = LASH_TEXTURE
    rng = np.random.default_rng(7)
    u = (np.arange(w) + 0.5) / w
    v = 1.0 - (np.arange(h) + 0.5) / h  # image rows run top down, v bottom up
    alpha = np.zeros((h, w))
    prepared = []
    for side in "lr":
        name = f"{side}_lashes"
        uv_faces_ict = mesh.uv_triangles[triangles[name]]
        used = np.unique(uv_faces_ict)
        remap = np.full(len(mesh.uv), -1, np.int64)
        remap[used] = np.arange(len(used))
        uv = mesh.uv[used] - np.floor(mesh.uv[used].min(axis=0))  # tile 6 -> [0, 1]
        prepared.append((name, uv, remap[uv_faces_ict]))
    # Both sides share the image: each side's cards get strands once (where they share uvs, once in all).
    cards = {tuple(round(x, 3) for x in card[:4]) + card[4:]: card
             for name, uv, uv_faces in prepared for card in _lash_cards(face, uv, uv_faces, name)}
    for root, tip, u0, u1, kind in cards.values():
        count, reach, strength = LASH_STRANDS[kind]
        t = (v - root) / (tip - root)  # 0 at the root, 1 at the card's far edge
        rows = (t >= 0) & (t <= 1)
        tt = t[rows][:, None]
        for centre, length, lean in zip(rng.uniform(u0, u1, count), rng.uniform(*reach, count),
                                        rng.normal(0.0, 0.012, count)):
            along = tt / length
            across = np.abs(u[None, :] - (centre + lean * along ** 2)) * w  # texels from the strand's axis
            half_width = 1.1 - 0.7 * np.clip(along, 0, 1)  # tapers from root to tip
            line = np.clip(half_width - across + 0.5, 0.0, 1.0) * np.clip((1.0 - along) / 0.25, 0.0, 1.0)
            alpha[rows] = np.maximum(alpha[rows], strength * line)
    rgba = np.zeros((h, w, 4), np.uint8)
    rgba[..., :3] = (np.array([0.07, 0.05, 0.045]) * 255).astype(np.uint8)
    rgba[..., 3] = np.round(alpha * 255).astype(np.uint8)
    image = Image.fromarray(rgba, "RGBA")
    for name, uv, uv_faces in prepared:
        part = face.parts[name]
        part.uv, part.uv_faces, part.texture = uv, uv_faces, image
        part.color = (1.0, 1.0, 1.0, 1.0)


def _iris_texture(face: FaceModel, centres) -> None:
    """A radial iris (darker limbal ring, lighter collarette, fibres) on a planar projection."""
    from PIL import Image

    n = IRIS_TEXTURE
    yy, xx = np.mgrid[0:n, 0:n]
    u, v = (xx + 0.5) / n * 2 - 1, 1 - (yy + 0.5) / n * 2
    r = np.hypot(u, v)
    a = np.arctan2(v, u)
    rng = np.random.default_rng(11)
    fibres = sum(rng.random() * np.cos(k * a + rng.random() * 6.28) for k in (23, 37, 51, 71)) / 4
    base = np.array([0.34, 0.46, 0.56])
    inner = np.array([0.52, 0.50, 0.40])
    t = smoothstep((r - 0.25) / 0.35)[..., None]
    col = inner * (1 - t) + base * t
    col = col * (0.85 + 0.25 * fibres[..., None])
    ring = smoothstep((r - 0.78) / 0.18)[..., None]
    col = col * (1 - 0.6 * ring)
    image = Image.fromarray(np.round(np.clip(col, 0, 1) * 255).astype(np.uint8), "RGB")
    for side in "lr":
        centre, axis = centres[side]
        part = face.parts[f"{side}_iris"]
        rel = part.vertices - centre
        e1 = np.cross(axis, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(e1, axis)
        off = rel - np.outer(rel @ axis, axis)
        big = np.linalg.norm(off, axis=1).max()
        part.uv = np.column_stack([0.5 + 0.5 * (off @ e1) / big * (1 if side == "l" else -1),
                                   0.5 + 0.5 * (off @ e2) / big])
        part.uv_faces = None
        part.texture = image
        part.color = (1.0, 1.0, 1.0, 1.0)


def paint_parts(face: FaceModel, mesh, numbers, triangles) -> None:
    """Give the parts their textures (skin, lashes, irises)."""
    _skin_texture(face, mesh, numbers, triangles)
    _lash_texture(face, mesh, triangles)
    centres = {}
    for side in "lr":
        s0, s1 = ICT_PIECES[f"{side}_sclera"][:2]
        c, _, axis = eye_axis(mesh.vertices[s0:s1])
        centres[side] = (c, axis)
    _iris_texture(face, centres)
