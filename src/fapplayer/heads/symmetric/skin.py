"""The built-in head's skin: a (row, column) grid of rays cast through symmetric_shape's field.

Columns are angles theta around the vertical axis (0 = the face's front midline, positive to
the face's left); column j and column (N - j) mod N are mirror images, so vertex mirroring is
an index map. Rows are a parameter u from the crown (0) to the bottom of the neck (3), see
`rays`: the eye line (u = 1) and the mouth line (u = 2) are level grid rows.
The mouth and the two eyes are slits along those rows: the vertices of the row between the
corners exist twice (an upper-lip / upper-lid copy and a lower one), so the lips and lids are
distinct vertex rows that animation can pull apart. The eye slits are then opened into almonds
whose lid margins lie on the eyeball (plus lid thickness) and are tangent to the iris.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...geometry import smoothstep
from ...meshgraph import triangle_edges
from . import shape as S

N_COLUMNS = 192
N_ROWS = 124
MOUTH_HALF_GAP = 0.25  # the lips' slit rows sit this far above / below the contact line (mm)
EYE_CORNER_DX = (12.2, 12.8)  # inner and outer eye corner, x distance from the pupil (mm)
EYE_ROW_U, MOUTH_ROW_U = 1.0, 2.0
# The lips' inner surfaces, (dy, dz) of each row behind the slit at the middle of the mouth
# (tapering to nothing at the corners): the upper lip tucks just behind the lower lip's edge,
# so the closed mouth shows a shadowed lip line rather than the teeth through the slit.
LIP_CURL_UPPER = ((-0.55, -2.2), (-0.75, -4.5))
LIP_CURL_LOWER = ((-0.5, -2.2), (-1.2, -4.2))


@dataclass
class SkinGrid:
    """The skin mesh and the bookkeeping that feature points and regions are chosen from."""

    vertices: np.ndarray  # (n, 3)
    faces: np.ndarray  # (t, 3), outward winding
    row: np.ndarray  # (n,) grid row of each vertex (-1 top pole, N_ROWS bottom pole)
    col: np.ndarray  # (n,) grid column (0 for the poles)
    upper_copy: np.ndarray  # (n,) bool: the upper-lip / upper-lid copy of a slit-row vertex
    mirror: np.ndarray  # (n,) index of each vertex's mirror image
    theta: np.ndarray  # (N_COLUMNS,) column angles
    u: np.ndarray  # (N_ROWS,) row parameters before the eye warps
    mouth_row: int
    mouth_cols: np.ndarray  # columns strictly inside the mouth slit
    mouth_corner_cols: tuple[int, int]  # (left, right) inner lip corner columns
    eye_row: int
    eye_cols: dict[str, np.ndarray]  # "l"/"r": columns strictly inside each eye slit
    eye_corner_cols: dict[str, tuple[int, int]]  # "l"/"r": (inner, outer) corner columns
    eye_lid_col: dict[str, int]  # "l"/"r": the column through the pupil (3.1 / 3.3)
    grid: np.ndarray  # (N_ROWS, N_COLUMNS) vertex of each grid node as quads below it see it
    grid_up: np.ndarray  # (N_ROWS, N_COLUMNS) ... as quads above it see it (slit upper copies)
    poles: tuple[int, int]  # (crown, bottom of the neck) vertices
    curl: np.ndarray  # (n,) 0, or k for the k-th row of a lip's inner surface (behind the slit)

    def index(self, row: int, col: int, upper: bool = False) -> int:
        """Vertex index of grid (row, col); the upper copy where the slit rows have one."""
        hit = np.flatnonzero((self.row == row) & (self.col == col) & (self.upper_copy == upper)
                             & (self.curl == 0))
        if len(hit) != 1:
            raise KeyError(f"no skin vertex at row {row}, column {col}, upper={upper}")
        return int(hit[0])


def directions(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Unit ray directions for angles theta (around y, from +z toward +x) and phi (from +y)."""
    s = np.sin(phi)
    return np.stack([s * np.sin(theta), np.cos(phi), s * np.cos(theta)], axis=-1)


def rays(theta, u) -> tuple[np.ndarray, np.ndarray]:
    """Origins and directions of the grid's rays at column angle theta and row parameter u.

    u in [0, 1]: fan from the eye line's centre, crown (0) to horizontal at the eye line (1);
    u in [1, 2]: horizontal rays from the vertical axis, eye line (1) down to the mouth line (2);
    u in [2, 3]: fan from the mouth line's centre, horizontal (2) to straight down (3).
    So the eye and mouth rows are level lines, and the head is star-shaped about each origin.
    """
    theta, u = np.broadcast_arrays(np.asarray(theta, float), np.asarray(u, float))
    y_eye, y_mouth = S.EYE_CENTER[1], S.MOUTH_Y
    y0 = np.where(u <= 1, y_eye, np.where(u >= 2, y_mouth, y_eye + (u - 1) * (y_mouth - y_eye)))
    phi = np.where(u <= 1, u * 0.5 * np.pi, np.where(u >= 2, 0.5 * np.pi * (u - 1), 0.5 * np.pi))
    origin = np.stack([np.zeros_like(y0), y0, np.zeros_like(y0)], axis=-1).reshape(-1, 3)
    return origin, directions(theta, phi).reshape(-1, 3)


def surface(theta, u) -> np.ndarray:
    """Skin points hit by the grid rays (theta, u)."""
    o, d = rays(theta, u)
    return o + S.cast_rays(o, d)[:, None] * d


def cast_toward(point) -> np.ndarray:
    """The skin point on the horizontal ray from the vertical axis through `point`."""
    p = np.asarray(point, float)
    o = np.array([[0.0, p[1], 0.0]])
    d = (p - o) / np.linalg.norm(p - o)
    return (o + S.cast_rays(o, d)[:, None] * d)[0]


def _resample(param: np.ndarray, points: np.ndarray, weight: np.ndarray, count: int) -> np.ndarray:
    # Parameter values spaced evenly in weighted arc length along a sampled curve.
    step = np.linalg.norm(np.diff(points, axis=0), axis=1) * 0.5 * (weight[1:] + weight[:-1])
    s = np.concatenate([[0.0], np.cumsum(step)])
    return np.interp(np.linspace(0.0, s[-1], count), s, param)


def _snap(values: np.ndarray, targets: list[float]) -> list[int]:
    # Move the nearest grid line exactly onto each target so that slits and corners exist.
    idx = []
    for t in targets:
        i = int(np.argmin(np.abs(values - t)))
        values[i] = t
        idx.append(i)
    if np.any(np.diff(values) <= 0):
        raise AssertionError("grid lines out of order after snapping")
    return idx


def _lid_point(x: float, y: float) -> np.ndarray:
    # The point of the lid surface (eyeball + lid thickness) in front of (x, y).
    c = S.EYE_CENTER
    r = S.EYE_RADIUS + S.LID_THICKNESS
    return np.array([x, y, c[2] + np.sqrt(r * r - (x - c[0]) ** 2 - (y - c[1]) ** 2)])


def _rows_and_columns():
    n_half = N_COLUMNS // 2
    # Columns: denser over the face, measured along a cross-section at mid-face height.
    th = np.linspace(0.0, np.pi, 721)
    ring = surface(th, np.full_like(th, 1.5))
    w = 1.0 + 2.6 * np.exp(-((th / 1.05) ** 4))
    theta = _resample(th, ring, w, n_half + 1)
    eye = S.EYE_CENTER
    lid_top = _lid_point(eye[0], eye[1] + S.IRIS_RADIUS)
    inner = _lid_point(eye[0] - EYE_CORNER_DX[0], eye[1])
    outer = _lid_point(eye[0] + EYE_CORNER_DX[1], eye[1])
    special = [float(np.arctan2(p[0], p[2])) for p in (inner, lid_top, outer)]
    # The inner lip corner: the column whose mouth-line ray meets the skin at MOUTH_CORNER_X.
    tc = np.linspace(0.1, 0.6, 251)
    xc = surface(tc, np.full_like(tc, MOUTH_ROW_U))[:, 0]
    special.append(float(np.interp(S.MOUTH_CORNER_X, xc, tc)))
    ci, cl, co, cm = _snap(theta, special)
    theta[0], theta[-1] = 0.0, np.pi
    full = np.concatenate([theta, -theta[-2:0:-1]])  # column N - j mirrors column j
    # Rows: denser from the brow to the chin, measured along the front and back midlines.
    us = np.linspace(1e-3, 3.0 - 1e-3, 1500)
    front = surface(np.zeros_like(us), us)
    back = surface(np.full_like(us, np.pi), us)
    y = front[:, 1]
    wf = 1.0 + 2.5 * np.exp(-(((y + 45.0) / 80.0) ** 4)) + 2.0 * np.exp(-((y / 22.0) ** 2)) \
        + 2.0 * np.exp(-(((y - S.MOUTH_Y) / 18.0) ** 2))
    step = np.linalg.norm(np.diff(front, axis=0), axis=1) * 0.5 * (wf[1:] + wf[:-1]) \
        + 0.6 * np.linalg.norm(np.diff(back, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    u = np.interp(np.linspace(0.0, s[-1], N_ROWS + 2), s, us)[1:-1]
    eye_row, mouth_row = _snap(u, [EYE_ROW_U, MOUTH_ROW_U])
    return full, u, (ci, cl, co, cm), eye_row, mouth_row


def _lid_margin_u(theta: np.ndarray, target_y, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    # Solve, per column, for the row parameter whose ray meets the lid sphere at the target height.
    c = S.EYE_CENTER
    r = S.EYE_RADIUS + S.LID_THICKNESS
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        o, d = rays(theta, mid)
        oc = o - c
        b = np.einsum("ij,ij->i", d, oc)
        disc = np.maximum(b * b - (np.einsum("ij,ij->i", oc, oc) - r * r), 0.0)
        p = o + (-b + np.sqrt(disc))[:, None] * d
        above = p[:, 1] > target_y(p[:, 0])
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    return 0.5 * (lo + hi)


def build_skin() -> SkinGrid:
    """Cast the grid, cut the slits, open the eyes; vertices, faces and bookkeeping."""
    theta, urow, (ci, cl, co, cm), eye_row, mouth_row = _rows_and_columns()
    n, m = N_COLUMNS, N_ROWS
    mirror_col = (-np.arange(n)) % n
    # Slits: the columns strictly between the corners, on the left (j) and mirrored.
    mouth_cols = np.concatenate([np.arange(0, cm), n - np.arange(1, cm)])
    eye_l = np.arange(ci + 1, co)
    eye_cols = {"l": eye_l, "r": np.sort(n - eye_l)}
    slit_cols = {mouth_row: np.sort(mouth_cols), eye_row: np.sort(np.concatenate([eye_l, n - eye_l]))}
    row, col, upper_copy, grid, grid_up = _vertex_table(n, m, slit_cols)
    top_pole, bottom_pole = m * n, m * n + 1

    th = np.where(row >= 0, theta[col], 0.0)
    ph = np.where(row == -1, 0.0, np.where(row == m, 3.0, urow[np.clip(row, 0, m - 1)]))
    d_up, d_lo = _lid_offsets(theta, ci, co, n)
    # Rows near the slit follow the margins with a smoothstep falloff (no folds: L > 1.5 |D|).
    span_up = 3.0 * np.max(np.abs(d_up))
    span_lo = 3.0 * np.max(np.abs(d_lo))
    grid_rows = (row >= 0) & (row < m)
    dist = ph - EYE_ROW_U
    s_up = np.clip(-dist / span_up, 0.0, 1.0)
    s_lo = np.clip(dist / span_lo, 0.0, 1.0)
    f_up = 1.0 - smoothstep(s_up)
    f_lo = 1.0 - smoothstep(s_lo)
    cc = np.where(grid_rows, col, 0)
    above = grid_rows & ((row < eye_row) | ((row == eye_row) & upper_copy))
    below = grid_rows & ((row > eye_row) | ((row == eye_row) & ~upper_copy))
    ph = np.where(above, ph + d_up[cc] * f_up, ph)
    ph = np.where(below, ph + d_lo[cc] * f_lo, ph)

    verts = surface(th, ph)
    # Lips: the slit rows, a hair above and below the contact line, closing at the corners.
    in_mouth = (row == mouth_row) & np.isin(col, mouth_cols)
    taper = np.sqrt(np.clip(1.0 - (th[in_mouth] / theta[cm]) ** 2, 0.0, 1.0))
    lift = np.where(upper_copy[in_mouth], 1.0, -1.0) * MOUTH_HALF_GAP * taper
    o = np.column_stack([np.zeros_like(lift), S.MOUTH_Y + lift, np.zeros_like(lift)])
    d = directions(th[in_mouth], np.full(len(lift), 0.5 * np.pi))
    verts[in_mouth] = o + S.cast_rays(o, d)[:, None] * d
    # The margins are exactly on the lid sphere; above and below the pupil exactly tangent.
    eye = S.EYE_CENTER
    for side, sign in (("l", 1.0), ("r", -1.0)):
        for is_up, height in ((True, S.IRIS_RADIUS), (False, -S.IRIS_RADIUS)):
            lid_col = cl if side == "l" else n - cl
            i = grid_up[eye_row, lid_col] if is_up else grid[eye_row, lid_col]
            p = _lid_point(eye[0], eye[1] + height)
            verts[i] = p * np.array([sign, 1.0, 1.0])
    verts[top_pole] = surface(np.array([0.0]), np.array([0.0]))[0]
    verts[bottom_pole] = surface(np.array([0.0]), np.array([3.0]))[0]

    # Exact mirror symmetry (the field is symmetric; this removes rounding).
    mirror = _mirror_map(row, col, upper_copy, np.zeros(len(row), int), n, m, mirror_col)
    left = verts[:, 0] > 0
    verts[mirror[left]] = verts[left] * np.array([-1.0, 1.0, 1.0])
    verts[mirror == np.arange(len(verts)), 0] = 0.0

    faces = _triangulate(grid, grid_up, top_pole, bottom_pole, theta)
    verts, faces, row, col, upper_copy, curl = _lip_curls(verts, faces, row, col, upper_copy, grid, grid_up,
                                                          mouth_row, cm, theta)
    mirror = _mirror_map(row, col, upper_copy, curl, n, m, mirror_col)
    return SkinGrid(verts, faces, row, col, upper_copy, mirror, theta, urow, mouth_row,
                    mouth_cols, (cm, n - cm), eye_row, eye_cols, {"l": (ci, co), "r": (n - ci, n - co)},
                    {"l": cl, "r": n - cl}, grid, grid_up, (top_pole, bottom_pole), curl)


def _vertex_table(n: int, m: int, slit_cols: dict[int, np.ndarray]):
    """(row, col, upper_copy, grid, grid_up): grid rows, then the two poles, then the upper
    copies of the slit rows; grid_up is the vertex a quad *above* a row uses."""
    rows = [np.repeat(np.arange(m), n), np.array([-1, m])]
    cols = [np.tile(np.arange(n), m), np.array([0, 0])]
    upper = [np.zeros(m * n + 2, bool)]
    for r, cs in slit_cols.items():
        rows.append(np.full(len(cs), r))
        cols.append(cs)
        upper.append(np.ones(len(cs), bool))
    grid = np.arange(m * n).reshape(m, n)
    grid_up = grid.copy()
    k = m * n + 2
    for r, cs in slit_cols.items():
        grid_up[r, cs] = np.arange(k, k + len(cs))
        k += len(cs)
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(upper), grid, grid_up


def _lid_offsets(theta: np.ndarray, ci: int, co: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per column, how far the upper and lower margins leave the eye row: margins on the lid
    sphere, tangent to the iris above and below the pupil, solved on the left eye (corners
    included: both margins meet there at the pupil's height) and copied to the mirrored columns."""
    eye = S.EYE_CENTER
    x_in, x_out = eye[0] - EYE_CORNER_DX[0], eye[0] + EYE_CORNER_DX[1]

    def almond(x, height):
        u = np.clip((x - x_in) / (x_out - x_in), 0.0, 1.0)
        u0 = (eye[0] - x_in) / (x_out - x_in)
        # A smooth bump that is 1 exactly at the pupil's x and 0 at both corners.
        left = np.sin(0.5 * np.pi * np.clip(u / u0, 0, 1))
        right = np.sin(0.5 * np.pi * np.clip((1 - u) / (1 - u0), 0, 1))
        return eye[1] + height * np.where(u <= u0, left, right) ** 1.5

    d_up, d_lo = np.zeros(n), np.zeros(n)
    cs = np.arange(ci, co + 1)
    t = theta[cs]
    start = np.full(len(cs), EYE_ROW_U)
    up = _lid_margin_u(t, lambda x: almond(x, S.IRIS_RADIUS), start - 0.25, start + 0.05)
    lo = _lid_margin_u(t, lambda x: almond(x, -S.IRIS_RADIUS), start - 0.05, start + 0.25)
    d_up[cs] = d_up[n - cs] = up - EYE_ROW_U
    d_lo[cs] = d_lo[n - cs] = lo - EYE_ROW_U
    return d_up, d_lo


def _mirror_map(row, col, upper_copy, curl, n: int, m: int, mirror_col: np.ndarray) -> np.ndarray:
    """Each vertex's mirror image: same row, lip copy and curl row, mirrored column."""
    on_grid = (row >= 0) & (row < m)
    code = (((row + 1) * n + np.where(on_grid, col, 0)) * 2 + upper_copy) * 8 + curl
    lookup = np.full(int(code.max()) + 1, -1)
    lookup[code] = np.arange(len(code))
    mcol = np.where(on_grid, mirror_col[col], 0)
    return lookup[(((row + 1) * n + mcol) * 2 + upper_copy) * 8 + curl]


def _lip_curls(verts, faces, row, col, upper_copy, grid, grid_up, mouth_row: int, cm: int, theta):
    """The lips' inner surfaces: rows curling back into the mouth from each slit row."""
    n = grid.shape[1]
    curl = np.zeros(len(verts), int)
    order = np.concatenate([np.arange(n - cm + 1, n), np.arange(0, cm)])  # right to left
    corners = (grid[mouth_row, n - cm], grid[mouth_row, cm])
    taper = np.sqrt(np.clip(1.0 - (theta[order] / theta[cm]) ** 2, 0.0, 1.0))
    for upper, offsets in ((True, LIP_CURL_UPPER), (False, LIP_CURL_LOWER)):
        slit = (grid_up if upper else grid)[mouth_row, order]
        prev = np.concatenate([[corners[0]], slit, [corners[1]]])
        new_faces = []
        for k, (dy, dz) in enumerate(offsets, start=1):
            start = len(verts)
            verts = np.concatenate([verts, verts[slit] + taper[:, None] * np.array([0.0, dy, dz])])
            row = np.concatenate([row, np.full(len(order), mouth_row)])
            col = np.concatenate([col, order])
            upper_copy = np.concatenate([upper_copy, np.full(len(order), upper)])
            curl = np.concatenate([curl, np.full(len(order), k)])
            cur = np.concatenate([[corners[0]], np.arange(start, start + len(order)), [corners[1]]])
            a, b, c, d = prev[:-1], prev[1:], cur[1:], cur[:-1]
            tris = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)])
            new_faces.append(tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])])
            prev = cur
        new_faces = np.concatenate(new_faces)
        # Wind the curl like the lip it hangs from: it must not repeat one of its directed edges.
        n_verts = len(verts)

        def directed(f):
            e = triangle_edges(f)
            return e[:, 0] * n_verts + e[:, 1]
        if np.isin(directed(new_faces), directed(faces)).any():
            new_faces = new_faces[:, ::-1]
        faces = np.concatenate([faces, new_faces])
    return verts, faces, row, col, upper_copy, curl


def _triangulate(grid, grid_up, top_pole, bottom_pole, theta) -> np.ndarray:
    m, n = grid.shape
    j = np.arange(n)
    jn = (j + 1) % n
    a = grid[:-1, j]
    b = grid[:-1, jn]
    d = grid_up[1:, j]
    c = grid_up[1:, jn]
    # The diagonal is mirrored with the columns so that the triangulation is symmetric too.
    left = np.broadcast_to((theta[j] >= 0) & (theta[jn] > 0), a.shape)
    t1 = np.where(left[..., None], np.stack([a, d, c], -1), np.stack([a, d, b], -1))
    t2 = np.where(left[..., None], np.stack([a, c, b], -1), np.stack([b, d, c], -1))
    quads = np.concatenate([t1.reshape(-1, 3), t2.reshape(-1, 3)])
    top = np.stack([np.full(n, top_pole), grid_up[0, j], grid_up[0, jn]], -1)
    bottom = np.stack([np.full(n, bottom_pole), grid[-1, jn], grid[-1, j]], -1)
    return np.concatenate([top, quads, bottom]).astype(np.int64)
