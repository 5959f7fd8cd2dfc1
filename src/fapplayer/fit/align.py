"""The similarity (scale, rotation, translation) that best aligns two point sets (Umeyama 1991)."""
from __future__ import annotations

import numpy as np

from ..errors import MissingFeaturePointsError


def similarity(source: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None
               ) -> tuple[float, np.ndarray, np.ndarray]:
    """(s, R, t) minimising sum w_i |s R source_i + t - target_i|^2, R a proper rotation."""
    source = np.asarray(source, float)
    target = np.asarray(target, float)
    w = np.ones(len(source)) if weights is None else np.asarray(weights, float)
    w = w / w.sum()
    mu_s, mu_t = w @ source, w @ target
    a, b = source - mu_s, target - mu_t
    var_s = float(w @ (a * a).sum(axis=1))
    if var_s == 0.0:
        raise MissingFeaturePointsError("the feature points to align all coincide")
    cov = (b * w[:, None]).T @ a
    u, d, vt = np.linalg.svd(cov)
    sign = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:  # the best orthogonal map would mirror: forbid it
        sign[2, 2] = -1.0
    rotation = u @ sign @ vt
    scale = float(np.trace(np.diag(d) @ sign) / var_s)
    return scale, rotation, mu_t - scale * rotation @ mu_s
