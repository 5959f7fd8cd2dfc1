"""Animator: one frame of FAP values -> the vertices of every part of a face."""
from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence

import numpy as np

from ..errors import MissingFeaturePointsError
from ..face import FaceModel
from ..mpeg4 import FAPS
from ..face.roles import is_mouth_cavity
from . import kernels
from .anatomy import jaw_hinge, jaw_weights, lid_slide, neck_shares, ride_lid, welded_graph
from .highlevel import highlevel_values
from .lowlevel import N_FAPS, PointMotion, describe_fill, fill_plan, unit_vectors
from .rig import build_rig
from ..geometry import axis_angle, fit_sphere, rotation
from .rigid import TongueBend, bite_height, lower_row

#: Lid vertices pushed out of the eyeball stay this fraction of its radius above its surface.
LID_GAP = 0.03
#: Share of lip protrusion (FAPs 16, 17) the lip's side points and its corners take.
LIP_PUSH_SIDE, LIP_PUSH_CORNER = 0.8, 0.3
#: A sliding lid vertex keeps at least this share of its distance from the eyeball's axis in depth.
LID_MIN_DEPTH = 0.3
#: How far apart (in MNS0, beyond their rest gap) two lips are no longer pressed together.
LIP_CONTACT = 0.1
#: How far (MNS0) below the upper incisors' edge a lip still meets the upper teeth.
TEETH_BAND = 0.1
EYE_ROLES = {"l": "left_eye", "r": "right_eye"}
# FAP numbers of each eye: yaw, pitch, thrust, dilation.
EYE_FAPS = {"l": (23, 25, 27, 29), "r": (24, 26, 28, 30)}


class Pose:
    """The face in one frame: `parts` maps every part name to its (n, 3) vertices.

    The arrays are views of buffers the Animator reuses for the next frame: copy to keep.
    """

    def __init__(self, animator: Animator, parts: dict[str, np.ndarray], head: tuple[np.ndarray, np.ndarray],
                 dq: np.ndarray, time: float | None = None, frame_number: int | None = None):
        self.parts = parts
        self.time = time
        self.frame_number = frame_number
        self._animator = animator
        self._head = head
        self._dq = dq  # this frame's control displacements, for feature points that are no vertex

    def feature_point(self, fp_id: str) -> np.ndarray:
        """(3,) position of feature point `fp_id` in this frame, read from the deformed mesh."""
        where = self._animator.point_vertices.get(fp_id)
        if where is not None:
            part, vertex = where
            return self.parts[part][vertex].copy()
        position = self._animator.free_point(fp_id, self._dq)
        if position is not None:
            r, t = self._head
            return r @ position + t
        raise MissingFeaturePointsError(f"the face has no feature point {fp_id}", self._animator.face.name)


class Animator:
    """Drives one face by FAP values: DFFD for the skin, rigid motion for eyes, teeth, tongue, head.

    Options (defaults on): `symmetric_fill`, a left/right FAP pair where a stream only ever sends
    one side drives both; `lip_coupling`, an inner-lip FAP whose outer counterpart is never sent
    drives both (and the other way round). Both act only where the stream tells what was sent
    (`frames`, or `pose(..., sent=mask)`), and each reports once in `warnings` when it acts.
    High- and low-level FAPs combine by addition: the profile values of FAP 1 and FAP 2 are
    summed, then the frame's low-level values are added.
    """

    def __init__(self, face: FaceModel, *, symmetric_fill: bool = True, lip_coupling: bool = True,
                 cache: bool = True):
        if not face.feature_points:
            raise MissingFeaturePointsError(
                "the face has no MPEG-4 feature points, so FAPs cannot move it: give its FDP file "
                "(--fdp FILE, Xface .fdp or JSON: docs/fdp-json.md)", face.name)
        self.face = face
        self.symmetric_fill = symmetric_fill
        self.lip_coupling = lip_coupling
        self.warnings: list[str] = []
        self._warned: set[str] = set()
        fapu = face.fapu
        self._units = unit_vectors(fapu)
        self._au = fapu.AU

        self.eyes = self._eyeballs()
        self.rig = build_rig(face, self.eyes, cache=cache)
        for message in self.rig.warnings or ():
            self._warn(message)
        if self.rig.derived_regions:
            self._warn(f"face {face.name!r} carries no {', '.join(self.rig.derived_regions)} region(s): "
                       "derived from its feature points")
        self.hinge, why = jaw_hinge(face)
        if self.hinge is None:
            self._warn(f"face {face.name!r} has {why}: the jaw translates instead of turning about its hinge")
        self.motion = PointMotion(self.rig.control_ids, fapu, self.rig.control_of, self.rig.gains,
                                  jaw_in_dffd=self.hinge is None, depth=self._lip_depth())

        # One buffer for all parts; the deformed ones first and contiguous, for Deformer.deform.
        order = self.rig.parts + [n for n in face.parts if n not in self.rig.slices]
        sizes = [len(face.parts[n].vertices) for n in order]
        self._buffer = np.zeros((sum(sizes), 3))
        self._n_deformed = sum(len(face.parts[n].vertices) for n in self.rig.parts)
        self._parts: dict[str, np.ndarray] = {}
        start = 0
        for n, size in zip(order, sizes):
            self._parts[n] = self._buffer[start:start + size]
            start += size
        self._parts = {n: self._parts[n] for n in face.parts}  # the face's own part order
        self._dq = np.zeros((len(self.rig.controls), 3))
        self._values = np.zeros(N_FAPS)

        self.point_vertices = {
            fid: (f.part, int(f.vertex)) for fid, f in face.feature_points.items()
            if f.part is not None and f.vertex is not None and f.part in face.parts
        }
        self._free_controls = {
            fid: int(self.rig.control_of[i]) for i, fid in enumerate(self.rig.control_ids)
            if fid not in self.point_vertices
        }
        self._thrust_units = {side: np.asarray(FAPS[t - 1].direction, float) * fapu.unit(FAPS[t - 1].fapu)
                              for side, (_, _, t, _) in EYE_FAPS.items()}
        self._setup_eyes()
        self._setup_lids()
        self._setup_tongue()
        self._setup_lashes()
        self._setup_jaw()
        self._setup_lip_stops()
        self._setup_lip_push()
        # Parts that move with the head only: reset to neutral each frame, then turned with it.
        self._rigid = [(self._parts[p.name], p.vertices) for p in face.parts.values()
                       if p.role in ("upper_teeth", "other", "hidden")]
        self.pivot = self._head_pivot()
        share = neck_shares(face, self.rig.rest, self.pivot)
        self.neck_share = share  # per deformed vertex: its share of a head turn
        neck = np.flatnonzero(share < 1.0)
        self._neck = (neck, share[neck] - 1.0)
        self._no_shift = np.zeros(3)
        self.animatable_faps = self._animatable()
        self._unsupported = np.ones(N_FAPS, bool)
        self._unsupported[[k - 1 for k in self.animatable_faps]] = False
        self._setup_warnings = list(self.warnings)

    def clear_warnings(self) -> None:
        """Forget the warnings of the streams played so far (the face's set-up warnings stay), to play another."""
        self.warnings = list(self._setup_warnings)
        self._warned = set(self.warnings)

    # ---------------------------------------------------------------- set-up
    def _warn(self, message: str) -> None:
        if message not in self._warned:
            self._warned.add(message)
            self.warnings.append(message)

    def _eyeballs(self) -> dict[str, tuple[np.ndarray, float]]:
        """Eyeball sphere per side: fitted to the largest part of that eye's role."""
        eyes = {}
        for side, role in EYE_ROLES.items():
            parts = self.face.parts_with_role(role)
            if parts:
                ball = max(parts, key=lambda p: len(p.vertices))
                eyes[side] = fit_sphere(ball.vertices)
        return eyes

    def _setup_eyes(self) -> None:
        """Eye parts, and for eyes with a part named "pupil" the radial field of its dilation.

        Dilation works across the eye's front about its axis (centre to the pupil's middle): at
        distance rho from the axis, the pupil (rho <= p, p its radius) scales to p' = p + value x
        IRISD / 2 and the iris between p and its outer radius R is squeezed linearly into p'..R,
        so the limbus and the sclera stay put and the iris never overlaps the pupil.
        """
        # (side, output view, neutral relative to the centre, (direction, rho, p, R) or None, neutral)
        self._eye_parts = []
        self._pupil_diameter = {}
        for side, (centre, _) in self.eyes.items():
            parts = self.face.parts_with_role(EYE_ROLES[side])
            pupils = [p for p in parts if "pupil" in p.name.lower()]
            field = None
            if pupils:
                axis = pupils[0].vertices.mean(axis=0) - centre
                axis /= np.linalg.norm(axis)
                def rho_of(v, centre=centre, axis=axis):
                    rel = v - centre
                    return np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
                p = float(rho_of(pupils[0].vertices).max())
                irises = [q for q in parts if "iris" in q.name.lower()]
                big = float(max(rho_of(q.vertices).max() for q in irises)) if irises else 2.0 * p
                self._pupil_diameter[side] = 2.0 * p
                field = (axis, rho_of, p, big)
            for part in parts:
                rel = part.vertices - centre
                radial = None
                if field is not None:
                    axis, rho_of, p, big = field
                    rho = rho_of(part.vertices)
                    front = (rel @ axis > 0) & (rho < big)
                    if front.any():
                        off = rel - np.outer(rel @ axis, axis)
                        unit = np.divide(off, rho[:, None], out=np.zeros_like(off), where=rho[:, None] > 1e-12)
                        radial = (np.flatnonzero(front), unit[front], rho[front], p, big)
                self._eye_parts.append((side, self._parts[part.name], rel, radial, part.vertices))

    def _setup_lids(self) -> None:
        """Lid vertices that must stay outside their eyeball, with the radius they keep."""
        rest = self.rig.rest
        self._lids = []
        self._lid_slides = []
        for side, (centre, radius) in self.eyes.items():
            idx = np.concatenate([self.rig.regions.get(f"{side}_{w}_eyelid", np.zeros(0, int)) for w in ("upper", "lower")])
            idx = np.unique(idx)
            if not len(idx):
                continue
            rel = rest[idx] - centre
            idx = idx[rel[:, 2] > 0.0]  # in front of the eyeball's centre only
            r0 = np.linalg.norm(rest[idx] - centre, axis=1)
            # Never deeper than at rest, never closer than LID_GAP above the eyeball.
            keep = np.minimum(r0, radius * (1.0 + LID_GAP))
            self._lids.append((side, idx, keep))
            slide, share, rho, depth = lid_slide(rest, idx, centre, radius, LID_MIN_DEPTH)
            self._lid_slides.append((side, slide, share, rho, depth))
        # A lid closes as far as the other lid's margin, not through it: FAP value per eye at
        # which the two margins meet (IRISD is measured on one eye; the other may differ).
        fp = self.face.positions()
        self._lid_limits = []
        for (up, lo), (f_up, f_lo) in ((("3.1", "3.3"), (19, 21)), (("3.2", "3.4"), (20, 22))):
            if up in fp and lo in fp and fp[up][1] > fp[lo][1]:
                self._lid_limits.append((f_up - 1, f_lo - 1, (fp[up][1] - fp[lo][1]) / self.face.fapu.IRISD))

    def _setup_lashes(self) -> None:
        """Each lash vertex rides the deformed skin vertex nearest it (where its strip grows): on
        a lid margin if the rig found them, else in a lid region; it turns with that vertex round
        its eyeball (anatomy.ride_lid), so that lashes tip with their lid."""
        from scipy.spatial import cKDTree

        self._jaw_parts = [(self._parts[p.name], p.vertices) for p in self.face.parts_with_role("lower_teeth")]
        both = self.face.parts_with_role("teeth")
        bite = bite_height(self.face) if both else 0.0
        self._teeth_rows = [(self._parts[p.name], p.vertices, lower_row(p, bite)) for p in both]
        self._lashes = []
        lashes = self.face.parts_with_role("lash")
        rest = self.rig.rest
        if not lashes or not len(rest):
            return
        lids = list((self.rig.margins or {}).values()) or [self.rig.regions[r] for r in self.rig.regions
                                                            if r.endswith("eyelid")]
        among = np.unique(np.concatenate(lids)) if lids else np.arange(len(rest))
        tree = cKDTree(rest[among])
        centres = {side: centre for side, (centre, _) in self.eyes.items()}
        for p in lashes:
            _, k = tree.query(p.vertices)
            anchor = among[k]
            # The eyeball whose lid the strip rides (None without eyeballs: the lashes only translate).
            side = min(centres, key=lambda s: np.linalg.norm(p.vertices.mean(axis=0) - centres[s]), default=None)
            centre = None if side is None else np.asarray(centres[side], float)
            self._lashes.append((self._parts[p.name], p.vertices, anchor, rest[anchor].copy(),
                                 p.vertices - rest[anchor], centre))

    def _lip_depth(self) -> dict[tuple[str, int], np.ndarray]:
        """Depth the standard's in-plane lip FAPs lack: {(point, FAP): displacement per unit value}.

        The corner FAPs (6, 7, 12, 13, 53, 54, 59, 60) slide their corner along the skin's tangent
        plane there (fitted to the deformed vertices within 0.2 MW0 in front of the corner), so a
        stretched corner goes back round the teeth and a raised one rides up the cheek.
        """
        fp = self.face.positions()
        rest = self.rig.rest
        out: dict[tuple[str, int], np.ndarray] = {}
        if not len(rest):
            return out
        reach = 0.2 * self.face.fapu.MW * 1024.0
        for k in (6, 7, 12, 13, 53, 54, 59, 60):
            point = FAPS[k - 1].feature_point
            if point not in fp:
                continue
            c = fp[point]
            near = rest[(np.linalg.norm(rest - c, axis=1) < reach) & (rest[:, 2] > c[2] - 0.3 * reach)]
            if len(near) < 6:
                continue
            a = np.column_stack([near[:, 0] - c[0], near[:, 1] - c[1], np.ones(len(near))])
            (gx, gy, _), *_ = np.linalg.lstsq(a, near[:, 2] - c[2], rcond=None)
            u = self._units[k - 1]
            out[(point, k)] = np.array([0.0, 0.0, gx * u[0] + gy * u[1]])
        return out

    def _setup_lip_push(self) -> None:
        """Lip protrusion (16, 17) pushes the whole lip forward, not its inner midpoint alone: the
        outer midpoint as much, the other lip points by LIP_PUSH_SIDE, the corners by
        LIP_PUSH_CORNER. Forward only: a lip drawn back (f, v) is its inner edge tucked under
        the teeth, the outer lip stays."""
        fp = self.face.positions()
        index = {fid: int(self.rig.control_of[i]) for i, fid in enumerate(self.rig.control_ids)}
        self._lip_push = []
        for k, mid, outer, sides in ((16, "2.3", "8.2", ("2.8", "2.9", "8.7", "8.8")),
                                     (17, "2.2", "8.1", ("2.6", "2.7", "8.5", "8.6", "8.9", "8.10"))):
            if mid not in fp:
                continue
            pairs = [(outer, 1.0)] + [(q, LIP_PUSH_SIDE) for q in sides] + [
                (q, LIP_PUSH_CORNER) for q in ("2.4", "2.5", "8.3", "8.4")]
            pairs = [(index[p], share) for p, share in pairs if p in index]
            if pairs:
                self._lip_push.append((k - 1, np.array([i for i, _ in pairs]),
                                       np.outer([w for _, w in pairs], self._units[k - 1])))

    def _setup_jaw(self) -> None:
        """The mandible's share of each deformed vertex (anatomy.jaw_weights) and its parts."""
        rig = self.rig
        self._jaw_skin = None
        if self.hinge is None or not len(rig.rest):
            return
        graph, weld = welded_graph(self.face, rig.parts, rig.slices, rig.rest)
        cavity = np.zeros(len(rig.rest), bool)
        for n in rig.parts:
            if "mouth_cavity" in self.face.parts[n].regions or is_mouth_cavity(n):
                cavity[rig.slices[n]] = True
        w = jaw_weights(self.face, rig.rest, graph, weld, rig.regions, self.hinge, cavity)
        idx = np.flatnonzero(w > 1e-4)
        self.jaw_share = w
        self._jaw_skin = (idx, w[idx])

    def _setup_lip_stops(self) -> None:
        """Pairs of inner-lip controls that may meet but not cross, and the teeth they stay in front of."""
        index = {fid: int(self.rig.control_of[i]) for i, fid in enumerate(self.rig.control_ids)}
        fp = self.face.positions()
        self._lip_contact = LIP_CONTACT * self.face.fapu.MNS * 1024.0
        self._lip_pairs = []
        for up, lo in (("2.2", "2.3"), ("2.7", "2.9"), ("2.6", "2.8")):
            if up in index and lo in index and index[up] != index[lo]:
                self._lip_pairs.append((index[up], index[lo], fp[up].copy(), fp[lo].copy(), self._share_of(lo)))
        # The inner midpoints stay in front of the teeth they face: the upper lip and a lower lip
        # raised to the upper incisors' edge (f, v) in front of the upper teeth (9.10), the lower
        # lip below the lower incisors' edge in front of the lower teeth (9.11, which ride with it).
        self._teeth_stops = None
        if all(p in index for p in ("2.2", "2.3")) and all(p in fp for p in ("9.10", "9.11")):
            self._teeth_stops = (index["2.2"], index["2.3"], fp["2.2"].copy(), fp["2.3"].copy(), fp["9.10"].copy(),
                                 fp["9.11"].copy(), self._share_of("2.3"), TEETH_BAND * self.face.fapu.MNS * 1024.0)

    def _setup_tongue(self) -> None:
        self._tongue = []
        parts = self.face.parts_with_role("tongue")
        if not parts:
            return
        allv = np.concatenate([p.vertices for p in parts])
        fps = self.face.feature_points
        if "6.1" in fps:
            tip = np.asarray(fps["6.1"].position, float)
        else:
            tip = allv[np.argmax(allv[:, 2])]
            self.point_vertices.setdefault("6.1", self._nearest_vertex(parts, tip))
        if "6.2" in fps:
            body = np.asarray(fps["6.2"].position, float)
        else:
            c = allv.mean(axis=0)
            ring = np.linalg.norm((allv - c)[:, [0, 2]], axis=1)
            close = ring <= np.quantile(ring, 0.1)
            body = allv[close][np.argmax(allv[close][:, 1])]  # top of the tongue above its centre
            self.point_vertices.setdefault("6.2", self._nearest_vertex(parts, body))
        for p in parts:
            self._tongue.append((self._parts[p.name], TongueBend(p.vertices, tip, body)))

    @staticmethod
    def _nearest_vertex(parts, point) -> tuple[str, int]:
        best = min(((float(np.linalg.norm(p.vertices - point, axis=1).min()), p) for p in parts), key=lambda t: t[0])[1]
        return best.name, int(np.argmin(np.linalg.norm(best.vertices - point, axis=1)))

    def _head_pivot(self) -> np.ndarray:
        fps = self.face.feature_points
        if "7.1" in fps:
            return np.asarray(fps["7.1"].position, float)
        # The top of the spine sits about level with the nose-to-mouth middle, on the midline,
        # a little behind the ears (or behind the middle of the head without ears).
        skin = [p.vertices for p in self.face.parts.values() if p.role == "skin"] or [
            p.vertices for p in self.face.parts.values()]
        skin = np.concatenate(skin)
        lo, hi = skin.min(axis=0), skin.max(axis=0)
        x = np.mean([fps[p].position[0] for p in ("3.5", "3.6") if p in fps]) if any(
            p in fps for p in ("3.5", "3.6")) else 0.5 * (lo[0] + hi[0])
        ys = [fps[p].position[1] for p in ("9.15", "2.2") if p in fps]
        y = float(np.mean(ys)) if ys else 0.5 * (lo[1] + hi[1])
        ears = [fps[p].position[2] for p in ("10.1", "10.2") if p in fps]
        z = (float(np.mean(ears)) if ears else 0.5 * (lo[2] + hi[2])) - 0.1 * (hi[2] - lo[2])
        pivot = np.array([x, y, z])
        self._warn(f"face {self.face.name!r} has no feature point 7.1; head rotations turn about "
                   f"an estimated top of the spine at {np.round(pivot, 3).tolist()}")
        return pivot

    def _animatable(self) -> list[int]:
        faps = set(self.motion.driven_faps) | {1, 2, 48, 49, 50}
        for side, (yaw, pitch, thrust, dilate) in EYE_FAPS.items():
            if side in self.eyes:
                faps |= {yaw, pitch, thrust}
                if side in self._pupil_diameter:
                    faps.add(dilate)
        if self._tongue:
            faps |= {43, 44, 45, 46, 47}
        return sorted(faps)

    def free_point(self, fp_id: str, dq: np.ndarray) -> np.ndarray | None:
        """Where a feature point that is no mesh vertex (a free control, or 7.1) is under control
        displacements `dq`, before the head turns; None if it is neither."""
        if fp_id == "7.1":
            return self.pivot
        i = self._free_controls.get(fp_id)
        return None if i is None else self.rig.controls[i] + dq[i]

    # ---------------------------------------------------------------- frames
    def pose(self, values, highlevel: Mapping[str, int] | None = None, *, sent=None) -> Pose:
        """The face for one frame of FAP values (68,), with FAP 1/2 fields if given.

        `sent` (68 bools: was FAP k transmitted at all) enables the fill options; without it the
        values are used as they are.
        """
        v = self._values
        np.copyto(v, np.asarray(values, float).reshape(N_FAPS))
        if sent is not None:
            for target, source, rule in fill_plan(sent, symmetric_fill=self.symmetric_fill,
                                                  lip_coupling=self.lip_coupling):
                v[target - 1] = v[source - 1]
                self._warn(describe_fill(target, source, rule))
        if highlevel is not None:
            v += highlevel_values(highlevel, self.warnings)
        return self._pose(v)

    def frames(self, stream, only: Sequence[int] | np.ndarray | None = None) -> Iterator[Pose]:
        """One Pose per stream frame: held values, fill options, FAP 1/2 profiles added.

        `only` (increasing frame indices) poses just those frames, for callers that show a few:
        the held values are those of the whole stream all the same.
        """
        values = stream.held_values().astype(float, copy=True)
        for target, source, rule in fill_plan(stream.mask.any(axis=0), symmetric_fill=self.symmetric_fill,
                                              lip_coupling=self.lip_coupling):
            values[:, target - 1] = values[:, source - 1]
            self._warn(describe_fill(target, source, rule))
        if stream.mask[:, :2].any():
            values += highlevel_values(stream.held_highlevel(), self.warnings)
        times = stream.frame_times()
        for f in range(len(values)) if only is None else np.asarray(only, dtype=np.int64):
            yield self._pose(values[f], float(times[f]), int(stream.frame_numbers[f]))

    def _pose(self, v: np.ndarray, time: float | None = None, frame_number: int | None = None) -> Pose:
        if np.any(v[self._unsupported]):
            for k in np.flatnonzero(self._unsupported & (v != 0)) + 1:
                f = FAPS[k - 1]
                self._warn(f"FAP {k} {f.name}: face {self.face.name!r} cannot show it "
                           f"(no feature point {f.feature_point} or no such part); ignored")
        self._stop_lids(v)
        r_jaw, t_jaw, theta, shift = self.jaw_transform(v, angle=True)
        dq = self.motion.displacements(v, out=self._dq)
        for k, idx, push in self._lip_push:
            if v[k] > 0:
                dq[idx] += v[k] * push
        self._stop_lips(dq, r_jaw, t_jaw, theta, max(float(v[2]), 0.0) * self.face.fapu.MNS)
        self.rig.deformer.deform(dq, out=self._buffer[: self._n_deformed])
        if self._jaw_skin is not None and (theta or v[13] or v[14]):
            idx, w = self._jaw_skin
            kernels.turn_share(self._buffer, idx, w, self.hinge.pivot, self.hinge.axis, theta, shift)
        centres = self._move_eyes(v)
        self._slide_lids()
        self._keep_lids_on_eyes(centres)
        for out, neutral in self._rigid:
            np.copyto(out, neutral)
        for out, neutral in self._jaw_parts:
            np.copyto(out, neutral)
            kernels.affine(out, r_jaw, t_jaw)
        for out, neutral, lower in self._teeth_rows:
            np.copyto(out, neutral)
            out[lower] = neutral[lower] @ r_jaw.T + t_jaw
        for out, neutral, anchor, anchor_rest, offset, centre in self._lashes:
            now = self._buffer[anchor]
            if centre is None or np.array_equal(now, anchor_rest):
                np.add(neutral, now, out=out)  # at rest, bit-exact
                out -= anchor_rest
            else:
                ride_lid(now, anchor_rest, offset, centre, out)
        if self._tongue:
            u = self._units
            tip = u[42] * v[42] + u[43] * v[43] + u[44] * v[44]
            body = u[45] * v[45]
            for out, bend in self._tongue:
                bend.apply(tip, body, v[46] * self._au, out)
                kernels.affine(out, r_jaw, t_jaw)
        head = self._rotate_head(v)
        return Pose(self, self._parts, head, dq.copy(), time, frame_number)

    def _jaw_rotation(self, theta: float) -> np.ndarray:
        return rotation(self.hinge.axis, theta) if theta else np.eye(3)

    def jaw_transform(self, values, *, angle: bool = False):
        """(R, t): the mandible's motion for FAP values (68,), x -> R x + t (with `angle`, also
        the opening angle in radians and the translation that comes on top of the turn).
        open_jaw turns it about the hinge so that 2.1 drops by value x MNS (a value below 0, which
        the standard does not allow, would drive the lower teeth into the upper ones: the jaw
        stays shut); thrust and shift translate it. A face without a hinge only translates."""
        v = np.asarray(values, float)
        if self.hinge is None:
            t = self.motion.jaw(v)
            return (np.eye(3), t, 0.0, t) if angle else (np.eye(3), t)
        theta = self.hinge.opening_angle(float(v[2]) * self.face.fapu.MNS) if v[2] > 0 else 0.0
        shift = self._units[13] * v[13] + self._units[14] * v[14]
        r = self._jaw_rotation(theta)
        t = shift + self.hinge.pivot - r @ self.hinge.pivot
        return (r, t, theta, shift) if angle else (r, t)

    def _share_of(self, fid: str) -> float:
        """The jaw's share at feature point `fid` (1 where the skin has no shares: no hinge)."""
        f = self.face.feature_points.get(fid)
        if self._jaw_skin is None or f is None or f.part not in self.rig.slices:
            return 1.0
        return float(self.jaw_share[self.rig.slices[f.part].start + int(f.vertex)])

    def _stop_lids(self, v: np.ndarray) -> None:
        """Closing FAPs of both lids of an eye that would cross: each gives up its share of the excess."""
        for up, lo, limit in self._lid_limits:
            excess = v[up] + v[lo] - limit
            if excess > 0:
                a, b = max(v[up], 0.0), max(v[lo], 0.0)
                v[up] -= excess * a / (a + b)
                v[lo] -= excess * b / (a + b)

    def _stop_lips(self, dq: np.ndarray, r_jaw: np.ndarray, t_jaw: np.ndarray, theta: float, drop: float) -> None:
        """Inner-lip controls that would cross meet and stop; lips pressed together stay together;
        lip midpoints stay in front of the teeth."""
        turning = self.hinge is not None and (theta or t_jaw.any())
        for up, lo, p_up, p_lo, share in self._lip_pairs:
            y_up = p_up[1] + dq[up, 1]
            if theta:
                # Lips pressed together (p, b, m over a slightly open jaw) stay pressed together:
                # the lower one keeps the place under the upper one that its FAPs give relative
                # to the chin's drop, instead of going lower and back with the turn (a point
                # ahead of the chin drops more). Fading out as the lips part by LIP_CONTACT MNS0.
                p = p_lo + dq[lo]
                q = p + share * ((r_jaw @ p + t_jaw) - p)
                parted = (y_up - (p[1] - share * drop)) - (p_up[1] - p_lo[1])
                contact = 1.0 - min(max(parted / self._lip_contact, 0.0), 1.0)
                if contact > 0:
                    dq[lo, 1] += contact * ((p[1] - share * drop) - q[1]) / (share * r_jaw[1, 1] + (1.0 - share))
                    dq[lo, 2] += contact * (p[2] - q[2]) / (share * r_jaw[2, 2] + (1.0 - share))
            q = p_lo + dq[lo]
            if turning:
                # The lower lip rides on the jaw by its share (without a hinge, dq holds the jaw).
                q = q + share * ((r_jaw @ q + t_jaw) - q)
            overlap = q[1] - y_up
            if overlap > 0:
                # Each lip gives back in proportion to how far it moved towards the other: a lip
                # moving into a still one stops at it.
                a, b = max(-dq[up, 1], 0.0), max(dq[lo, 1], 0.0)
                share_up = a / (a + b) if a + b > 0 else 0.5
                dq[up, 1] += share_up * overlap
                dq[lo, 1] -= (1.0 - share_up) * overlap
        if self._teeth_stops is None:
            return
        up, lo, p_up, p_lo, upper_teeth, lower_teeth, share, band = self._teeth_stops
        if p_up[1] + dq[up, 1] > upper_teeth[1] - band:
            dq[up, 2] = max(dq[up, 2], upper_teeth[2] - p_up[2])
        if p_lo[1] + dq[lo, 1] < lower_teeth[1]:  # in the jaw's frame: the lower teeth ride with it
            dq[lo, 2] = max(dq[lo, 2], lower_teeth[2] - p_lo[2])
        q = p_lo + dq[lo]
        if turning:
            q = q + share * ((r_jaw @ q + t_jaw) - q)
        if q[1] > upper_teeth[1] - band and q[2] < upper_teeth[2]:
            dq[lo, 2] += (upper_teeth[2] - q[2]) / (share * r_jaw[2, 2] + (1.0 - share))

    def _slide_lids(self) -> None:
        """Lid vertices slide round the eyeball: depth from their new height on their circle."""
        for side, idx, share, rho, depth in self._lid_slides:
            kernels.slide_on_circle(self._buffer, idx, share, rho, depth, self.eyes[side][0], LID_MIN_DEPTH)

    def _move_eyes(self, v: np.ndarray) -> dict[str, np.ndarray]:
        transforms, centres = {}, {}
        for side, (centre, _) in self.eyes.items():
            yaw, pitch, thrust, dilate = EYE_FAPS[side]
            r = rotation(FAPS[yaw - 1].direction, v[yaw - 1] * self._au) @ rotation(
                FAPS[pitch - 1].direction, v[pitch - 1] * self._au)
            c = centre + self._thrust_units[side] * v[thrust - 1]
            transforms[side] = (r, c)
            centres[side] = c
        for side, out, rel, radial, neutral in self._eye_parts:
            r, c = transforms[side]
            dilate = v[EYE_FAPS[side][3] - 1] if radial is not None else 0.0
            if not (dilate or v[EYE_FAPS[side][0] - 1] or v[EYE_FAPS[side][1] - 1] or v[EYE_FAPS[side][2] - 1]):
                np.copyto(out, neutral)  # at rest, bit-exact
                continue
            if dilate:
                idx, unit, rho, p, big = radial
                p_new = min(max(p + 0.5 * dilate * self.face.fapu.IRISD, 0.05 * p), 0.95 * big)
                new = np.where(rho <= p, rho * (p_new / p), p_new + (rho - p) * (big - p_new) / (big - p))
                moved = rel.copy()
                moved[idx] += unit * (new - rho)[:, None]
                np.matmul(moved, r.T, out=out)
            else:
                np.matmul(rel, r.T, out=out)
            out += c
        return centres

    def _keep_lids_on_eyes(self, centres: dict[str, np.ndarray]) -> None:
        """Lid vertices inside their eyeball come forward onto it (x and y kept, so a lid point
        still moves by exactly its FAP along y); neutral lids stay bit-exact."""
        for side, idx, keep in self._lids:
            kernels.out_of_ball(self._buffer, idx, keep, centres[side])

    def _rotate_head(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pitch, yaw, roll = v[47], v[48], v[49]
        if not (pitch or yaw or roll):
            return np.eye(3), np.zeros(3)
        r = rotation(FAPS[48].direction, yaw * self._au) @ rotation(FAPS[47].direction, pitch * self._au) @ rotation(
            FAPS[49].direction, roll * self._au)
        t = self.pivot - r @ self.pivot
        kernels.affine(self._buffer, r, t)
        neck, back = self._neck
        if len(neck):
            # The neck turns by only its share of the head's angle, about the same axis (it
            # twists): turned back by (1 - share) x the angle.
            angle, axis = axis_angle(r)
            if angle:
                kernels.turn_share(self._buffer, neck, back, self.pivot, axis, angle, self._no_shift)
        return r, t
