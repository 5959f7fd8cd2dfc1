"""A head's outline on a photo: the silhouette as a signed distance, and the vertices of the
built-in head that make its outline in a photo (on the rim, where the surface turns away from
the camera, and on the edge of the head's picture)."""
from __future__ import annotations

import numpy as np

from ..face.model import FaceModel, FacePart
from .targets import eye_separation


def profile_region(face: FaceModel, whole: bool) -> np.ndarray:
    """(n,) bool over the built-in head's skin: where its outline seen from the side may be used:
    with `whole`, all but near the mesh's cut edge (the shoulders); else the face's profile, from
    the hairline (11.1) to the throat, forward of the ears (10.9, 10.10), which hair does not hide."""
    skin = face.parts["skin"]
    v = skin.vertices
    es = eye_separation(face)
    keep = ~near_cut(skin, es)
    if not whole:
        top = face.feature_point("11.1")[1] if "11.1" in face.feature_points else v[:, 1].max()
        chin = face.feature_point("2.1")[1] if "2.1" in face.feature_points else v[:, 1].min()
        ears = [face.feature_point(k)[2] for k in ("10.9", "10.10") if k in face.feature_points]
        keep &= (v[:, 1] < top) & (v[:, 1] > chin - 1.5 * es)
        keep &= v[:, 2] > (max(ears) if ears else np.median(v[:, 2]))
        keep &= np.abs(v[:, 0]) < 0.5 * es  # the middle of the face, not a cheek seen past the nose
    return keep


def on_outline(points: np.ndarray, cell: float) -> np.ndarray:
    """(n,) bool: which 2-D points (n, 2) lie on the outline of the region they fill (cells of
    `cell`, gaps of a few cells closed)."""
    from scipy import ndimage

    lo = points.min(axis=0) - 4 * cell
    ij = np.floor((points - lo) / cell).astype(int)
    grid = np.zeros(ij.max(axis=0) + 5, bool)
    grid[ij[:, 0], ij[:, 1]] = True
    grid = ndimage.binary_fill_holes(ndimage.binary_closing(grid, iterations=5))
    edge = grid & ~ndimage.binary_erosion(grid)
    return ndimage.distance_transform_edt(~edge)[ij[:, 0], ij[:, 1]] <= 1.0


def near_cut(part: FacePart, es: float) -> np.ndarray:
    """(n,) bool: vertices of a part within half an eye distance of its mesh's border (the built-in
    head ends at the shoulders: that edge is no outline of a person)."""
    from scipy.spatial import cKDTree

    from ..meshgraph import boundary_vertices

    border = boundary_vertices(part.faces)
    if not len(border):
        return np.zeros(len(part.vertices), bool)
    distance, _ = cKDTree(part.vertices[border]).query(part.vertices)
    return distance < 0.5 * es


def rim_outline(part: FacePart, vertices: np.ndarray, to_camera: np.ndarray, pixels: np.ndarray, allowed: np.ndarray,
                cell: float) -> np.ndarray:
    """Vertices of `part` (at `vertices`, pixel space) on its outline in a photo: on the rim, where
    the surface turns from facing the camera to facing away (`to_camera` (n, 3) from each vertex
    towards it; of each edge crossing, the vertex nearer edge-on), and on the outline of the
    part's picture (`pixels` (n, 2), cells of `cell` pixels); `allowed` (n,) bool."""
    from dataclasses import replace

    from ..meshgraph import triangle_edges

    normals = replace(part, vertices=vertices).vertex_normals()
    ray = to_camera / np.maximum(np.linalg.norm(to_camera, axis=1, keepdims=True), 1e-300)
    facing = np.einsum("ij,ij->i", normals, ray)
    edges = triangle_edges(part.faces)
    crossing = edges[facing[edges[:, 0]] * facing[edges[:, 1]] < 0]
    nearer = np.where(np.abs(facing[crossing[:, 0]]) <= np.abs(facing[crossing[:, 1]]), crossing[:, 0], crossing[:, 1])
    rim = np.zeros(len(vertices), bool)
    rim[nearer] = True
    return np.flatnonzero(rim & allowed & on_outline(pixels, cell))


class Outline:
    """A photo's silhouette as a signed distance (pixels, positive outside) and its outward normal."""

    def __init__(self, mask: np.ndarray):
        from scipy import ndimage

        mask = np.asarray(mask, bool)
        outside = ndimage.distance_transform_edt(~mask) - 0.5
        inside = ndimage.distance_transform_edt(mask) - 0.5
        self.distance = ndimage.gaussian_filter(np.where(mask, -inside, outside), 1.0)
        gy, gx = np.gradient(self.distance)
        self.gradient = np.stack([gx, gy])
        self.shape = mask.shape

    def at(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(signed distance (n,), outward unit normal (n, 2), inside the picture (n,)) at pixels (n, 2)."""
        from scipy.ndimage import map_coordinates

        h, w = self.shape
        u, v = uv[:, 0] - 0.5, uv[:, 1] - 0.5
        inside = (u >= 2) & (u <= w - 3) & (v >= 2) & (v <= h - 3)
        d = map_coordinates(self.distance, [v, u], order=1, mode="nearest")
        g = np.stack([map_coordinates(self.gradient[k], [v, u], order=1, mode="nearest") for k in range(2)], axis=1)
        n = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)
        return d, n, inside


