"""Where a side photo (a 90-degree profile) sees the head: its place, scale and in-plane turn
against the front photo's pixel space, found from the head's outline.

In front-pixel space q = (u, -v, depth towards the front camera), a profile camera sees the
plane (z, y): a point's profile coordinates are m = (sign z, -y), `sign` +1 when the face looks
towards +u on the side photo. The side photo shows them orthographically as

    side pixel = a Rot(theta) m + offset

a the side photo's scale against the front's, theta the head's nod between the two photos (a
turn about the side camera's axis), offset where the head stands. Feature points marked on the
side photo can be mislabelled (a profile's bumps and hollows are easily taken one for another),
so the place is found from the whole outline: the head's profile curve (the middle of the
head, `outline.rim_outline`) matched to the photo's silhouette by iterative closest
points, started from the nose tip (the most forward point, which is found reliably) at several
scales, keeping the best.
"""
from __future__ import annotations

from dataclasses import dataclass

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .cameras import Camera
    from .outline import Outline


@dataclass(frozen=True)
class SideView:
    """side pixel (orthographic) = a Rot(theta) (sign q_z, -q_y) + offset."""

    a: float
    theta: float
    offset: np.ndarray  # (2,)
    sign: float

    def turn(self) -> np.ndarray:
        """Rot(theta), (2, 2)."""
        c, s = np.cos(self.theta), np.sin(self.theta)
        return np.array([[c, -s], [s, c]])

    def profile(self, q: np.ndarray) -> np.ndarray:
        """(n, 2) profile coordinates m = (sign z, -y) of q-points (n, 3)."""
        q = np.asarray(q, float).reshape(-1, 3)
        return np.stack([self.sign * q[:, 2], -q[:, 1]], axis=1)

    def pixels(self, q: np.ndarray) -> np.ndarray:
        """(n, 2) orthographic side pixels of q-points (n, 3)."""
        return self.shown(self.profile(q))

    def shown(self, m: np.ndarray) -> np.ndarray:
        """(n, 2) orthographic side pixels of profile coordinates m (n, 2)."""
        return self.a * np.asarray(m, float).reshape(-1, 2) @ self.turn().T + self.offset

    def back(self, pixels: np.ndarray) -> np.ndarray:
        """(n, 2) profile coordinates m of orthographic side pixels: `pixels`'s inverse."""
        return (np.asarray(pixels, float).reshape(-1, 2) - self.offset) @ self.turn() / self.a


def similarity_2d(source: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None, *,
                  turn: bool = True) -> tuple[float, float, np.ndarray]:
    """(a, theta, offset) minimising sum w |a Rot(theta) source + offset - target|^2 (no mirror);
    theta = 0 unless `turn`."""
    src, dst = np.asarray(source, float), np.asarray(target, float)
    w = np.ones(len(src)) if weights is None else np.asarray(weights, float)
    w = w / w.sum()
    mu_s, mu_t = w @ src, w @ dst
    x, y = src - mu_s, dst - mu_t
    # With complex numbers: minimise the weighted |z x_complex - y_complex|, z = a e^{i theta}.
    xs, ys = x[:, 0] + 1j * x[:, 1], y[:, 0] + 1j * y[:, 1]
    z = np.sum(w * np.conj(xs) * ys) / max(float(np.sum(w * np.abs(xs) ** 2)), 1e-300)
    a, theta = (float(np.abs(z)), float(np.angle(z))) if turn else (max(float(z.real), 1e-12), 0.0)
    c, s = np.cos(theta), np.sin(theta)
    turn = np.array([[c, -s], [s, c]])
    return a, theta, mu_t - a * turn @ mu_s


def refine(view: SideView, model_m: np.ndarray, across: np.ndarray, outline: Outline | None, camera: Camera,
           reach: float, *, named_m: np.ndarray | None = None, named_across: np.ndarray | None = None,
           named_px: np.ndarray | None = None, named_weight: np.ndarray | float | None = None, rounds: int = 12,
           turn: bool = False) -> tuple[SideView, float]:
    """`view` improved by iterative closest points: the profile coordinates `model_m` (n, 2) of
    the head's profile curve onto the outline (photos.Outline), and `named_m` (k, 2) onto
    side-photo pixels `named_px`. `across` (n,) and `named_across` (k,) are the points' depths
    towards the side camera from the head's centre, in front pixels, for `camera`'s
    perspective; `reach` (side pixels) the farthest match. Returns the view and the mean
    distance (side pixels, each capped at `reach`) of the curve from the outline, as measured in
    the last round, before its own small update (the rounds end when a view moves no more). The nod stays
    as it is unless `turn` (a start is found without one: the curve alone would fit it to any
    difference of shape)."""
    has_named = named_m is not None and len(named_m)
    cost = np.inf
    for _ in range(rounds):
        src, dst, weights = [], [], []
        if outline is not None:
            depth = view.a * np.asarray(across, float)
            seen = camera.perspective(view.shown(model_m), depth)
            distance, normal, inside = outline.at(seen)
            ok = inside & (np.abs(distance) < reach)
            cost = float(np.mean(np.where(ok, np.minimum(np.abs(distance), reach), reach)))
            if ok.sum() < 3:
                break
            goal = camera.orthographic(seen - distance[:, None] * normal, depth)
            src, dst = [model_m[ok]], [goal[ok]]
            weights = [np.minimum(1.0, 2.0 / np.maximum(np.abs(distance[ok]), 1e-9))]  # Huber, 2 pixels
        if has_named:
            flat = camera.orthographic(named_px, view.a * np.asarray(named_across, float))
            predicted = view.shown(named_m)
            miss = np.linalg.norm(flat - predicted, axis=1)
            src.append(named_m)
            dst.append(flat)
            weights.append(named_weight * np.minimum(1.0, 2.0 / np.maximum(miss, 1e-9)))
        src = np.concatenate(src)
        a, theta, offset = similarity_2d(src, np.concatenate(dst), np.concatenate(weights), turn=turn)
        moved = abs(a / view.a - 1) + abs(theta - view.theta) + float(np.linalg.norm(offset - view.offset)) / (
            view.a * max(float(np.ptp(src, axis=0).max()), 1e-9))
        view = SideView(a, theta, offset, view.sign)
        if moved < 1e-5:
            break
    return view, cost


def register(model_m: np.ndarray, across: np.ndarray, nose_m: np.ndarray, nose_px: np.ndarray, top_m: float,
             top_px: float, sign: float, outline: Outline | None, camera: Camera, reach: float) -> SideView:
    """The side view that best lays the head's profile curve `model_m` on the outline, tried from
    the nose tip (`nose_m` on the head, `nose_px` on the photo) at scales around the one that
    makes the head's top (`top_m`, profile coordinate -y, and `top_px`, a row) meet the outline's
    (hair makes that one too large, so smaller scales are tried more). `reach` is in front pixels."""
    guess = abs(float(nose_px[1] - top_px) / max(abs(float(nose_m[1] - top_m)), 1e-9))
    best = None
    for factor in np.linspace(0.7, 1.2, 11):
        a = guess * factor
        view = SideView(a, 0.0, np.asarray(nose_px, float) - a * np.asarray(nose_m, float), sign)
        view, cost = refine(view, model_m, across, outline, camera, reach * a)
        if best is None or cost < best[1]:
            best = (view, cost)
    return best[0]
