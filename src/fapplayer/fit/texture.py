"""The photo texture of a fitted head (DESIGN §1.3, issue 27): one atlas per skin part, from the
front photo and, if given, the side photo.

Each part is unwrapped on a vertical cylinder through it (the seam at the back of the head).
Each texel is a point of the fitted surface, projected into both photos by their cameras
(cameras.PhotoPair); each photo's colour counts by cos^2 of the angle between the surface and
the way to its camera, where nothing hides the point from it, so cheeks fade from one photo to
the other, and the side photo's mirror image stands for the far side. Only face pixels count
(each photo's mask, feathered: photo_weight). Each photo's shading is divided out first. Where
no photo sees the head, the part's own albedo, brought to the photos' colour, fills in.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..face.model import FaceModel, FacePart

if TYPE_CHECKING:
    from PIL import Image

    from .cameras import PhotoPair

FALLBACK_WEIGHT = 0.05  # the head's own albedo against a photo's full weight of 1
LUMA = np.array([0.299, 0.587, 0.114])  # an RGB colour's luminance (Rec. 601 weights)
#: Taking a photo's shading out multiplies a colour by at most this, or divides it by as much,
#: and fully only where the photo sees the surface at least this well (cos^2 of the angle).
MAX_CORRECTION = 1.5
FULL_CORRECTION = 0.25
#: A photo's mask fades in over this share of its region's size (the face's, the head's).
FEATHER = 0.1
MATCH_BLUR = 0.02  # the width, as a share of the atlas's, over which the albedo is matched to the photos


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
    lum = np.asarray(colours, float)[keep] @ LUMA
    basis, w = sh_basis(normals[keep]), w[keep]
    scale = max(float(np.average(lum, weights=w)), 1e-6)
    ridge = np.diag([0.0, 1e-3, 1e-3, 1e-3, 3e-3, 3e-3, 3e-3, 3e-3, 3e-3][:basis.shape[1]]) * w.sum()
    robust = np.ones_like(w)
    coefficients = np.zeros(basis.shape[1])
    for _ in range(rounds):
        ww = w * robust
        coefficients = np.linalg.solve(basis.T @ (basis * ww[:, None]) + ridge, basis.T @ (ww * lum / scale))
        residual = lum / scale - basis @ coefficients
        spread = 1.4826 * float(np.median(np.abs(residual))) + 1e-6
        robust = np.minimum(1.0, 2.0 * spread / np.maximum(np.abs(residual), 1e-12))
    return coefficients * scale


def unshaded(colours: np.ndarray, normals: np.ndarray, coefficients: np.ndarray | None,
             weights: np.ndarray | None = None) -> np.ndarray:
    """`colours` (n, 3) with the shading taken out: divided by the shading at their normals over
    its mean where the photo sees (`weights`, the photo's level of brightness kept there). The
    correction is held within MAX_CORRECTION either way and fades out where the photo sees the
    surface edge-on (weight below FULL_CORRECTION): there the fitted normals, and the shading
    extrapolated to them, are least sure."""
    colours = np.asarray(colours, float)
    if coefficients is None:
        return colours
    field = sh_basis(normals) @ coefficients
    weights = np.ones(len(colours)) if weights is None else np.asarray(weights, float)
    mean = max(float(np.average(field, weights=weights)) if weights.sum() > 0 else float(field.mean()), 1e-6)
    factor = np.clip(mean / np.maximum(field, 1e-6), 1.0 / MAX_CORRECTION, MAX_CORRECTION)
    factor = factor ** np.clip(weights / FULL_CORRECTION, 0.0, 1.0)
    return colours * factor[:, None]


def depth_buffer(face: FaceModel, pose: np.ndarray, project: Callable[[np.ndarray], np.ndarray], shape: tuple[int, int],
                 cell: float) -> np.ndarray:
    """(rows, cols) the nearest distance to the camera at `pose` of the drawn parts of `face` (the
    lashes aside: strands, not a surface), on a grid of `cell`-pixel squares over a picture of
    `shape` (h, w); `project` maps face-frame points to its pixels. Each triangle is sampled
    finer than a square; a square left empty between samples takes its nearest neighbour's."""
    from scipy.ndimage import minimum_filter

    h, w = shape
    rows, cols = int(np.ceil(h / cell)), int(np.ceil(w / cell))
    buffer = np.full((rows, cols), np.inf)
    for part in face.parts.values():
        if part.role in ("hidden", "lash") or len(part.faces) == 0:
            continue
        corners_px = project(part.vertices)[part.faces]  # (t, 3, 2)
        longest = float(np.max(np.linalg.norm(corners_px - np.roll(corners_px, 1, axis=1), axis=2)))
        n = int(np.clip(np.ceil(2 * longest / cell), 1, 8))
        ii, jj = np.mgrid[0:n + 1, 0:n + 1]
        keep = ii + jj <= n
        weights = np.stack([ii[keep], jj[keep], n - ii[keep] - jj[keep]], axis=1) / n
        points = np.einsum("sk,tkc->tsc", weights, part.vertices[part.faces]).reshape(-1, 3)
        pixels = project(points)
        distance = np.linalg.norm(points - pose[:3, 3], axis=1)
        i, j = np.floor(pixels[:, 1] / cell).astype(int), np.floor(pixels[:, 0] / cell).astype(int)
        ok = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
        np.minimum.at(buffer, (i[ok], j[ok]), distance[ok])
    return np.where(np.isinf(buffer), minimum_filter(buffer, size=3), buffer)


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
        # a surface seen edge-on changes depth fast across a square: the tolerance grows with it
        seen = seen_from(self.buffer, self.cell, pixels, distance, tolerance / np.clip(cosine, 0.2, 1.0))
        weight = np.clip(cosine, 0.0, None) ** 2 * inside * seen
        if self.weight_mask is not None:
            weight = weight * _sample(self.weight_mask[:, :, None], pixels)[0][:, 0]
        return colours, weight


def matched_albedo(albedo: np.ndarray, photo: np.ndarray, total: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """The head's own albedo at the texels `hit` (n, 3) brought to the photos' colour, for where
    no photo sees: multiplied by the photos' ratio to it, smoothed over the atlas (a Gaussian of
    MATCH_BLUR of its width, weighted by where the photos see) and, far from anything seen, by
    the ratio over all of it; near what the photos see, its own features (brows, lips, the shade
    of its nostrils) are smoothed away too, so that they do not show beside the person's."""
    from scipy.ndimage import gaussian_filter

    seen = total > 0.3
    if seen.sum() <= 10:
        return albedo
    height, width = hit.shape
    sigma = MATCH_BLUR * width
    where = np.flatnonzero(hit.ravel())

    def blurred(values, weights):
        """Normalised Gaussian average over the atlas of values (n, c) at the hit texels."""
        field = np.zeros((height * width, values.shape[1] + 1))
        field[where, :-1] = values * weights[:, None]
        field[where, -1] = weights
        field = field.reshape(height, width, -1)
        out = np.stack([gaussian_filter(field[..., c], sigma, mode="wrap") for c in range(field.shape[2])], axis=-1)
        out = out.reshape(-1, field.shape[2])[where]
        return out[:, :-1] / np.maximum(out[:, -1:], 1e-9), out[:, -1]

    plain, _ = blurred(albedo, albedo_skin(albedo))  # the albedo's skin colour, without its features
    ratio = np.log(np.maximum(photo / np.maximum(total, 1e-9)[:, None], 1.0)) - np.log(np.maximum(albedo, 1.0))
    overall = np.median(ratio[seen], axis=0)
    local, near = blurred(ratio - overall, seen.astype(float))
    closeness = np.clip(near / 0.2, 0.0, 1.0)[:, None]
    base = albedo * (1.0 - closeness) + plain * closeness
    return base * np.exp(overall + local * closeness)


def albedo_skin(albedo: np.ndarray) -> np.ndarray:
    """(n,) 1 where a head's own colours (n, 3) are skin, 0 where darker (hair painted on the
    scalp, the brows, the lips): brighter than three quarters of their median luminance."""
    luminance = albedo @ LUMA
    return (luminance > 0.75 * np.median(luminance)).astype(float)


def photo_part(part: FacePart) -> bool:
    """Whether the photos texture this part: skin, but not the mouth's inside."""
    return part.role == "skin" and "mouth_cavity" not in part.regions and len(part.faces) > 0


def photo_weight(mask: np.ndarray | None) -> np.ndarray | None:
    """The weight photo_texture gives each pixel of a photo: its mask feathered over FEATHER of
    the mask's size, the square root of its area (None without a mask: every pixel counts)."""
    if mask is None:
        return None
    return feathered(mask, FEATHER * float(np.sqrt(max(np.count_nonzero(mask), 1))))


def photo_texture(face: FaceModel, pair: PhotoPair, front_image: Image.Image, side_image: Image.Image | None, *,
                  size: tuple[int, int] = (1024, 512),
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

    front_weight = photo_weight(front_mask)
    side_weight = None if side_image is None else photo_weight(side_mask)
    tolerance = 0.05 * eye_separation(face)
    front = _Photo(face, front_image, front_weight, pair.front_camera_pose, pair.front)
    side = None if side_image is None else _Photo(face, side_image, side_weight, pair.side_camera_pose, pair.side)
    width, height = size
    parts = dict(face.parts)
    for name, part in face.parts.items():
        if not photo_part(part):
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
        # Where no photo sees the head: the part's own albedo (its texture, or its colour), brought
        # to the photos' colour where they see it and near there (matched_albedo); it enters the
        # blend with a small constant weight, so photo and albedo meet without an edge.
        fallback = np.tile(np.asarray(part.color[:3], float) * 255, (len(points), 1))
        if part.texture is not None and part.uv is not None:
            old_uv_faces = part.uv_faces if part.uv_faces is not None else part.faces
            old_uv = (np.asarray(part.uv, float)[old_uv_faces[tri_of[hit]]] * b).sum(axis=1)
            albedo = np.asarray(part.texture.convert("RGB"), float)
            th, tw = albedo.shape[:2]
            fallback, _ = _sample(albedo, np.stack([old_uv[:, 0] * tw, (1 - old_uv[:, 1]) * th], axis=1))
        if remove_shading:
            # The shading is measured on skin only: where the head's own albedo is skin, not the
            # hair it paints on the scalp, the brows or the lips (a person's are there too).
            skin = albedo_skin(fallback)
            lights = [shading(rgb, n, weight * skin) for rgb, weight, n in views[:2]]
            lights += lights[1:]  # the mirror image (views[2]) shares the side photo's light
            views = [(unshaded(rgb, n, light, weight), weight, n) for (rgb, weight, n), light in zip(views, lights)]
        total = sum(weight for _, weight, _ in views)
        photo = sum(weight[:, None] * rgb for rgb, weight, _ in views)
        fallback = matched_albedo(fallback, photo, total, hit)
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
