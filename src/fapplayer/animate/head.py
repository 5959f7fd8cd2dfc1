"""The head: pitch, yaw and roll (FAPs 48-50) turn everything about feature point 7.1 (estimated
where the face lacks it), R = yaw . pitch . roll; the neck takes only its share of the turn
(anatomy.neck_shares), so it twists rather than swings. Parts that move with the head only
(upper teeth, "other" and hidden parts) are held at rest before the turn."""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..face import FaceModel
from ..geometry import axis_angle
from ..mpeg4.faps import head_rotation
from . import kernels
from .anatomy import neck_shares
from .fap_numbers import HEAD_PITCH, HEAD_ROLL, HEAD_YAW

#: Roles of the parts that move with the head only.
RIGID_ROLES = ("upper_teeth", "other", "hidden")


def head_pivot(face: FaceModel, warn: Callable[[str], None]) -> np.ndarray:
    """Feature point 7.1, or an estimate of the top of the spine (said once through `warn`)."""
    fps = face.feature_points
    if "7.1" in fps:
        return np.asarray(fps["7.1"].position, float)
    # The top of the spine sits about level with the nose-to-mouth middle, on the midline,
    # a little behind the ears (or behind the middle of the head without ears).
    skin = [p.vertices for p in face.parts.values() if p.role == "skin"] or [p.vertices for p in face.parts.values()]
    skin = np.concatenate(skin)
    lo, hi = skin.min(axis=0), skin.max(axis=0)
    x = np.mean([fps[p].position[0] for p in ("3.5", "3.6") if p in fps]) if any(
        p in fps for p in ("3.5", "3.6")) else 0.5 * (lo[0] + hi[0])
    ys = [fps[p].position[1] for p in ("9.15", "2.2") if p in fps]
    y = float(np.mean(ys)) if ys else 0.5 * (lo[1] + hi[1])
    ears = [fps[p].position[2] for p in ("10.1", "10.2") if p in fps]
    z = (float(np.mean(ears)) if ears else 0.5 * (lo[2] + hi[2])) - 0.1 * (hi[2] - lo[2])
    pivot = np.array([x, y, z])
    warn(f"face {face.name!r} has no feature point 7.1; head rotations turn about "
         f"an estimated top of the spine at {np.round(pivot, 3).tolist()}")
    return pivot


class Head:
    """The head's turn, set up once per face."""

    def __init__(self, face: FaceModel, rest: np.ndarray, pivot: np.ndarray, parts: dict[str, np.ndarray]):
        self.pivot = pivot
        #: Per deformed vertex: its share of a head turn.
        self.neck_share = neck_shares(face, rest, pivot)
        neck = np.flatnonzero(self.neck_share < 1.0)
        self._neck, self._neck_back = neck, self.neck_share[neck] - 1.0
        self._no_shift = np.zeros(3)
        self.rigid = [(parts[p.name], p.vertices) for p in face.parts.values() if p.role in RIGID_ROLES]

    def hold_rigid(self) -> None:
        """Parts that move with the head only back at rest (the turn then carries them)."""
        for out, neutral in self.rigid:
            np.copyto(out, neutral)

    def turn(self, buffer: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Turn the whole buffer by the head FAPs in `v`, the neck by its share; returns (R, t)."""
        pitch, yaw, roll = v[HEAD_PITCH - 1], v[HEAD_YAW - 1], v[HEAD_ROLL - 1]
        if not (pitch or yaw or roll):
            return np.eye(3), np.zeros(3)
        r = head_rotation(pitch, yaw, roll)
        t = self.pivot - r @ self.pivot
        kernels.affine(buffer, r, t)
        if len(self._neck):
            # The neck turns by only its share of the head's angle, about the same axis (it
            # twists): turned back by (1 - share) x the angle.
            angle, axis = axis_angle(r)
            if angle:
                kernels.turn_share(buffer, self._neck, self._neck_back, self.pivot, axis, angle, self._no_shift)
        return r, t
