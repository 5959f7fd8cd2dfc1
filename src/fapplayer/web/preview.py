"""What the personalisation page draws its 3-D preview from, as arrays packed for the browser.

The page never waits for a fit to see a drag: with each fit the server sends, besides the fitted
vertices and where they fall on each photo, the fit's own linear answer to a moved point, so the
browser moves the head itself while the point moves, and the next fit corrects it.
- **Influence**: DFFD moves what the identity leaves with one Sibson-weighted control a measured
  point (fit/fit.py); a control's column of the exact Sibson coordinates of every vertex, with
  respect to the measured points of the fitted head and a lattice around it (`influence`), is
  how far each vertex follows when that point moves.
- **Drag maps**: a point dragged by (du, dv) pixels on one photo moves in 3-D by the least
  displacement that shifts its image there by (du, dv) and keeps its horizontal position on the
  other photo (the front gives x, the side z); with the front photo alone, by the least
  displacement at all (none along the camera's axis). Both come from the photo pair's own
  projections (`PhotoPair.front`, `.side`), differentiated numerically, so they hold for any
  camera the fit uses.
- **Photo coordinates**: every vertex's pixel on each photo; the page textures the skin by them,
  an approximation of `fit.texture.photo_texture` drawn at every refit (front weight n_z^2, side
  the rest, each photo's face mask, the head's own albedo by one gain a channel where no photo
  sees it; no shading removal, no test of which photo sees which vertex). Between vertices the
  page interpolates them linearly, which is exact for an orthographic pair.

`pack` is the wire format: b"FAPP", a little-endian uint32 header length, the header as JSON
(it lists each array's name, dtype, shape and byte offset), then the arrays, each 4-byte aligned.
"""
from __future__ import annotations

import json
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from typing import TYPE_CHECKING

from ..fit.texture import FALLBACK_WEIGHT, photo_part

if TYPE_CHECKING:
    import scipy.sparse as sp

    from ..face import FaceModel
    from ..fit.photos import PhotoFit

MAGIC = b"FAPP"
#: Roles the preview draws (the hidden helper surfaces and anything marked "other" stay out).
SHOWN_ROLES = ("skin", "left_eye", "right_eye", "upper_teeth", "lower_teeth", "teeth", "tongue", "lash")
STEP = 1e-3  # the numerical derivative's step, a share of the eye separation


def pack(header: Mapping, arrays: Mapping[str, np.ndarray]) -> bytes:
    """Header and arrays in the page's binary format (see the module's docstring)."""
    layout, chunks, offset = {}, [], 0
    for name, array in arrays.items():
        a = np.ascontiguousarray(array)
        if a.dtype not in (np.float32, np.int32, np.uint32, np.uint8):
            raise TypeError(f"{name}: {a.dtype} does not cross to JavaScript typed arrays")
        layout[name] = {"dtype": a.dtype.name, "shape": list(a.shape), "offset": offset}
        data = a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes()
        chunks.append(data + b"\0" * (-len(data) % 4))
        offset += len(chunks[-1])
    text = json.dumps({**header, "arrays": layout}, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    return MAGIC + struct.pack("<I", len(text)) + text + b"".join(chunks)


def unpack(data: bytes) -> tuple[dict, dict[str, np.ndarray]]:
    """`pack`'s header and arrays back (for tests and scripts)."""
    if data[:4] != MAGIC:
        raise ValueError("not a fapplayer preview (no FAPP magic)")
    (n,) = struct.unpack("<I", data[4:8])
    header = json.loads(data[8: 8 + n])
    base = 8 + n
    arrays = {}
    for name, item in header.pop("arrays").items():
        dtype = np.dtype(item["dtype"]).newbyteorder("<")
        count = int(np.prod(item["shape"]))
        start = base + item["offset"]
        arrays[name] = np.frombuffer(data, dtype, count, start).reshape(item["shape"])
    return header, arrays


@dataclass
class Topology:
    """The preview's parts, split for drawing (one uv a vertex), in one vertex numbering.

    Part vertices of every shown part are numbered one after another (`offsets`); a fit sends
    positions in that numbering; each part draws `render_index` (its render vertex -> its own
    vertex) and `render_faces`, and computes normals on its unsplit `faces`."""

    names: list[str]
    offsets: np.ndarray  # (parts + 1,) start of each part's vertices
    parts: list[dict]  # per part: what the page needs to know of its look
    arrays: dict[str, np.ndarray]

    @property
    def n_vertices(self) -> int:
        """Vertices of all shown parts."""
        return int(self.offsets[-1])

    def stacked(self, face: FaceModel) -> np.ndarray:
        """(n, 3) the shown parts' vertices of `face` (same topology) in the preview's numbering."""
        return np.concatenate([face.parts[k].vertices for k in self.names])

    def packed(self) -> bytes:
        """The topology for the page (sent once)."""
        return pack({"parts": self.parts, "vertices": self.n_vertices, "albedo_weight": FALLBACK_WEIGHT}, self.arrays)


def topology(face: FaceModel) -> Topology:
    """The shown parts of `face` and how each is drawn."""
    from ..render.surfaces import has_transparency

    names = [k for k, p in face.parts.items() if p.role in SHOWN_ROLES and len(p.faces)]
    offsets = np.cumsum([0] + [len(face.parts[k].vertices) for k in names])
    parts, arrays = [], {}
    for i, name in enumerate(names):
        part = face.parts[name]
        split = part.render_arrays()
        arrays[f"{name}.faces"] = part.faces.astype(np.int32)
        arrays[f"{name}.render_faces"] = split.faces.astype(np.int32)
        arrays[f"{name}.render_index"] = split.vertex_index.astype(np.int32)
        if split.uv is not None:
            arrays[f"{name}.uv"] = split.uv.astype(np.float32)
        textured = part.texture is not None and split.uv is not None
        parts.append({"name": name, "role": part.role, "offset": int(offsets[i]), "vertices": len(part.vertices),
                      "photo": photo_part(part), "texture": f"texture/{name}.png" if textured else None,
                      "color": [float(c) for c in part.color],
                      "blend": bool(textured and has_transparency(part.texture)) or part.color[3] < 1.0})
    return Topology(names, offsets, parts, arrays)


def jacobian(project: Callable[[np.ndarray], np.ndarray], point: np.ndarray, step: float) -> np.ndarray:
    """(2, 3) the derivative of `project` ((n, 3) -> (n, 2) pixels) at `point`, by central differences."""
    offsets = np.concatenate([np.eye(3), -np.eye(3)]) * step
    pixels = np.asarray(project(point[None] + offsets), float)
    return ((pixels[:3] - pixels[3:]) / (2 * step)).T


def drag_maps(j_front: np.ndarray, j_side: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    """(3, 2) maps from a pixel drag on the front photo, and on the side photo, to a 3-D move."""
    if j_side is None:
        return np.linalg.pinv(j_front), None
    front = np.linalg.solve(np.vstack([j_front, j_side[:1]]), np.vstack([np.eye(2), np.zeros((1, 2))]))
    side = np.linalg.solve(np.vstack([j_side, j_front[:1]]), np.vstack([np.eye(2), np.zeros((1, 2))]))
    return front, side


def influence(vertices: np.ndarray, controls: np.ndarray, margin: float = 0.5) -> sp.csc_matrix:
    """(n, c) CSC: each vertex's Sibson coordinate for each control, the lattice's columns left out."""
    from ..dffd import bounding_lattice, sibson_coordinates

    fixed = bounding_lattice(np.concatenate([vertices, controls]), margin=margin)
    weights = sibson_coordinates(np.concatenate([controls, fixed]), vertices)
    return weights[:, : len(controls)].tocsc()


def fit_preview(top: Topology, fitted: PhotoFit, points: Mapping[str, Mapping[str, list[float]]],
                images: Mapping[str, object], generation: int, seconds: float) -> bytes:
    """The page's view of one fit: vertices, their photo pixels, the influence and drag maps of
    each measured point, where every feature point of the head lands on each photo."""
    face = fitted.face
    pair = fitted.pair
    projections = {"front": pair.front}
    if images.get("side") is not None:
        projections["side"] = pair.side
    from ..fit.targets import eye_separation

    step = STEP * eye_separation(face)
    vertices = top.stacked(face)
    arrays = {"positions": vertices.astype(np.float32)}
    for view, project in projections.items():
        arrays[f"{view}_pixels"] = np.asarray(project(vertices), np.float32)
    ids = [k for k in face.feature_points]
    where = np.array([face.feature_point(k) for k in ids])
    arrays["feature_points"] = where.astype(np.float32)
    # a feature point that is a vertex of a shown part follows that vertex in the page (-1: free)
    arrays["feature_point_vertex"] = np.array(
        [top.offsets[top.names.index(fp.part)] + fp.vertex if fp.part in top.names else -1
         for fp in (face.feature_points[k] for k in ids)], np.int32)
    landed = {view: {k: [round(float(u), 2), round(float(v), 2)] for k, (u, v) in zip(ids, project(where))}
              for view, project in projections.items()}
    # One control a place (two points may be one vertex, as a closed mouth's 2.2 and 2.3 can be).
    # Controls sit exactly on their vertices (as the fit takes them from its query rows): a vertex a
    # rounding error away from a control is a degenerate case for Sibson's coordinates.
    measured = [k for k in fitted.measured if k in face.feature_points]
    row = dict(zip(ids, arrays["feature_point_vertex"]))
    exact = np.array([vertices[row[k]] if row[k] >= 0 else face.feature_point(k) for k in measured])
    places, column = np.unique(exact, axis=0, return_inverse=True)
    weights = influence(vertices, places)
    arrays["influence_start"] = weights.indptr.astype(np.int32)
    arrays["influence_rows"] = weights.indices.astype(np.int32)
    arrays["influence_weights"] = weights.data.astype(np.float32)
    controls = {}
    for k, c in zip(measured, column.ravel()):
        p = face.feature_point(k)
        j = {view: jacobian(project, p, step) for view, project in projections.items()}
        front, side = drag_maps(j["front"], j.get("side"))
        controls[k] = {"column": int(c), "jacobian": {v: m.tolist() for v, m in j.items()},
                       "drag": {"front": front.tolist(), **({"side": side.tolist()} if side is not None else {})}}
    # The side view looks at the side of the head the side photo shows (+1: from +x, the face's left).
    side_from = -1.0
    if "side" in projections:
        side_from = -float(np.sign(jacobian(pair.side, where.mean(axis=0), step)[0, 2]) or 1.0)
    header = {"generation": generation, "seconds": round(seconds, 2), "points": points, "landed": landed,
              "feature_point_ids": ids, "side_from": side_from,
              "controls": controls, "measured": fitted.measured, "from_prior": fitted.from_prior,
              "warnings": list(dict.fromkeys(fitted.warnings)), "albedo_gain": albedo_gain(top, fitted, images)}
    return pack(header, arrays)


def albedo_gain(top: Topology, fitted: PhotoFit, images: Mapping[str, object]) -> list[float]:
    """Per channel, the front photo's mean colour over the head's own albedo where the photo sees
    the skin (at the vertices): the page's stand-in for photo_texture's finer colour match."""
    face = fitted.face
    seen_photo, seen_albedo = [], []
    for name in top.names:
        part = face.parts[name]
        if not photo_part(part) or part.texture is None or part.uv is None:
            continue
        split = part.render_arrays()
        points = part.vertices[split.vertex_index]
        facing = np.clip(part.vertex_normals()[split.vertex_index, 2], 0, None) ** 2
        front = _pixels(images["front"], fitted.pair.front(points))
        albedo = part.texture if part.texture.mode == "RGB" else part.texture.convert("RGB")
        w, h = albedo.size
        own = _pixels(albedo, np.stack([split.uv[:, 0] * w, (1 - split.uv[:, 1]) * h], axis=1))
        take = (facing > 0.5) & front[1]
        seen_photo.append(front[0][take])
        seen_albedo.append(own[0][take])
    if not seen_photo or sum(len(s) for s in seen_photo) < 10:
        return [1.0, 1.0, 1.0]
    photo, albedo = np.concatenate(seen_photo), np.concatenate(seen_albedo)
    return [round(float(g), 4) for g in photo.mean(axis=0) / np.maximum(albedo.mean(axis=0), 1e-6)]


def _pixels(image, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest colours (float) of an RGB PIL image at pixel positions (n, 2), and which fell inside."""
    # Only the pixels asked for are converted: the whole of a 12-megapixel photo in float took
    # 0.6 s on every refit of the page.
    a = np.asarray(image if image.mode == "RGB" else image.convert("RGB"))
    h, w = a.shape[:2]
    col, row = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    return a[row.clip(0, h - 1), col.clip(0, w - 1)].astype(float), inside
