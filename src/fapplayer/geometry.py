"""Geometry every stage may use: rotation matrices (the one formula: VRML transforms, eyes and
head, camera views), the least-squares sphere (eyeballs), farthest-point sampling (controls) and
the smoothstep fade (the one answer for a smooth 0 -> 1 ramp).

Our own closed form rather than `scipy.spatial.transform.Rotation`: the animator builds a few
per frame, and scipy's object costs about three times as much for one matrix (70 against 24 µs).
"""
from __future__ import annotations

import numpy as np


def rotation(axis, angle: float) -> np.ndarray:
    """3x3 matrix of a right-handed turn by `angle` radians about `axis` (any length; zero: no turn)."""
    axis = np.asarray(axis, float)
    norm = float(np.linalg.norm(axis))
    if norm == 0.0:
        return np.eye(3)  # VRML writers emit "0 0 0 0" (or an angle with no axis) for "no rotation"
    x, y, z = axis / norm
    c, s = np.cos(angle), np.sin(angle)
    t = 1.0 - c
    return np.array([
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ])

def axis_angle(r: np.ndarray) -> tuple[float, np.ndarray]:
    """(angle in [0, pi], unit axis) of a rotation matrix: `rotation`'s inverse (axis x for no turn)."""
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = 0.5 * float(np.linalg.norm(w))
    c = 0.5 * (float(np.trace(r)) - 1.0)
    angle = float(np.arctan2(s, c))
    if s < 1e-12:
        if c > 0:
            return 0.0, np.array([1.0, 0.0, 0.0])
        # A half turn: the axis is the column of r + I with the largest norm.
        m = r + np.eye(3)
        k = int(np.argmax(np.linalg.norm(m, axis=0)))
        return angle, m[:, k] / np.linalg.norm(m[:, k])
    return angle, w / (2.0 * s)


def fit_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares sphere through points (n>=4, not coplanar): (centre (3,), radius)."""
    p = np.asarray(points, float)
    # |p|^2 = 2 c.p + (r^2 - |c|^2) is linear in (c, r^2 - |c|^2).
    a = np.column_stack([2.0 * p, np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(a, (p * p).sum(axis=1), rcond=None)
    centre = sol[:3]
    return centre, float(np.sqrt(sol[3] + centre @ centre))

def farthest_points(points: np.ndarray, count: int, avoid: np.ndarray, min_gap: float) -> np.ndarray:
    """Indices of up to `count` well-spread points, none within min_gap of `avoid` or each other."""
    if len(points) == 0 or count <= 0:
        return np.zeros(0, int)
    d = np.full(len(points), np.inf)
    if len(avoid):
        for a in avoid:
            np.minimum(d, np.linalg.norm(points - a, axis=1), out=d)
    start = int(np.argmin(np.linalg.norm(points - points.mean(axis=0), axis=1)))
    chosen = []
    if d[start] >= min_gap:
        chosen.append(start)
        np.minimum(d, np.linalg.norm(points - points[start], axis=1), out=d)
    while len(chosen) < count:
        i = int(np.argmax(d))
        if d[i] < min_gap:
            break
        chosen.append(i)
        np.minimum(d, np.linalg.norm(points - points[i], axis=1), out=d)
    return np.array(sorted(chosen), int)


def smoothstep(t: np.ndarray) -> np.ndarray:
    """3t^2 - 2t^3 of t clipped to [0, 1]: 0 below 0, 1 above 1, flat at both ends."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)
