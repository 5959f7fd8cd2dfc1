"""Degenerate control sets for Sibson coordinates: duplicates, flat tetrahedra, cospherical cells.

Qhull's tetrahedralisation of real rigs is not always a clean Delaunay one: controls coincide,
four cocircular points make a flat tetrahedron, nearly cospherical points share one cell split
arbitrarily. These functions turn it into what the kernel can use exactly (sibson.py, section
"Degenerate control sets"); delaunay.py splits cospherical cells again.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..errors import DffdError
from ..meshgraph import graph_components
from .sibson_kernel import FACES

DUPLICATE_TOL = 1e-10
FLAT_TOL = 1e-10
COSPHERICAL_TOL = 1e-8


def merge_duplicates(P: np.ndarray, scale: float) -> np.ndarray:
    """For each control the index of the first control coinciding with it (itself if none)."""
    rep = np.arange(len(P))
    pairs = cKDTree(P).query_pairs(DUPLICATE_TOL * scale, output_type="ndarray")
    if len(pairs):
        graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                              shape=(len(P), len(P)))
        label = graph_components(graph)
        first = np.full(label.max() + 1, len(P))
        np.minimum.at(first, label, np.arange(len(P)))
        rep = first[label]
    return rep


def orient(P: np.ndarray, S: np.ndarray, N: np.ndarray):
    """Positively oriented simplices; flat ones oriented consistently with their neighbours."""
    T = P[S]
    e1, e2, e3 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0], T[:, 3] - T[:, 0]
    vol = np.einsum("ij,ij->i", e1, np.cross(e2, e3))
    edges = np.stack([e1, e2, e3, T[:, 2] - T[:, 1], T[:, 3] - T[:, 1], T[:, 3] - T[:, 2]], 1)
    longest = np.sqrt((edges ** 2).sum(-1).max(axis=1))
    flat = np.abs(vol) <= FLAT_TOL * longest ** 3
    S, N = S.copy(), N.copy()
    swap = (vol < 0) & ~flat
    S[swap, :2] = S[swap, 1::-1]
    N[swap, :2] = N[swap, 1::-1]
    outward = FACES[:, [0, 2, 1]]
    pending = set(np.flatnonzero(flat).tolist())
    while pending:
        progressed = False
        for t in sorted(pending):
            for k in range(4):
                u = N[t, k]
                if u < 0 or u in pending:
                    continue
                ku = int(np.flatnonzero(N[u] == t)[0])
                mine = tuple(S[t, outward[k]])
                theirs = tuple(S[u, outward[ku]])
                r = theirs.index(mine[0])
                if theirs[r:] + theirs[:r] == mine:  # same turn: t is inside out
                    S[t, :2] = S[t, 1::-1]
                    N[t, :2] = N[t, 1::-1]
                pending.discard(t)
                progressed = True
                break
        if not progressed:
            raise DffdError("controls span no volume (every tetrahedron is flat)")
    return S, N, flat, np.abs(vol) / longest ** 3


def centres(P, S, flat):
    """Circumcentres of the tetrahedra; for flat ones the circle centre of their largest face."""
    T = P[S]
    a = T[:, 0]
    u, v, w = T[:, 1] - a, T[:, 2] - a, T[:, 3] - a
    num = ((u ** 2).sum(1)[:, None] * np.cross(v, w) + (v ** 2).sum(1)[:, None] * np.cross(w, u)
           + (w ** 2).sum(1)[:, None] * np.cross(u, v))
    den = 2 * np.einsum("ij,ij->i", u, np.cross(v, w))
    C = np.empty_like(a)
    ok = ~flat
    C[ok] = a[ok] + num[ok] / den[ok, None]
    if flat.any():
        faces = T[flat][:, FACES]                      # (f, 4 faces, 3 vertices, 3)
        e, g = faces[:, :, 1] - faces[:, :, 0], faces[:, :, 2] - faces[:, :, 0]
        n = np.cross(e, g)
        best = (n ** 2).sum(-1).argmax(axis=1)
        pick = np.arange(len(best))
        f0, e, g, n = faces[pick, best, 0], e[pick, best], g[pick, best], n[pick, best]
        ee, gg = (e ** 2).sum(-1)[:, None], (g ** 2).sum(-1)[:, None]
        C[flat] = f0 + np.cross(ee * g - gg * e, n) / (2 * (n ** 2).sum(-1)[:, None])
    return C


def cospherical_clusters(C, r, N, flat, resplit=None):
    """Adjacent tetrahedra with one circumsphere (within COSPHERICAL_TOL), as CSR clusters.

    Qhull merges nearly cospherical points into one cell and splits it arbitrarily ("Qt"), which
    is then Delaunay only within its merging tolerance; deciding the cavity per tetrahedron there
    can leave it with dents. Taking such a cell whole keeps the cavity star-shaped; cells split
    again by their own Delaunay (resplit) are Delaunay and are decided tetrahedron by tetrahedron.
    """
    nt = len(C)
    t = np.repeat(np.arange(nt), 4)
    u = N.ravel()
    pair = (u > t) & ~flat[t] & ~flat[np.maximum(u, 0)]
    if resplit is not None:
        pair &= ~resplit[t] & ~resplit[np.maximum(u, 0)]
    t, u = t[pair], u[pair]
    tol = COSPHERICAL_TOL * r[t]
    same = (np.linalg.norm(C[t] - C[u], axis=1) <= tol) & (np.abs(r[t] - r[u]) <= tol)
    graph = sp.coo_matrix((np.ones(int(same.sum())), (t[same], u[same])), shape=(nt, nt))
    label = graph_components(graph)
    members = np.argsort(label, kind="stable").astype(np.int64)
    ptr = np.zeros(label.max() + 2, np.int64)
    np.cumsum(np.bincount(label), out=ptr[1:])
    return label.astype(np.int64), ptr, members
