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
ROUNDS = 200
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
    m, _, k = basis.shape
    measured = np.asarray(measured, bool)
    rows = measured.reshape(-1)
    per_point = np.ones(m) if noise_scale is None else np.asarray(noise_scale, float)
    if rows.sum() < 4:
        raise MissingFeaturePointsError("fitting identity modes needs at least 4 measured coordinates")
    w = np.zeros(k)
    rho = np.ones(m)
    # A first scale and place with R = I, from the measured coordinates alone.
    design = np.concatenate([rest.reshape(-1, 1), np.tile(np.eye(3), (m, 1))], axis=1)[rows]
    (s, *t), *_ = np.linalg.lstsq(design, goal.reshape(-1)[rows], rcond=None)
    t = np.array(t)
    if not s > 0:
        s = 1.0
    rot = np.eye(3)
    for round_ in range(ROUNDS):
        shaped = rest + basis @ w
        filled = np.where(measured, goal, s * shaped @ rot.T + t)
        _, rot, _ = similarity(shaped, filled, rho)
        # (s, t, v = s w) for this rotation: linear least squares with the prior on w = v / s.
        turned_rest = rest @ rot.T  # (m, 3)
        turned_basis = np.einsum("ij,mjk->mik", rot, basis)  # (m, 3, K)
        design = np.concatenate([turned_rest.reshape(-1, 1), np.tile(np.eye(3), (m, 1)),
                                 turned_basis.reshape(3 * m, k)], axis=1)
        sigma = sigma0 * s * np.repeat(per_point, 3)
        weight = (np.sqrt(np.repeat(rho, 3)) / sigma)[rows]
        a = design[rows] * weight[:, None]
        b = goal.reshape(-1)[rows] * weight
        prior = np.zeros((k, 4 + k))
        prior[:, 4:] = np.eye(k) / s
        solution, *_ = np.linalg.lstsq(np.concatenate([a, prior]), np.concatenate([b, np.zeros(k)]), rcond=None)
        s_new, t = float(solution[0]), solution[1:4]
        if not s_new > 0:
            raise MissingFeaturePointsError("the targets cannot be matched by a face of positive size")
        w_new = solution[4:] / s_new
        done = np.abs(w_new - w).max(initial=0.0) < TOLERANCE and abs(s_new - s) < TOLERANCE * s and round_ > 5
        w, s = w_new, s_new
        predicted = s * (rest + basis @ w) @ rot.T + t
        misfit = np.sqrt(np.sum(np.where(measured, goal - predicted, 0.0) ** 2, axis=1))
        limit = ROBUST * sigma0 * s * per_point
        rho = np.minimum(1.0, limit / np.maximum(misfit, 1e-300))
        if done:
            break
    return w, s, rot, t, rho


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
    vertices = {name: part.vertices + np.tensordot(w, modes[name], axes=1) for name, part in face.parts.items()
                if name in modes}
    shaped = face.deformed(vertices, name=face.name)
    kept = [ids[i] for i in on_vertex]
    predicted = s * np.array([shaped.feature_point(k) for k in kept]) @ rot.T + t
    return IdentityFit(w, shaped, s, rot, t, kept, predicted, rho)
