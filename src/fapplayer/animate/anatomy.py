"""What anatomy adds to the FAPs: the jaw's hinge, the skull that does not stretch, the neck's
twist, lids that slide over the eyeball. All per-vertex work is done here, once per face, into
arrays that a frame only multiplies (see Animator).

Rules (each falls back to the plain DFFD with one warning where a face lacks what it needs):

- **Jaw hinge.** The condyles sit just in front of the ear: per side, 55 % of the way up the
  ear's front root (10.7 -> 10.9; 10.8 -> 10.10 on the right) and 0.15 ES0 in front of it. A face
  with only the ear's top (10.1, 10.2) takes 37 % of the way down from it to the mouth corners'
  height and 0.37 ES0 in front of it (the same point on the ICT head); one without ear points
  takes them from the jaw's angles: gonion (2.13 / 2.14) + ENS0 x (0, 0.94,
  -0.74), the ramus's rise and lean on the ICT head. The axis runs through the condyles' middle
  along the face's x (to its left); open_jaw turns the mandible about it by the angle that lowers 2.1 by
  value x MNS (closed form, `JawHinge.opening_angle`); thrust and shift (14, 15) translate it.
- **Skin on the mandible** takes a share w of the jaw's motion (a *rotational* blend: a vertex
  turns by w x the angle, so the chin does not shear). w is harmonic along the mesh (edge
  weights 1 / length) between w = 1 on the lower lip's middle (within 0.4 of the half mouth
  width, so the opening tapers to the corners), the jaw region within 0.6 of it (the chin: the
  skin under the corners is left to the fade, or the corners would crease), the skin
  along the mandible's lower border (0.1 MW0 below the jaw line, the plane through 2.1, 2.13,
  2.14, to 0.25 MW0 above it, in front of 0.7 of the way from the jaw's angles to the chin:
  over the angles the skin lies on the masseter) and the mouth's floor behind the
  lower teeth (cavity vertices below the bite, between the corners); and w = 0 on the upper
  lip, above the plane through the hinge axis and the mouth corners by more than 1 MNS0 (the
  cheeks), deeper than 0.6 MW0 below the jaw line (the neck), behind the condyles by more than
  0.1 MW0 (ears, nape) and on the palate (cavity vertices above the bite). So the lips part
  along the mesh's own slit and the fade follows the surface, not straight-line distance.
  Vertices whose mirror image is a vertex take the mean of both (a mesh's diagonals need not
  be mirror-symmetric). The jaw is a pure hinge (no forward glide of the condyles, which real
  jaws add only beyond about 2 cm of opening) unless a stream sends thrust_jaw: then the
  condyles glide so that 2.1 lands exactly where the FAPs put it (jaw.Jaw.motion).
- **Skull.** Vertices that move with the skull (the face's "skull" region: the ICT head's
  `idx_to_rigid_verts`; else temples, beside the eyes beyond their outer corners by 0.1 ES0,
  above the corners and in front of the ears, and the nose bridge between the inner corners,
  above them) take no DFFD motion, except near an ear point, which ear FAPs move. Above the
  brows the DFFD motion fades out (smoothstep) from the top of the brows to the hairline
  (11.1, else the top of the skin): the frontalis lifts the forehead's skin less and less
  towards its insertion in the scalp, and the scalp does not follow a brow. (ICT's sculpted
  browOuterUp moves the forehead 0.62, 0.38, 0.12 and 0.07 cm at 0.25, 1.25, 2.5 and 3.5 cm
  above the brows, 5 cm below the hairline; this fade gives 0.55, 0.35, 0.13 and 0.03.)
- **Neck.** A head turn (48-50) turns each skin vertex about 7.1 by a share of the angle: 1
  above the neck's top (the jaw line, and at the back 7.1's height, whichever is lower), 0 at
  the neck's base (the lowest skin) and its lowest 10 %, smoothstep in between: the neck
  twists, its base stays.
- **Lids.** A lid vertex in front of its eyeball keeps its distance from the eyeball's
  horizontal axis (through the centre, along x) as it moves up or down: it slides round the
  ball. Full over the ball (distance up to 1.2 radii), fading out by 1.7 radii and beyond
  0.7 radii sideways from the centre.
- **Lashes** ride their lid: each lash vertex keeps its offset from the lid vertex it grows
  from (the nearest margin vertex), and that offset turns about the eyeball's horizontal axis
  by the angle through which the lid vertex went round it. A closing upper lid so tips its
  lashes down with it, as the lid's plate does, instead of carrying them down still pointing up.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..face import FaceModel
from ..geometry import smoothstep
from ..meshgraph import graph_components, triangle_edges, welded_graph

HINGE_UP = 0.55  # share of the ear's front root (10.7 -> 10.9) at which the condyle sits
HINGE_FORWARD = 0.15  # ES0 in front of the ear's root
EAR_TOP_TO_CONDYLE = (0.37, 0.37)  # down towards the mouth corners' height, ES0 forward, from 10.1
GONION_TO_CONDYLE = (0.94, -0.74)  # ENS0 up and forward from the jaw's angle to its condyle
LIP_CORE = 0.4  # share of the half mouth width in which the lower lip rides fully
CHEEK_BAND = 1.0  # MNS0 above the hinge-corner plane where the jaw's pull has ended
CHIN_CORE = 0.6  # share of the half mouth width in which the jaw region (the chin) rides fully
JAW_LINE_BAND = (0.1, 0.25)  # MW0 below and above the jaw line that ride fully
JAW_LINE_REACH = 0.7  # share of the way from the jaw's angles to the chin (in depth) behind which it no longer does
NECK_DEPTH = 0.6  # MW0 below the jaw line where the jaw's pull has ended
BEHIND = 0.1  # MW0 behind the condyles where the jaw's pull has ended
NECK_BASE = 0.1  # share of the neck's height, from its base, that a head turn leaves in place
TEMPLE_OUT = 0.1  # ES0 beyond the outer eye corners where the temples begin
EAR_REACH = 0.35  # ES0 around an ear point that ear FAPs may move
FOREHEAD_FADE = 1.0  # share of the way from the brows' top to the hairline where the fade ends
LID_FULL, LID_END, LID_SIDE = 1.2, 1.7, 0.7  # eyeball radii: the lid slide's reach


@dataclass
class JawHinge:
    """The mandible's hinge: a point on the axis through both condyles and the axis (unit, to
    the face's left, so that a positive angle opens the mouth)."""

    pivot: np.ndarray
    axis: np.ndarray
    chin: np.ndarray  # 2.1, whose drop fixes the angle

    @cached_property
    def _chin_circle(self) -> tuple[float, float, float]:
        # The chin's height as the jaw turns: y(theta) - r_y = a (cos - 1) + b sin; once per hinge.
        r = self.chin - self.pivot
        along = (r @ self.axis) * self.axis
        a, b = float((r - along)[1]), float(np.cross(self.axis, r)[1])
        return a, float(np.hypot(a, b)), float(np.arctan2(b, a))

    def opening_angle(self, drop: float) -> float:
        """The angle that lowers the chin by `drop` (>= 0; the widest opening if beyond reach)."""
        # a cos + b sin = a - drop, with a cos + b sin = m cos(theta - phi).
        a, m, phi = self._chin_circle
        if m == 0.0:
            return 0.0
        c = float(np.clip((a - drop) / m, -1.0, 1.0))
        return phi - np.copysign(1.0, phi) * float(np.arccos(c)) if phi != 0.0 else float(np.arccos(c))


def jaw_hinge(face: FaceModel) -> tuple[JawHinge | None, str | None]:
    """The face's jaw hinge (module docstring), or None and the reason."""
    fp = face.positions()
    if "2.1" not in fp:
        return None, "no feature point 2.1 (the chin)"
    es0, ens0 = face.fapu.ES * 1024.0, face.fapu.ENS * 1024.0
    condyles = []
    corners = [fp[p] for p in ("8.3", "8.4", "2.4", "2.5") if p in fp]
    for low, high, top, gonion in (("10.7", "10.9", "10.1", "2.13"), ("10.8", "10.10", "10.2", "2.14")):
        if low in fp and high in fp:
            p = fp[low] + HINGE_UP * (fp[high] - fp[low])
            front = max(fp[low][2], fp[high][2])
            condyles.append(np.array([p[0], p[1], front + HINGE_FORWARD * es0]))
        elif top in fp and corners:
            down, fwd = EAR_TOP_TO_CONDYLE
            y = fp[top][1] - down * (fp[top][1] - float(np.mean([c[1] for c in corners])))
            condyles.append(np.array([fp[top][0], y, fp[top][2] + fwd * es0]))
        elif gonion in fp:
            up, fwd = GONION_TO_CONDYLE
            condyles.append(fp[gonion] + ens0 * np.array([0.0, up, fwd]))
    if len(condyles) != 2:
        return None, "no ear points (10.7/10.9, 10.8/10.10, 10.1/10.2) or jaw angles (2.13, 2.14) to place its hinge"
    left, right = condyles
    if left[0] <= right[0]:
        return None, "its condyles (from the ear points or the jaw angles) are not left and right of each other"
    # The axis is the face's own left-right (x): the neutral face is symmetric in the standard's
    # frame, and an axis tilted by an ear placed a little higher would swing the chin sideways.
    return JawHinge(0.5 * (left + right), np.array([1.0, 0.0, 0.0]), np.asarray(fp["2.1"], float)), None


def skin_graph(face: FaceModel, parts: list[str], slices: dict[str, slice], rest: np.ndarray, *,
               lengths: bool = False):
    """(graph, weld): meshgraph.welded_graph of the deformed parts, concatenated in `rest`'s order
    (sockets stitched to the skin are one surface); `lengths`: weighted by length, for distances."""
    edges = [triangle_edges(face.parts[n].faces + slices[n].start) for n in parts]
    return welded_graph(rest, np.concatenate(edges) if edges else np.zeros((0, 2), int), lengths=lengths)


def harmonic(graph, fixed: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The harmonic function on the graph taking `values` at the `fixed` nodes (bool mask);
    0 on pieces of the graph that hold no fixed node."""
    from scipy.sparse import diags
    from scipy.sparse.linalg import spsolve

    n = graph.shape[0]
    out = np.zeros(n)
    label = graph_components(graph)
    anchored = np.zeros(label.max() + 1 if n else 0, bool)
    anchored[label[fixed]] = True
    free = np.flatnonzero(~fixed & anchored[label])
    out[fixed] = values[fixed]
    if not len(free):
        return out
    lap = (diags(np.asarray(graph.sum(axis=1)).ravel()) - graph).tocsr()
    known = np.flatnonzero(fixed)
    rhs = -(lap[free][:, known] @ out[known])
    out[free] = spsolve(lap[free][:, free].tocsc(), rhs)
    return np.clip(out, 0.0, 1.0)


def _mouth_frame(fp: dict[str, np.ndarray]) -> tuple[float, float] | None:
    corners = [fp[p] for p in ("8.3", "8.4", "2.4", "2.5") if p in fp]
    if len(corners) < 2:
        return None
    x = np.array([c[0] for c in corners])
    return 0.5 * (x.max() + x.min()), 0.5 * (x.max() - x.min())


def jaw_weights(face: FaceModel, rest: np.ndarray, graph, weld: np.ndarray, regions: dict[str, np.ndarray],
                hinge: JawHinge, cavity: np.ndarray) -> np.ndarray:
    """(n,) share of the jaw's motion each deformed vertex takes (module docstring); `cavity`
    (bool, n) marks the vertices lining the inside of the mouth."""
    fp = face.positions()
    mns0, mw0 = face.fapu.MNS * 1024.0, face.fapu.MW * 1024.0
    n = len(rest)
    one = np.zeros(n, bool)
    zero = np.zeros(n, bool)
    frame = _mouth_frame(fp)
    xm, hw = frame if frame is not None else (float(fp["2.1"][0]), 0.5 * mw0)
    dx = np.abs(rest[:, 0] - xm)
    if "lower_lip" in regions:
        lower = regions["lower_lip"]
        one[lower[dx[lower] <= LIP_CORE * hw]] = True
    if "jaw" in regions:
        jaw = regions["jaw"]
        one[jaw[(dx[jaw] <= CHIN_CORE * hw) & ~cavity[jaw]]] = True
    if "upper_lip" in regions:
        zero[regions["upper_lip"]] = True
    rel = rest - hinge.pivot
    corners = [fp[p] for p in ("8.3", "8.4") if p in fp] or [fp[p] for p in ("2.4", "2.5") if p in fp]
    if corners:
        to_corner = np.mean(corners, axis=0) - hinge.pivot
        normal = np.cross(hinge.axis, to_corner)
        normal /= np.linalg.norm(normal)
        if normal[1] < 0:
            normal = -normal
        zero |= rel @ normal > CHEEK_BAND * mns0
    jaw_line = [fp[p] for p in ("2.1", "2.13", "2.14") if p in fp]
    if len(jaw_line) == 3:
        normal = np.cross(jaw_line[1] - jaw_line[0], jaw_line[2] - jaw_line[0])
        normal /= np.linalg.norm(normal)
        if normal[1] < 0:
            normal = -normal
        height = (rest - jaw_line[0]) @ normal
        zero |= height < -NECK_DEPTH * mw0
        # The mandible's lower border: skin along it rides, back to the jaw's angles.
        # Only its front part, though: over the angles the skin lies on the masseter, not the
        # bone (the sculpted jawForward moves the angles' skin 0.29 cm with the chin's 1.09).
        angle_z = min(jaw_line[1][2], jaw_line[2][2])
        front = rest[:, 2] > angle_z + JAW_LINE_REACH * (jaw_line[0][2] - angle_z)
        one |= (height > -JAW_LINE_BAND[0] * mw0) & (height < JAW_LINE_BAND[1] * mw0) & front & ~cavity
    else:
        zero |= rest[:, 1] < fp["2.1"][1] - NECK_DEPTH * mw0
    zero |= rel[:, 2] < -BEHIND * mw0
    # Inside the mouth: the floor behind the lower incisors rides, the palate stays; the cheeks'
    # inner walls between take what the mesh passes on.
    if cavity.any() and any(face.parts_with_role(r) for r in ("upper_teeth", "lower_teeth", "teeth")):
        from .rigid import bite_height

        bite = bite_height(face)
        middle = cavity & (dx <= hw)
        one |= middle & (rest[:, 1] < bite)
        zero |= middle & (rest[:, 1] > bite)
    one &= ~zero
    # On weld ids: every copy of a stitched vertex gets one value.
    m = int(weld.max()) + 1 if n else 0
    fixed = np.zeros(m, bool)
    values = np.zeros(m)
    fixed[weld[zero]] = True
    fixed[weld[one]] = True
    values[weld[one]] = 1.0
    return mirror_mean(rest, harmonic(graph, fixed, values)[weld], xm)


def mirror_mean(rest: np.ndarray, field: np.ndarray, mid_x: float) -> np.ndarray:
    """The field averaged with its value at each vertex's mirror image (x -> 2 mid_x - x) where
    that image is a vertex (to 1e-9 of the face's size): a mesh triangulated without mirror
    symmetry (quads split one way) would otherwise give a symmetric face lopsided weights."""
    from scipy.spatial import cKDTree

    if not len(rest):
        return field
    image = rest * np.array([-1.0, 1.0, 1.0]) + np.array([2.0 * mid_x, 0.0, 0.0])
    d, k = cKDTree(rest).query(image)
    pair = d <= 1e-9 * float(np.ptp(rest, axis=0).max())
    out = field.copy()
    out[pair] = 0.5 * (field[pair] + field[k[pair]])
    return out


def skull_factors(face: FaceModel, rest: np.ndarray, parts: list[str], slices: dict[str, slice],
                  regions: dict[str, np.ndarray], keep: np.ndarray) -> tuple[np.ndarray, str | None]:
    """(n,) factor on each deformed vertex's DFFD motion (0 on the skull, fading above the
    brows) and the warning for a face whose rule is incomplete. `keep` (indices) stay at 1."""
    fp = face.positions()
    es0 = face.fapu.ES * 1024.0
    n = len(rest)
    factor = np.ones(n)
    warning = None
    skull = np.zeros(n, bool)
    given = [slices[p].start + np.asarray(face.parts[p].regions["skull"], int)
             for p in parts if "skull" in face.parts[p].regions]
    if given:
        skull[np.concatenate(given)] = True
    elif all(p in fp for p in ("3.7", "3.8", "3.11", "3.12")):
        x, y, z = rest[:, 0], rest[:, 1], rest[:, 2]
        xm = 0.25 * sum(fp[p][0] for p in ("3.7", "3.8", "3.11", "3.12"))
        outer = 0.5 * (abs(fp["3.7"][0] - xm) + abs(fp["3.8"][0] - xm))
        inner = 0.5 * (abs(fp["3.11"][0] - xm) + abs(fp["3.12"][0] - xm))
        corner_y = 0.5 * (fp["3.7"][1] + fp["3.8"][1])
        ears = [fp[p][2] for p in ("10.1", "10.2", "10.3", "10.4", "10.5", "10.6") if p in fp]
        ear_z = max(ears) if ears else float(np.mean([fp["3.7"][2], fp["3.8"][2]])) - 0.6 * es0
        skull |= (np.abs(x - xm) > outer + TEMPLE_OUT * es0) & (y > corner_y) & (z > ear_z)
        bridge_top = max(fp[p][1] for p in ("4.1", "4.2") if p in fp) if ("4.1" in fp or "4.2" in fp) else np.inf
        skull |= (np.abs(x - xm) < inner) & (y > 0.5 * (fp["3.11"][1] + fp["3.12"][1])) & (y < bridge_top) & (
            z > np.mean([fp["3.11"][2], fp["3.12"][2]]))
    else:
        warning = "no eye corners (3.7, 3.8, 3.11, 3.12) and no 'skull' region: temples and nose bridge follow the DFFD"
    for r in regions:
        if r.endswith("eyelid") or r.endswith("lip") or r == "jaw":
            skull[regions[r]] = False
    ears = [fp[p] for p in ("10.1", "10.2", "10.3", "10.4", "10.5", "10.6", "10.7", "10.8", "10.9", "10.10")
            if p in fp]
    if ears:
        from scipy.spatial import cKDTree

        d, _ = cKDTree(np.array(ears)).query(rest)
        skull &= d > EAR_REACH * es0
    factor[skull] = 0.0
    brows = [fp[p][1] for p in ("4.1", "4.2", "4.3", "4.4", "4.5", "4.6") if p in fp]
    if brows:
        top = max(brows)
        hair = fp["11.1"][1] if "11.1" in fp else float(rest[:, 1].max())
        mid = top + FOREHEAD_FADE * (hair - top)
        if mid > top:
            fade = 1.0 - smoothstep((rest[:, 1] - top) / (mid - top))
            lids = np.zeros(n, bool)
            for r in regions:
                if r.endswith("eyelid"):
                    lids[regions[r]] = True
            factor = np.where(lids, factor, np.minimum(factor, fade))
    factor[np.asarray(keep, int)] = 1.0
    return factor, warning


def neck_shares(face: FaceModel, rest: np.ndarray, pivot: np.ndarray) -> np.ndarray:
    """(n,) share of a head turn each deformed vertex takes (module docstring)."""
    if not len(rest):
        return np.ones(0)
    fp = face.positions()
    base = float(rest[:, 1].min())
    jaw_line = [fp[p] for p in ("2.1", "2.13", "2.14") if p in fp]
    if len(jaw_line) == 3:
        normal = np.cross(jaw_line[1] - jaw_line[0], jaw_line[2] - jaw_line[0])
        if abs(normal[1]) > 1e-12:
            p0 = jaw_line[0]
            top = p0[1] - (normal[0] * (rest[:, 0] - p0[0]) + normal[2] * (rest[:, 2] - p0[2])) / normal[1]
        else:
            top = np.full(len(rest), pivot[1])
        top = np.minimum(top, max(pivot[1], p0[1]))
    else:
        top = np.full(len(rest), pivot[1])
    span = top - base
    # The lowest NECK_BASE of the neck stays put: it is where the neck meets the shoulders.
    t = (rest[:, 1] - base - NECK_BASE * span) / np.maximum((1.0 - NECK_BASE) * span, 1e-9)
    share = np.where(span > 1e-9, smoothstep(t), 1.0)
    return np.where(rest[:, 1] >= top, 1.0, share)


def lid_slide(rest: np.ndarray, idx: np.ndarray, centre: np.ndarray, radius: float, min_depth: float):
    """(idx, share, distance from the eyeball's axis, depth on that circle) for a lid's vertices
    in front of its eyeball (module docstring). The height on the circle is clipped so that the
    depth stays at least min_depth x the distance (the same clip a frame applies)."""
    rel = rest[idx] - centre
    rho = np.hypot(rel[:, 1], rel[:, 2])
    share = (1.0 - smoothstep((rho / radius - LID_FULL) / (LID_END - LID_FULL))) * (
        1.0 - smoothstep((np.abs(rel[:, 0]) / radius - LID_SIDE) / (LID_END - LID_FULL)))
    use = (rel[:, 2] > 0) & (share > 0)
    idx, share, rel, rho = idx[use], share[use], rel[use], rho[use]
    height = np.clip(np.abs(rel[:, 1]), 0.0, rho * np.sqrt(1.0 - min_depth ** 2))
    depth = np.sqrt(rho * rho - height * height)
    return idx, share, rho, depth
