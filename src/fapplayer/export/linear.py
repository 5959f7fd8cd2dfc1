"""The Animator as a glTF player can play it: joints with skin weights, and a morph basis.

Everything here is read back from `Animator.pose`, numerically, so that a change of the rig
carries over by itself:

- **Joints.** The head turns about its pivot, the neck by half that turn (the Animator's neck
  takes a share of the head's turn, from none at its base to all of it at the jaw line: a
  vertex between two of base, neck and head is a linear blend of the two, which is within a
  quarter of the error of blending base and head), the mandible about its hinge, each eyeball
  about its centre. A vertex's weights are the Animator's own shares (`neck_share`,
  `jaw_share`) as a product of the two blends, so a vertex of the chin that the neck also turns
  has up to four joints: the jaw's motion once in each of the base, neck and head frames.
- **Transforms per frame.** Read from the posed vertices that move rigidly with one joint (a
  least-squares rigid fit on the skull and upper teeth for the head, on the lower teeth for the
  jaw, on the eyeball for an eye), never recomputed from FAP values.
- **Morph basis.** One target per FAP that moves a vertex beyond what the joints do: the
  Animator posed with that FAP alone at its probe value, the joints' motion undone, divided by
  the value. A target holds only the vertices it moves (glTF sparse accessors).
- **Weights per frame.** What is left of a posed frame once the joints' motion is undone, fitted
  by least squares over every vertex of every part with the basis. So the nonlinear parts of
  the rig (the lid and lip stops, the lids sliding round the eyeball, the lip push, the jaw's
  contact logic) are projected onto the basis frame by frame instead of being linearised once:
  a lid stop, which only changes a FAP's value, comes out exact.
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..animate import Animator
from ..geometry import axis_angle, rotation
from ..mpeg4 import FAPS

#: The joints, in the order of the glTF skin. "jaw_base" and "jaw_neck" are the jaw's motion
#: in the frame of the neck's base and of the half-turned neck (chin vertices the neck turns).
JOINTS = ("base", "neck", "head", "jaw_base", "jaw_neck", "jaw", "l_eye", "r_eye")
J = {name: k for k, name in enumerate(JOINTS)}
#: The share of a head turn the neck joint takes.
NECK_JOINT_SHARE = 0.5
#: FAPs the joints carry whole (they never get a morph target of their own unless the joints leave
#: something over): head rotation, eyeball rotation and thrust, jaw thrust and shift.
JOINT_FAPS = frozenset({14, 15, 23, 24, 25, 26, 27, 28, 48, 49, 50})
# Lengths are shares of the face's eye separation ES0 (6.6 cm on the built-in head), so that
# a head in millimetres or metres is probed and thresholded alike.
#: Probe values: the primary targets at NEAR, the correctives at FAR (a point's motion; turns in radians).
NEAR, FAR = 0.06, 0.18
NEAR_TURN, FAR_TURN = 0.16, 0.48
#: A corrective target is made where the primary one misses the far probe by more than this.
CORRECTIVE = 0.003
#: A negative probe further than this from the positive target mirrored gets a target of its own.
ASYMMETRY = 0.0015
#: Below this a vertex is not moved by a probe.
STILL = 1.5e-7
#: A target leaves out the vertices it moves less than this at weight 1 (40 micrometres on the
#: built-in head, far below what shows, and over a third of the targets' bytes: DFFD's support is
#: wide and thin at its edge; with the rig of issue 24's third round the 10 s stream's file is
#: 5.89 MB at 30 micrometres and 5.69 at 40, against the goal of 6). What the dropped rows add up to in a frame
#: is measured with the rest of its miss, and held to the bound by residual.py.
SPARSE = 6e-4
#: Tikhonov damping of the per-frame fit, relative to the mean diagonal of the normal matrix.
DAMPING = 1e-6
#: Joint weights below this are left out of a vertex's skin (the others renormalised).
MIN_WEIGHT = 1e-4
#: glTF's limit: four joints a vertex (JOINTS_0, WEIGHTS_0).
MAX_INFLUENCES = 4
#: Roles whose parts move with the head only; "hidden" parts are never drawn and not exported.
HEAD_ROLES = ("upper_teeth", "other")
EYE_ROLES = {"left_eye": "l_eye", "right_eye": "r_eye"}


def probe_value(animator: Animator, fap: int, far: bool = False) -> float:
    """The value at which FAP `fap` is probed: it moves its point by NEAR (or FAR) x ES0, or turns
    by NEAR_TURN (or FAR_TURN) radians."""
    info = FAPS[fap - 1]
    fapu = animator.face.fapu
    if info.kind == "rotation":
        return (FAR_TURN if far else NEAR_TURN) / fapu.unit(info.fapu)
    return (FAR if far else NEAR) * fapu.ES * 1024.0 / fapu.unit(info.fapu)


@dataclass(frozen=True)
class Target:
    """What a morph target stands for: FAP `fap` at `value` (weight 1 is that value).

    `side` is +1 or -1 for a target of one sign (a FAP whose two sides move differently, or a
    unidirectional FAP: +1), 0 for one that serves both signs (weight = value / `value`). A
    "corrective" target is what the primary one misses at `value`: 0 up to the primary's value,
    rising linearly to 1 at its own. A "residual" target belongs to one stream, not to a FAP
    (`fap` 0, `value` 0): what the FAP targets miss in some of its frames (residual.py); its
    `label` says which.
    """

    fap: int
    side: float
    kind: str
    value: float
    label: str = ""


def rigid_fit(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 4x4 rigid motion x -> R x + t that takes points `a` (m, 3) nearest to `b` (Kabsch)."""
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = cb - r @ ca
    return m


def turn_about(r: np.ndarray, pivot: np.ndarray) -> np.ndarray:
    """4x4 of rotation `r` (3x3) about the point `pivot`."""
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = pivot - r @ pivot
    return m


def invert(m: np.ndarray) -> np.ndarray:
    """Inverse of a 4x4 rigid motion."""
    out = np.eye(4)
    out[:3, :3] = m[:3, :3].T
    out[:3, 3] = -m[:3, :3].T @ m[:3, 3]
    return out


@dataclass
class FrameFit:
    """One frame as the glTF plays it: joint matrices (8, 4, 4) and morph weights (K,)."""

    joints: np.ndarray
    weights: np.ndarray
    time: float = 0.0


@dataclass
class PartLayout:
    """Where one exported part's vertices sit in the stacked arrays of a LinearRig."""

    name: str
    start: int
    stop: int


@dataclass
class LinearRig:
    """A face's Animator as joints, skin weights and a morph basis (module docstring)."""

    animator: Animator
    parts: list[PartLayout]
    rest: np.ndarray  # (n, 3) every exported vertex, parts stacked
    skin: np.ndarray  # (n, 8) joint weights, rows sum to 1
    targets: sp.csc_matrix  # (3n, K): column k, the displacement of target k per unit weight
    target_list: list[Target]  # what each target stands for
    pivots: dict[str, np.ndarray]  # joint name -> its point (the rest translation of its node)
    anchors: dict[str, np.ndarray] = field(default_factory=dict)  # joint -> rigid vertex indices
    warnings: list[str] = field(default_factory=list)
    length: float = 1.0  # the face's ES0, which the probes and thresholds are shares of
    normal_factor: tuple | None = None  # Cholesky factor of the fit's normal equations (`prepare`)
    skin_rows: tuple | None = None  # the distinct rows of `skin` and the row of each vertex

    @property
    def n_targets(self) -> int:
        """Number of morph targets."""
        return self.targets.shape[1]

    def part(self, name: str) -> slice:
        """The rows of part `name` in `rest`."""
        layout = next(p for p in self.parts if p.name == name)
        return slice(layout.start, layout.stop)

    # ------------------------------------------------------------------ frames
    def stacked(self, parts) -> np.ndarray:
        """The exported parts of a pose's `parts` stacked like `rest` (a new array)."""
        return np.concatenate([np.asarray(parts[p.name], float) for p in self.parts])

    def skinning(self, joints: np.ndarray) -> np.ndarray:
        """(n, 3, 4) the blended affine map of every vertex for joint matrices (8, 4, 4)."""
        rows, row_of = self._skin_rows()
        return self._blends(rows, joints)[row_of]

    @staticmethod
    def _blends(rows: np.ndarray, joints: np.ndarray) -> np.ndarray:
        return (rows @ joints[:, :3, :].reshape(len(JOINTS), 12)).reshape(-1, 3, 4)

    def _skin_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """The distinct rows of `skin` and the row of each vertex: most vertices share a few
        (the skull is all head), so per-frame blends and inverses are made once per row."""
        if self.skin_rows is None or len(self.skin_rows[1]) != len(self.skin):
            rows, row_of = np.unique(self.skin, axis=0, return_inverse=True)
            self.skin_rows = (rows, row_of.ravel())
        return self.skin_rows

    def joint_matrices(self, y: np.ndarray) -> np.ndarray:
        """(8, 4, 4) world matrices of the joints (relative to rest) read from posed vertices `y`."""
        rest = self.rest
        m = np.tile(np.eye(4), (len(JOINTS), 1, 1))
        head = rigid_fit(rest[self.anchors["head"]], y[self.anchors["head"]])
        angle, axis = axis_angle(head[:3, :3])
        neck = turn_about(rotation(axis, NECK_JOINT_SHARE * angle), self.pivots["head"])
        m[J["neck"]], m[J["head"]] = neck, head
        inverse = invert(head)
        local = lambda idx: (y[idx] @ inverse[:3, :3].T + inverse[:3, 3])  # noqa: E731 - in the head's frame
        if "jaw" in self.anchors:
            jaw = rigid_fit(rest[self.anchors["jaw"]], local(self.anchors["jaw"]))
            m[J["jaw_base"]], m[J["jaw_neck"]], m[J["jaw"]] = jaw, neck @ jaw, head @ jaw
        else:
            m[J["jaw_neck"]], m[J["jaw"]] = neck, head
        for eye in ("l_eye", "r_eye"):
            if eye in self.anchors:
                m[J[eye]] = head @ rigid_fit(rest[self.anchors[eye]], local(self.anchors[eye]))
            else:
                m[J[eye]] = head
        return m

    def unskin(self, y: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """Posed vertices `y` with the joints' motion undone: where the morphs must put them."""
        rows, row_of = self._skin_rows()
        blends = self._blends(rows, joints)
        inverse = np.linalg.inv(blends[:, :, :3])
        return np.einsum("nij,nj->ni", inverse[row_of], y - blends[row_of, :, 3])

    def play(self, frame: FrameFit) -> np.ndarray:
        """(n, 3) the vertices a glTF player shows for `frame` (morph, then skin)."""
        morphed = self.rest + (self.targets @ frame.weights).reshape(-1, 3)
        a = self.skinning(frame.joints)
        return np.einsum("nij,nj->ni", a[:, :, :3], morphed) + a[:, :, 3]

    def fit(self, parts, time: float = 0.0) -> FrameFit:
        """The joints and weights that reproduce a pose's `parts` best (module docstring)."""
        return self._solve(parts, time)[0]

    def fit_and_miss(self, parts, time: float = 0.0) -> tuple[FrameFit, np.ndarray]:
        """The fit of a pose's `parts` and what its morphs miss, (n, 3) in the rest frame: the
        morph a vertex would need on top of the weighted targets to land on the pose. A vertex
        is played at most that far from the pose (skinning blends rotations with weights
        summing to 1, which never lengthens a vector)."""
        fit, residual = self._solve(parts, time)
        miss = residual - self.targets @ fit.weights if self.n_targets else residual
        return fit, miss.reshape(-1, 3)

    def _solve(self, parts, time: float) -> tuple[FrameFit, np.ndarray]:
        """The fit, and the unskinned pose less the rest (3n,) it was fitted to."""
        y = self.stacked(parts)
        joints = self.joint_matrices(y)
        residual = (self.unskin(y, joints) - self.rest).ravel()
        if not self.n_targets:
            return FrameFit(joints, np.zeros(0), time), residual
        from scipy.linalg import cho_solve

        if self.normal_factor is None:
            self.prepare()
        return FrameFit(joints, cho_solve(self.normal_factor, self.targets.T @ residual), time), residual

    def fits_and_misses(self, stream) -> Iterator[tuple[FrameFit, np.ndarray]]:
        """`fit_and_miss` of every frame of `stream`."""
        for pose in self.animator.frames(stream):
            yield self.fit_and_miss(pose.parts, pose.time or 0.0)

    def with_targets(self, columns: sp.spmatrix, targets: list[Target]) -> LinearRig:
        """This rig with more targets after its own (a stream's: residual.py); the rest is shared."""
        from dataclasses import replace

        return replace(self, targets=sp.hstack([self.targets, columns], format="csc"),
                       target_list=self.target_list + list(targets), normal_factor=None,
                       warnings=list(self.warnings))

    def prepare(self) -> None:
        """Factor the normal equations of the fit (once per rig; damped, so near-twin targets such
        as a FAP's two sides cannot trade large opposite weights)."""
        from scipy.linalg import cho_factor

        g = (self.targets.T @ self.targets).toarray()
        g[np.diag_indices_from(g)] += DAMPING * float(np.mean(np.diag(g)))
        self.normal_factor = cho_factor(g)


def skin_influences(skin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """JOINTS_0 (uint8) and WEIGHTS_0 (normalized uint16, summing to 65535) of skin rows (n, 8)."""
    w = np.where(skin >= MIN_WEIGHT, skin, 0.0)
    order = np.argsort(-w, axis=1, kind="stable")[:, :MAX_INFLUENCES]
    top = np.take_along_axis(w, order, axis=1)
    if np.any(np.count_nonzero(w, axis=1) > MAX_INFLUENCES):
        raise ValueError("a vertex has more than four joints")
    top = top / top.sum(axis=1, keepdims=True)
    # Unused slots point at joint 0 with weight 0. Weights as normalized uint16 (a step of
    # 1.5e-5: 1.5 um at 10 cm from a joint turned by a radian), rounded sums fixed on the largest.
    joints = np.where(top > 0, order, 0).astype(np.uint8)
    q = np.round(top * 65535.0).astype(np.int64)
    q[:, 0] += 65535 - q.sum(axis=1)
    return joints, q.astype(np.uint16)


def skin_from_influences(joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(n, 8) skin rows of JOINTS_0 and WEIGHTS_0 (the weights a glTF player blends with)."""
    skin = np.zeros((len(joints), len(JOINTS)))
    np.add.at(skin, (np.arange(len(joints))[:, None], joints.astype(np.int64)), weights / 65535.0)
    return skin


def exported_parts(animator: Animator) -> list[str]:
    """The parts a file gets: every part but the hidden ones (shading shells, corneas), in face order."""
    return [name for name, part in animator.face.parts.items() if part.role != "hidden"]


def build_linear_rig(animator: Animator, faps: Iterable[int] | None = None) -> LinearRig:
    """The LinearRig of an Animator's face (module docstring); `faps` limits the targets to those FAPs."""
    face = animator.face
    names = exported_parts(animator)
    layouts, start = [], 0
    for name in names:
        n = len(face.parts[name].vertices)
        layouts.append(PartLayout(name, start, start + n))
        start += n
    rest = np.concatenate([face.parts[n].vertices for n in names]) if names else np.zeros((0, 3))
    warnings: list[str] = []
    rig = LinearRig(animator, layouts, rest, np.zeros((len(rest), len(JOINTS))), sp.csc_matrix((3 * len(rest), 0)),
                    [], {}, {}, warnings)
    rig.length = float(face.fapu.ES) * 1024.0
    pivot = np.asarray(animator.pivot, float)
    rig.pivots = {"base": np.zeros(3), "neck": pivot, "head": pivot}
    # The jaw turns about its hinge; without one it only translates, from the chin (or the pivot).
    if animator.hinge is not None:
        jaw_point = np.asarray(animator.hinge.pivot, float)
    elif "2.1" in face.feature_points:
        jaw_point = np.asarray(face.feature_points["2.1"].position, float)
    else:
        jaw_point = pivot
    for j in ("jaw_base", "jaw_neck", "jaw"):
        rig.pivots[j] = jaw_point
    for side, eye in (("l", "l_eye"), ("r", "r_eye")):
        rig.pivots[eye] = np.asarray(animator.eyes[side][0], float) if side in animator.eyes else pivot

    neutral = rig.stacked(animator.pose(np.zeros(len(FAPS))).parts)
    _assign_skin(rig, neutral)
    # The skin as the file stores it (four joints, uint16 weights), so that the fit and the
    # residual check see the weights a player blends with.
    rig.skin = skin_from_influences(*skin_influences(rig.skin))
    _build_targets(rig, neutral, faps)
    rig.prepare()
    return rig


def _jaw_probe(animator: Animator) -> np.ndarray:
    v = np.zeros(len(FAPS))
    v[2] = probe_value(animator, 3)
    return v


def _assign_skin(rig: LinearRig, neutral: np.ndarray) -> None:
    """Joint weights of every vertex: the Animator's shares for the deformed parts, the roles for the rest."""
    animator, face = rig.animator, rig.animator.face
    skin = rig.skin
    deformed = set(animator.rig.parts)
    has_jaw = animator.hinge is not None
    # Which vertices of the rigid parts ride on the jaw: those the jaw probe moves (a "teeth"
    # part holds both rows; the tongue and lower teeth ride whole).
    opened = rig.stacked(animator.pose(_jaw_probe(animator)).parts)
    jaw_moved = np.linalg.norm(opened - neutral, axis=1) > STILL * rig.length
    for layout in rig.parts:
        part = face.parts[layout.name]
        rows = slice(layout.start, layout.stop)
        if layout.name in deformed:
            s = np.asarray(animator.neck_share, float)[animator.rig.slices[layout.name]]
            w = (np.asarray(animator.jaw_share, float)[animator.rig.slices[layout.name]] if has_jaw
                 else np.zeros(len(s)))
            # s in [0, NECK_JOINT_SHARE] blends base and neck, above it neck and head.
            low = s <= NECK_JOINT_SHARE
            t_low = np.where(low, s / NECK_JOINT_SHARE, 0.0)
            t_high = np.where(low, 0.0, (s - NECK_JOINT_SHARE) / (1.0 - NECK_JOINT_SHARE))
            frames = {"base": np.where(low, 1.0 - t_low, 0.0),
                      "neck": np.where(low, t_low, 1.0 - t_high),
                      "head": np.where(low, 0.0, t_high)}
            jaws = {"base": "jaw_base", "neck": "jaw_neck", "head": "jaw"}
            block = np.zeros((len(s), len(JOINTS)))
            for frame, share in frames.items():
                block[:, J[frame]] += share * (1.0 - w)
                block[:, J[jaws[frame]]] += share * w
            skin[rows] = block
        elif part.role in EYE_ROLES:
            eye = EYE_ROLES[part.role]
            skin[rows, J[eye if eye[0] in animator.eyes else "head"]] = 1.0
        elif part.role == "teeth":  # both rows in one part: each vertex goes where the jaw probe says
            moved = jaw_moved[rows]
            skin[rows, J["jaw"]] = moved
            skin[rows, J["head"]] = ~moved
        elif part.role in ("lower_teeth", "tongue"):
            skin[rows, J["jaw"]] = 1.0
        else:  # upper teeth, lashes (their lid's motion is in the targets), other rigid parts
            skin[rows, J["head"]] = 1.0


def _build_targets(rig: LinearRig, neutral: np.ndarray, faps: Iterable[int] | None) -> None:
    animator = rig.animator
    wanted = [k for k in animator.animatable_faps if k > 2 and (faps is None or k in set(faps))]
    n = len(rig.rest)

    def pose(k: int, value: float) -> np.ndarray:
        v = np.zeros(len(FAPS))
        v[k - 1] = value
        return rig.stacked(animator.pose(v).parts)

    near = {k: pose(k, probe_value(animator, k)) for k in wanted}
    _find_anchors(rig, neutral, near)
    columns: list[np.ndarray] = []
    targets: list[Target] = []
    for k in wanted:
        value = probe_value(animator, k)
        plus = _residual(rig, near[k])
        minus = _residual(rig, pose(k, -value)) if FAPS[k - 1].bidirectional else None
        if minus is not None and np.abs(minus + plus).max() <= ASYMMETRY * rig.length:
            sides = [(0.0, plus)]  # the negative side is the positive one mirrored: one target serves both
        else:
            sides = [(1.0, plus)] + ([(-1.0, minus)] if minus is not None else [])
        for side, d in sides:
            if d.any():
                d[np.linalg.norm(d, axis=1) <= SPARSE * rig.length] = 0.0
                columns.append(d.ravel())
                targets.append(Target(k, side, "primary", (side or 1.0) * value))
    basis = np.column_stack(columns) if columns else np.zeros((3 * n, 0))
    # Corrective targets where the primary ones extrapolate badly: the far probe's miss.
    for k in wanted:
        sides = (1.0, -1.0) if FAPS[k - 1].bidirectional else (1.0,)
        for side in sides:
            primary = [i for i, t in enumerate(targets) if t.fap == k and t.side in (side, 0.0)]
            if not primary:
                continue
            d = _residual(rig, pose(k, side * probe_value(animator, k, far=True))).ravel()
            i = primary[0]
            ratio = probe_value(animator, k, far=True) / probe_value(animator, k)
            scale = ratio if targets[i].side else side * ratio
            miss = d - scale * basis[:, i]
            if np.abs(miss).max() > CORRECTIVE * rig.length:
                miss.reshape(-1, 3)[np.linalg.norm(miss.reshape(-1, 3), axis=1) <= SPARSE * rig.length] = 0.0
                columns.append(miss)
                targets.append(Target(k, side, "corrective", side * probe_value(animator, k, far=True)))
    rig.targets = sp.csc_matrix(np.column_stack(columns)) if columns else sp.csc_matrix((3 * n, 0))
    rig.target_list = targets


def _find_anchors(rig: LinearRig, neutral: np.ndarray, probes: dict[int, np.ndarray]) -> None:
    """Rigid anchors: vertices wholly on one joint that no FAP but the joint's own (and its
    parents') moves."""
    n = len(rig.rest)
    moved_by = {k: np.linalg.norm(y - neutral, axis=1) > STILL * rig.length for k, y in probes.items()}
    whole = rig.skin.max(axis=1) >= 1.0
    owner = np.argmax(rig.skin, axis=1)
    head_faps = {48, 49, 50}
    allowed = {"head": head_faps, "jaw": head_faps | {3, 14, 15},
               "l_eye": head_faps | {23, 25, 27}, "r_eye": head_faps | {24, 26, 28}}
    for joint, own in allowed.items():
        still = np.ones(n, bool)
        for k, m in moved_by.items():
            if k not in own:
                still &= ~m
        idx = np.flatnonzero(whole & still & (owner == J[joint]))
        if len(idx) >= 3 and np.linalg.matrix_rank(rig.rest[idx] - rig.rest[idx].mean(axis=0), tol=1e-6) == 3:
            rig.anchors[joint] = idx
        elif joint == "head":
            raise ValueError("no vertices move with the head alone: cannot read its turn")
        elif joint == "jaw" and rig.animator.hinge is not None:
            rig.warnings.append("the face has no rigid lower teeth: the jaw's turn is left to the open_jaw target")


def _residual(rig: LinearRig, y: np.ndarray) -> np.ndarray:
    """What is left of posed vertices `y` once the joints' motion is undone (still vertices: 0)."""
    d = rig.unskin(y, rig.joint_matrices(y)) - rig.rest
    d[np.linalg.norm(d, axis=1) <= STILL * rig.length] = 0.0
    return d
