"""Two orthogonal photos -> 3D feature points, and a texture for the fitted head (DESIGN §1.3).

Landmarks are pixels: the front photo gives (x, y), the side photo (z, y). The two photos are
brought to one scale with the points marked on both (side v = a * front v + b, least squares),
then a point is (x from the front, mean of the two y, z from the side). A point marked on one
photo only borrows the missing coordinate from its mirror partner on the other (faces are
taken to be symmetric). The pixel-space points are then moved onto the face by a similarity,
so the targets are in the face's own units and pose, and `fit_face` changes only the shape.

The texture is one atlas per skin part, unwrapped on a vertical cylinder through the part
(the seam at the back of the head). Each texel is a point of the fitted surface, projected into
both photos; the colours are blended by the surface normal: front weight n_z^2 where the
surface faces the camera, side weight the rest (n_x^2 + n_y^2, and all of it behind the ear
line), so cheeks fade from one photo to the other. The far side of the head reuses the side
photo (symmetry again).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import FaceFormatError, MissingFeaturePointsError
from ..face.io.fdpjson import read_point_json
from ..face.model import FaceModel, FacePart
from .align import similarity


FALLBACK_WEIGHT = 0.05  # the head's own albedo against a photo's full weight of 1


@dataclass(frozen=True)
class PhotoPair:
    """How face-frame points project into the two photos (pixels, origin top-left, v down)."""

    scale: float  # pixel space q -> face p = scale * rotation @ q + translation
    rotation: np.ndarray
    translation: np.ndarray
    a: float  # side v = a * front v + b
    b: float
    sign: float  # side u = sign * a * q_z

    def pixel_space(self, points: np.ndarray) -> np.ndarray:
        """Face-frame points (n, 3) back in pixel space q = (u_front, -v_front, z in front pixels)."""
        return (np.asarray(points, float) - self.translation) @ self.rotation / self.scale

    def front(self, points: np.ndarray) -> np.ndarray:
        """(n, 2) pixel (u, v) of face-frame points on the front photo."""
        q = self.pixel_space(points)
        return np.stack([q[:, 0], -q[:, 1]], axis=1)

    def side(self, points: np.ndarray) -> np.ndarray:
        """(n, 2) pixel (u, v) of face-frame points on the side photo."""
        q = self.pixel_space(points)
        return np.stack([self.sign * self.a * q[:, 2], -self.a * q[:, 1] + self.b], axis=1)


def read_landmarks(path: str | Path) -> dict[str, np.ndarray]:
    """A landmark file: JSON {"2.1": [u, v], ...} in pixels (optionally under "landmarks")."""
    return read_point_json(path, 2, what="landmark", key="landmarks")


def read_photo(path: str | Path):
    """A photo as an RGB PIL image (a missing or unreadable file is an error)."""
    from ..images import open_image

    return open_image(Path(path), "photo", FaceFormatError).convert("RGB")  # bounded before decoding


def mirror_partners(face: FaceModel) -> dict[str, str]:
    """Each feature point's left/right counterpart on `face` (the nearest point to its mirror image)."""
    ids = list(face.feature_points)
    pos = np.array([face.feature_point(k) for k in ids])
    size = float(np.ptp(pos, axis=0).max()) if len(pos) else 1.0
    out = {}
    for i, k in enumerate(ids):
        if abs(pos[i, 0]) < 1e-3 * size:
            continue
        mirrored = pos[i] * [-1, 1, 1]
        d = np.linalg.norm(pos - mirrored, axis=1)
        d[np.sign(pos[:, 0]) == np.sign(pos[i, 0])] = np.inf
        j = int(np.argmin(d))
        if d[j] < 0.1 * size:
            out[k] = ids[j]
    return out


def photo_targets(face: FaceModel, front: Mapping[str, np.ndarray], side: Mapping[str, np.ndarray]
                  ) -> tuple[dict[str, np.ndarray], PhotoPair, list[str]]:
    """3D targets in `face`'s frame and units from front (x, y) and side (z, y) landmarks."""
    shared = [k for k in front if k in side]
    if len(shared) < 2 or np.ptp([front[k][1] for k in shared]) == 0:
        raise MissingFeaturePointsError(
            "the front and side landmarks need at least 2 points in common, at different heights, to be "
            f"scaled to one another (found {len(shared)} in common)")
    a, b = np.polyfit([front[k][1] for k in shared], [side[k][1] for k in shared], 1)
    if a <= 0:
        raise FaceFormatError("the side photo's landmarks run upside down relative to the front photo's")
    partners = mirror_partners(face)
    midline = [front[k][0] for k in front if k in face.feature_points and k not in partners]
    pairs = [(front[k][0] + front[partners[k]][0]) / 2 for k in front if partners.get(k) in front]
    x0 = float(np.median(midline + pairs)) if midline + pairs else None
    ids, rows, skipped = [], [], []
    for k in dict.fromkeys([*front, *side]):
        if k not in face.feature_points:
            skipped.append(k)
            continue
        partner = partners.get(k)
        if k in front:
            x = front[k][0]
        elif partner in front and x0 is not None:
            x = 2 * x0 - front[partner][0]
        else:
            skipped.append(k)
            continue
        side_uv = side.get(k, side.get(partner))
        if side_uv is None:
            skipped.append(k)
            continue
        ys = [-front[k][1]] if k in front else []
        if k in side:
            ys.append(-(side[k][1] - b) / a)
        ids.append(k)
        rows.append((x, float(np.mean(ys)), side_uv[0] / a))
    if len(ids) < 3:
        raise MissingFeaturePointsError(f"only {len(ids)} landmarks give 3D points; fitting needs at least 3")
    q = np.array(rows)
    goal = np.array([face.feature_point(k) for k in ids])
    best = None
    for sign in (1.0, -1.0):  # which way the side photo looks: the one a rotation can match
        qs = q * [1, 1, sign]
        s, r, t = similarity(qs, goal)
        residual = float(np.sum((s * qs @ r.T + t - goal) ** 2))
        if best is None or residual < best[0]:
            best = (residual, sign, qs, s, r, t)
    _, sign, qs, s, r, t = best
    pair = PhotoPair(s, r, t, float(a), float(b), sign)
    targets = dict(zip(ids, s * qs @ r.T + t))
    warnings = [f"landmarks without a 3D position (no partner on the other photo, or not on the face), ignored: "
                f"{', '.join(skipped)}"] if skipped else []
    return targets, pair, warnings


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
    triangles overlap in the unwrap, the one farthest from the axis (the outer surface) wins."""
    tri_of = np.full((height, width), -1, np.int64)
    bary = np.zeros((height, width, 3))
    best = np.full((height, width), -np.inf)
    for t, (p0, p1, p2) in enumerate(uv_px):
        xmin, ymin = np.floor(np.minimum(np.minimum(p0, p1), p2)).astype(int)
        xmax, ymax = np.ceil(np.maximum(np.maximum(p0, p1), p2)).astype(int)
        ymin, ymax = max(ymin, 0), min(ymax, height - 1)
        if ymax < ymin or xmax < xmin:
            continue
        xs, ys = np.meshgrid(np.arange(xmin, xmax + 1) + 0.5, np.arange(ymin, ymax + 1) + 0.5)
        d = (p1[1] - p2[1]) * (p0[0] - p2[0]) + (p2[0] - p1[0]) * (p0[1] - p2[1])
        if abs(d) < 1e-12:
            continue
        l0 = ((p1[1] - p2[1]) * (xs - p2[0]) + (p2[0] - p1[0]) * (ys - p2[1])) / d
        l1 = ((p2[1] - p0[1]) * (xs - p2[0]) + (p0[0] - p2[0]) * (ys - p2[1])) / d
        l2 = 1 - l0 - l1
        inside = (l0 >= -1e-6) & (l1 >= -1e-6) & (l2 >= -1e-6)
        if not inside.any():
            continue
        r = l0 * depth[t, 0] + l1 * depth[t, 1] + l2 * depth[t, 2]
        rows = (ys - 0.5).astype(int)
        cols = (xs - 0.5).astype(int) % width  # seam copies run past u = 1: the texture repeats
        take = inside & (r > best[rows, cols])
        rr, cc = rows[take], cols[take]
        best[rr, cc] = r[take]
        tri_of[rr, cc] = t
        bary[rr, cc] = np.stack([l0[take], l1[take], l2[take]], axis=1)
    return tri_of, bary


def _sample(image: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear colours of `image` at pixel positions (n, 2) and whether each fell inside."""
    from scipy.ndimage import map_coordinates

    h, w = image.shape[:2]
    u, v = uv[:, 0] - 0.5, uv[:, 1] - 0.5
    inside = (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    colours = np.stack([map_coordinates(image[:, :, c], [v, u], order=1, mode="nearest") for c in range(3)], axis=1)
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


def photo_texture(face: FaceModel, pair: PhotoPair, front_image, side_image, *, size: tuple[int, int] = (1024, 512),
                  front_mask: np.ndarray | None = None, side_mask: np.ndarray | None = None) -> FaceModel:
    """`face` with each skin part (the mouth cavity aside) textured from the two photos (the side one may be None)."""
    front = np.asarray(front_image.convert("RGB"), float)
    # Only face pixels: each photo's samples are weighted by its mask (the face mesh's hull on the
    # front, the silhouette on the side), feathered over 3 % of the photo's size.
    front_weight = feathered(front_mask, 0.03 * max(front.shape[:2]))
    side = None if side_image is None else np.asarray(side_image.convert("RGB"), float)
    side_weight = None if side is None else feathered(side_mask, 0.03 * max(side.shape[:2]))
    width, height = size
    parts = dict(face.parts)
    for name, part in face.parts.items():
        if part.role != "skin" or "mouth_cavity" in part.regions or len(part.faces) == 0:
            continue
        from PIL import Image
        from scipy.ndimage import distance_transform_edt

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
        front_rgb, front_ok = _sample(front, pair.front(points))
        if side is None:  # a front photo only: what it does not see keeps the part's own colour
            side_rgb, side_ok = np.zeros_like(front_rgb), np.zeros(len(points), bool)
        else:
            side_rgb, side_ok = _sample(side, pair.side(points))
        if front_weight is not None:
            front_ok = front_ok * _sample(front_weight[:, :, None].repeat(3, axis=2), pair.front(points))[0][:, 0]
        if side is not None and side_weight is not None:
            side_ok = side_ok * _sample(side_weight[:, :, None].repeat(3, axis=2), pair.side(points))[0][:, 0]
        w_front = np.clip(normals[:, 2], 0, None) ** 2 * front_ok
        w_side = (1 - np.clip(normals[:, 2], 0, None) ** 2) * side_ok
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
        total = w_front + w_side
        seen = total > 0.5
        if seen.sum() > 10:
            photo = (w_front[seen, None] * front_rgb[seen] + w_side[seen, None] * side_rgb[seen]) / total[seen, None]
            fallback = fallback * (photo.mean(axis=0) / np.maximum(fallback[seen].mean(axis=0), 1e-6))
        w_albedo = FALLBACK_WEIGHT
        blend = (w_front[:, None] * front_rgb + w_side[:, None] * side_rgb + w_albedo * fallback) / \
            (total + w_albedo)[:, None]
        atlas = np.zeros((height, width, 3))
        atlas[hit] = blend
        # texels no triangle covers take their nearest covered neighbour, so filtering at
        # triangle borders never reaches black
        _, (ri, ci) = distance_transform_edt(~hit, return_indices=True)
        atlas = atlas[ri, ci]
        texture = Image.fromarray(np.clip(np.round(atlas), 0, 255).astype(np.uint8), "RGB")
        parts[name] = replace(part, uv=uv, uv_faces=uv_faces, texture=texture, regions=dict(part.regions))
    return replace(face, parts=parts, warnings=list(face.warnings))


@dataclass
class PhotoFit:
    """A head fitted to photos: the face (in the generic face's units and pose), how it projects
    into the photos, the fit's report, and which points came from where."""

    face: FaceModel
    pair: PhotoPair
    fit: object  # fit.Fit
    measured: dict[str, str]  # point -> "front", "side" or "front+side"
    from_prior: list[str]  # points of the face no photo measured: where the identity put them
    warnings: list[str]


def photo_observations(front: Mapping[str, np.ndarray], side: Mapping[str, np.ndarray] | None = None,
                       *, facing: float | None = None) -> tuple[dict, dict, tuple[float, float, float], list[str]]:
    """(targets, measured, (a, b, sign), warnings) in front-pixel space q = (u, -v, depth) from
    front (x, y) and side (z, y) landmarks; a coordinate no photo measures is left to the fit.

    The side photo is brought to the front's scale by its points marked on both (side v = a front
    v + b); its u, over a, is the depth, with `sign` +1 when the face looks towards +u on it
    (given as `facing`, or, unknown, the way that makes the nose stand forward of the eyes).
    """
    side = dict(side or {})
    warnings: list[str] = []
    a, b, sign = 1.0, 0.0, 1.0
    if side:
        shared = [k for k in front if k in side]
        if len(shared) < 2 or np.ptp([front[k][1] for k in shared]) == 0:
            raise MissingFeaturePointsError(
                "the front and side landmarks need at least 2 points in common, at different heights, to be "
                f"scaled to one another (found {len(shared)} in common)")
        a, b = np.polyfit([front[k][1] for k in shared], [side[k][1] for k in shared], 1)
        if a <= 0:
            raise FaceFormatError("the side photo's landmarks run upside down relative to the front photo's")
        if facing is not None:
            sign = 1.0 if facing > 0 else -1.0
        else:  # the nose stands forward of the eyes, the ears and the top and back of the skull
            behind = [side[k][0] for k in ("3.5", "3.6", "3.7", "3.8", "10.1", "10.2", "11.4", "11.6") if k in side]
            if "9.3" in side and behind:
                sign = 1.0 if side["9.3"][0] > np.mean(behind) else -1.0
    targets, measured = {}, {}
    for k in dict.fromkeys([*front, *side]):
        x = y = z = 0.0
        mask = [False, False, False]
        if k in front:
            x, y = front[k][0], -front[k][1]
            mask[0] = mask[1] = True
        if k in side:
            z = sign * side[k][0] / a
            mask[2] = True
            if k not in front:
                y, mask[1] = -(side[k][1] - b) / a, True
        targets[k] = np.array([x, y, z], float)
        measured[k] = np.array(mask)
    return targets, measured, (float(a), float(b), sign), warnings


def fit_photos(face: FaceModel, front: Mapping[str, np.ndarray], side: Mapping[str, np.ndarray] | None = None, *,
               modes: Mapping[str, np.ndarray] | None = None, facing: float | None = None,
               name: str | None = None) -> PhotoFit:
    """`face` fitted to landmarks on a front photo and, if given, a side photo (pixels)."""
    from .fit import fit_person

    targets, measured, (a, b, sign), warnings = photo_observations(front, side, facing=facing)
    known = {k: v for k, v in targets.items() if k in face.feature_points}
    unknown = sorted(set(targets) - set(known))
    if unknown:
        warnings.append(f"landmarks for feature points the face does not define, ignored: {', '.join(unknown)}")
    fit = fit_person(face, known, modes=modes, measured={k: measured[k] for k in known}, name=name)
    # Back from pixel space to the face's own units and pose: q = s R p + t.
    s, rot, t = fit.scale, fit.rotation, fit.translation

    def home(q):
        return (np.asarray(q, float) - t) @ rot / s

    fitted = fit.face
    vertices = {k: home(p.vertices) for k, p in fitted.parts.items()}
    positions = {k: home(fp.position) for k, fp in fitted.feature_points.items() if fp.part is None}
    placed = fitted.deformed(vertices, positions, name=fitted.name)
    placed.warnings = list(fitted.warnings)
    pair = PhotoPair(1.0 / s, rot.T, -rot.T @ t / s, a, b, sign)
    where = {k: "+".join(n for n, m in (("front", k in front), ("side", k in (side or {}))) if m) for k in known}
    prior = sorted(k for k in face.feature_points if k not in known)
    return PhotoFit(placed, pair, fit, where, prior, warnings + fit.warnings)
