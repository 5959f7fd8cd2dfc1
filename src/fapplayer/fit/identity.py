"""The identity prior: ICT's 100 identity modes, and the person among them the feature points show.

A plausible person is neutral + sum_k w_k mode_k with w_k ~ N(0, 1) (ICT's PCA). Given targets
for some feature points, measured along some axes only (a front photo measures x and y, a
profile z and y), the fit finds the weights, and the similarity (scale, rotation, translation)
that places the face among the targets, by maximum a posteriori:

    minimise  sum over measured coordinates  rho_i (target - s R (p_i + A_i w) - t)^2 / sigma^2  +  |w|^2

with sigma = NOISE x the eye separation, the misfit a point may have that the modes cannot explain
(the detector's error, a different reading of where a point lies). For a fixed rotation the
problem is linear in (s, t, s w), so scale and weights are solved together (the overall size is
shared between the scale and the first modes: alternating between them creeps); the rotation is
then re-estimated on the targets completed with the model's prediction where they are not
measured, and the two steps alternate. Points the model cannot bring near their targets are
down-weighted (rho, a Huber weight), so that one wrong point does not bend the whole head; their
residual is what `fit_face` then judges (and warns about).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

from ..errors import MissingFeaturePointsError
from ..face.model import FaceModel
from .align import similarity
from .targets import eye_separation, parse_targets

#: Expected misfit of a measured feature point that the modes cannot explain, as a share of the
#: eye separation (ES0); it weighs the data against the prior N(0, 1) on the weights. Chosen on
#: synthetic photos (benchmarks/bench_fit.py): the detector's own error is 2-3 % of ES.
NOISE = 0.025
#: A point whose misfit is more than ROBUST sigma counts with weight ROBUST sigma / misfit (Huber).
ROBUST = 2.0
ROUNDS = 100
TOLERANCE = 1e-6  # stop when no weight changes more than this in a round


@cache
def _ict_modes() -> dict[str, np.ndarray]:
    from ..heads.ict import ict_identity_modes, ict_number

    first = ict_identity_modes()  # modes 0-29, shipped with the head
    with resources.files(__package__).joinpath("data/ict_identity_modes_30_100.npz").open("rb") as fh, \
            np.load(fh) as d:
        more = d["modes"].astype(np.float32) * d["scale"]
    out = {}
    for name, modes in first.items():
        numbers = ict_number(name, np.arange(modes.shape[1]))
        out[name] = np.concatenate([modes, more[:, numbers]])
        out[name].flags.writeable = False
    return out


def ict_identity_modes_100() -> dict[str, np.ndarray]:
    """All 100 of ICT's identity modes per part of the ICT head: part -> (100, n, 3) cm (read-only).

    Modes 0-29 come with the head (float16); 30-99 are `fit/data/ict_identity_modes_30_100.npz`
    (int8 with a scale per mode and axis, at most 6 um off; tools/make_identity_modes.py).
    """
    return _ict_modes()


@dataclass
class IdentityFit:
    """The person the targets show: weights, the reshaped face and where it sits among the targets."""

    weights: np.ndarray  # (K,)
    face: FaceModel  # reshaped, in the face's own frame
    scale: float  # face frame -> targets' frame: scale * rotation @ p + translation
    rotation: np.ndarray
    translation: np.ndarray
    ids: list[str]  # the feature points fitted
    predicted: np.ndarray  # (m, 3) where the reshaped face puts them, in the targets' frame
    robust: np.ndarray  # (m,) the Huber weight each point ended with (1: trusted fully)

    def align(self, points: np.ndarray) -> np.ndarray:
        """Face-frame points (n, 3) in the targets' frame."""
        return self.scale * np.asarray(points, float) @ self.rotation.T + self.translation


def solve_identity(rest: np.ndarray, basis: np.ndarray, goal: np.ndarray, measured: np.ndarray, sigma0: float,
                   *, noise_scale: np.ndarray | None = None) -> tuple[np.ndarray, float, np.ndarray, np.ndarray,
                                                                         np.ndarray]:
    """(w, s, R, t, rho) for points `rest` (m, 3) with modes `basis` (m, 3, K) and `goal` (m, 3)
    measured where `measured` (m, 3) is true; sigma0 is the noise in the face's units."""
    point, axis = np.nonzero(np.asarray(measured, bool))
    return solve_rows(rest, basis, point, np.eye(3)[axis], np.asarray(goal, float)[point, axis], sigma0,
                      noise_scale=noise_scale)


def _first_pose(rest, point, direction, value) -> tuple[float, np.ndarray, np.ndarray]:
    """(s, R, t): a first scale and place with R = I from the measurements alone, then the rotation
    that best matches the points completed with that placement where they are not measured."""
    design = np.concatenate([np.einsum("jc,jc->j", direction, rest[point])[:, None], direction], axis=1)
    (s, *t), *_ = np.linalg.lstsq(design, value, rcond=None)
    t = np.array(t)
    if not s > 0:
        s = 1.0
    filled = s * rest + t
    gap = value - np.einsum("jc,jc->j", direction, filled[point])
    np.add.at(filled, point, direction * gap[:, None])
    _, rot, _ = similarity(rest, filled)
    return float(s), rot, t


def _damped_step(step, state, n_view, side, weight, residuals):
    """(the state moved by the largest of step, step/2, ... step/128 that does not raise the
    cost, that fraction); the state itself when none does (a face of negative size is an error)."""
    from ..geometry import rotation
    from .sideview import SideView

    w, s, rot, t, view = state

    def moved(fraction):
        part = fraction * step
        turned_by = rotation(part[4:7], float(np.linalg.norm(part[4:7]))) @ rot
        new_view = view if side is None else SideView(view.a + part[7], view.theta + part[8],
                                                      view.offset + np.array([0.0, part[9]]), view.sign)
        return w + part[7 + n_view:], s + part[0], turned_by, t + part[1:4], new_view

    def cost(w_, s_, rot_, t_, view_):
        _, _, g, sg = residuals(w_, s_, rot_, t_, view_)
        total = float(np.sum(weight[:len(g)] * g * g)) + float(w_ @ w_)
        if side is not None:
            total += float(np.sum(weight[len(g):] * sg * sg)) + (view_.theta / side.turn_sigma) ** 2
        return total

    fraction, now = 1.0, cost(*state)
    for _ in range(8):
        candidate = moved(fraction)
        if candidate[1] > 0 and cost(*candidate) <= now * (1 + 1e-12):
            return candidate, fraction
        fraction *= 0.5
    if not s > 0:
        raise MissingFeaturePointsError("the targets cannot be matched by a face of positive size")
    return state, 0.0


@dataclass(frozen=True)
class SideRows:
    """Measurements on a side photo (sideview.SideView): row j says that point `point[j]`, seen
    on the side photo, lies at `value[j]` along the unit `normal[j]` (side pixels, orthographic)."""

    point: np.ndarray  # (n,)
    normal: np.ndarray  # (n, 2)
    value: np.ndarray  # (n,)
    view: object  # sideview.SideView: where to start; its u offset is held (the depth's origin is free)
    turn_sigma: float = 0.1  # radians: the prior on the nod between the photos


def solve_rows(rest: np.ndarray, basis: np.ndarray, point: np.ndarray, direction: np.ndarray, value: np.ndarray,
               sigma0: float, *, noise_scale: np.ndarray | None = None,
               start: tuple[np.ndarray, float, np.ndarray, np.ndarray] | None = None,
               side: SideRows | None = None):
    """(w, s, R, t, rho), and the side view last when `side` is given, from measurements along
    directions: row j says that point `point[j]` (rest (m, 3), modes basis (m, 3, K)), placed by
    s R (.) + t, lies at `value[j]` along the unit `direction[j]` (a front photo measures x and
    y, a silhouette the outline's normal). `side` adds measurements on a side photo, whose view
    is solved for with the rest.

    `noise_scale` (m,) multiplies sigma0 per point; `start` = (w, s, R, t) continues from an
    earlier solution. Gauss-Newton: weights, scale, place, a small turn and the side view's
    scale, nod and height, all at once, with the prior w ~ N(0, 1), then the Huber weights.
    """
    from scipy.linalg import cho_factor, cho_solve

    rest = np.asarray(rest, float)
    basis = np.asarray(basis, float)
    point = np.asarray(point, np.int64)
    direction = np.asarray(direction, float).reshape(-1, 3)
    value = np.asarray(value, float)
    m, _, k = basis.shape
    per_point = np.ones(m) if noise_scale is None else np.asarray(noise_scale, float)
    if len(point) + (0 if side is None else len(side.point)) < 4:
        raise MissingFeaturePointsError("fitting identity modes needs at least 4 measured coordinates")
    rho = np.ones(m)
    if start is None:
        w = np.zeros(k)
        s, rot, t = _first_pose(rest, point, direction, value)
    else:
        w, s, rot, t = (np.array(start[0], float), float(start[1]), np.array(start[2], float),
                        np.array(start[3], float))
    view = None if side is None else side.view
    n_view = 0 if side is None else 3  # a, theta, v offset
    size = 7 + n_view + k
    profile_map = None if side is None else np.array([[0.0, 0.0, side.view.sign], [0.0, -1.0, 0.0]])  # q -> m

    def residuals(w, s, rot, t, view):
        shaped = rest + basis @ w
        q = s * shaped @ rot.T + t
        gaps = value - np.einsum("jc,jc->j", direction, q[point])
        side_gaps = None
        if side is not None:
            seen = view.a * (q[side.point] @ profile_map.T) @ view.turn().T + view.offset
            side_gaps = side.value - np.einsum("jc,jc->j", side.normal, seen)
        return shaped, q, gaps, side_gaps

    for round_ in range(ROUNDS):
        shaped, q, gaps, side_gaps = residuals(w, s, rot, t, view)
        turned = q - t  # s R shaped
        rotated_basis = np.einsum("ij,mjk->mik", rot, basis)  # R A, (m, 3, K)

        def model_columns(pts, dirs):
            """Columns (s, t, turn, [view], w) of rows measuring dirs . q[pts]."""
            return np.concatenate([np.einsum("jc,jc->j", dirs, (turned[pts] / s))[:, None], dirs,
                                   np.cross(turned[pts], dirs), np.zeros((len(pts), n_view)),
                                   s * np.einsum("jc,jck->jk", dirs, rotated_basis[pts])], axis=1)

        design = [model_columns(point, direction)]
        resid = [gaps]
        weight = [rho[point] / (sigma0 * s * per_point[point]) ** 2]
        if side is not None:
            turn = view.turn()
            # side pixel = a Rot(theta) M q + offset: d/dq = a M^T Rot^T n
            tilde = view.a * (side.normal @ turn) @ profile_map  # (n, 3)
            cols = model_columns(side.point, tilde)
            flat = q[side.point] @ profile_map.T  # M q, (n, 2)
            spun = flat @ turn.T
            cols[:, 7] = np.einsum("jc,jc->j", side.normal, spun)  # d/da
            quarter = spun @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # Rot(theta + 90 degrees) M q
            cols[:, 8] = view.a * np.einsum("jc,jc->j", side.normal, quarter)  # d/dtheta
            cols[:, 9] = side.normal[:, 1]  # d/d(v offset)
            design.append(cols)
            resid.append(side_gaps)
            weight.append(rho[side.point] / (sigma0 * s * view.a * per_point[side.point]) ** 2)
        design, resid, weight = np.concatenate(design), np.concatenate(resid), np.concatenate(weight)
        normal = design.T @ (design * weight[:, None])
        rhs = design.T @ (resid * weight)
        prior = slice(7 + n_view, size)
        normal[prior, prior] += np.eye(k)
        rhs[prior] -= w
        if side is not None:
            normal[8, 8] += 1.0 / side.turn_sigma ** 2
            rhs[8] -= view.theta / side.turn_sigma ** 2
        # Columns scaled to a unit diagonal. A coordinate nothing measures (the depth of a front
        # photo alone) is held instead of making the system singular, and the turn is damped a
        # little (no bias where it converges, at no turn).
        diag = np.sqrt(np.diag(normal))
        unmeasured = diag <= 1e-12 * diag.max()
        diag[unmeasured] = 1.0
        scaled = normal / np.outer(diag, diag)
        scaled[unmeasured, unmeasured] = 1.0
        scaled[4:7, 4:7] += 1e-6 * np.eye(3)
        step = cho_solve(cho_factor(scaled), rhs / diag) / diag

        # Gauss-Newton's step, halved while it would not lower the cost (or would turn the face
        # inside out): a far start or a turn the linear model misjudges does not throw it off.
        candidate, fraction = _damped_step(step, (w, s, rot, t, view), n_view, side, weight, residuals)
        step = step * fraction
        angle = float(np.linalg.norm(step[4:7]))
        w, s, rot, t, view = candidate
        done = (np.abs(step[7 + n_view:]).max(initial=0.0) < TOLERANCE and abs(step[0]) < TOLERANCE * s
                and angle < TOLERANCE and (side is None or abs(step[7]) < TOLERANCE * view.a))
        _, _, gaps, side_gaps = residuals(w, s, rot, t, view)
        sq = np.bincount(point, gaps * gaps, minlength=m)
        if side is not None:
            sq += np.bincount(side.point, (side_gaps / view.a) ** 2, minlength=m)
        limit = ROBUST * sigma0 * s * per_point
        rho = np.minimum(1.0, limit / np.maximum(np.sqrt(sq), 1e-300))
        if done and round_ > 1:
            break
    if side is None:
        return w, s, rot, t, rho
    return w, s, rot, t, rho, view


def shaped_by(face: FaceModel, modes: Mapping[str, np.ndarray], w: np.ndarray, near: int = 8) -> FaceModel:
    """`face` with identity weights `w` on `modes` (part -> (K, n, 3)); its free feature points (on no
    vertex: a head pivot, the hair's thickness over the crown) move as their `near` nearest vertices do."""
    from scipy.spatial import cKDTree

    if not modes or not len(w):
        return face
    vertices = {name: part.vertices + np.tensordot(w, modes[name], axes=1) for name, part in face.parts.items()
                if name in modes}
    free = {k: fp.position for k, fp in face.feature_points.items() if fp.part is None}
    positions = {}
    if free and vertices:
        rest = np.concatenate([face.parts[name].vertices for name in vertices])
        moved = np.concatenate(list(vertices.values()))
        _, nearest = cKDTree(rest).query(np.array(list(free.values())), k=min(near, len(rest)))
        nearest = nearest.reshape(len(free), -1)
        shift = (moved[nearest] - rest[nearest]).mean(axis=1)
        positions = {k: p + d for (k, p), d in zip(free.items(), shift)}
    return face.deformed(vertices, positions, name=face.name)


def fit_identity(face: FaceModel, targets: Mapping[str, object], modes: Mapping[str, np.ndarray], *,
                 measured: Mapping[str, object] | None = None, noise: float | None = None) -> IdentityFit:
    """The identity (weights of `modes`, part -> (K, n, 3)) and pose that best explain `targets`.

    `measured` says, per feature point, which of its target's x, y, z are measured (default: all).
    """

    ids, goal, mask, _ = parse_targets(face, targets, measured)
    on_vertex = [i for i, k in enumerate(ids) if face.feature_points[k].part in modes]
    if len(on_vertex) < 3:
        raise MissingFeaturePointsError("fitting identity modes needs at least 3 targets on vertices the modes move")
    fps = [face.feature_points[ids[i]] for i in on_vertex]
    rest = np.array([fp.position for fp in fps])
    basis = np.stack([modes[fp.part][:, fp.vertex] for fp in fps], axis=0).transpose(0, 2, 1).astype(float)
    sigma0 = (NOISE if noise is None else noise) * eye_separation(face)
    w, s, rot, t, rho = solve_identity(rest, basis, goal[on_vertex], mask[on_vertex], sigma0)
    shaped = shaped_by(face, modes, w)
    kept = [ids[i] for i in on_vertex]
    predicted = s * np.array([shaped.feature_point(k) for k in kept]) @ rot.T + t
    return IdentityFit(w, shaped, s, rot, t, kept, predicted, rho)
