"""The photo texture of a fitted head (DESIGN §1.3, issue 27): one atlas per skin part, from the
front photo and, if given, the side photo.

Each part is unwrapped on a vertical cylinder through it (the seam at the back of the head).
Each texel is a point of the fitted surface, projected into both photos by their cameras
(photos.PhotoPair); the colours are blended by the surface normal: front weight n_z^2 where the
surface faces the camera, side weight the rest, so cheeks fade from one photo to the other. Only
face pixels count (each photo's mask: the face mesh's hull on the front, the silhouette on the
side, feathered). Where no photo sees the head, the part's own albedo, brought to the photos'
colour, fills in.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..face.model import FaceModel, FacePart

FALLBACK_WEIGHT = 0.05  # the head's own albedo against a photo's full weight of 1


def cylinder_uv(part: FacePart) -> tuple[np.ndarray, np.ndarray]:
    """(uv, uv_faces): u around a vertical axis through the part (0.5 in front, seam behind),
    v up its height; triangles across the seam get shifted copies (u > 1, texture repeats)."""
    v = part.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = (lo + hi) / 2
    theta = np.arctan2(v[:, 0] - centre[0], v[:, 2] - centre[2])
    uv = np.stack([0.5 + theta / (2 * np.pi), (v[:, 1] - lo[1]) / max(hi[1] - lo[1], 1e-12)], axis=1)
    uv[:, 1] = 0.01 + 0.98 * uv[:, 1]
    uv_faces = part.faces.copy()
    cu = uv[part.faces, 0]
    seam = np.ptp(cu, axis=1) > 0.5
    if np.any(seam):
        corners = np.argwhere(seam[:, None] & (cu < 0.5))
        originals = part.faces[corners[:, 0], corners[:, 1]]
        extra, inverse = np.unique(originals, return_inverse=True)
        uv_faces[corners[:, 0], corners[:, 1]] = len(uv) + inverse
        uv = np.concatenate([uv, uv[extra] + [1.0, 0.0]])
    return uv, uv_faces


def _rasterise(uv_px: np.ndarray, depth: np.ndarray, width: int, height: int):
    """Per texel: the triangle covering it (-1 none) and its barycentric coordinates; where
    triangles overlap in the unwrap, the one farthest from the axis (the outer surface) wins.

    Triangles go in batches of like size (their bounding squares), all texels of a batch at once.
    """
    uv_px = np.asarray(uv_px, float)
    lo = np.floor(uv_px.min(axis=1)).astype(int)
    hi = np.ceil(uv_px.max(axis=1)).astype(int)
    span = np.maximum(hi - lo + 1, 1).max(axis=1)
    p0, p1, p2 = uv_px[:, 0], uv_px[:, 1], uv_px[:, 2]
    det = (p1[:, 1] - p2[:, 1]) * (p0[:, 0] - p2[:, 0]) + (p2[:, 0] - p1[:, 0]) * (p0[:, 1] - p2[:, 1])
    found = []  # (texel, triangle, l0, l1, r)
    size = 1
    while size <= max(int(span.max()), 1):
        batch = np.flatnonzero((span <= size) & (span > size // 2) & (np.abs(det) >= 1e-12))
        for chunk in np.array_split(batch, max(1, len(batch) * size * size // 2_000_000 + 1)):
            if not len(chunk):
                continue
            oy, ox = np.mgrid[0:size, 0:size]
            xs = lo[chunk, 0, None, None] + ox + 0.5  # (t, size, size)
            ys = lo[chunk, 1, None, None] + oy + 0.5
            a, b_, c = p0[chunk, :, None, None], p1[chunk, :, None, None], p2[chunk, :, None, None]
            d = det[chunk, None, None]
            l0 = ((b_[:, 1] - c[:, 1]) * (xs - c[:, 0]) + (c[:, 0] - b_[:, 0]) * (ys - c[:, 1])) / d
            l1 = ((c[:, 1] - a[:, 1]) * (xs - c[:, 0]) + (a[:, 0] - c[:, 0]) * (ys - c[:, 1])) / d
            l2 = 1 - l0 - l1
            rows = (ys - 0.5).astype(int)
            inside = (l0 >= -1e-6) & (l1 >= -1e-6) & (l2 >= -1e-6) & (rows >= 0) & (rows < height)
            t, i, j = np.nonzero(inside)
            tri = chunk[t]
            r = l0[t, i, j] * depth[tri, 0] + l1[t, i, j] * depth[tri, 1] + l2[t, i, j] * depth[tri, 2]
            cols = (xs[t, i, j] - 0.5).astype(int) % width  # seam copies run past u = 1: the texture repeats
            found.append((rows[t, i, j] * width + cols, tri, l0[t, i, j], l1[t, i, j], r))
        size *= 2
    tri_of = np.full(height * width, -1, np.int64)
    bary = np.zeros((height * width, 3))
    if found:
        texel, tri, l0, l1, r = (np.concatenate(x) for x in zip(*found))
        order = np.lexsort((-r, texel))  # per texel, the outermost first
        texel, tri, l0, l1 = texel[order], tri[order], l0[order], l1[order]
        first = np.r_[True, texel[1:] != texel[:-1]]
        tri_of[texel[first]] = tri[first]
        bary[texel[first]] = np.stack([l0[first], l1[first], 1 - l0[first] - l1[first]], axis=1)
    return tri_of.reshape(height, width), bary.reshape(height, width, 3)


def _sample(image: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear colours of `image` at pixel positions (n, 2) and whether each fell inside."""
    from scipy.ndimage import map_coordinates

    h, w = image.shape[:2]
    u, v = uv[:, 0] - 0.5, uv[:, 1] - 0.5
    inside = (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    colours = np.stack([map_coordinates(image[:, :, c], [v, u], order=1, mode="nearest")
                        for c in range(image.shape[2])], axis=1)
    return colours, inside


def feathered(mask: np.ndarray | None, feather: float) -> np.ndarray | None:
    """A mask's weight: 0 outside, rising to 1 over `feather` pixels inside (no hard edge to show)."""
    if mask is None:
        return None
    from scipy.ndimage import distance_transform_edt

    return np.clip(distance_transform_edt(mask) / max(feather, 1e-9), 0.0, 1.0)


def hull_mask(points: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(h, w) bool: the convex hull of pixel points (n, 2), e.g. the face mesh's 468."""
    from skimage.draw import polygon
    from scipy.spatial import ConvexHull

    hull = np.asarray(points, float)[ConvexHull(points).vertices]
    mask = np.zeros(shape, bool)
    rr, cc = polygon(hull[:, 1], hull[:, 0], shape)
    mask[rr, cc] = True
    return mask


def sh_basis(normals: np.ndarray) -> np.ndarray:
    """(n, 9) the real spherical harmonics up to order 2 (unnormalised) of unit normals (n, 3):
    the low-frequency part of any lighting, as irradiance on a surface of that normal."""
    x, y, z = np.asarray(normals, float).T
    return np.stack([np.ones_like(x), x, y, z, x * y, y * z, 3 * z * z - 1, x * z, x * x - y * y], axis=1)


def shading(colours: np.ndarray, normals: np.ndarray, weights: np.ndarray, rounds: int = 6) -> np.ndarray | None:
    """Coefficients (9,) of the photo's shading, luminance = sh_basis(n) @ c, fitted to the
    luminance of `colours` (n, 3) seen on surface normals (n, 3), weighted; a robust fit (lips,
    brows, eyes and the odd wrong pixel are not shading) with the second-order terms held small.
    None when too little is seen to tell."""
    w = np.asarray(weights, float)
    keep = w > 0.05
    if keep.sum() < 50:
        return None
    lum = np.asarray(colours, float)[keep] @ np.array([0.299, 0.587, 0.114])
    basis, w = sh_basis(normals[keep]), w[keep]
    scale = max(float(np.average(lum, weights=w)), 1e-6)
    ridge = np.diag([0.0, 1e-3, 1e-3, 1e-3, 3e-3, 3e-3, 3e-3, 3e-3, 3e-3]) * w.sum()
    robust = np.ones_like(w)
    coefficients = np.zeros(9)
    for _ in range(rounds):
        ww = w * robust
        coefficients = np.linalg.solve(basis.T @ (basis * ww[:, None]) + ridge, basis.T @ (ww * lum / scale))
        residual = lum / scale - basis @ coefficients
        spread = 1.4826 * float(np.median(np.abs(residual))) + 1e-6
        robust = np.minimum(1.0, 2.0 * spread / np.maximum(np.abs(residual), 1e-12))
    return coefficients * scale


def unshaded(colours: np.ndarray, normals: np.ndarray, coefficients: np.ndarray | None, floor: float = 0.3
             ) -> np.ndarray:
    """`colours` (n, 3) with the shading taken out: divided by the shading at their normals over
    its mean over the lit half of the head (the photo's level of brightness is kept); the shading
    is held above `floor` of its mean, so that a dark side is not blown up."""
    if coefficients is None:
        return np.asarray(colours, float)
    field = sh_basis(normals) @ coefficients
    front = sh_basis(_hemisphere()) @ coefficients
    mean = max(float(np.mean(front)), 1e-6)
    return np.asarray(colours, float) * (mean / np.maximum(field, floor * mean))[:, None]


def _hemisphere() -> np.ndarray:
    """Unit normals spread over the half sphere facing +z (a face's own directions, roughly)."""
    golden = np.pi * (3.0 - np.sqrt(5.0))
    i = np.arange(400)
    z = 1.0 - (i + 0.5) / 400
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(golden * i), r * np.sin(golden * i), z], axis=1)


def depth_buffer(face: FaceModel, pose: np.ndarray, project, shape: tuple[int, int], cell: float) -> np.ndarray:
    """(rows, cols) the nearest distance to the camera at `pose` of the drawn parts of `face`, on
    a grid of `cell`-pixel squares over a picture of `shape` (h, w); `project` maps face-frame
    points to its pixels. Empty squares are infinitely far; squares are widened by one, so that a
    surface is never seen through its own triangles' gaps."""
    from scipy.ndimage import minimum_filter

    h, w = shape
    rows, cols = int(np.ceil(h / cell)), int(np.ceil(w / cell))
    buffer = np.full((rows, cols), np.inf)
    weights = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [.5, .5, 0], [0, .5, .5], [.5, 0, .5], [1 / 3, 1 / 3, 1 / 3]])
    for part in face.parts.values():
        if part.role == "hidden" or len(part.faces) == 0:
            continue
        points = np.einsum("sk,tkc->tsc", weights, part.vertices[part.faces]).reshape(-1, 3)
        pixels = project(points)
        distance = np.linalg.norm(points - pose[:3, 3], axis=1)
        i, j = np.floor(pixels[:, 1] / cell).astype(int), np.floor(pixels[:, 0] / cell).astype(int)
        ok = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
        np.minimum.at(buffer, (i[ok], j[ok]), distance[ok])
    return minimum_filter(buffer, size=3)


def seen_from(buffer: np.ndarray, cell: float, pixels: np.ndarray, distance: np.ndarray, tolerance: float
              ) -> np.ndarray:
    """(n,) bool: points at `pixels` (n, 2) and `distance` from the camera that nothing nearer hides."""
    rows, cols = buffer.shape
    i = np.clip(np.floor(pixels[:, 1] / cell).astype(int), 0, rows - 1)
    j = np.clip(np.floor(pixels[:, 0] / cell).astype(int), 0, cols - 1)
    return distance <= buffer[i, j] + tolerance


class _Photo:
    """One photo as the texture sees it: its pixels, mask, camera and a depth buffer of the head."""

    def __init__(self, face: FaceModel, image, weight_mask, pose_of, project):
        self.rgb = np.asarray(image.convert("RGB"), float)
        h, w = self.rgb.shape[:2]
        self.pose, _ = pose_of(h)
        self.project = project
        self.weight_mask = weight_mask
        skin = np.concatenate([p.vertices for p in face.parts.values() if p.role == "skin"])
        extent = np.ptp(project(skin), axis=0).max()
        self.cell = float(np.clip(extent / 300.0, 1.0, max(h, w)))  # about 300 squares across the head
        self.buffer = depth_buffer(face, self.pose, project, (h, w), self.cell)

    def colours(self, points: np.ndarray, normals: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
        """(colours (n, 3), weight (n,)) of face-frame points: cos^2 of the angle to the camera,
        times the photo's mask, for points inside the photo that nothing hides."""
        pixels = self.project(points)
        colours, inside = _sample(self.rgb, pixels)
        to_camera = self.pose[:3, 3] - points
        distance = np.linalg.norm(to_camera, axis=1)
        cosine = np.einsum("ij,ij->i", normals, to_camera) / np.maximum(distance, 1e-300)
        seen = seen_from(self.buffer, self.cell, pixels, distance, tolerance)
        weight = np.clip(cosine, 0.0, None) ** 2 * inside * seen
        if self.weight_mask is not None:
            weight = weight * _sample(self.weight_mask[:, :, None], pixels)[0][:, 0]
        return colours, weight


def photo_texture(face: FaceModel, pair, front_image, side_image, *, size: tuple[int, int] = (1024, 512),
                  front_mask: np.ndarray | None = None, side_mask: np.ndarray | None = None,
                  remove_shading: bool = True) -> FaceModel:
    """`face` (fitted, in the pose `pair` gives it) with each skin part (the mouth cavity aside)
    textured from the front photo and, if given, the side photo.

    Each photo's colour counts where its camera sees the surface (a depth buffer of the head:
    the nose hides a cheek, the head its far side), by cos^2 of the angle to the camera and the
    photo's mask (the face mesh's hull on the front, the silhouette on the side: only face
    pixels), feathered. The far side of the head takes the side photo's colour at its mirror
    image. Each photo's low-frequency shading (second-order spherical harmonics of its luminance
    over the fitted normals, `shading`) is divided out first, so the texture holds the skin's
    colour and not the photo's light. Where no photo sees the head, the part's own albedo,
    brought to the photos' colour, fills in.
    """
    from PIL import Image
    from scipy.ndimage import distance_transform_edt

    from .targets import eye_separation

    front_size = max(np.asarray(front_image).shape[:2])
    front_weight = feathered(front_mask, 0.03 * front_size)
    side_weight = None
    if side_image is not None:
        side_weight = feathered(side_mask, 0.03 * max(np.asarray(side_image).shape[:2]))
    tolerance = 0.05 * eye_separation(face)
    front = _Photo(face, front_image, front_weight, pair.front_camera_pose, pair.front)
    side = None if side_image is None else _Photo(face, side_image, side_weight, pair.side_camera_pose, pair.side)
    width, height = size
    parts = dict(face.parts)
    for name, part in face.parts.items():
        if part.role != "skin" or "mouth_cavity" in part.regions or len(part.faces) == 0:
            continue
        uv, uv_faces = cylinder_uv(part)
        uv_px = np.stack([uv[uv_faces, 0] * width, (1 - uv[uv_faces, 1]) * height], axis=2)
        centre = (part.vertices.min(axis=0) + part.vertices.max(axis=0)) / 2
        radius = np.hypot(part.vertices[:, 0] - centre[0], part.vertices[:, 2] - centre[2])
        tri_of, bary = _rasterise(uv_px, radius[part.faces], width, height)
        hit = tri_of >= 0
        if not hit.any():
            continue
        corners = part.faces[tri_of[hit]]
        b = bary[hit][:, :, None]
        points = (part.vertices[corners] * b).sum(axis=1)
        normals = (part.vertex_normals()[corners] * b).sum(axis=1)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        front_rgb, w_front = front.colours(points, normals, tolerance)
        views = [(front_rgb, w_front, normals)]
        if side is not None:
            side_rgb, w_side = side.colours(points, normals, tolerance)
            mirror = np.array([-1.0, 1.0, 1.0])  # the far side: the side photo's colour of its mirror image
            mirror_rgb, w_mirror = side.colours(points * mirror, normals * mirror, tolerance)
            w_mirror = w_mirror * (w_side < 0.05)
            views += [(side_rgb, w_side, normals), (mirror_rgb, w_mirror, normals * mirror)]
        if remove_shading:
            corrected = []
            for index, (rgb, weight, n) in enumerate(views):
                if index == 2:  # the mirror image shares the side photo's light
                    coefficients = side_coefficients
                else:
                    coefficients = shading(rgb, n, weight)
                    if index == 1:
                        side_coefficients = coefficients
                corrected.append((unshaded(rgb, n, coefficients), weight, n))
            views = corrected
        # Where no photo sees the head: the part's own albedo (its texture, or its colour), brought
        # to the photos' colour by one gain a channel measured where the photos do see it; it
        # enters the blend with a small constant weight, so photo and albedo meet without an edge.
        fallback = np.tile(np.asarray(part.color[:3], float) * 255, (len(points), 1))
        if part.texture is not None and part.uv is not None:
            old_uv_faces = part.uv_faces if part.uv_faces is not None else part.faces
            old_uv = (np.asarray(part.uv, float)[old_uv_faces[tri_of[hit]]] * b).sum(axis=1)
            albedo = np.asarray(part.texture.convert("RGB"), float)
            th, tw = albedo.shape[:2]
            fallback, _ = _sample(albedo, np.stack([old_uv[:, 0] * tw, (1 - old_uv[:, 1]) * th], axis=1))
        total = sum(weight for _, weight, _ in views)
        photo = sum(weight[:, None] * rgb for rgb, weight, _ in views)
        seen = total > 0.3
        if seen.sum() > 10:
            mean_photo = (photo[seen] / total[seen, None]).mean(axis=0)
            fallback = fallback * (mean_photo / np.maximum(fallback[seen].mean(axis=0), 1e-6))
        blend = (photo + FALLBACK_WEIGHT * fallback) / (total + FALLBACK_WEIGHT)[:, None]
        atlas = np.zeros((height, width, 3))
        atlas[hit] = blend
        # texels no triangle covers take their nearest covered neighbour, so filtering at
        # triangle borders never reaches black
        _, (ri, ci) = distance_transform_edt(~hit, return_indices=True)
        atlas = atlas[ri, ci]
        texture = Image.fromarray(np.clip(np.round(atlas), 0, 255).astype(np.uint8), "RGB")
        parts[name] = replace(part, uv=uv, uv_faces=uv_faces, texture=texture, regions=dict(part.regions))
    return replace(face, parts=parts, warnings=list(face.warnings))
