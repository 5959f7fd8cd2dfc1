"""Personalisation: deform a face so that its feature points land on a person's (DESIGN §1.3).

With identity modes (a linear shape model, neutral + sum_k w_k mode_k with w_k ~ N(0, 1): the ICT
head's `ict_identity_modes()`), the weights come first: alternately, the similarity that best
aligns the face's feature points to the targets, and the weights that best explain what is left
(ridge regression: the least squares of the points' misfit over NOISE^2 plus |w|^2, the prior).
The whole head takes that shape; DFFD then moves only the residual, so the points still land
exactly and the rest of the head follows a plausible person rather than a smooth warp.

Then (or without modes, directly) a similarity (scale, rotation, translation; Umeyama's least squares) takes the face's
feature points as close to the targets as a rigid, uniformly scaled move can, so that pose and
size are not mistaken for shape. Then single-level DFFD moves what is left: the targeted feature
points are Sibson controls displaced onto their targets, a fixed lattice around the head holds
space still far away, and every vertex of every part moves by its Sibson-weighted share. A
vertex on a control has the coordinate delta of that control, so the targeted points land on
their targets exactly. Eyes then take the similarity nearest to their deformation, so that
they stay balls that can turn.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import FaceFormatError, MissingFeaturePointsError
from ..face.io.fdpjson import MAX_COORDINATE, coordinates, read_point_json
from ..face.model import FaceModel


def similarity(source: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(s, R, t) minimising sum |s R source_i + t - target_i|^2, R a proper rotation (Umeyama 1991)."""
    source = np.asarray(source, float)
    target = np.asarray(target, float)
    mu_s, mu_t = source.mean(axis=0), target.mean(axis=0)
    a, b = source - mu_s, target - mu_t
    var_s = (a * a).sum() / len(a)
    if var_s == 0.0:
        raise MissingFeaturePointsError("the feature points to align all coincide")
    cov = b.T @ a / len(a)
    u, d, vt = np.linalg.svd(cov)
    sign = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:  # the best orthogonal map would mirror: forbid it
        sign[2, 2] = -1.0
    rotation = u @ sign @ vt
    scale = float(np.trace(np.diag(d) @ sign) / var_s)
    return scale, rotation, mu_t - scale * rotation @ mu_s


def read_targets(path: str | Path) -> dict[str, np.ndarray]:
    """A targets file: JSON {"2.1": [x, y, z], ...} (optionally under "feature_points")."""
    return read_point_json(path, 3, what="targets", key="feature_points")


def _targets(face: FaceModel, targets: Mapping[str, object]) -> tuple[list[str], np.ndarray, list[str]]:
    from ..mpeg4 import FEATURE_POINTS

    ids, points, skipped = [], [], []
    for fp_id, value in targets.items():
        if fp_id not in FEATURE_POINTS:
            raise FaceFormatError(f"target {fp_id!r} is not an MPEG-4 feature point (2.1 ... 11.6)")
        xyz = coordinates(value, 3)
        if xyz is None:
            raise FaceFormatError(f"target {fp_id}: expected [x, y, z] (numbers within ±{MAX_COORDINATE:g}), "
                                  f"found {value!r}")
        if fp_id not in face.feature_points:
            skipped.append(fp_id)
            continue
        ids.append(fp_id)
        points.append(xyz)
    if len(ids) < 3:
        raise MissingFeaturePointsError(
            f"fitting needs at least 3 targets on feature points the face defines, found {len(ids)}"
            + (f" (the face has none of {', '.join(skipped)})" if skipped else ""))
    points = np.array(points)
    if not np.ptp(points, axis=0).any():
        # No size or orientation to align to: the similarity's scale would be 0 and its inverse infinite.
        x, y, z = points[0]
        raise FaceFormatError(f"expected targets spread over a face, found all {len(ids)} at one point ({x:g}, {y:g}, {z:g})")
    return ids, points, skipped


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


#: Expected misfit of a feature point the modes cannot explain, as a share of the eye separation
#: (ES0): it weighs the data against the prior N(0, 1) on the weights. Measured on the ICT head
#: (benchmarks/bench_fit.py): at 0.005 a person made of the 30 modes is fitted to 3-16 % of
#: DFFD's whole-mesh error but one using 10 modes the fit does not know to 24-55 %; at 0.015,
#: 17-25 % and 29-46 %.
NOISE = 0.015
#: Alternations of similarity and weights at most (the overall size is shared between the
#: similarity's scale and the first modes, so the alternation creeps along that valley).
IDENTITY_ROUNDS = 300
IDENTITY_TOLERANCE = 1e-7  # stop when no weight changes more than this in a round


def fit_identity(face: FaceModel, targets: Mapping[str, object], modes: Mapping[str, np.ndarray]
                 ) -> tuple[np.ndarray, FaceModel]:
    """(weights, face reshaped by them) for `modes` (part -> (K, n, 3)) against `targets`.

    The reshaped face stays in the face's own frame (the alignment is only used to compare).
    """
    ids, goal, _ = _targets(face, targets)
    on_vertex = [i for i, k in enumerate(ids) if face.feature_points[k].part in modes]
    if len(on_vertex) < 3:
        raise MissingFeaturePointsError("fitting identity modes needs at least 3 targets on vertices the modes move")
    fps = [face.feature_points[ids[i]] for i in on_vertex]
    rest = np.array([fp.position for fp in fps])
    basis = np.stack([modes[fp.part][:, fp.vertex] for fp in fps], axis=1)  # (K, m, 3)
    k = basis.shape[0]
    a = basis.transpose(1, 2, 0).reshape(-1, k).astype(float)  # (3m, K)
    goal = goal[on_vertex]
    sigma = NOISE * face.fapu.ES * 1024.0
    w = np.zeros(k)
    normal = a.T @ a / sigma ** 2 + np.eye(k)
    for _ in range(IDENTITY_ROUNDS):
        shaped = rest + (a @ w).reshape(-1, 3)
        s, rot, t = similarity(shaped, goal)
        back = (goal - t) @ rot / s  # the targets in the face's frame
        w_new = np.linalg.solve(normal, a.T @ (back - rest).reshape(-1) / sigma ** 2)
        done = np.abs(w_new - w).max() < IDENTITY_TOLERANCE
        w = w_new
        if done:
            break
    vertices = {name: part.vertices + np.tensordot(w, modes[name], axes=1) for name, part in face.parts.items()
                if name in modes}
    return w, face.deformed(vertices, name=face.name)


def fit_face(face: FaceModel, targets: Mapping[str, object], *, name: str | None = None,
             lattice_margin: float = 0.5, modes: Mapping[str, np.ndarray] | None = None) -> FaceModel:
    """`face` deformed so that its feature points land on `targets` ({"2.1": (x, y, z), ...}, any
    subset of the points it defines); the rest of the head follows smoothly. With `modes` (part
    -> (K, n, 3) identity modes, e.g. `ict_identity_modes()`) the head first takes the identity
    that best explains the targets, and DFFD moves only what is left."""
    from ..dffd import bounding_lattice, sibson_coordinates

    if modes is not None:
        _, face = fit_identity(face, targets, modes)
    ids, goal, skipped = _targets(face, targets)
    rest = np.array([face.feature_point(k) for k in ids])
    s, rot, t = similarity(rest, goal)

    def align(p):
        return s * np.asarray(p, float) @ rot.T + t

    names = list(face.parts)
    offset = dict(zip(names, np.cumsum([0] + [len(face.parts[k].vertices) for k in names])))
    free = [k for k, fp in face.feature_points.items() if fp.part is None]
    queries = np.concatenate([align(face.parts[k].vertices) for k in names]
                             + [align(np.array([face.feature_point(k) for k in free]).reshape(-1, 3))])
    # Controls are taken from the query rows themselves, so a vertex on a feature point
    # coincides with its control to the bit and gets the control's coordinate delta.
    n_vertices = offset[names[-1]] + len(face.parts[names[-1]].vertices)
    rows = np.array([offset[fp.part] + fp.vertex if fp.part is not None else n_vertices + free.index(k)
                     for k, fp in ((k, face.feature_points[k]) for k in ids)])
    # Several feature points may be one vertex (Song's 2.4 and 8.3): one control each place.
    unique_rows, group = np.unique(rows, return_inverse=True)
    group = group.ravel()
    controls = queries[unique_rows]
    displacement = np.zeros_like(controls)
    warnings = []
    for g in range(len(unique_rows)):
        members = np.flatnonzero(group == g)
        displacement[g] = goal[members].mean(axis=0) - controls[g]
        if len(members) > 1 and np.ptp(goal[members], axis=0).max() > 1e-9 * np.abs(goal).max():
            warnings.append(f"feature points {', '.join(ids[m] for m in members)} are one point on the face but "
                            "have different targets: it goes to their mean")

    fixed = bounding_lattice(np.concatenate([queries, goal]), margin=lattice_margin)
    weights = sibson_coordinates(np.concatenate([controls, fixed]), queries)
    moved = queries + weights[:, : len(controls)] @ displacement

    _keep_eyes_rigid(face, names, offset, rows, queries, moved, goal)

    vertices = {k: moved[offset[k]: offset[k] + len(face.parts[k].vertices)] for k in names}
    positions = dict(zip(free, moved[n_vertices:]))
    for fp_id, xyz in zip(ids, goal):
        if fp_id in positions:  # a free point that is a control sits on its target
            positions[fp_id] = xyz.copy()
    fitted = face.deformed(vertices, positions, name=name or f"{face.name}-fitted")
    if skipped:
        warnings.append(f"targets for feature points the face does not define, ignored: {', '.join(skipped)}")
    fitted.warnings = warnings + fitted.warnings
    return fitted
