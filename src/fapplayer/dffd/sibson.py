"""Exact 3D Sibson (natural neighbour) coordinates of query points with respect to control points.

The public API (`triangulate`, `Triangulation.coordinates`, `sibson_coordinates`); the compiled
sums are in sibson_kernel.py, the handling of degenerate control sets in degenerate.py and
delaunay.py.

Method. Delaunay tetrahedralisation of the controls (Qhull via scipy). For a query x, the
Bowyer-Watson cavity is the set of tetrahedra whose circumsphere contains x, found by walking
neighbours from the tetrahedron that contains x. Without inserting x, the Voronoi cell V(x) of x
in P' = P + {x} has as vertices the circumcentres g_f of the new tetrahedra (x, f) over the cavity
boundary faces f; the old Voronoi vertices inside V(x) are the circumcentres c_T of the cavity
tetrahedra. The part of V(x) stolen from neighbour p_i is bounded by the face of V(x) facing p_i
and by pieces of old Voronoi faces. Its volume is summed, by the divergence theorem with the
origin at x, as signed cones over those faces, whose boundaries are walked one segment at a
time: c_T -> c_T' (interior cavity face), c_T -> g_f (boundary face) and g_f -> z_e (half of a
Voronoi edge of V(x), z_e = circumcentre of x and a boundary edge e). Only these points appear:
never a circumcentre of x with an interior face or edge of the cavity, which degenerates when x is
coplanar with it, so the formula stays exact on grids and near the hull.

Terms (q_k = p_k - x; each cavity tetrahedron positively oriented; its face (a, b, c) ordered
with the fourth vertex on the positive side; w = c_T' - x for an interior face, counted once, or
g_f - x for a boundary face; s = (c_T - x) x w / 6):
    R_a += (q_c - q_b) . s / 2,   R_b += (q_a - q_c) . s / 2,   R_c += (q_b - q_a) . s / 2,
and for each edge (u, v) = (a, b), (b, c), (c, a) of a boundary face, with D = det(q_u, q_v, g)
and z_uv = alpha q_u + beta q_v:
    R_u -= alpha D / 12,   R_v -= beta D / 12.
R_i is the volume stolen from p_i; sum_i R_i = VOL(V(x)) and U_i = R_i / sum_k R_k.

Degenerate control sets. Sibson coordinates are unique even where the Delaunay tetrahedralisation
is not (cospherical points): tetrahedra whose circumsphere passes through x (within a relative
1e-12) are taken into the cavity; either choice gives the same Voronoi cell, so the result does
not depend on how Qhull split a cospherical cell. Qhull's triangulated output ("Qt") may contain
flat tetrahedra inside a cospherical cell (four cocircular points); they are oriented from their
neighbours, take as circumcentre the centre of their circle (any point of its axis is exact) and
join the cavity when x is in their plane or on the inner side of their half-space. Qhull merges
points cospherical within its precision (relative to the whole set) into one cell and splits it
only within that tolerance (even with overlaps): such cells, adjacent tetrahedra sharing one
circumsphere to COSPHERICAL_TOL, are split again by their own Delaunay (delaunay.py); a cell that
cannot be (its boundary would change) joins or stays out of the cavity as a whole.
No joggling: the same input gives the same bits, and a row's bits do not depend on the other
query points or the number of threads.

Choices.
- Duplicates (controls within DUPLICATE_TOL of each other, or left out by Qhull as coincident) are
  merged with a DuplicateControlsWarning: the first of them takes the coordinate, the others get 0.
- A point within DELTA_TOL of a control gets the delta row of that control.
- Points on or outside the hull (nearer than HULL_TOL to it: there the coordinates would keep only
  ~eps * size / distance correct digits): outside="raise" (OutsideHullError, a FapplayerError and a
  ValueError, naming how many and the first), "nan" (rows of NaN in every column), "nearest" (the
  nearest hull point, moved NEAREST_NUDGE of the way towards the controls' centroid so that it is
  strictly inside: within ~1e-6 of the coordinates on the hull).
- Accuracy: ~1e-15 against the half-space-intersection reference on random, near-hull (to 1e-5 of
  the size), grid, box, octahedron, icosahedron, coplanar and nearly cospherical (a real rig's
  eyelids, 1e-9) sets. A nearly cospherical cell that cannot be split again without changing its
  boundary (a grid jittered by delta: its quads' diagonals) is taken whole, and rows near its
  sphere are then accurate to about delta (1e-12 at delta = 1e-11): Delaunay repair by flips
  across cells would be the way to float accuracy there.
"""
from __future__ import annotations

import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
from scipy.spatial import Delaunay, QhullError

from ..cores import usable_core_count
from ..errors import DffdError, OutsideHullError
from ..geometry import closest_on_triangles
from .degenerate import centres, cospherical_clusters, merge_duplicates, orient
from .delaunay import retriangulate_cells
from .sibson_kernel import FACES, sibson_kernel

Outside = Literal["raise", "nan", "nearest"]

# Relative tolerances (fractions of the controls' bounding-box diagonal, or of a determinant's
# magnitude). Coordinates lose about eps * size / distance-to-hull of accuracy, so points nearer the
# hull than HULL_TOL are treated as on it rather than given a row with few correct digits.
# DUPLICATE_TOL, FLAT_TOL and COSPHERICAL_TOL live with the degenerate-cell handling
# (degenerate.py), DELTA_TOL, HULL_TOL and INSPHERE_TOL with the kernel (sibson_kernel.py).
NEAREST_NUDGE = 1e-6
_PARALLEL_MIN = 4096
_FIRST_WIDTH = 32


class DuplicateControlsWarning(UserWarning):
    """Coincident controls were merged: the first of each group takes the coordinate."""


@dataclass(frozen=True, eq=False)
class Triangulation:
    """Delaunay tetrahedralisation of (merged) controls, prepared for Sibson queries."""

    controls: np.ndarray      # (m, 3) as given
    column: np.ndarray        # (u,) original column of each unique control
    points: np.ndarray        # (u, 3) unique controls
    simplices: np.ndarray     # (t, 4) positively oriented (flat ones combinatorially)
    neighbors: np.ndarray     # (t, 4) neighbour opposite each vertex, -1 at the hull
    centres: np.ndarray       # (t, 3) circumcentres (circle centres for flat tetrahedra)
    flat: np.ndarray          # (t,) uint8
    radii2: np.ndarray        # (t,) in-sphere test mode and squared radius (see the kernel)
    cluster: np.ndarray       # (t,) cospherical cluster of each tetrahedron
    cluster_ptr: np.ndarray   # (c + 1,) CSR pointers into cluster_members
    cluster_members: np.ndarray  # (t,) tetrahedra by cluster
    hull_planes: np.ndarray   # (h, 4) outward unit normal and offset: n.x + d <= 0 inside
    scale: float              # bounding-box diagonal
    delaunay: Delaunay

    def coordinates(self, points: np.ndarray, *, outside: Outside = "raise") -> sp.csr_matrix:
        """(n, m) CSR of Sibson coordinates of points (see sibson_coordinates)."""
        if outside not in ("raise", "nan", "nearest"):
            raise DffdError(f'outside must be "raise", "nan" or "nearest", found {outside!r}')
        X = _as_points(points, "points")
        n, m = len(X), len(self.controls)
        idx, wts, cnt, status = self._run(X)
        off = np.flatnonzero(status == 1)
        if len(off) and outside == "raise":
            raise OutsideHullError(
                f"{len(off)} of {n} points are on or outside the convex hull of the controls "
                f"(first: point {off[0]} at {X[off[0]].tolist()}); use outside='nan' or "
                f"'nearest', or surround the points with fixed controls (bounding_lattice)")
        if len(off) and outside == "nearest":
            moved = self.nearest_inside(X[off])
            i2, w2, c2, s2 = self._run(moved)
            idx[off], wts[off], cnt[off], status[off] = i2, w2, c2, s2
        failed = np.flatnonzero(status == 3)
        if len(failed):
            raise DffdError(f"Sibson coordinates failed numerically for {len(failed)} points "
                            f"(first: point {failed[0]} at {X[failed[0]].tolist()})")
        nan_rows = status == 1
        counts = np.where(nan_rows, m, cnt).astype(np.int64)
        indptr = np.zeros(n + 1, np.int64)
        np.cumsum(counts, out=indptr[1:])
        keep = np.arange(idx.shape[1], dtype=np.int32)[None, :] < cnt[:, None]
        keep[nan_rows] = False
        indices = self.column.astype(np.int32)[idx[keep]]
        data = wts[keep]
        if nan_rows.any():
            pos = np.repeat(~nan_rows, counts)
            full_i = np.empty(indptr[-1], np.int32)
            full_d = np.full(indptr[-1], np.nan)
            full_i[pos], full_d[pos] = indices, data
            full_i[~pos] = np.tile(np.arange(m, dtype=np.int32), int(nan_rows.sum()))
            indices, data = full_i, full_d
        return sp.csr_matrix((data, indices, indptr), shape=(n, m))

    def _run(self, X: np.ndarray):
        """Kernel call, with a second, wider pass for points with many natural neighbours."""
        n = len(X)
        width = min(_FIRST_WIDTH, len(self.points))
        idx = np.empty((n, width), np.int32)
        wts = np.empty((n, width))
        cnt = np.zeros(n, np.int64)
        status = np.zeros(n, np.int8)
        self._kernel(X, width, idx, wts, cnt, status)
        wide = np.flatnonzero(status == 2)
        if len(wide):
            full = len(self.points)
            i2 = np.zeros((len(wide), full), np.int32)
            w2 = np.zeros((len(wide), full))
            c2 = np.zeros(len(wide), np.int64)
            s2 = np.zeros(len(wide), np.int8)
            self._kernel(X[wide], full, i2, w2, c2, s2)
            widest = max(int(c2.max()), width)
            idx = np.concatenate([idx, np.zeros((n, widest - width), np.int32)], axis=1)
            wts = np.concatenate([wts, np.zeros((n, widest - width))], axis=1)
            idx[wide], wts[wide] = i2[:, :widest], w2[:, :widest]
            cnt[wide], status[wide] = c2, s2
        return idx, wts, cnt, status

    def _kernel(self, X, width, idx, wts, cnt, status):
        X = np.ascontiguousarray(X)

        def run(lo: int, hi: int) -> None:
            sibson_kernel(self.points, self.simplices, self.neighbors, self.centres, self.radii2,
                           self.cluster, self.cluster_ptr, self.cluster_members,
                           self.hull_planes, X[lo:hi], self.scale, width, FACES,
                           idx[lo:hi], wts[lo:hi], cnt[lo:hi], status[lo:hi])

        threads = kernel_threads()
        if threads == 1 or len(X) < _PARALLEL_MIN:
            run(0, len(X))
            return
        bounds = np.linspace(0, len(X), 4 * threads + 1).astype(int)
        with ThreadPoolExecutor(threads) as pool:
            for job in [pool.submit(run, lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:])]:
                job.result()

    def hull_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of points to the hull boundary (positive inside)."""
        X = _as_points(points, "points")
        return -(X @ self.hull_planes[:, :3].T + self.hull_planes[:, 3]).max(axis=1)

    def nearest_inside(self, points: np.ndarray) -> np.ndarray:
        """Nearest hull point of each point, nudged a little towards the controls' centroid."""
        X = _as_points(points, "points")
        tris = self.points[self.delaunay.convex_hull]
        best = np.empty_like(X)
        for lo in range(0, len(X), 256):
            chunk = X[lo:lo + 256]
            corners = tris[None]
            bary = closest_on_triangles(chunk[:, None, :], corners[..., 0, :], corners[..., 1, :], corners[..., 2, :])
            cand = (bary[..., :, None] * corners).sum(axis=-2)
            d2 = ((cand - chunk[:, None, :]) ** 2).sum(-1)
            best[lo:lo + 256] = cand[np.arange(len(chunk)), d2.argmin(axis=1)]
        centroid = self.points.mean(axis=0)
        return best + NEAREST_NUDGE * (centroid - best)


def kernel_threads() -> int:
    """Threads for the kernel: FAPPLAYER_THREADS, else the CPUs this process may use."""
    env = os.environ.get("FAPPLAYER_THREADS")
    if env and env.isdigit() and int(env) > 0:
        return int(env)
    return usable_core_count()


def _as_points(a, what: str) -> np.ndarray:
    """(n, 3) float64 C array or a DffdError naming the argument."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise DffdError(f"{what} must be an (n, 3) array, found shape {arr.shape}")
    if not np.isfinite(arr).all():
        bad = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        raise DffdError(f"{what} must be finite, found {arr[bad].tolist()} at row {bad}")
    return np.ascontiguousarray(arr)


def triangulate(controls: np.ndarray) -> Triangulation:
    """Delaunay tetrahedralisation of the controls, duplicates merged (with a warning)."""
    P = _as_points(controls, "controls")
    if len(P) < 4:
        raise DffdError(f"need at least 4 controls spanning a volume, found {len(P)}")
    scale = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    rep = merge_duplicates(P, scale) if scale > 0 else np.zeros(len(P), int)
    column = np.flatnonzero(rep == np.arange(len(P)))
    U = P[column]
    try:
        dt = Delaunay(U, qhull_options="Qbb Qc Qz Q12")
    except QhullError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "QH error"
        raise DffdError(f"controls span no volume (coplanar or too few distinct points): "
                        f"{first}") from None
    used = np.zeros(len(U), bool)
    used[dt.simplices.ravel()] = True
    if not used.all():
        # Qhull left out points within its precision of others: merge them into their neighbour.
        for p, _, v in dt.coplanar:
            rep[rep == column[p]] = column[v]
    merged = np.flatnonzero(rep != np.arange(len(P)))
    if len(merged):
        warnings.warn(f"{len(merged)} controls coincide with others and were merged (first: "
                      f"control {merged[0]} into {rep[merged[0]]})", DuplicateControlsWarning,
                      stacklevel=3)
    S, N, flat, shape = orient(U, dt.simplices.astype(np.int64), dt.neighbors.astype(np.int64))
    C = centres(U, S, flat)
    r2 = ((C - U[S[:, 0]]) ** 2).sum(axis=1)
    cluster, cptr, cmem = cospherical_clusters(C, np.sqrt(r2), N, flat)
    # Cells cospherical to rounding are Delaunay however split; only the others need a new split.
    cells = [tets for tets in (cmem[cptr[c]:cptr[c + 1]] for c in np.flatnonzero(np.diff(cptr) > 1))
             if np.ptp(np.sqrt(r2[tets])) > 1e-13 * np.sqrt(r2[tets[0]])
             or np.ptp(C[tets], axis=0).max() > 1e-13 * np.sqrt(r2[tets[0]])]
    if cells:
        S2, N2, fresh = retriangulate_cells(U, S, N, cells)
        if fresh.any():
            S, N, flat, shape = orient(U, S2, N2)
            C = centres(U, S, flat)
            r2 = ((C - U[S[:, 0]]) ** 2).sum(axis=1)
            cluster, cptr, cmem = cospherical_clusters(C, np.sqrt(r2), N, flat, fresh)
    # The quick test |c - x|^2 vs r^2 only where c is well conditioned (not a sliver, not huge).
    radii2 = np.where(flat, -1.0, np.where((shape > 1e-3) & (r2 < 1e6 * scale ** 2), r2, 0.0))
    hull = U[dt.convex_hull]
    normal = np.cross(hull[:, 1] - hull[:, 0], hull[:, 2] - hull[:, 0])
    length = np.linalg.norm(normal, axis=1)
    good = length > 1e-12 * scale ** 2
    normal = normal[good] / length[good, None]
    offset = -np.einsum("ij,ij->i", normal, hull[good, 0])
    inner = U.mean(axis=0) @ normal.T + offset
    sign = np.where(inner > 0, -1.0, 1.0)
    planes = np.column_stack([normal * sign[:, None], offset * sign])
    # Coplanar hull triangles (a lattice's faces) give one plane: each plane is tested per point.
    _, first = np.unique(np.round(planes / [1, 1, 1, scale], 10), axis=0, return_index=True)
    planes = planes[np.sort(first)]
    return Triangulation(P, column, U, np.ascontiguousarray(S), np.ascontiguousarray(N),
                         np.ascontiguousarray(C), flat.astype(np.uint8), radii2, cluster, cptr,
                         cmem,
                         np.ascontiguousarray(planes), scale, dt)


def sibson_coordinates(controls: np.ndarray, points: np.ndarray, *,
                       outside: Outside = "raise") -> sp.csr_matrix:
    """(n, m) CSR of exact Sibson coordinates of points with respect to controls."""
    return triangulate(controls).coordinates(points, outside=outside)
