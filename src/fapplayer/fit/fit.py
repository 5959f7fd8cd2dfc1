"""Personalisation: deform a face so that its feature points land on a person's (DESIGN §1.3),
without ever making a monster.

1. Identity (identity.py): with identity modes (ICT's 100), the weights and the similarity that
   best explain the targets under the prior w ~ N(0, 1); without modes, the similarity alone.
   Either way a target may be measured along some axes only (a front photo gives x and y): the
   others are taken from where the fitted face puts the point.
2. What is left, the residual, is judged before DFFD moves it:
   - the mouth stays closed: inner upper and lower lip points (2.2/2.3, 2.6/2.8, 2.7/2.9) move
     up or down by the mean of their residuals' vertical parts, and the inner mouth corners
     (2.4, 2.5) by their outer corners' (8.3, 8.4: what a photo shows of a corner), so the lips
     keep the gap they have at rest (neither opens nor crosses), while a lip may still stand
     forward of the other;
   - the eyes stay round: the lid and corner points of an eye move by the similarity closest to
     their residuals (the eye as a whole may move and grow, not fold);
   - a residual larger than PLAUSIBLE (a share of the eye separation) is implausible for a face
     (the identity would explain a real one): the point is named in a warning and moves PLAUSIBLE
     of the way only.
3. Single-level DFFD moves the residual: the targeted feature points are Sibson controls
   displaced by it, a fixed lattice around the head holds space still far away, and every vertex
   follows by its Sibson-weighted share; a vertex on a control gets that control's displacement
   exactly. Then no skin triangle may change shape by more than SHAPE_BOUND (`shape_change`: the
   ratio of the larger to the smaller stretch of the triangle's own plane, 1 for a similar
   triangle; a flipped triangle is infinite): while one does, the control that pulls it most is
   moved less, and the points left short of their targets are named in a warning.
4. Eyes take the similarity nearest to their deformation, so that they stay balls that can turn.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..face.model import FaceModel
from .align import similarity
from .identity import NOISE, IdentityFit, fit_identity, solve_identity
from .targets import eye_separation, parse_targets

#: The largest change of shape DFFD may give a skin triangle (larger over smaller stretch).
SHAPE_BOUND = 1.5
#: The largest residual (after the identity) a target may have and still be taken as it is, as
#: a share of the eye separation: with identity modes, and with none (DFFD alone takes the whole
#: difference between the generic face and the person).
PLAUSIBLE = {True: 0.08, False: 0.25}
SHRINK = 0.7  # a control that breaks the shape bound moves this share of what it did, per round
SHAPE_ROUNDS = 60
#: Lip points that touch at rest: inner upper and lower lip, inner and outer mouth corner.
LIP_PAIRS = (("2.2", "2.3"), ("2.6", "2.8"), ("2.7", "2.9"), ("2.4", "8.3"), ("2.5", "8.4"))
OUTER_CORNERS = ("8.3", "8.4")
#: A point left short by the shape bound is named when it is farther than this from its target
#: (a share of the eye separation; less is within a detector's error).
SHORT_WARNING = 0.03
EYES = (("3.1", "3.3", "3.5", "3.7", "3.9", "3.11", "3.13"), ("3.2", "3.4", "3.6", "3.8", "3.10", "3.12", "3.14"))


def shape_change(before: np.ndarray, after: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per triangle, larger over smaller singular value of the map from its shape in `before` to
    its shape in `after` (each in its own plane): 1 for a similar triangle, inf for a flipped or
    collapsed one; nan for a triangle of no area before."""
    def local(v):
        a, b, c = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
        e1, e2 = b - a, c - a
        n = np.cross(e1, e2)
        l1 = np.linalg.norm(e1, axis=1)
        u = e1 / np.maximum(l1, 1e-300)[:, None]
        w = np.cross(n / np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None], u)
        m = np.stack([np.stack([l1, np.einsum("ij,ij->i", e2, u)], 1),
                      np.stack([np.zeros_like(l1), np.einsum("ij,ij->i", e2, w)], 1)], 1)  # (t, 2, 2)
        return m, n

    m0, n0 = local(np.asarray(before, float))
    m1, n1 = local(np.asarray(after, float))
    det0 = m0[:, 0, 0] * m0[:, 1, 1]
    ok = np.abs(det0) > 1e-12 * np.einsum("ij,ij->i", m0[:, 0], m0[:, 0]).clip(1e-300)
    inv = np.zeros_like(m0)
    inv[ok, 0, 0] = 1 / m0[ok, 0, 0]
    inv[ok, 1, 1] = 1 / m0[ok, 1, 1]
    inv[ok, 0, 1] = -m0[ok, 0, 1] / det0[ok]
    g = m1 @ inv
    # singular values of a 2x2 in closed form
    p = np.einsum("tij,tij->t", g, g)
    d = np.abs(g[:, 0, 0] * g[:, 1, 1] - g[:, 0, 1] * g[:, 1, 0])
    root = np.sqrt(np.maximum(p * p - 4 * d * d, 0))
    big, small = np.sqrt((p + root) / 2), np.sqrt(np.maximum((p - root) / 2, 0))
    out = np.where(small > 1e-12 * big, big / np.maximum(small, 1e-300), np.inf)
    out[np.einsum("ij,ij->i", n0, n1) <= 0] = np.inf
    out[~ok] = np.nan
    return out


@dataclass
class Fit:
    """A fitted face, and what became of each target."""

    face: FaceModel
    identity: IdentityFit | None
    scale: float  # the alignment of the (reshaped) face among the targets: scale * rotation @ p + translation
    rotation: np.ndarray
    translation: np.ndarray
    targets: dict[str, np.ndarray] = field(default_factory=dict)  # what each point was moved to, targets' frame
    settled: list[str] = field(default_factory=list)  # moved by the mouth or eye rule, not as targeted
    reached: list[str] = field(default_factory=list)  # landed exactly on `targets`
    implausible: dict[str, float] = field(default_factory=dict)  # id -> residual (share of ES) before capping
    short: dict[str, float] = field(default_factory=dict)  # id -> distance left (share of ES), shape bound
    shape_change: float = 1.0  # the largest over the skin's triangles, DFFD's part
    warnings: list[str] = field(default_factory=list)


def _keep_eyes_rigid(face, names, offset, rows, queries, moved, goal) -> None:
    """Move each eye (all parts of one eye role) by the similarity closest to what the DFFD did.

    An eyeball sheared by the deformation would no longer turn as a ball. When a targeted
    feature point is on the eye (the pupil, 3.5/3.6), the translation is set so that it still
    lands exactly on its target.
    """
    for role in ("left_eye", "right_eye"):
        eye = [np.arange(offset[k], offset[k] + len(face.parts[k].vertices)) for k in names if face.parts[k].role == role]
        if not eye:
            continue
        idx = np.concatenate(eye)
        if len(idx) < 3:
            continue
        s, rot, t = similarity(queries[idx], moved[idx])
        on_eye = [i for i, row in enumerate(rows) if np.isin(row, idx)]
        if on_eye:
            i = on_eye[0]
            t = goal[i] - s * rot @ queries[rows[i]]
        moved[idx] = s * queries[idx] @ rot.T + t


def _settle_residual(ids: list[str], predicted: np.ndarray, residual: np.ndarray, up: np.ndarray) -> None:
    """Mouth closed and eyes round (module docstring, step 2), in place; `up` is the face's +y."""
    index = {k: i for i, k in enumerate(ids)}
    for upper, lower in LIP_PAIRS:
        if upper in index and lower in index:
            i, j = index[upper], index[lower]
            # The inner corner (2.4) follows the outer one (8.3), the point a photo shows; upper
            # and lower lip meet half way.
            mean = residual[j] @ up if lower in OUTER_CORNERS else (residual[i] + residual[j]) @ up / 2
            residual[i] += (mean - residual[i] @ up) * up
            residual[j] += (mean - residual[j] @ up) * up
    for eye in EYES:
        rows = [index[k] for k in eye if k in index]
        if len(rows) >= 3 and np.ptp(predicted[rows], axis=0).max() > 0:
            s, rot, t = similarity(predicted[rows], predicted[rows] + residual[rows])
            residual[rows] = s * predicted[rows] @ rot.T + t - predicted[rows]


def _within_bound(queries, weights, displacement, triangles, linked, bound):
    """(moved queries, each skin triangle's change of shape, each control's share of its move):
    DFFD moves the queries by the controls' displacements, less for a control while a triangle it
    pulls most changes shape by more than `bound` (controls in one `linked` group together)."""
    factor = np.ones(len(displacement))
    for _ in range(SHAPE_ROUNDS):
        moved = queries + weights @ (displacement * factor[:, None])
        change = shape_change(queries, moved, triangles)
        bad = np.flatnonzero(np.nan_to_num(change, nan=1.0) > bound)
        if not len(bad):
            return moved, change, factor
        pull = (weights[triangles[bad, 0]] + weights[triangles[bad, 1]] + weights[triangles[bad, 2]]).tocsr()
        pull = pull.multiply(np.linalg.norm(displacement * factor[:, None], axis=1)[None, :]).tocsr()
        worst = np.zeros(len(displacement), bool)
        worst[np.asarray(pull.argmax(axis=1)).ravel()] = True
        for members in linked:  # settled points shrink together, or the mouth would open after all
            if worst[members].any():
                worst[members] = True
        factor[worst] *= SHRINK
    factor[:] = 0.0  # the bound cannot be met this way: DFFD does nothing rather than harm
    return queries.copy(), shape_change(queries, queries, triangles), factor


def fit_person(face: FaceModel, targets: Mapping[str, object], *, name: str | None = None,
               modes: Mapping[str, np.ndarray] | None = None, measured: Mapping[str, object] | None = None,
               noise: float | None = None, bound: float = SHAPE_BOUND, lattice_margin: float = 0.5,
               identity: IdentityFit | None = None) -> Fit:
    """`face` fitted to `targets` ({"2.1": (x, y, z), ...}, any subset of its points; `measured`
    says which axes of each are measured, default all): identity, then DFFD on the residual.

    `identity`, when given, is the identity and pose found already (from more than these
    targets: a photo's whole face mesh and outline, fit/photos.py); with no weights, the face's
    own shape placed by a similarity."""
    from ..dffd import bounding_lattice, sibson_coordinates

    ids, goal, mask, skipped = parse_targets(face, targets, measured)
    with_modes = modes is not None or (identity is not None and identity.weights.size > 0)
    if identity is not None:
        shaped = identity.face
        s, rot, t = identity.scale, identity.rotation, identity.translation
    elif modes is not None:
        identity = fit_identity(face, targets, modes, measured=measured, noise=noise)
        shaped = identity.face
        s, rot, t = identity.scale, identity.rotation, identity.translation
    else:
        shaped = face
        rest = np.array([face.feature_point(k) for k in ids])
        sigma0 = (NOISE if noise is None else noise) * eye_separation(face)
        _, s, rot, t, _ = solve_identity(rest, np.zeros((len(ids), 3, 0)), goal, mask, sigma0)

    def align(p):
        return s * np.asarray(p, float) @ rot.T + t

    es = s * eye_separation(shaped)
    predicted = align(np.array([shaped.feature_point(k) for k in ids]))
    completed = np.where(mask, goal, predicted)
    residual = completed - predicted
    raw = residual.copy()
    _settle_residual(ids, predicted, residual, rot[:, 1])
    report = Fit(face, identity, s, rot, t)
    report.settled = [k for k, a, b in zip(ids, raw, residual) if np.linalg.norm(a - b) > 1e-9 * es]
    size = np.linalg.norm(residual, axis=1) / es
    limit = PLAUSIBLE[with_modes]
    for i in np.flatnonzero(size > limit):
        report.implausible[ids[i]] = float(size[i])
        residual[i] *= limit / size[i]
    goal_used = predicted + residual
    report.targets = dict(zip(ids, goal_used))

    names = list(shaped.parts)
    offset = dict(zip(names, np.cumsum([0] + [len(shaped.parts[k].vertices) for k in names])))
    free = [k for k, fp in shaped.feature_points.items() if fp.part is None]
    queries = np.concatenate([align(shaped.parts[k].vertices) for k in names]
                             + [align(np.array([shaped.feature_point(k) for k in free]).reshape(-1, 3))])
    # Controls are taken from the query rows themselves, so a vertex on a feature point
    # coincides with its control to the bit and gets the control's coordinate delta.
    n_vertices = offset[names[-1]] + len(shaped.parts[names[-1]].vertices)
    rows = np.array([offset[fp.part] + fp.vertex if fp.part is not None else n_vertices + free.index(k)
                     for k, fp in ((k, shaped.feature_points[k]) for k in ids)])
    # Several feature points may be one vertex (Song's 2.4 and 8.3): one control each place.
    unique_rows, group = np.unique(rows, return_inverse=True)
    group = group.ravel()
    controls = queries[unique_rows]
    displacement = np.zeros_like(controls)
    for g in range(len(unique_rows)):
        members = np.flatnonzero(group == g)
        displacement[g] = goal_used[members].mean(axis=0) - controls[g]
        if len(members) > 1 and np.ptp(goal_used[members], axis=0).max() > 1e-9 * np.abs(goal_used).max():
            report.warnings.append(f"feature points {', '.join(ids[m] for m in members)} are one point on the face "
                                   "but have different targets: it goes to their mean")

    fixed = bounding_lattice(np.concatenate([queries, goal_used]), margin=lattice_margin)
    weights = sibson_coordinates(np.concatenate([controls, fixed]), queries)[:, : len(controls)].tocsr()
    skin = [(offset[k], shaped.parts[k].faces) for k in names if shaped.parts[k].role == "skin"]
    triangles = np.concatenate([f + o for o, f in skin]) if skin else np.zeros((0, 3), np.int64)
    control_of = dict(zip(ids, group))
    linked = [np.array(sorted({control_of[k] for k in members if k in control_of}), np.int64)
              for members in (*LIP_PAIRS, *EYES)]
    moved, change, factor = _within_bound(queries, weights, displacement, triangles, linked, bound)
    report.shape_change = float(np.nanmax(change)) if len(change) else 1.0

    _keep_eyes_rigid(shaped, names, offset, rows, queries, moved, goal_used)

    vertices = {k: moved[offset[k]: offset[k] + len(shaped.parts[k].vertices)] for k in names}
    positions = dict(zip(free, moved[n_vertices:]))
    landed = moved[rows]
    for i, fp_id in enumerate(ids):
        if fp_id in positions:  # a free point that is a control sits on its target
            positions[fp_id] = landed[i] = goal_used[i].copy()
    fitted = shaped.deformed(vertices, positions, name=name or f"{face.name}-fitted")
    left = np.linalg.norm(landed - goal_used, axis=1) / es
    for i, k in enumerate(ids):
        if factor[group[i]] < 1.0 and left[i] > SHORT_WARNING:
            report.short[k] = float(left[i])
        elif left[i] <= 1e-9:
            report.reached.append(k)
    if report.implausible:
        report.warnings.append(
            "targets implausible for a face (farther from where the identity puts them than "
            f"{limit:g} x the eye separation), moved only that far: "
            + ", ".join(f"{k} ({v:.2f})" for k, v in sorted(report.implausible.items(), key=lambda kv: -kv[1])))
    if report.short:
        report.warnings.append(
            f"targets left more than {SHORT_WARNING:g} x the eye separation short, so that no skin triangle "
            f"changes shape by more than {bound:g}x: "
            + ", ".join(f"{k} ({v:.2f} x ES)" for k, v in sorted(report.short.items(), key=lambda kv: -kv[1])))
    if skipped:
        report.warnings.append(f"targets for feature points the face does not define, ignored: {', '.join(skipped)}")
    fitted.warnings = report.warnings + fitted.warnings
    report.face = fitted
    return report


def fit_face(face: FaceModel, targets: Mapping[str, object], *, name: str | None = None,
             lattice_margin: float = 0.5, modes: Mapping[str, np.ndarray] | None = None,
             measured: Mapping[str, object] | None = None) -> FaceModel:
    """`face` deformed so that its feature points land on `targets` ({"2.1": (x, y, z), ...}, any
    subset of the points it defines); the rest of the head follows smoothly. With `modes` (part
    -> (K, n, 3) identity modes, e.g. `ict_identity_modes_100()`) the head first takes the identity
    that best explains the targets, and DFFD moves only what is left (`fit_person` says more)."""
    return fit_person(face, targets, name=name, modes=modes, measured=measured, lattice_margin=lattice_margin).face
