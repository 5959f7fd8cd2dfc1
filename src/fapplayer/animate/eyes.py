"""The eyeballs: each eye's parts turn about its sphere's centre, move forward by thrust, and a
part named "pupil" dilates.

Dilation works across the eye's front about its axis (centre to the pupil's middle): at
distance rho from the axis, the pupil (rho <= p, p its radius) scales to p' = p + value x
IRISD / 2 and the iris between p and its outer radius R is squeezed linearly into p'..R, so
the limbus and the sclera stay put and the iris never overlaps the pupil.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..face import FaceModel
from ..geometry import fit_sphere, rotation
from ..mpeg4 import FAPS
from .fap_numbers import EYE_FAPS

EYE_ROLES = {"l": "left_eye", "r": "right_eye"}
_UNTURNED = np.eye(3)  # an eye neither yawed nor pitched (read, never written)


def eyeballs(face: FaceModel) -> dict[str, tuple[np.ndarray, float]]:
    """Eyeball sphere (centre, radius) per side: fitted to the largest part of that eye's role."""
    eyes = {}
    for side, role in EYE_ROLES.items():
        parts = face.parts_with_role(role)
        if parts:
            ball = max(parts, key=lambda p: len(p.vertices))
            eyes[side] = fit_sphere(ball.vertices)
    return eyes


@dataclass(frozen=True)
class PupilField:
    """The vertices of an eye part across the pupil and iris: where dilation moves them."""

    idx: np.ndarray  # vertices in front of the centre, within the iris's outer radius
    unit: np.ndarray  # (k, 3) unit vectors away from the eye's axis
    rho: np.ndarray  # (k,) distance from the axis
    pupil: float  # the pupil's radius p
    iris: float  # the iris's outer radius R


@dataclass(frozen=True)
class EyePart:
    """One part of an eye's role, as it turns with its eyeball."""

    side: str
    out: np.ndarray  # the part's view into the pose buffer
    rel: np.ndarray  # neutral vertices relative to the eyeball's centre
    pupil: PupilField | None
    neutral: np.ndarray


class Eyeballs:
    """The eyes' parts, set up once per face; `move` places them for a frame."""

    def __init__(self, face: FaceModel, eyes: dict[str, tuple[np.ndarray, float]], parts: dict[str, np.ndarray]):
        self.face = face
        self.eyes = eyes
        fapu = face.fapu
        self._au = fapu.AU
        self._irisd = fapu.IRISD
        self._thrust_units = {side: np.asarray(FAPS[f.thrust - 1].direction, float) * fapu.unit(FAPS[f.thrust - 1].fapu)
                              for side, f in EYE_FAPS.items()}
        self.parts: list[EyePart] = []
        #: Per side with a pupil part: the pupil's diameter (the eye can dilate).
        self.pupil_diameter: dict[str, float] = {}
        for side, (centre, _) in eyes.items():
            eye_parts = face.parts_with_role(EYE_ROLES[side])
            pupils = [p for p in eye_parts if "pupil" in p.name.lower()]
            field = None
            if pupils:
                axis = pupils[0].vertices.mean(axis=0) - centre
                axis /= np.linalg.norm(axis)
                rho_of = _distance_from_axis(centre, axis)
                p = float(rho_of(pupils[0].vertices).max())
                irises = [q for q in eye_parts if "iris" in q.name.lower()]
                big = float(max(rho_of(q.vertices).max() for q in irises)) if irises else 2.0 * p
                self.pupil_diameter[side] = 2.0 * p
                field = (axis, rho_of, p, big)
            for part in eye_parts:
                rel = part.vertices - centre
                pupil = None
                if field is not None:
                    axis, rho_of, p, big = field
                    rho = rho_of(part.vertices)
                    front = (rel @ axis > 0) & (rho < big)
                    if front.any():
                        off = rel - np.outer(rel @ axis, axis)
                        unit = np.divide(off, rho[:, None], out=np.zeros_like(off), where=rho[:, None] > 1e-12)
                        pupil = PupilField(np.flatnonzero(front), unit[front], rho[front], p, big)
                self.parts.append(EyePart(side, parts[part.name], rel, pupil, part.vertices))

    def faps(self) -> set[int]:
        """The FAPs these eyes can show: yaw, pitch and thrust of each eyeball, dilation with a pupil."""
        out: set[int] = set()
        for side, f in EYE_FAPS.items():
            if side in self.eyes:
                out |= {f.yaw, f.pitch, f.thrust}
                if side in self.pupil_diameter:
                    out.add(f.dilate)
        return out

    def move(self, v: np.ndarray) -> dict[str, np.ndarray]:
        """Place every eye part for FAP values `v`; returns each eyeball's centre this frame."""
        transforms, centres = {}, {}
        for side, (centre, _) in self.eyes.items():
            f = EYE_FAPS[side]
            if v[f.yaw - 1] or v[f.pitch - 1]:  # most frames turn no eye: no rotation to build
                r = rotation(FAPS[f.yaw - 1].direction, v[f.yaw - 1] * self._au) @ rotation(
                    FAPS[f.pitch - 1].direction, v[f.pitch - 1] * self._au)
            else:
                r = _UNTURNED
            c = centre + self._thrust_units[side] * v[f.thrust - 1]
            transforms[side] = (r, c)
            centres[side] = c
        for part in self.parts:
            r, c = transforms[part.side]
            f = EYE_FAPS[part.side]
            dilate = v[f.dilate - 1] if part.pupil is not None else 0.0
            if not (dilate or v[f.yaw - 1] or v[f.pitch - 1] or v[f.thrust - 1]):
                np.copyto(part.out, part.neutral)  # at rest, bit-exact
                continue
            if dilate:
                field = part.pupil
                p, big, rho = field.pupil, field.iris, field.rho
                p_new = min(max(p + 0.5 * dilate * self._irisd, 0.05 * p), 0.95 * big)
                new = np.where(rho <= p, rho * (p_new / p), p_new + (rho - p) * (big - p_new) / (big - p))
                moved = part.rel.copy()
                moved[field.idx] += field.unit * (new - rho)[:, None]
                np.matmul(moved, r.T, out=part.out)
            else:
                np.matmul(part.rel, r.T, out=part.out)
            np.add(part.out, c, out=part.out)
        return centres


def _distance_from_axis(centre: np.ndarray, axis: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """rho(v): each vertex's distance from the line through `centre` along unit `axis`."""
    def rho_of(v: np.ndarray) -> np.ndarray:
        rel = v - centre
        return np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    return rho_of
