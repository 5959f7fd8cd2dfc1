"""The ICT head's 84 feature points and its animation regions, from ICT's 68 landmarks and the mesh.

Units are cm; "left" is the face's own left (+x); "lm k" is iBUG landmark k (ICT's
`idx_to_landmark_verts`, 0-based); "front(x, y)" is the skin vertex seen first from the front
at (x, y): of the skin vertices within 0.2 cm of (x, y) in the picture plane, the most forward;
"nearest(p)" is the skin vertex nearest p. Right-side points are the mirror rules of the left.

The two seams ICT's mesh stitches are found, not guessed: the *mouth slit* is the loop of skin
vertices the mouth socket shares (split at its extreme-x vertices into an upper and a lower
chain); an eye's *socket border* is the loop its eye socket shares. The *visible lid margin* is
not that border (the skin runs on about 0.26 cm into the lid's inner side before the socket
begins): it is, across the eye in 0.1 cm steps of x, the lowest upper-lid vertex (the highest
lower-lid vertex) among the skin vertices within 0.9 cm (along the mesh) of the border's upper
(lower) chain and nearer to it than to the other chain: seen from the front, the edge of the lid
(along the mesh the lid's inner side is about 0.7 cm wide at the pupil); a pick more than 0.1 cm
off the envelope of its two neighbours (a bin the margin row skips) is dropped.

Feature points:
  2.1  lm 8 (menton)                    2.10 the most forward midline vertex between 8.2 and 2.1
  2.2 / 2.3  lm 62 / lm 66: the inner lip contour, where the lips touch (0.08 cm apart), in
        front of the slit (the slit runs 0.5 cm deeper, inside the mouth)
  2.4 / 2.5  lm 64 / lm 60 (inner lip corners); 2.6 / 2.7 lm 63 / lm 61; 2.8 / 2.9 lm 65 / lm 67
  2.11 / 2.12  lm 9 / lm 7 (chin corners)
  2.13 / 2.14  nearest(mean of lm 12, 13) / of lm 4, 3 (the jaw's angle, gonion)
  3.1 / 3.3  visible upper / lower margin vertex nearest the pupil's x (3.2 / 3.4 right)
  3.5 / 3.6  the pupil vertex nearest the eye's axis (part l_pupil / r_pupil; ICT's pupil is
        recessed, so its most forward vertices are on its rim)
  3.7 / 3.11  lm 45 / lm 42 (left eye's outer / inner corner); 3.8 / 3.12  lm 39 / lm 36
  3.9   front(x(3.3), y(3.3) - 0.5 IRISD0): lower lid's outer edge, where it meets the cheek
  3.13  front(x(3.1), y(3.1) + 0.35 (y(4.3) - y(3.1))): the upper lid's crease
  4.1 / 4.3 / 4.5  lm 22 / the highest of lm 22-26 / lm 26 (inner end, top, outer end of the brow)
  5.1   front(0.8 x(3.7), (y(9.15) + y(8.3)) / 2): centre of the cheek
  5.3   front(0.95 x(3.7), y(3.3) - 0.45 (y(3.3) - y(9.15))): the cheekbone under the outer eye
  6.1   the tongue's most forward vertex; 6.2 the tongue's highest midline vertex in the middle
        third of its length; 6.3 / 6.4 its leftmost / rightmost vertex within 0.3 cm of z(6.2)
  7.1   (0, y(10.7), z(10.7) - 1.0): top of the spine, level with the lobes' lower contact and
        1 cm behind it (a free point)
  8.1 / 8.2  lm 51 / lm 57; 8.3 / 8.4  lm 54 / lm 48
  8.5 / 8.7  nearest(the upper / lower outer-lip landmark polyline at x = x(8.3) / 2)
  8.9 / 8.10  lm 50 / lm 52 (Cupid's bow peaks, right / left)
  9.1   front(1.15 x(lm 35), y(lm 35) + 0.35 (y(lm 30) - y(lm 35))): the nostril wing
  9.3   lm 30; 9.15 lm 33; 9.5 / 9.4  lm 35 / lm 31; 9.12 lm 29
  9.7   front(0.35 x(3.11), y(lm 28)); 9.13  front(0.5 x(lm 35), y(lm 29))
  9.8 / 9.10  of the upper teeth's vertices within 0.3 cm of the midline and in front (within
        0.4 cm of their most forward z), those within 0.05 cm of the highest / lowest: the one
        nearest the midline (where the central incisors meet); 9.11 / 9.9 the lower teeth's, likewise
  10.x  the ear: skin vertices farther out than 1.08 |x(lm 16)| (the skull's side there is
        narrower) within 7 cm below and 4 cm above lm 16 and 6 cm behind it; 10.1 the highest,
        10.5 the lowest, 10.3 the rearmost; 10.9 / 10.7 nearest(x(lm 16), y(10.1) - 0.25 h,
        z_front) / nearest(x(lm 16), y(10.5) + 0.15 h, z_front), h the ear's height, z_front
        its most forward z: where the ear's front root meets the head
  11.1  the midline vertex at y(lm 21) + 0.85 (y(9.15) - y(2.1)) on the forehead (the upper
        third of the face a little shorter than the lower one); 11.3 / 11.2 front(x(4.5), y(11.1) - 0.3 (y(11.1) -
        y(4.3))): the hairline's temple corners; 11.4 the highest skin vertex; 11.5 11.4 + 0.3 cm
        up (painted hair, a free point); 11.6 the rearmost midline vertex above y(10.1)

Regions (FacePart.regions of the skin, the mouth socket and the eye sockets):
  upper_lip / lower_lip  lip-zone vertices nearer (along the mesh) to the slit's upper / lower
        chain; the zone: |x| <= x(8.3) + 0.1 - 0.25 |y - y(8.3)|, from 0.15 of the way down
        from 9.15 to 8.1 to a quarter of the way from 8.2 to 2.1, in front of the corners' z -
        1.5 cm; in the mouth socket, the vertices within 1.2 cm of their chain (the lower half
        beyond that: jaw)
  jaw    skin below the mouth corners' level less 0.3 cm (not lower lip) down to 0.6 cm under
         2.1, within 1.3 (x(2.13) - x(2.14)) / 2, in front of the jaw's angles
  l_upper_eyelid / l_lower_eyelid (r_*)  skin within 1.2 cm / 1.0 cm (along the mesh) of the
         socket border's upper / lower chain and nearer to it than to the other; the eye
         socket's vertices, split the same way
  l_upper_lid_margin, l_lower_lid_margin (r_*)  the visible margins (lid controls sit there)
  mouth_slit_upper, mouth_slit_lower  the slit's chains (skin vertices)
  skull  ICT's `idx_to_rigid_verts` (skin and sockets): what moves with the skull, not the skin
Followers: 10 well-spread vertices of the socket's floor beyond 1.2 cm follow 2.1 (the jaw),
10 of its roof and cheeks follow 9.12 (the skull).
"""
from __future__ import annotations

import numpy as np

from ...face.model import FaceModel, FeaturePoint, resolve_fapu
from ...mpeg4 import FEATURE_POINTS
from ...meshgraph import edge_graph, geodesic
from .mesh import ICT_PIECES, eye_axis

FRONT_RADIUS = 0.2
MARGIN_REACH = 0.9
MARGIN_STEP = 0.1
HAIR_THICKNESS = 0.3
TEETH_EDGE_BAND = 0.05  # cm: the incisors' edge, as a height band (see 9.8-9.11)
HAIRLINE_HEIGHT = 0.85  # brows to hairline, as a share of the lower face's height (nose to chin)
SOCKET_LIP_DEPTH = 1.2  # cm along the socket from the slit that still moves with its lip
SOCKET_FOLLOWERS = 10  # socket vertices carried by the jaw, and by the skull


def split_loop(loop: np.ndarray, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(upper, lower) chains of a closed loop of vertices, cut at its extreme-x vertices (both
    chains include the ends), each ordered by x."""
    ordered = order_loop(loop, vertices)
    x = vertices[ordered, 0]
    a, b = int(np.argmin(x)), int(np.argmax(x))
    if a > b:
        a, b = b, a
    one = ordered[a:b + 1]
    two = np.concatenate([ordered[b:], ordered[:a + 1]])
    if vertices[one, 1].mean() < vertices[two, 1].mean():
        one, two = two, one
    return one[np.argsort(vertices[one, 0])], two[np.argsort(vertices[two, 0])]


def order_loop(loop: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """The loop's vertices in order around it (by angle about its centroid in the picture plane)."""
    p = vertices[loop]
    c = p.mean(axis=0)
    return np.asarray(loop)[np.argsort(np.arctan2(p[:, 1] - c[1], p[:, 0] - c[0]))]


def visible_margin(vertices: np.ndarray, graph, chain: np.ndarray, other: np.ndarray, upper: bool,
                   x_range) -> np.ndarray:
    """The visible lid margin next to one chain of a socket border (see the module docstring)."""
    d = geodesic(graph, chain, MARGIN_REACH)
    d_other = geodesic(graph, other, MARGIN_REACH)
    near = np.flatnonzero((d <= MARGIN_REACH) & (d < d_other))
    lo, hi = x_range
    near = near[(vertices[near, 0] >= lo) & (vertices[near, 0] <= hi)]
    bins = np.floor((vertices[near, 0] - lo) / MARGIN_STEP).astype(int)
    out = []
    for b in np.unique(bins):
        members = near[bins == b]
        y = vertices[members, 1]
        out.append(int(members[np.argmin(y) if upper else np.argmax(y)]))
    out = np.unique(out)
    out = out[np.argsort(vertices[out, 0])]
    # A bin the margin's row skips holds only a vertex behind it: drop picks that stand out of
    # the envelope of their neighbours (higher on an upper margin, lower on a lower one).
    sign = 1.0 if upper else -1.0
    keep = np.ones(len(out), bool)
    y = vertices[out, 1]
    for i in range(1, len(out) - 1):
        if sign * (y[i] - 0.5 * (y[i - 1] + y[i + 1])) > MARGIN_STEP:
            keep[i] = False
    return out[keep]


class _Skin:
    """Point pickers on the skin part."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.v = vertices
        self.faces = faces
        self.graph = edge_graph(vertices, faces)
        tri = vertices[faces]
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n = np.zeros_like(vertices)
        for k in range(3):
            np.add.at(n, faces[:, k], fn)
        self.normals = n / (np.linalg.norm(n, axis=1, keepdims=True) + 1e-30)

    def front(self, x: float, y: float) -> int:
        d = np.hypot(self.v[:, 0] - x, self.v[:, 1] - y)
        near = np.flatnonzero((d < FRONT_RADIUS) & (self.normals[:, 2] > 0.0))
        if not len(near):
            return int(np.argmin(d + 1e3 * (self.normals[:, 2] <= 0.0)))
        return int(near[np.argmax(self.v[near, 2])])

    def nearest(self, p, among: np.ndarray | None = None) -> int:
        among = np.arange(len(self.v)) if among is None else np.asarray(among)
        return int(among[np.argmin(np.linalg.norm(self.v[among] - np.asarray(p, float), axis=1))])


def _mirror(p) -> np.ndarray:
    return np.asarray(p, float) * np.array([-1.0, 1.0, 1.0])


class _Picks:
    """The feature points picked so far (id -> (part, vertex)), with the skin's pickers and ICT's landmarks."""

    def __init__(self, face: FaceModel, mesh, numbers: dict[str, np.ndarray]):
        self.parts = face.parts
        self.sk = _Skin(face.parts["skin"].vertices, face.parts["skin"].faces)
        self.v = self.sk.v
        self.local = {name: {int(n): i for i, n in enumerate(nums)} for name, nums in numbers.items()}
        self.lm = np.array([self.local["skin"][int(n)] for n in mesh.landmarks])
        self.numbers = numbers
        self.pts: dict[str, tuple[str, int]] = {}

    def L(self, k: int) -> np.ndarray:  # noqa: N802 - "lm k" in the module docstring
        """The position of iBUG landmark k on the skin."""
        return self.v[self.lm[k]]

    def at(self, fid: str) -> np.ndarray:
        """The position of a feature point picked on the skin."""
        return self.v[self.pts[fid][1]]

    def skin(self, fid: str, i: int) -> None:
        """Feature point `fid` is skin vertex i."""
        self.pts[fid] = ("skin", int(i))

    def pair(self, left: str, right: str, rule) -> None:
        """A left point by `rule(sign)` (sign +1 for the left side) and its mirror rule."""
        self.skin(left, rule(1.0))
        self.skin(right, rule(-1.0))

    def border(self, part: str) -> np.ndarray:
        """The skin vertices `part` (a socket stitched to the skin) shares with it."""
        return np.array([self.local["skin"][int(n)] for n in self.numbers[part] if int(n) in self.local["skin"]])


def _mouth_and_landmark_points(p: _Picks) -> None:
    """The inner lips, outer lips, nose, brows and chin: landmarks and points between them."""
    v, lm = p.v, p.lm
    # The inner lip contour is where the lips touch (ICT's landmarks 60-67), in front of the
    # slit, which runs deeper inside the mouth.
    for fid, k in (("2.2", 62), ("2.3", 66), ("2.4", 64), ("2.5", 60), ("2.6", 63), ("2.7", 61), ("2.8", 65),
                   ("2.9", 67)):
        p.skin(fid, lm[k])
    for fid, k in (("8.1", 51), ("8.2", 57), ("8.3", 54), ("8.4", 48), ("8.9", 50), ("8.10", 52), ("2.1", 8),
                   ("2.11", 9), ("2.12", 7), ("9.3", 30), ("9.15", 33), ("9.5", 35), ("9.4", 31), ("9.12", 29),
                   ("4.1", 22), ("4.2", 21), ("4.5", 26), ("4.6", 17), ("3.7", 45), ("3.11", 42), ("3.8", 39),
                   ("3.12", 36)):
        p.skin(fid, lm[k])
    p.skin("4.3", lm[22 + int(np.argmax(v[lm[22:27], 1]))])
    p.skin("4.4", lm[17 + int(np.argmax(v[lm[17:22], 1]))])
    upper_outer = v[lm[[48, 49, 50, 51, 52, 53, 54]]]
    lower_outer = v[lm[[54, 55, 56, 57, 58, 59, 48]]]

    def on_polyline(poly, x):
        o = np.argsort(poly[:, 0])
        q = poly[o]
        return np.array([x, np.interp(x, q[:, 0], q[:, 1]), np.interp(x, q[:, 0], q[:, 2])])

    x83 = p.at("8.3")[0]
    p.pair("8.5", "8.6", lambda s: p.sk.nearest(on_polyline(upper_outer, s * x83 / 2)))
    p.pair("8.7", "8.8", lambda s: p.sk.nearest(on_polyline(lower_outer, s * x83 / 2)))
    y21 = p.at("2.1")[1]
    mid = np.flatnonzero(np.abs(v[:, 0]) < 1e-3)
    chin = mid[(v[mid, 1] < p.at("8.2")[1]) & (v[mid, 1] > y21) & (v[mid, 2] > 0)]
    p.skin("2.10", chin[np.argmax(v[chin, 2])])
    gonion = 0.5 * (p.L(12) + p.L(13))
    p.pair("2.13", "2.14", lambda s: p.sk.nearest(_mirror(gonion) if s < 0 else gonion))


def _eye_points(p: _Picks, mesh) -> tuple[dict[str, np.ndarray], dict[str, dict[str, np.ndarray]]]:
    """The lid margins, pupils and lid points, with the eye regions of the skin and of each socket."""
    v, sk = p.v, p.sk
    at_x = lambda chain, x: int(chain[np.argmin(np.abs(v[chain, 0] - x))])  # noqa: E731
    eye_regions: dict[str, np.ndarray] = {}
    socket_regions: dict[str, dict[str, np.ndarray]] = {}
    for side, pupil_id, up_id, lo_id, outer, inner in (("l", "3.5", "3.1", "3.3", "3.7", "3.11"),
                                                       ("r", "3.6", "3.2", "3.4", "3.12", "3.8")):
        sock = f"{side}_eye_socket"
        b_up, b_lo = split_loop(p.border(sock), v)
        xs = sorted([p.at(outer)[0], p.at(inner)[0]])
        m_up = visible_margin(v, sk.graph, b_up, b_lo, True, xs)
        m_lo = visible_margin(v, sk.graph, b_lo, b_up, False, xs)
        eye_regions[f"{side}_upper_lid_margin"] = m_up
        eye_regions[f"{side}_lower_lid_margin"] = m_lo
        pupil = p.parts[f"{side}_pupil"]
        s0, s1 = ICT_PIECES[f"{side}_sclera"][:2]
        centre, _, axis = eye_axis(mesh.vertices[s0:s1])
        rel = pupil.vertices - centre
        k = int(np.argmin(np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)))
        p.pts[pupil_id] = (f"{side}_pupil", k)
        px = pupil.vertices[k, 0]
        p.skin(up_id, at_x(m_up, px))
        p.skin(lo_id, at_x(m_lo, px))
        # Lid regions by distance along the mesh from the border's chains.
        d_up, d_lo = geodesic(sk.graph, b_up, 2.0), geodesic(sk.graph, b_lo, 2.0)
        eye_regions[f"{side}_upper_eyelid"] = np.flatnonzero((d_up < 1.2) & (d_up <= d_lo))
        eye_regions[f"{side}_lower_eyelid"] = np.flatnonzero((d_lo < 1.0) & (d_lo < d_up))
        # The socket: split the same way from its shared border.
        sp = p.parts[sock]
        g = edge_graph(sp.vertices, sp.faces)
        sock_local = {int(n): i for i, n in enumerate(p.numbers[sock])}
        su = np.array([sock_local[int(p.numbers["skin"][i])] for i in b_up])
        sl = np.array([sock_local[int(p.numbers["skin"][i])] for i in b_lo])
        du, dl = geodesic(g, su), geodesic(g, sl)
        socket_regions[sock] = {f"{side}_upper_eyelid": np.flatnonzero(du <= dl),
                                f"{side}_lower_eyelid": np.flatnonzero(dl < du)}
    for side, up_id, lo_id, brow_id in (("l", "3.1", "3.3", "4.3"), ("r", "3.2", "3.4", "4.4")):
        p_up, p_lo = p.at(up_id), p.at(lo_id)
        iris0 = p_up[1] - p_lo[1]
        brow = p.at(brow_id)
        p.skin({"l": "3.13", "r": "3.14"}[side], sk.front(p_up[0], p_up[1] + 0.35 * (brow[1] - p_up[1])))
        p.skin({"l": "3.9", "r": "3.10"}[side], sk.front(p_lo[0], p_lo[1] - 0.5 * iris0))
    return eye_regions, socket_regions


def _cheek_and_nose_points(p: _Picks) -> None:
    """Cheeks and the nose's sides, picked on the skin seen from the front."""
    sk = p.sk
    x37, y33, y915 = p.at("3.7")[0], p.at("3.3")[1], p.at("9.15")[1]
    y83 = p.at("8.3")[1]
    p.pair("5.1", "5.2", lambda s: sk.front(s * 0.8 * x37, 0.5 * (y915 + y83)))
    p.pair("5.3", "5.4", lambda s: sk.front(s * 0.95 * x37, y33 - 0.45 * (y33 - y915)))
    n35, n30 = p.L(35), p.L(30)
    p.pair("9.1", "9.2", lambda s: sk.front(s * 1.15 * n35[0], n35[1] + 0.35 * (n30[1] - n35[1])))
    x311 = p.at("3.11")[0]
    p.pair("9.7", "9.6", lambda s: sk.front(s * 0.35 * x311, p.L(28)[1]))
    p.pair("9.13", "9.14", lambda s: sk.front(s * 0.5 * n35[0], p.L(29)[1]))


def _ear_and_skull_points(p: _Picks) -> None:
    """The ears, the hairline and the skull's outline."""
    v, sk = p.v, p.sk
    x16 = abs(p.L(16)[0])
    for sign, ids in ((1.0, ("10.1", "10.5", "10.3", "10.9", "10.7")), (-1.0, ("10.2", "10.6", "10.4", "10.10", "10.8"))):
        lm16 = p.L(16) if sign > 0 else p.L(0)
        ear = np.flatnonzero((sign * v[:, 0] > 1.08 * x16) & (v[:, 1] > lm16[1] - 7.0) & (v[:, 1] < lm16[1] + 4.0)
                             & (v[:, 2] > lm16[2] - 6.0) & (v[:, 2] < lm16[2] + 1.0))
        top, bottom, back = (int(ear[np.argmax(v[ear, 1])]), int(ear[np.argmin(v[ear, 1])]),
                             int(ear[np.argmin(v[ear, 2])]))
        h = v[top, 1] - v[bottom, 1]
        z_front = v[ear, 2].max()
        p.skin(ids[0], top)
        p.skin(ids[1], bottom)
        p.skin(ids[2], back)
        p.skin(ids[3], sk.nearest((sign * x16, v[top, 1] - 0.25 * h, z_front)))
        p.skin(ids[4], sk.nearest((sign * x16, v[bottom, 1] + 0.15 * h, z_front)))
    mid = np.flatnonzero(np.abs(v[:, 0]) < 1e-3)
    y_glabella = p.L(21)[1]
    y111 = y_glabella + HAIRLINE_HEIGHT * (p.at("9.15")[1] - p.at("2.1")[1])
    forehead = mid[(v[mid, 2] > 0) & (v[mid, 1] > y_glabella)]
    p.skin("11.1", forehead[np.argmin(np.abs(v[forehead, 1] - y111))])
    y111 = p.at("11.1")[1]
    x45, y43 = p.at("4.5")[0], p.at("4.3")[1]
    p.pair("11.3", "11.2", lambda s: sk.front(s * x45, y111 - 0.3 * (y111 - y43)))
    p.skin("11.4", int(np.argmax(v[:, 1])))
    back = mid[v[mid, 1] > p.at("10.1")[1]]
    p.skin("11.6", back[np.argmin(v[back, 2])])


def _teeth_and_tongue_points(p: _Picks) -> None:
    """The incisors' edges and roots (9.8-9.11) and the tongue's points (6.1-6.4)."""
    for part, top_id, bottom_id in (("upper_teeth", "9.8", "9.10"), ("lower_teeth", "9.11", "9.9")):
        t = p.parts[part].vertices
        front = np.flatnonzero((np.abs(t[:, 0]) < 0.3) & (t[:, 2] > t[:, 2].max() - 0.4))
        # The central incisors' edge (or root line) is a band: of its vertices, the one nearest
        # the midline, where the two incisors meet and the lip touches (not an incisor's corner).
        for fid, extreme in ((top_id, t[front, 1].max()), (bottom_id, t[front, 1].min())):
            band = front[np.abs(t[front, 1] - extreme) < TEETH_EDGE_BAND]
            p.pts[fid] = (part, int(band[np.argmin(np.abs(t[band, 0]))]))
    tv = p.parts["tongue"].vertices
    p.pts["6.1"] = ("tongue", int(np.argmax(tv[:, 2])))
    z0, z1 = tv[:, 2].min(), tv[:, 2].max()
    middle = np.flatnonzero((tv[:, 2] > z0 + (z1 - z0) / 3) & (tv[:, 2] < z1 - (z1 - z0) / 3)
                            & (np.abs(tv[:, 0]) < 0.15))
    p.pts["6.2"] = ("tongue", int(middle[np.argmax(tv[middle, 1])]))
    band = np.flatnonzero(np.abs(tv[:, 2] - tv[p.pts["6.2"][1], 2]) < 0.3)
    p.pts["6.3"] = ("tongue", int(band[np.argmax(tv[band, 0])]))
    p.pts["6.4"] = ("tongue", int(band[np.argmin(tv[band, 0])]))


def attach_rig(face: FaceModel, mesh, numbers: dict[str, np.ndarray]) -> None:
    """Set `face`'s feature points, regions and FAPU (the parts are made by build.py)."""
    p = _Picks(face, mesh, numbers)
    # The mouth slit: skin vertices the mouth socket borrows.
    up_chain, lo_chain = split_loop(p.border("mouth_socket"), p.v)
    _mouth_and_landmark_points(p)
    eye_regions, socket_regions = _eye_points(p, mesh)
    _cheek_and_nose_points(p)
    _ear_and_skull_points(p)
    _teeth_and_tongue_points(p)
    # Free points.
    p107 = p.at("10.7")
    free = {"7.1": np.array([0.0, p107[1], p107[2] - 1.0]),
            "11.5": p.at("11.4") + np.array([0.0, HAIR_THICKNESS, 0.0])}
    fps = {}
    for fid in FEATURE_POINTS:
        if fid in free:
            fps[fid] = FeaturePoint(fid, free[fid].copy())
        else:
            part, i = p.pts[fid]
            fps[fid] = FeaturePoint(fid, face.parts[part].vertices[i].copy(), part, i)
    face.feature_points = fps

    # Regions.
    skin_part = face.parts["skin"]
    regions = lip_regions(face, p.sk, up_chain, lo_chain, numbers, p.local)
    regions.update(eye_regions)
    regions["mouth_slit_upper"], regions["mouth_slit_lower"] = up_chain, lo_chain
    skin_part.regions = regions
    for sock, named in socket_regions.items():
        face.parts[sock].regions = named
    # ICT's skull-rigid vertices, wherever they lie (skin, mouth and eye sockets).
    for name in ("skin", "mouth_socket", "l_eye_socket", "r_eye_socket"):
        own = p.local[name]
        face.parts[name].regions["skull"] = np.array(sorted(own[int(n)] for n in mesh.rigid if int(n) in own), np.int64)
    face.fapu, face.fapu_source, face.warnings = resolve_fapu(face, None)


def lip_regions(face: FaceModel, sk: _Skin, up_chain, lo_chain, numbers, local) -> dict[str, np.ndarray]:
    """upper_lip, lower_lip and jaw of the skin, and the mouth socket's (module docstring)."""
    v = sk.v
    fp = face.positions()
    x83, y83 = fp["8.3"][0], fp["8.3"][1]
    top = fp["9.15"][1] - 0.15 * (fp["9.15"][1] - fp["8.1"][1])
    bottom = fp["8.2"][1] - 0.25 * (fp["8.2"][1] - fp["2.1"][1])
    z_front = 0.5 * (fp["8.3"][2] + fp["8.4"][2]) - 1.5
    # The lips narrow away from the corners' level: the upper lip towards the nose, the lower
    # one (faster) towards the chin.
    width = x83 + 0.1 - 0.25 * np.abs(v[:, 1] - y83)
    zone = (np.abs(v[:, 0]) <= width) & (v[:, 1] < top) & (v[:, 1] >= bottom) & (v[:, 2] > z_front)
    d_up, d_lo = geodesic(sk.graph, up_chain, 10.0), geodesic(sk.graph, lo_chain, 10.0)
    # Below a corner the skin is as near (along the mesh) to the upper chain's end as to the
    # lower's: there, under the corners' level, it is lower lip (else 22 vertices under the
    # corners took the upper lip's place and stayed when the jaw opened, folding the cheek).
    upper = (d_up <= d_lo) & np.isfinite(d_up) & (v[:, 1] >= y83 - 0.3)
    out = {"upper_lip": np.flatnonzero(zone & upper),
           "lower_lip": np.flatnonzero(zone & ~upper & np.isfinite(d_lo))}
    half = 0.65 * (fp["2.13"][0] - fp["2.14"][0])
    gonion_z = min(fp["2.13"][2], fp["2.14"][2])
    # Below the mouth corners' level everything in front of the jaw's angles rides on the jaw
    # (what is not lower lip), so that the lower lip meets jaw skin on all sides but the top.
    jaw = (v[:, 1] < y83 - 0.3) & (v[:, 1] > fp["2.1"][1] - 0.6) & (np.abs(v[:, 0]) <= half) & (v[:, 2] > gonion_z)
    out["jaw"] = np.flatnonzero(jaw & ~np.isin(np.arange(len(v)), out["lower_lip"]))
    sock = face.parts["mouth_socket"]
    g = edge_graph(sock.vertices, sock.faces)
    sock_local = {int(n): i for i, n in enumerate(numbers["mouth_socket"])}
    su = np.array([sock_local[int(numbers["skin"][i])] for i in up_chain])
    sl = np.array([sock_local[int(numbers["skin"][i])] for i in lo_chain])
    du, dl = geodesic(g, su), geodesic(g, sl)
    sock.regions = {"upper_lip": np.flatnonzero((du <= dl) & (du < SOCKET_LIP_DEPTH)),
                    "lower_lip": np.flatnonzero((dl < du) & (dl < SOCKET_LIP_DEPTH)),
                    "jaw": np.flatnonzero((dl < du) & (dl >= SOCKET_LIP_DEPTH)),
                    "mouth_cavity": np.arange(len(sock.vertices))}
    # Deep in the mouth the socket is far from every feature point: its floor rides with the
    # jaw (followers of 2.1, which only the jaw moves), its roof and cheeks with the skull
    # (followers of 9.12, which no FAP moves and no lower-lip or jaw vertex may follow).
    from ...geometry import farthest_points
    for fid, deep in (("2.1", (dl < du) & (dl >= SOCKET_LIP_DEPTH)), ("9.12", (du <= dl) & (du >= SOCKET_LIP_DEPTH))):
        idx = np.flatnonzero(deep)
        pick = idx[farthest_points(sock.vertices[idx], SOCKET_FOLLOWERS, np.zeros((0, 3)), 0.3)]
        face.feature_points[fid].followers = [("mouth_socket", int(i)) for i in pick]
    return out
