"""Animator: one frame of FAP values -> the vertices of every part of a face.

A thin composition of named parts, each built once per face with a per-frame method, run in the
order the package docstring gives: lids (stop), jaw (motion), the controls (FAPs, soft chin,
the open axes' anatomy), their sent axes exact with the lips' and brows' stops
(exact.py), the DFFD with the puffed cheeks' domes (cheeks.py), jaw (skin), brows (furrows), eyeballs, lids (slide, keep on the eyes), head (rigid parts), jaw (teeth), lashes, tongue, head
(turn).
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence

import numpy as np

from ..errors import MissingFeaturePointsError
from ..face import FaceModel
from ..mpeg4 import FAPS
from .anatomy import jaw_hinge
from .brows import Brows
from .cheeks import Cheeks
from .exact import ExactAxes, sent_faps
from .eyes import Eyeballs, eyeballs
from .fap_numbers import EXPRESSION, HEAD_PITCH, HEAD_ROLL, HEAD_YAW, VISEME
from .head import Head, head_pivot
from .highlevel import highlevel_values
from .jaw import Jaw
from .lashes import Lashes
from .lids import Lids
from .lips import Lips
from .openaxes import OpenAxes
from .lowlevel import N_FAPS, PointMotion, describe_fill, fill_plan, unit_vectors
from .rig import build_rig
from .tongue import Tongue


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

    The parts, each public for callers that need one: `jaw` (jaw.Jaw), `lips` (lips.Lips),
    `lids` (lids.Lids), `eyeballs` (eyes.Eyeballs), `lashes` (lashes.Lashes), `tongue`
    (tongue.Tongue), `head` (head.Head); `rig` the DFFD, `motion` the FAP -> control map.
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
        units = unit_vectors(face.fapu)

        #: Eyeball sphere (centre, radius) per side ("l", "r").
        self.eyes = eyeballs(face)
        self.rig = build_rig(face, self.eyes, cache=cache)
        for message in self.rig.warnings or ():
            self._warn(message)
        if self.rig.derived_regions:
            self._warn(f"face {face.name!r} carries no {', '.join(self.rig.derived_regions)} region(s): "
                       "derived from its feature points")
        self.hinge, why = jaw_hinge(face)
        if self.hinge is None:
            self._warn(f"face {face.name!r} has {why}: the jaw translates instead of turning about its hinge")
        self.motion = PointMotion(self.rig.control_ids, face.fapu, self.rig.control_of, self.rig.gains,
                                  jaw_in_dffd=self.hinge is None, opening_gains=self.rig.opening_gains)
        self._layout(face)

        self.point_vertices = {
            fid: (f.part, int(f.vertex)) for fid, f in face.feature_points.items()
            if f.part is not None and f.vertex is not None and f.part in face.parts
        }
        # Feature points with a control and no vertex (the derived lid, lining and fold controls
        # are controls, not feature points: Pose.feature_point does not answer for them).
        self._free_controls = {
            fid: int(self.rig.control_of[i]) for i, fid in enumerate(self.rig.control_ids)
            if fid not in self.point_vertices and fid in face.feature_points
        }
        parts = self._parts
        self.eyeballs = Eyeballs(face, self.eyes, parts)
        self.lids = Lids(face, self.rig, self.eyes)
        self.tongue = Tongue(face, parts)
        for fid, where in self.tongue.points.items():
            self.point_vertices.setdefault(fid, where)
        self.lashes = Lashes(face, self.rig, self.eyes, parts)
        self.jaw = Jaw(face, self.rig, self.hinge, self.motion, units, parts)
        #: The jaw's share of each deformed vertex (None without a hinge).
        self.jaw_share = self.jaw.share
        self.lips = Lips(face, self.rig, units, self.jaw.share)
        self.exact = ExactAxes(self.rig, self.jaw, self.jaw.share, face.fapu)
        self.open_axes = OpenAxes(face, self.rig, self.eyes)
        self.brows = Brows(face, self.rig)
        self.cheeks = Cheeks(face, self.rig, self.open_axes)
        #: The head's pivot: feature point 7.1, or the estimated top of the spine.
        self.pivot = head_pivot(face, self._warn)
        self.head = Head(face, self.rig.rest, self.pivot, parts)
        #: Per deformed vertex: its share of a head turn.
        self.neck_share = self.head.neck_share
        #: The one answer to which FAPs this face can move.
        self.animatable_faps = sorted(set(self.motion.driven_faps) | {VISEME, EXPRESSION, HEAD_PITCH, HEAD_YAW,
                                                                      HEAD_ROLL} | self.eyeballs.faps()
                                      | self.tongue.faps())
        self._unsupported = np.ones(N_FAPS, bool)
        self._unsupported[[k - 1 for k in self.animatable_faps]] = False
        self._setup_warnings = list(self.warnings)

    def _layout(self, face: FaceModel) -> None:
        """One buffer for all parts; the deformed ones first and contiguous, for Deformer.deform."""
        order = self.rig.parts + [n for n in face.parts if n not in self.rig.slices]
        sizes = [len(face.parts[n].vertices) for n in order]
        self._buffer = np.zeros((sum(sizes), 3))
        self._n_deformed = sum(len(face.parts[n].vertices) for n in self.rig.parts)
        views: dict[str, np.ndarray] = {}
        start = 0
        for n, size in zip(order, sizes):
            views[n] = self._buffer[start:start + size]
            start += size
        self._parts = {n: views[n] for n in face.parts}  # the face's own part order
        self._dq = np.zeros((len(self.rig.controls), 3))
        self._own = np.zeros((len(self.rig.controls), 3))
        self._values = np.zeros(N_FAPS)

    def clear_warnings(self) -> None:
        """Forget the warnings of the streams played so far (the face's set-up warnings stay), to play another."""
        self.warnings = list(self._setup_warnings)
        self._warned = set(self.warnings)

    def _warn(self, message: str) -> None:
        if message not in self._warned:
            self._warned.add(message)
            self.warnings.append(message)

    def free_point(self, fp_id: str, dq: np.ndarray) -> np.ndarray | None:
        """Where a feature point that is no mesh vertex (a free control, or 7.1) is under control
        displacements `dq`, before the head turns; None if it is neither."""
        if fp_id == "7.1":
            return self.pivot
        i = self._free_controls.get(fp_id)
        return None if i is None else self.rig.controls[i] + dq[i]

    def jaw_transform(self, values, *, angle: bool = False, sent=None):
        """(R, t): the mandible's motion for FAP values (68,), x -> R x + t (with `angle`, also
        the opening angle in radians and the translation that comes on top of the turn).
        open_jaw turns it about the hinge so that 2.1 drops by value x MNS (a value below 0, which
        the standard does not allow, would drive the lower teeth into the upper ones: the jaw
        stays shut); thrust and shift translate it, and when sent (`sent`, 68 bools; without
        it the FAPs whose value is not 0) put 2.1 exactly at their value (jaw.Jaw.motion). A
        face without a hinge only translates."""
        v = np.asarray(values, float)
        m = self.jaw.motion(v, sent_faps(v, sent))
        return (m.rotation, m.translation, m.angle, m.shift) if angle else (m.rotation, m.translation)

    # ---------------------------------------------------------------- frames
    def pose(self, values, highlevel: Mapping[str, int] | None = None, *, sent=None) -> Pose:
        """The face for one frame of FAP values (68,), with FAP 1/2 fields if given.

        `sent` (68 bools: was FAP k transmitted) says which FAPs the frame defines (exact.py)
        and enables the fill options; without it the FAPs whose value is not 0 are sent and the
        values are used as they are.
        """
        v = self._values
        np.copyto(v, np.asarray(values, float).reshape(N_FAPS))
        s = sent_faps(v, sent)
        self._filled(v[None], s[None], sent, highlevel)  # views: v and s change in place
        return self._pose(v, s)

    def frames(self, stream, only: Sequence[int] | np.ndarray | None = None) -> Iterator[Pose]:
        """One Pose per stream frame: held values, fill options, FAP 1/2 profiles added.

        A FAP is sent in a frame from the first frame that transmits it on (its value is held
        after that). `only` (increasing frame indices) poses just those frames, for callers that
        show a few: the held values are those of the whole stream all the same.
        """
        values = stream.held_values().astype(float, copy=True)
        sent = np.logical_or.accumulate(stream.mask, axis=0) if len(stream.mask) else stream.mask.copy()
        self._filled(values, sent, stream.mask.any(axis=0), stream.held_highlevel() if stream.mask[:, :2].any() else None)
        times = stream.frame_times()
        for f in range(len(values)) if only is None else np.asarray(only, dtype=np.int64):
            yield self._pose(values[f], sent[f], float(times[f]), int(stream.frame_numbers[f]))

    def _filled(self, values: np.ndarray, sent: np.ndarray, transmitted: np.ndarray | None,
                highlevel: Mapping | None) -> None:
        """In place on frames' values and sent masks (F, 68): the fill options for the FAPs a
        stream transmits (none without `transmitted`), then the FAP 1/FAP 2 profiles added."""
        if transmitted is not None:
            for target, source, rule in fill_plan(transmitted, symmetric_fill=self.symmetric_fill,
                                                  lip_coupling=self.lip_coupling):
                values[:, target - 1] = values[:, source - 1]
                sent[:, target - 1] = sent[:, source - 1]
                self._warn(describe_fill(target, source, rule))
        if highlevel is not None:
            profile = highlevel_values(highlevel, self.warnings)
            values += profile
            sent |= profile != 0

    def _stops(self, final: np.ndarray, jaw, dq: np.ndarray, exact: np.ndarray) -> None:
        """Where tissue stops what the FAPs ask: the lips, the inner brows (on the controls' final
        positions, exact.ExactAxes.resolve)."""
        self.lips.stop(final, jaw, dq, exact)
        self.brows.stop(final)

    def _pose(self, v: np.ndarray, sent: np.ndarray, time: float | None = None,
              frame_number: int | None = None) -> Pose:
        if np.any(v[self._unsupported]):
            for k in np.flatnonzero(self._unsupported & (v != 0)) + 1:
                f = FAPS[k - 1]
                self._warn(f"FAP {k} {f.name}: face {self.face.name!r} cannot show it "
                           f"(no feature point {f.feature_point} or no such part); ignored")
        buffer = self._buffer
        self.lids.stop(v)
        jaw = self.jaw.motion(v, sent)
        dq = self.motion.displacements(v, out=self._dq)
        self.lids.follow_gaze(v, dq)
        own = self._own
        np.copyto(own, dq)
        self.open_axes.add(v, dq, sent)
        self.exact.resolve(dq, own, v, sent, jaw, self._stops)
        self.lips.follow_skin(dq)
        puffs = self.cheeks.excess(v, sent)
        self.rig.deformer.deform(self.cheeks.before_dffd(dq, puffs), out=buffer[: self._n_deformed])
        self.cheeks.bulge(buffer, puffs)
        self.jaw.turn_skin(buffer, jaw, v)
        self.brows.furrow(buffer)
        centres = self.eyeballs.move(v)
        self.lids.slide(buffer)
        self.lids.keep_on_eyes(buffer, centres)
        self.head.hold_rigid()
        self.jaw.carry(jaw)
        self.lashes.ride(buffer)
        self.tongue.bend(v, jaw)
        head = self.head.turn(buffer, v)
        return Pose(self, self._parts, head, dq.copy(), time, frame_number)
