"""What the renderer decides about a part's surface without GL: whether its texture has real
transparency, whether its inside can be seen, and whether its back faces can be culled. Here
rather than in gpu.py (which imports pyrender) so that the glTF exporter decides the same
without a GL context."""
from __future__ import annotations

import numpy as np

from ..face.model import FaceModel, FacePart
from ..meshgraph import components, triangle_edges


def has_transparency(image) -> bool:
    """Whether a texture image has real transparency (an alpha channel that is not all opaque)."""
    if not (image.mode in ("RGBA", "LA", "PA") or "transparency" in image.info):
        return False
    return int(np.asarray(image.convert("RGBA"))[..., 3].min()) < 255


OUTWARD_SHARE = 0.5  # how clearly a part's triangles must face outwards to have back faces culled


def outward_share(part: FacePart) -> float:
    """Area-weighted mean cosine between triangle normals and the direction out from the part's centre.

    Near 1 for a closed or cap-like surface wound outwards (a head, an eyeball), negative for one
    seen from inside (a mouth cavity), near 0 for flat or mixed parts.
    """
    v, f = part.vertices, part.faces
    if len(f) == 0:
        return 0.0
    normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    out = v[f].mean(axis=1) - v.mean(axis=0)
    out /= np.linalg.norm(out, axis=1, keepdims=True) + 1e-30
    area = np.linalg.norm(normals, axis=1).sum()
    return float(np.einsum("ij,ij->i", normals, out).sum() / area) if area > 0 else 0.0


def closed_outward(part: FacePart) -> bool:
    """Whether every piece of the part is a closed surface wound consistently, with its normals outwards.

    Teeth are such pieces, 16 to a row: a share of outward-facing triangles measured from the
    row's centre cannot tell (it is near 0.1), yet none of their back faces can ever be seen.
    Closed and consistent means each edge is crossed once in each direction; outwards, that
    each piece encloses a positive volume.
    """
    v, f = np.asarray(part.vertices, float), np.asarray(part.faces, np.int64)
    if len(f) == 0:
        return False
    n = len(v)
    edges = triangle_edges(f)
    forward, backward = edges[:, 0] * n + edges[:, 1], edges[:, 1] * n + edges[:, 0]
    if len(np.unique(forward)) != len(forward) or not np.isin(backward, forward).all():
        return False
    piece = components(f, n)
    volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))
    return bool((np.bincount(piece[f[:, 0]], volume) > 0)[np.unique(piece[f[:, 0]])].all())


def single_sided(part: FacePart, blend: bool, inside_seen: bool = False) -> bool:
    """Whether the part's back faces can be left undrawn (culled); never when `inside_seen`."""
    # Back faces of an opaque surface wound outwards are never seen from outside; not drawing them
    # saves a third of the rasteriser's time. Anything else (inconsistent winding, thin or
    # inward-facing parts, blended hair and lashes) is drawn from both sides: a part wound inwards
    # may be a cavity seen from inside or a head with its winding reversed, and only the second
    # would vanish if culled.
    return not blend and not inside_seen and (outward_share(part) > OUTWARD_SHARE or closed_outward(part))


def mouth_unlined(face: FaceModel) -> bool:
    """Whether nothing lines the face's mouth (a face with lip feature points): no part with a
    "mouth_cavity" region is stitched
    to the skin (shares a vertex position with another skin part, as ICT's mouth socket does at
    the lips). Then an open mouth shows the inside of the skin, whose back faces must be drawn,
    or the background shows through the head (the Song head, whose throat hangs behind an open
    mouth: at three-quarter with the jaw open, in profile between parted lips)."""
    def rows(part) -> np.ndarray:  # each vertex's position as one comparable item
        v = np.ascontiguousarray(part.vertices, dtype=np.float64)
        return v.view(np.dtype((np.void, 24))).ravel()

    if not any(p in face.feature_points for p in ("2.2", "2.3", "8.1", "8.2")):
        return False  # no mouth
    skin = [p for p in face.parts.values() if p.role == "skin"]
    for cavity in (p for p in face.parts.values() if "mouth_cavity" in p.regions):
        lining = rows(cavity)
        if any(q is not cavity and np.isin(rows(q), lining).any() for q in skin):
            return False
    return True


def seen_inside(face: FaceModel) -> frozenset[str]:
    """The parts whose inside can be seen, so that both their sides are drawn: the skin of a face
    whose mouth nothing lines (`mouth_unlined`)."""
    if not mouth_unlined(face):
        return frozenset()
    return frozenset(name for name, part in face.parts.items() if part.role == "skin")
