"""The symmetric test head: a small procedural head, generated here (numpy), deterministic,
mirror-symmetric about x = 0 to the last bit. Tests use it where exact symmetry or a small, fast
mesh matters; the default head is the ICT head (ict.py).

`symmetric_head()` returns a FaceModel (millimetres, the MPEG-4 frame: x to the face's left, y up,
z forward; origin on the vertical axis at the eye line) with these parts (role in brackets):
  skin [skin]            head, face, neck and both ears, textured (lips, brows, lash lines,
                         nostrils, short hair); slits for the mouth and the eyes
  mouth_cavity [skin]    dark pouch behind the lips (deforms with the lips, seen from inside)
  upper_teeth [upper_teeth], lower_teeth [lower_teeth] (touching: 0.3 mm apart), tongue [tongue]
  l_eye_white, l_iris, l_pupil [left_eye] and r_eye_white, r_iris, r_pupil [right_eye]:
                         each eyeball is one sphere (centre LEFT_EYE_CENTER / its mirror,
                         radius symmetric_shape.EYE_RADIUS) cut into three parts; the pupil's
                         front vertex is 3.5 / 3.6.
The neutral face of the standard: lips in contact (slit rows 0.5 mm apart), teeth touching,
eyelids tangent to the iris (3.1.y - 3.3.y is the iris diameter, the margins lie on the
eyeball + 1 mm of lid). All 84 feature points are set; every one is a vertex of a part except
7.1 (the head's pivot, inside the neck) and 11.5 (hair thickness over the crown 11.4: the
painted hair is cropped, 3 mm). FAPU are measured from them (model.resolve_fapu, as for every loaded face).

Regions (FacePart.regions, vertex indices, mutually disjoint within the skin part):
  upper_lip   skin from the nose bottom down to the mouth slit's upper row, within the lips
  lower_lip   from the slit's lower row down to the chin fold (mentolabial sulcus)
  jaw         the chin and jaw line below the lower lip, back to the jaw corners, which move
              with the mandible (the lower lip is not in it: take the union for "all the jaw
              carries")
  l_upper_eyelid, l_lower_eyelid, r_upper_eyelid, r_lower_eyelid: lid skin from the margin
              (the slit row) to the lid crease / the lower lid's edge (3.13 / 3.9 and mirrors)
  The inner lip corners 2.4 / 2.5 and the eye corners belong to no lip / lid region (both lips
  and both lids meet there). mouth_cavity is a region of the mouth_cavity part (all of it).

Symmetry: the head is mirror-symmetric about x = 0 to the last bit: `mirror_vertex_index(part)`
gives, for a part name, the mirrored part's name and the index of each vertex's mirror image.

How it is made: symmetric_shape sculpts a signed distance field (smooth unions of ellipsoids and
capsules), symmetric_skin casts a grid of rays through it (rows level at the eye and mouth lines,
slits cut along them, lids opened onto the eyeball), symmetric_organs makes the separate parts and
the ears, symmetric_texture paints the skin in the grid's own layout.
"""
from __future__ import annotations

import copy
from functools import cache

import numpy as np

from ...mpeg4 import FEATURE_POINTS
from . import organs as O
from . import shape as S
from .skin import SkinGrid, build_skin, cast_toward
from .texture import skin_texture
from ...face.model import FaceModel, FacePart, FeaturePoint, resolve_fapu

LEFT_EYE_CENTER = S.EYE_CENTER.copy()
HEAD_PIVOT = np.array([0.0, -38.0, -18.0])  # 7.1: top of the spine, behind the ear line
HAIR_THICKNESS = 3.0  # the painted hair is cropped short: 11.5 is this far above the crown

SKIN = (0.87, 0.68, 0.57, 1.0)
COLORS = {
    "mouth_cavity": (0.35, 0.07, 0.08, 1.0),
    "upper_teeth": (0.93, 0.90, 0.80, 1.0),
    "lower_teeth": (0.93, 0.90, 0.80, 1.0),
    "tongue": (0.80, 0.42, 0.45, 1.0),
    "eye_white": (0.90, 0.88, 0.84, 1.0),
    "iris": (0.30, 0.45, 0.58, 1.0),
    "pupil": (0.03, 0.03, 0.03, 1.0),
}


def _flip(v: np.ndarray) -> np.ndarray:
    return v * np.array([-1.0, 1.0, 1.0])


def _mirror_part(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # Mirroring reverses handedness: swap two corners to keep the winding outward.
    return _flip(v), f[:, [0, 2, 1]]


class _Skin:
    """The skin part under construction: grid, ears, and point pickers on them."""

    def __init__(self) -> None:
        g = build_skin()
        self.grid: SkinGrid = g
        ev, ef = O.ear()
        rv, rf = _mirror_part(ev, ef)
        n = len(g.vertices)
        ne = len(ev)
        self.vertices = np.concatenate([g.vertices, ev, rv])
        self.faces = np.concatenate([g.faces, ef + n, rf + n + ne])
        self.mirror = np.concatenate([g.mirror, np.arange(ne) + n + ne, np.arange(ne) + n])
        self.ear = {"l": np.arange(n, n + ne), "r": np.arange(n + ne, n + 2 * ne)}
        self.n_grid = n

    def on_grid(self, mask: np.ndarray) -> np.ndarray:
        return np.flatnonzero(np.concatenate([mask, np.zeros(len(self.vertices) - self.n_grid, bool)]))

    def nearest(self, target, candidates: np.ndarray) -> int:
        d = np.linalg.norm(self.vertices[candidates] - np.asarray(target, float), axis=1)
        return int(candidates[np.argmin(d)])

    def front(self, x: float, y: float, candidates: np.ndarray | None = None) -> int:
        """The vertex nearest the skin point seen straight from the front at (x, y)."""
        z = np.linspace(160.0, 0.0, 1601)
        pts = np.column_stack([np.full_like(z, x), np.full_like(z, y), z])
        inside = S.head_sdf(pts) < 0
        hit = pts[int(np.argmax(inside))]
        return self.nearest(hit, self.on_grid(self.grid.row >= 0) if candidates is None else candidates)

    def toward(self, target) -> int:
        """The grid vertex nearest the skin point on the ray from the head centre to `target`."""
        return self.nearest(cast_toward(target), self.on_grid(self.grid.row >= 0))


def _skin_points(sk: _Skin) -> dict[str, int]:
    g = sk.grid
    v = sk.vertices
    n_col = len(g.theta)
    pts: dict[str, int] = {}

    def both(left_id: str, right_id: str, index: int) -> None:
        pts[left_id] = index
        pts[right_id] = int(sk.mirror[index])

    mid = sk.on_grid((g.col == 0) & (g.row >= 0) & (g.row < len(g.u)))
    back = sk.on_grid(g.col == n_col // 2)
    above_mouth = sk.on_grid((g.row < g.mouth_row) | ((g.row == g.mouth_row) & g.upper_copy))
    below_mouth = sk.on_grid((g.row > g.mouth_row) | ((g.row == g.mouth_row) & ~g.upper_copy))

    # Mouth: inner contour on the slit rows, outer contour on the vermilion border.
    pts["2.2"] = g.index(g.mouth_row, 0, upper=True)
    pts["2.3"] = g.index(g.mouth_row, 0)
    cl, cr = g.mouth_corner_cols
    both("2.4", "2.5", g.index(g.mouth_row, cl))
    slit_up = np.array([g.index(g.mouth_row, c, upper=True) for c in range(1, cl)])
    half = 0.5 * v[pts["2.4"], 0]
    up_mid = int(slit_up[np.argmin(np.abs(v[slit_up, 0] - half))])
    both("2.6", "2.7", up_mid)
    lo_mid = g.index(g.mouth_row, int(g.col[up_mid]))
    both("2.8", "2.9", lo_mid)
    both("8.3", "8.4", g.index(g.mouth_row, cl + 1))
    y0 = S.MOUTH_Y
    up_border = lambda x: float(S.lip_border(x, True))  # noqa: E731
    lo_border = lambda x: float(S.lip_border(x, False))  # noqa: E731
    pts["8.1"] = sk.front(0.0, up_border(0.0), np.intersect1d(mid, above_mouth))
    pts["8.2"] = sk.front(0.0, lo_border(0.0), np.intersect1d(mid, below_mouth))
    half_o = 0.5 * v[pts["8.3"], 0]
    both("8.5", "8.6", sk.front(half_o, up_border(half_o), above_mouth))
    both("8.7", "8.8", sk.front(half_o, lo_border(half_o), below_mouth))
    xs = np.linspace(0.0, 12.0, 241)
    bow = float(xs[np.argmax(S.lip_border(xs, True))])  # the Cupid's bow peak
    both("8.10", "8.9", sk.front(bow, up_border(bow), above_mouth))

    # Chin and jaw.
    chin = mid[(v[mid, 1] < y0 - 15) & (v[mid, 2] > 55)]
    pts["2.1"] = int(chin[np.argmax(v[chin, 2] - v[chin, 1])])
    boss = chin[v[chin, 1] > v[pts["2.1"], 1]]
    pts["2.10"] = int(boss[np.argmax(v[boss, 2])])
    both("2.11", "2.12", sk.front(17.0, v[pts["2.1"], 1] + 7.0))
    both("2.13", "2.14", sk.toward((52.0, -82.0, 0.0)))

    # Eyes: margins at the pupil's column, corners at the slit ends.
    r = g.eye_row
    lid = g.eye_lid_col["l"]
    both("3.1", "3.2", g.index(r, lid, upper=True))
    both("3.3", "3.4", g.index(r, lid))
    inner, outer = g.eye_corner_cols["l"]
    both("3.11", "3.12", g.index(r, inner))
    both("3.7", "3.8", g.index(r, outer))
    column = sk.on_grid(g.col == lid)
    up_col = column[(g.row[column] < r)]
    lo_col = column[(g.row[column] > r)]
    both("3.13", "3.14", sk.nearest(v[pts["3.1"]] + [0, 4.5, 0], up_col))
    both("3.9", "3.10", sk.nearest(v[pts["3.3"]] + [0, -4.0, 0], lo_col))

    # Brows, cheeks.
    # Eyebrows: the painted brow's inner end, its highest point, its outer end.
    bx = np.linspace(*S.BROW_X, 371)
    by, bh = S.brow_line(bx)
    top = int(np.argmax(by + bh))
    both("4.1", "4.2", sk.front(bx[4], float(by[4])))
    both("4.3", "4.4", sk.front(bx[top], float(by[top] + bh[top])))
    both("4.5", "4.6", sk.front(bx[-5], float(by[-5])))
    both("5.1", "5.2", sk.front(40.0, -44.0))
    both("5.3", "5.4", sk.front(47.0, -17.0))

    # Nose: tip and subnasale on the midline profile, the rest seen from the front.
    nose = mid[(v[mid, 1] > y0 + 5) & (v[mid, 1] < 15)]
    pts["9.3"] = int(nose[np.argmax(v[nose, 2])])
    # Subnasale: going down from the tip, where the columella (steeply receding) meets the
    # upper lip (steeply descending): the profile's slope passes 45 degrees.
    under = nose[(v[nose, 1] < v[pts["9.3"], 1]) & (v[nose, 1] > v[pts["8.1"], 1])]
    under = under[np.argsort(-v[under, 1])]
    slope = np.abs(np.diff(v[under, 2])) / np.maximum(np.abs(np.diff(v[under, 1])), 1e-9)
    steep = np.flatnonzero(slope > 1.0)
    pts["9.15"] = int(under[steep[-1] + 1])
    pts["9.12"] = int(nose[np.argmin(np.abs(v[nose, 1] + 12.0))])
    both("9.7", "9.6", sk.front(6.5, 7.0))
    both("9.13", "9.14", sk.front(8.5, -13.0))
    both("9.1", "9.2", sk.front(19.5, -38.0))
    both("9.5", "9.4", sk.front(12.0, -43.0))

    # Hairline and skull.
    # Hairline: its middle, and its corners at the temples (where it turns back, azimuth 0.6).
    pts["11.1"] = sk.front(0.0, float(S.hairline(0.0)), mid)
    corner = 0.6
    both("11.3", "11.2", sk.toward((100 * np.sin(corner), float(S.hairline(corner)), 100 * np.cos(corner))))
    pts["11.4"] = int(np.flatnonzero(g.row == -1)[0])
    pts["11.6"] = int(back[np.argmin(v[back, 2])])

    # Ears: top, back, lobe bottom, and where the ear meets the head at its top and bottom.
    ear = sk.ear["l"]
    ev = v[ear]
    both("10.1", "10.2", int(ear[np.argmax(ev[:, 1])]))
    both("10.3", "10.4", int(ear[np.argmin(ev[:, 2])]))
    both("10.5", "10.6", int(ear[np.argmin(ev[:, 1])]))
    # Contact: where the ear's surface passes through the skin, on its front (attached) half.
    contact = ear[(np.abs(S.face_without_eyes(ev)) < 1.0) & (ev[:, 2] > O.EAR_CENTER[2])]
    both("10.9", "10.10", int(contact[np.argmax(v[contact, 1])]))
    both("10.7", "10.8", int(contact[np.argmin(v[contact, 1])]))
    return pts


def _skin_regions(sk: _Skin, pts: dict[str, int]) -> dict[str, np.ndarray]:
    g = sk.grid
    v = sk.vertices[: sk.n_grid]
    x, y, z = v.T
    ax = np.abs(x)
    front = z > 40.0
    grid_rows = (g.row >= 0) & (g.row < len(g.u))
    corner = S.MOUTH_CORNER_X
    on_slit = (g.row == g.mouth_row) & np.isin(g.col, g.mouth_cols)
    above = (g.row < g.mouth_row) | (on_slit & g.upper_copy)
    below = (g.row > g.mouth_row) | (on_slit & ~g.upper_copy)
    nose_bottom = sk.vertices[pts["9.15"], 1]
    upper = grid_rows & front & above & (y < nose_bottom - 1.0) & (y > S.MOUTH_Y - 1.0) \
        & (ax < corner + 2.0 + 0.3 * (y - S.MOUTH_Y))
    upper &= ~((g.row == g.mouth_row) & ~on_slit)
    fold = S.MOUTH_Y - 19.0
    lower = grid_rows & front & below & (y > fold) & (ax < corner + 1.0 - 0.35 * (S.MOUTH_Y - y))
    lower &= ~((g.row == g.mouth_row) & ~on_slit)
    # The mandible: below the lips' level, in front of the jaw corners, above the throat.
    gonion = sk.vertices[pts["2.13"]]
    menton = sk.vertices[pts["2.1"]]
    t = np.clip((z - gonion[2]) / (menton[2] - gonion[2]), 0.0, 1.0)
    bottom = gonion[1] - 8.0 + t * (menton[1] - 10.0 - gonion[1] + 8.0)
    jaw = grid_rows & below & (y < S.MOUTH_Y - 4.0) & (z > gonion[2] - 6.0) & (y > bottom) & ~lower
    regions = {"upper_lip": upper, "lower_lip": lower, "jaw": jaw}
    r = g.eye_row
    for side in ("l", "r"):
        cols = np.isin(g.col, g.eye_cols[side])
        crease = sk.vertices[pts["3.13" if side == "l" else "3.14"], 1]
        lid_low = sk.vertices[pts["3.9" if side == "l" else "3.10"], 1]
        up = grid_rows & cols & ((g.row < r) | ((g.row == r) & g.upper_copy)) & (y <= crease + 0.5)
        lo = grid_rows & cols & ((g.row > r) | ((g.row == r) & ~g.upper_copy)) & (y >= lid_low - 0.5)
        regions[f"{side}_upper_eyelid"] = up
        regions[f"{side}_lower_eyelid"] = lo
    return {k: sk.on_grid(m) for k, m in regions.items()}


def _generate() -> tuple[FaceModel, dict[str, tuple[str, np.ndarray]]]:
    sk = _Skin()
    pts = _skin_points(sk)
    parts: dict[str, FacePart] = {}
    mirrors: dict[str, tuple[str, np.ndarray]] = {}
    image, uv, uv_faces = skin_texture(sk.grid, sk.vertices)
    # The ears take the texel of the cheekbone (5.3): plain skin.
    rows, cols = np.nonzero(sk.grid.faces == pts["5.3"])
    ear_faces = np.full((len(sk.faces) - len(uv_faces), 3), uv_faces[rows[0], cols[0]], np.int64)
    parts["skin"] = FacePart("skin", "skin", sk.vertices, sk.faces, uv=uv,
                             uv_faces=np.concatenate([uv_faces, ear_faces]), texture=image,
                             color=SKIN, regions=_skin_regions(sk, pts))
    mirrors["skin"] = ("skin", sk.mirror)
    fps: dict[str, FeaturePoint] = {}
    for fid, i in pts.items():
        fps[fid] = FeaturePoint(fid, sk.vertices[i].copy(), "skin", i)

    def symmetric_part(name, role, v, f, color, regions=None):
        # A part centred on x = 0: its vertices pair up with their mirror images inside it.
        from scipy.spatial import cKDTree
        v = v.copy()
        dist, mirror = cKDTree(v).query(_flip(v))
        if np.max(dist) > 1e-9:
            raise AssertionError(f"symmetric head part {name} is not mirror-symmetric")
        left = v[:, 0] > 1e-9
        v[mirror[left]] = _flip(v[left])
        v[mirror == np.arange(len(v)), 0] = 0.0
        parts[name] = FacePart(name, role, v, f, color=color, regions=regions or {})
        mirrors[name] = (name, mirror)

    cv, cf = O.mouth_cavity()
    symmetric_part("mouth_cavity", "skin", cv, cf, COLORS["mouth_cavity"],
                   {"mouth_cavity": np.arange(len(cv))})
    for upper in (True, False):
        tv, tf, named = O.teeth(upper)
        name = "upper_teeth" if upper else "lower_teeth"
        symmetric_part(name, name, tv, tf, COLORS[name])
        ids = ("9.8", "9.10") if upper else ("9.11", "9.9")
        for fid, key in zip(ids, ("top", "bottom")):
            fps[fid] = FeaturePoint(fid, parts[name].vertices[named[key]].copy(), name, named[key])
    gv, gf, named = O.tongue()
    symmetric_part("tongue", "tongue", gv, gf, COLORS["tongue"])
    for fid, key in (("6.1", "tip"), ("6.2", "top"), ("6.3", "left"), ("6.4", "right")):
        fps[fid] = FeaturePoint(fid, parts["tongue"].vertices[named[key]].copy(), "tongue", named[key])

    for name, v, f in O.eyeball():
        key = {"white": "eye_white"}.get(name, name)
        parts[f"l_{key}"] = FacePart(f"l_{key}", "left_eye", v, f, color=COLORS[key])
        rv, rf = _mirror_part(v, f)
        parts[f"r_{key}"] = FacePart(f"r_{key}", "right_eye", rv, rf, color=COLORS[key])
        same = np.arange(len(v))
        mirrors[f"l_{key}"] = (f"r_{key}", same)
        mirrors[f"r_{key}"] = (f"l_{key}", same)
    front = int(np.argmax(parts["l_pupil"].vertices[:, 2]))
    fps["3.5"] = FeaturePoint("3.5", parts["l_pupil"].vertices[front].copy(), "l_pupil", front)
    fps["3.6"] = FeaturePoint("3.6", parts["r_pupil"].vertices[front].copy(), "r_pupil", front)

    fps["7.1"] = FeaturePoint("7.1", HEAD_PIVOT.copy())
    fps["11.5"] = FeaturePoint("11.5", fps["11.4"].position + np.array([0.0, HAIR_THICKNESS, 0.0]))
    ordered = {fid: fps[fid] for fid in FEATURE_POINTS}
    face = FaceModel("fapplayer symmetric test head", parts, ordered, fapu=None)
    face.fapu, face.fapu_source, face.warnings = resolve_fapu(face, None)  # every unit measured: no warning
    return face, mirrors


@cache
def _cached() -> tuple[FaceModel, dict[str, tuple[str, np.ndarray]]]:
    return _generate()


def generate_head() -> FaceModel:
    """Build the generic head from scratch (what symmetric_head caches)."""
    return _generate()[0]


def symmetric_head() -> FaceModel:
    """The generic head: skin, eyes, teeth, tongue, mouth cavity, all 84 feature points, FAPU.

    Built once per process; each call returns an independent copy, so callers may modify it.
    """
    return copy.deepcopy(_cached()[0])


def mirror_vertex_index(part: str) -> tuple[str, np.ndarray]:
    """For a symmetric head part: (mirrored part's name, index of each vertex's mirror image).

    `vertices[i]` of `part` mirrored in x = 0 is `vertices[index[i]]` of the returned part (to
    the last bit); the skin, mouth cavity, teeth and tongue are their own mirror parts, l_* and
    r_* eye parts mirror each other vertex by vertex.
    """
    try:
        name, index = _cached()[1][part]
    except KeyError:
        raise KeyError(f"the symmetric head has no part {part!r}") from None
    return name, index.copy()
