"""Geometry every stage may use: rotation matrices (the one formula: VRML transforms, eyes and
head, camera views), the least-squares sphere (eyeballs), farthest-point sampling (controls) and
the smoothstep fade (the one answer for a smooth 0 -> 1 ramp).

Our own closed form rather than `scipy.spatial.transform.Rotation`: the animator builds a few
per frame, and scipy's object costs about three times as much for one matrix (70 against 24 µs).
"""
from __future__ import annotations

import numpy as np


def _turn(axis, c, s):
    """The entries (rows of three) of a turn with cosine c and sine s about `axis` (unit): the one
    rotation formula, for scalars or arrays of angles alike."""
    x, y, z = axis
    t = 1.0 - c
    return ((c + x * x * t, x * y * t - z * s, x * z * t + y * s),
            (y * x * t + z * s, c + y * y * t, y * z * t - x * s),
            (z * x * t - y * s, z * y * t + x * s, c + z * z * t))


def _unit(axis) -> np.ndarray | None:
    axis = np.asarray(axis, float)
    norm = float(np.linalg.norm(axis))
    return None if norm == 0.0 else axis / norm  # VRML writers emit "0 0 0 0" for "no rotation"


def rotation(axis, angle: float) -> np.ndarray:
    """3x3 matrix of a right-handed turn by `angle` radians about `axis` (any length; zero: no turn)."""
    unit = _unit(axis)
    if unit is None:
        return np.eye(3)
    return np.array(_turn(unit, np.cos(angle), np.sin(angle)))


def rotations(axis, angles) -> np.ndarray:
    """(n, 3, 3) matrices of right-handed turns by each of `angles` (radians) about one `axis`."""
    angles = np.asarray(angles, float).reshape(-1)
    unit = _unit(axis)
    if unit is None:
        return np.broadcast_to(np.eye(3), (len(angles), 3, 3)).copy()
    return np.stack([np.stack(row, -1) for row in _turn(unit, np.cos(angles), np.sin(angles))], -2)


def rotation_angle(r: np.ndarray) -> np.ndarray:
    """The angle in [0, pi] of each rotation matrix of `r` (..., 3, 3) (`axis_angle`'s, for many)."""
    r = np.asarray(r, float)
    w = np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], -1)
    return np.arctan2(0.5 * np.linalg.norm(w, axis=-1), 0.5 * (np.trace(r, axis1=-2, axis2=-1) - 1.0))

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


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Barycentric weights (..., 3) of the point of each triangle (a, b, c) nearest to p (broadcast),
    by the Voronoi regions of the triangle: its corners, then its edges, then its inside."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.sum(ab * ap, -1), np.sum(ac * ap, -1)
    bp = p - b
    d3, d4 = np.sum(ab * bp, -1), np.sum(ac * bp, -1)
    cp = p - c
    d5, d6 = np.sum(ab * cp, -1), np.sum(ac * cp, -1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    shape = np.broadcast(d1, d3).shape
    out = np.zeros(shape + (3,))
    done = np.zeros(shape, bool)

    def take(mask, u, v, w):
        nonlocal done
        mask = mask & ~done
        out[mask] = np.stack([u, v, w], -1)[mask] if np.ndim(u) else np.array([u, v, w])
        done = done | mask

    tiny = 1e-300
    take((d1 <= 0) & (d2 <= 0), 1.0, 0.0, 0.0)  # vertex regions
    take((d3 >= 0) & (d4 <= d3), 0.0, 1.0, 0.0)
    take((d6 >= 0) & (d5 <= d6), 0.0, 0.0, 1.0)
    t = d1 / np.where(np.abs(d1 - d3) > tiny, d1 - d3, tiny)  # edge ab
    take((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t, t, np.zeros_like(t))
    t = d2 / np.where(np.abs(d2 - d6) > tiny, d2 - d6, tiny)  # edge ac
    take((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t, np.zeros_like(t), t)
    num, den = d4 - d3, (d4 - d3) + (d5 - d6)
    t = num / np.where(np.abs(den) > tiny, den, tiny)  # edge bc
    take((va <= 0) & (num >= 0) & ((d5 - d6) >= 0), np.zeros_like(t), 1 - t, t)
    total = va + vb + vc
    total = np.where(np.abs(total) > tiny, total, tiny)
    take(np.ones(shape, bool), va / total, vb / total, vc / total)  # inside
    return out
