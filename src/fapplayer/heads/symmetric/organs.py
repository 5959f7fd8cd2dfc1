"""The built-in head's separate parts: eyeballs, teeth, tongue, mouth cavity and ears.

Each generator returns plain arrays (vertices, faces) in the face frame, millimetres, for the
left side where there are two; symmetric.py mirrors them. All closed meshes wind outward except the
mouth cavity, which is seen from inside and winds inward.
"""
from __future__ import annotations

import numpy as np

from . import shape as S


def _sphere_rings(n_ring: int, alphas: np.ndarray):
    # Rings of a sphere around the +z axis at polar angles `alphas` (0 = front pole excluded).
    beta = np.linspace(0.0, 2 * np.pi, n_ring, endpoint=False)
    a, b = np.meshgrid(alphas, beta, indexing="ij")
    return np.stack([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)], -1)


def _band(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    # Quads between two index rings of equal length, wound so normals follow first -> second x ring order.
    nxt = np.roll(first, -1)
    nxt2 = np.roll(second, -1)
    return np.concatenate([np.stack([first, second, nxt2], -1), np.stack([first, nxt2, nxt], -1)])


def eyeball(n_ring: int = 48) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The left eyeball as (name, vertices, faces) for pupil, iris and white, sharing their edges."""
    a_p = np.arcsin(S.PUPIL_RADIUS / S.EYE_RADIUS)
    a_i = np.arcsin(S.IRIS_RADIUS / S.EYE_RADIUS)
    pieces = [("pupil", np.linspace(0.0, a_p, 4)[1:]),
              ("iris", np.linspace(a_p, a_i, 6)),
              ("white", np.linspace(a_i, np.pi, 26)[:-1])]
    out = []
    for name, alphas in pieces:
        ring = _sphere_rings(n_ring, alphas).reshape(-1, 3)
        idx = np.arange(len(ring)).reshape(len(alphas), n_ring)
        faces = [ _band(idx[k], idx[k + 1]) for k in range(len(alphas) - 1)]
        verts = [ring]
        if name == "pupil":  # front pole: 3.5 is this vertex
            verts.append(np.array([[0.0, 0.0, 1.0]]))
            pole = len(ring)
            faces.append(np.stack([np.full(n_ring, pole), idx[0], np.roll(idx[0], -1)], -1))
        if name == "white":  # back pole
            verts.append(np.array([[0.0, 0.0, -1.0]]))
            pole = len(ring)
            faces.append(np.stack([np.full(n_ring, pole), np.roll(idx[-1], -1), idx[-1]], -1))
        v = np.concatenate(verts) * S.EYE_RADIUS
        if name == "iris":
            # The iris is a flatter disc than the globe: pushed back toward its rim's plane.
            rim_z = S.EYE_RADIUS * np.cos(a_i)
            v[:, 2] = rim_z + 0.35 * (v[:, 2] - rim_z)
        if name == "pupil":
            rim_z = S.EYE_RADIUS * np.cos(a_i)
            v[:, 2] = rim_z + 0.35 * (v[:, 2] - rim_z)
        out.append((name, v + S.EYE_CENTER, np.concatenate(faces)))
    return out


def _sweep(path: np.ndarray, normals: np.ndarray, section: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # A closed tube: the 2D section (offset along the path normal, y) swept along the path,
    # capped at both ends. path (k, 3), normals (k, 3) horizontal, section (s, 2) counter-clockwise.
    k, s = len(path), len(section)
    verts = (path[:, None, :] + section[None, :, 0, None] * normals[:, None, :]
             + section[None, :, 1, None] * np.array([0.0, 1.0, 0.0]))
    verts = verts.reshape(-1, 3)
    idx = np.arange(k * s).reshape(k, s)
    faces = [_band(idx[i], idx[i + 1]) for i in range(k - 1)]
    caps = np.array([path[0] + 0.0, path[-1] + 0.0])
    caps[:, 1] += section[:, 1].mean()
    c0, c1 = k * s, k * s + 1
    faces.append(np.stack([np.full(s, c0), idx[0], np.roll(idx[0], -1)], -1))
    faces.append(np.stack([np.full(s, c1), np.roll(idx[-1], -1), idx[-1]], -1))
    return np.concatenate([verts, caps]), np.concatenate(faces)


def _arch(front_z: float, half_width: float, depth: float, count: int):
    # A dental arch: a parabola in the horizontal plane, with outward horizontal normals.
    x = half_width * np.sin(np.linspace(-0.5 * np.pi, 0.5 * np.pi, count))
    k = depth / half_width ** 2
    z = front_z - k * x * x
    path = np.stack([x, np.zeros_like(x), z], -1)
    normal = np.stack([2 * k * x, np.zeros_like(x), np.ones_like(x)], -1)
    return path, normal / np.linalg.norm(normal, axis=1)[:, None]


def _rounded_rect(width: float, height: float, r: float, per_corner: int = 3) -> np.ndarray:
    # Counter-clockwise outline in (offset, y), starting at the front (offset > 0) bottom.
    pts = []
    corners = [(width / 2 - r, -height / 2 + r, -90), (width / 2 - r, height / 2 - r, 0),
               (-width / 2 + r, height / 2 - r, 90), (-width / 2 + r, -height / 2 + r, 180)]
    for cx, cy, a0 in corners:
        for a in np.radians(np.linspace(a0, a0 + 90, per_corner + 1)):
            pts.append((cx + r * np.cos(a), cy + r * np.sin(a)))
    return np.array(pts)


TEETH_GAP = 0.3
UPPER_TEETH = dict(top=S.MOUTH_Y + 9.0, bottom=S.MOUTH_Y - 2.0, front_z=83.5)
LOWER_TEETH = dict(top=S.MOUTH_Y - 2.0 - TEETH_GAP, bottom=S.MOUTH_Y - 11.0, front_z=81.5)


def teeth(upper: bool) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """An arch of teeth (upper or lower) and its named vertices: 'top'/'bottom' front midline."""
    spec = UPPER_TEETH if upper else LOWER_TEETH
    height = spec["top"] - spec["bottom"]
    path, normal = _arch(spec["front_z"], 23.0 if upper else 21.0, 30.0, 41)
    section = _rounded_rect(6.0, height, 1.2)
    path[:, 1] = 0.5 * (spec["top"] + spec["bottom"])
    v, f = _sweep(path, normal, section)
    s = len(section)
    # Teeth as separate crowns: shallow notches at the biting edge between neighbours.
    along = np.repeat(np.arange(len(path)), s)
    x = v[:len(along), 0]
    edge_y = spec["bottom"] if upper else spec["top"]
    near_edge = np.abs(v[:len(along), 1] - edge_y) < 1.5
    tooth = np.abs(np.sin(np.pi * x / 8.5))  # boundaries every ~8.5 mm, one at the midline
    shift = (1.0 if upper else -1.0) * 0.9 * np.exp(-((tooth / 0.18) ** 2)) * near_edge
    v[:len(along), 1] += shift
    mid = len(path) // 2
    front_top = mid * s + int(np.argmax(section[:, 0] * 10 + section[:, 1]))
    front_bottom = mid * s + int(np.argmax(section[:, 0] * 10 - section[:, 1]))
    # The midline notch would move the named edge vertex: keep the named points on the edge.
    v[front_top, 1] = spec["top"]
    v[front_bottom, 1] = spec["bottom"]
    return v, f, {"top": front_top, "bottom": front_bottom}


def tongue(n_ring: int = 32, n_rows: int = 16) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """A tongue resting on the floor of the mouth; named vertices tip, top, left."""
    c = np.array([0.0, S.MOUTH_Y - 9.5, 56.0])
    r = np.array([15.5, 5.0, 22.0])
    # Rings around the z axis (the tongue's length), poles at the back and at the tip.
    alphas = np.linspace(0.0, np.pi, n_rows + 2)[1:-1]
    ring = _sphere_rings(n_ring, alphas).reshape(-1, 3)
    v = np.concatenate([ring, [[0, 0, 1.0], [0, 0, -1.0]]]) * r
    # Flatter on top, a shallow groove along the midline.
    top = v[:, 1] > 1e-9
    v[top, 1] *= 0.8
    v[top, 1] -= 0.8 * np.exp(-((v[top, 0] / 4.0) ** 2))
    v += c
    idx = np.arange(len(ring)).reshape(n_rows, n_ring)
    tip, back = len(ring), len(ring) + 1
    faces = [_band(idx[k], idx[k + 1]) for k in range(n_rows - 1)]
    faces.append(np.stack([np.full(n_ring, tip), idx[0], np.roll(idx[0], -1)], -1))
    faces.append(np.stack([np.full(n_ring, back), np.roll(idx[-1], -1), idx[-1]], -1))
    f = np.concatenate(faces)
    # Ring vertex b = 0 lies at +x (left border), b = n_ring/4 on top.
    mid_row = n_rows // 2
    named = {"tip": tip, "top": int(idx[mid_row, n_ring // 4]), "left": int(idx[mid_row, 0]),
             "right": int(idx[mid_row, n_ring // 2])}
    return v, f, named


def mouth_cavity(n_ring: int = 48, n_rows: int = 14) -> tuple[np.ndarray, np.ndarray]:
    """A pouch behind the lips, open at the front, wound to be seen from inside."""
    # Back half of an ellipsoid plus a collar forward to a rim just behind the lips.
    c = np.array([0.0, S.MOUTH_Y - 4.0, 58.0])
    r = np.array([31.0, 21.0, 28.0])
    beta = np.linspace(0.0, 2 * np.pi, n_ring, endpoint=False)
    rings = []
    for a in np.linspace(0.5 * np.pi, np.pi, n_rows)[:-1]:  # equator to just before the back pole
        rings.append(c + r * np.stack([np.sin(a) * np.cos(beta), np.sin(a) * np.sin(beta),
                                       np.full_like(beta, np.cos(a))], -1))
    collar = []
    # The rim runs a few millimetres under the skin around the mouth, so it never shows.
    rx, ry = S.MOUTH_CORNER_X + 2.0, 12.0
    rim_x, rim_y = rx * np.cos(beta), S.MOUTH_Y + ry * np.sin(beta)
    rim = np.stack([rim_x, rim_y, S.front_depth(rim_x, rim_y) - 7.0], -1)
    for t in (1.0, 0.66, 0.33):
        collar.append((1 - t) * rings[0] + t * rim)
    all_rings = collar + rings
    v = np.concatenate(all_rings + [[c + np.array([0, 0, -r[2]])]])
    idx = np.arange(len(all_rings) * n_ring).reshape(len(all_rings), n_ring)
    faces = [_band(idx[k + 1], idx[k]) for k in range(len(all_rings) - 1)]
    pole = len(v) - 1
    faces.append(np.stack([np.full(n_ring, pole), idx[-1], np.roll(idx[-1], -1)], -1))
    return v, np.concatenate(faces)


EAR_CENTER = np.array([71.0, -8.0, -13.0])
EAR_SIZE = (16.5, 31.0)  # half width (front to back) and half height, mm
EAR_SINK = 3.0


def ear(n_ring: int = 56, n_rows: int = 26) -> tuple[np.ndarray, np.ndarray]:
    """The left ear: a closed shell with a rolled helix, antihelix, deep concha and a soft lobe.

    Built on a sphere's rings: the front pole is the middle of the ear's outer face, the back
    pole the middle of its inner face, the equator its rim. The front edge and the concha sink
    into the side of the head, which hides the seam.
    """
    a_w, a_u = EAR_SIZE
    theta = np.linspace(0.0, np.pi, n_rows + 2)[1:-1]
    beta = np.linspace(0.0, 2 * np.pi, n_ring, endpoint=False)
    th, be = np.meshgrid(theta, beta, indexing="ij")
    th = np.concatenate([th.ravel(), [0.0, np.pi]])
    be = np.concatenate([be.ravel(), [0.0, 0.0]])
    rho = np.sin(th)  # 0 in the middle of either face, 1 on the rim
    side = np.cos(th)  # +1 outer face, -1 inner face
    cw, su = np.cos(be), np.sin(be)  # beta = 0 points backward, pi/2 up
    # Outline: round at the top, a narrower lobe at the bottom, straight-ish front edge.
    lobe = np.clip(-su, 0.0, 1.0) ** 3
    w = cw * a_w * (1.0 - 0.35 * lobe) * rho
    u = su * a_u * rho
    # Relief of the outer face: helix roll at the rim, scapha groove, antihelix ridge, and the
    # concha bowl in front of the middle; none of it in the lobe.
    ridge = 1.0 - np.clip((-su - 0.35) / 0.4, 0.0, 1.0)
    helix = 2.2 * np.exp(-(((rho - 0.9) / 0.1) ** 2)) * ridge
    scapha = -1.0 * np.exp(-(((rho - 0.74) / 0.06) ** 2)) * ridge
    antihelix = 1.6 * np.exp(-(((rho - 0.58) / 0.1) ** 2)) * ridge * np.clip(0.6 + cw, 0.0, 1.0)
    cw_c, cu_c = -0.25, -0.15  # concha centre, in outline units (front of and below the middle)
    dc = np.hypot(w / a_w - cw_c, u / a_u - cu_c)
    concha = -6.0 * np.exp(-((dc / 0.33) ** 2))
    middle = helix + scapha + antihelix + concha + 1.5 * lobe
    half = 1.1 + 1.4 * np.exp(-(((rho - 0.9) / 0.12) ** 2)) * ridge + 2.0 * lobe
    n = middle + half * side
    # Frame: u up leaning back 15 degrees, w backward and standing off the head by 24 degrees.
    lean, stand = np.radians(15.0), np.radians(24.0)
    e_u = np.array([0.0, np.cos(lean), -np.sin(lean)])
    e_w = np.array([np.sin(stand), 0.0, -np.cos(stand)])
    e_w = e_w - (e_w @ e_u) * e_u
    e_w /= np.linalg.norm(e_w)
    e_n = np.cross(e_w, e_u)  # outward (+x) for the left ear
    v = EAR_CENTER + w[:, None] * e_w + u[:, None] * e_u + n[:, None] * e_n
    # Slide the ear sideways until its front edge is sunk EAR_SINK mm under the skin.
    front = EAR_CENTER - a_w * e_w
    o = np.array([[0.0, front[1], front[2]]])
    d = np.array([[1.0, 0.0, 0.0]])
    surface_x = S.cast_rays(o, d, sdf=S.face_without_eyes, t_max=120.0, t_min=10.0)[0]
    v[:, 0] += surface_x - EAR_SINK - front[0]
    k = n_rows * n_ring
    idx = np.arange(k).reshape(n_rows, n_ring)
    outer, inner = k, k + 1
    faces = [_band(idx[r], idx[r + 1]) for r in range(n_rows - 1)]
    faces.append(np.stack([np.full(n_ring, outer), idx[0], np.roll(idx[0], -1)], -1))
    faces.append(np.stack([np.full(n_ring, inner), np.roll(idx[-1], -1), idx[-1]], -1))
    f = np.concatenate(faces)
    vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum()
    return v, (f if vol > 0 else f[:, ::-1])
