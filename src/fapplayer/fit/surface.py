"""Points on a part's surface (a triangle and barycentric weights), found by casting a pixel into
a picture of it or by nearness, and moved by the part's identity modes.

The face mesh's 468 landmarks are such points on the built-in head's skin (fit/data/
mediapipe_on_ict.npz, tools/calibrate_mesh_points.py): a photo's landmark then measures where a
point of the head's surface lies, as a feature point does.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import closest_on_triangles


@dataclass(frozen=True)
class SurfacePoints:
    """n points on one part: point i = sum_k bary[i, k] * vertex[faces[triangle[i], k]]."""

    part: str
    triangle: np.ndarray  # (n,) int
    bary: np.ndarray  # (n, 3)

    def corners(self, faces: np.ndarray) -> np.ndarray:
        """(n, 3) the vertices of each point's triangle."""
        return np.asarray(faces)[self.triangle]

    def positions(self, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """(n, 3) where the points are on a part with these vertices."""
        return np.einsum("nk,nkc->nc", self.bary, np.asarray(vertices, float)[self.corners(faces)])

    def modes(self, modes: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """(n, 3, K) how the points move with identity modes (K, vertices, 3) of their part."""
        moved = np.asarray(modes)[:, self.corners(faces)]  # (K, n, 3, 3)
        return np.einsum("nk,Knkc->ncK", self.bary, moved.astype(float))


def closest_points(vertices: np.ndarray, faces: np.ndarray, queries: np.ndarray, candidates: int = 24
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(triangle (n,), barycentric (n, 3), point (n, 3)): the nearest point of the mesh to each query.

    Only the `candidates` triangles whose centroids are nearest are tried: exact for a mesh whose
    triangles are small against the queries' distance to it, as a head's are to points on it.
    """
    from scipy.spatial import cKDTree

    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    q = np.asarray(queries, float).reshape(-1, 3)
    tree = cKDTree(v[f].mean(axis=1))
    _, near = tree.query(q, k=min(candidates, len(f)))
    near = near.reshape(len(q), -1)
    a, b, c = (v[f[near, i]] for i in range(3))  # (n, k, 3)
    bary = closest_on_triangles(q[:, None, :], a, b, c)
    points = bary[..., 0:1] * a + bary[..., 1:2] * b + bary[..., 2:3] * c
    best = np.argmin(np.sum((points - q[:, None, :]) ** 2, axis=2), axis=1)
    rows = np.arange(len(q))
    return near[rows, best], bary[rows, best], points[rows, best]


def pixel_hits(pixels: np.ndarray, corners_px: np.ndarray, corners_depth: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(triangle (n,), barycentric (n, 3), depth (n,)) of the nearest triangle under each pixel
    position (n, 2), given each triangle's corners projected (t, 3, 2) and their depths (t, 3);
    triangle -1 where none covers it. Barycentric weights are the picture's (exact for a small
    triangle far from the camera)."""
    from scipy.spatial import cKDTree

    pixels = np.asarray(pixels, float).reshape(-1, 2)
    centroids = corners_px.mean(axis=1)
    reach = float(np.max(np.linalg.norm(corners_px - centroids[:, None], axis=2)))
    tree = cKDTree(centroids)
    tri = np.full(len(pixels), -1, np.int64)
    bary = np.zeros((len(pixels), 3))
    depth = np.full(len(pixels), np.inf)
    for i, near in enumerate(tree.query_ball_point(pixels, reach)):
        if not near:
            continue
        near = np.asarray(near)
        a, b, c = (corners_px[near, k] for k in range(3))
        d = (b[:, 1] - c[:, 1]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (a[:, 1] - c[:, 1])
        ok = np.abs(d) > 1e-12
        d = np.where(ok, d, 1.0)
        p = pixels[i]
        l0 = ((b[:, 1] - c[:, 1]) * (p[0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (p[1] - c[:, 1])) / d
        l1 = ((c[:, 1] - a[:, 1]) * (p[0] - c[:, 0]) + (a[:, 0] - c[:, 0]) * (p[1] - c[:, 1])) / d
        l2 = 1 - l0 - l1
        inside = ok & (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
        if not inside.any():
            continue
        z = l0 * corners_depth[near, 0] + l1 * corners_depth[near, 1] + l2 * corners_depth[near, 2]
        z = np.where(inside, z, np.inf)
        j = int(np.argmin(z))
        tri[i], bary[i], depth[i] = near[j], (l0[j], l1[j], l2[j]), z[j]
    return tri, bary, depth
