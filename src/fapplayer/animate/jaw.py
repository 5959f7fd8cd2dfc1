"""The jaw: the mandible's motion for a frame's FAPs, the skin's share of it (anatomy.jaw_weights)
and the parts it carries rigidly (lower teeth and gum, the lower row of a "teeth" part).

open_jaw turns the mandible about its hinge (anatomy.jaw_hinge) so that 2.1 drops by value x
MNS; thrust_jaw and shift_jaw translate it. A face without a hinge only translates it, by the
displacement PointMotion gives the jaw.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..face import FaceModel
from ..face.roles import is_mouth_cavity
from ..geometry import rotation
from . import kernels
from .anatomy import JawHinge, jaw_weights, skin_graph
from .fap_numbers import OPEN_JAW, SHIFT_JAW, THRUST_JAW
from .lowlevel import PointMotion
from .rig import Rig
from .rigid import bite_height, lower_row


@dataclass(frozen=True)
class JawMotion:
    """The mandible in one frame: x -> rotation @ x + translation."""

    rotation: np.ndarray  # (3, 3)
    translation: np.ndarray  # (3,)
    angle: float  # the opening angle about the hinge, radians (0 without a hinge)
    shift: np.ndarray  # (3,) the translation that comes on top of the turn (thrust, shift)


@dataclass(frozen=True)
class SkinShare:
    """The deformed vertices that take part of the jaw's motion, and their shares."""

    idx: np.ndarray
    share: np.ndarray


@dataclass(frozen=True)
class TeethRow:
    """A "teeth" part holding both rows: its lower row rides the jaw, the rest stays."""

    out: np.ndarray
    neutral: np.ndarray
    lower: np.ndarray  # bool mask of the lower row


class Jaw:
    """The mandible of one face, set up once per face."""

    def __init__(self, face: FaceModel, rig: Rig, hinge: JawHinge | None, motion: PointMotion,
                 units: np.ndarray, parts: dict[str, np.ndarray]):
        self.face = face
        self.hinge = hinge
        self._motion = motion
        self._units = units
        #: The jaw's share of each deformed vertex (None without a hinge: the skin follows the DFFD).
        self.share: np.ndarray | None = None
        self.skin: SkinShare | None = None
        self.lower_teeth = [(parts[p.name], p.vertices) for p in face.parts_with_role("lower_teeth")]
        both = face.parts_with_role("teeth")
        bite = bite_height(face) if both else 0.0
        self.rows = [TeethRow(parts[p.name], p.vertices, lower_row(p, bite)) for p in both]
        if hinge is None or not len(rig.rest):
            return
        graph, weld = skin_graph(face, rig.parts, rig.slices, rig.rest)
        cavity = np.zeros(len(rig.rest), bool)
        for n in rig.parts:
            if "mouth_cavity" in face.parts[n].regions or is_mouth_cavity(n):
                cavity[rig.slices[n]] = True
        w = jaw_weights(face, rig.rest, graph, weld, rig.regions, hinge, cavity)
        idx = np.flatnonzero(w > 1e-4)
        self.share = w
        self.skin = SkinShare(idx, w[idx])

    def motion(self, v: np.ndarray, sent: np.ndarray | None = None) -> JawMotion:
        """The mandible's motion for FAP values (68,), `sent` (68 bools) saying which were sent.

        open_jaw turns the mandible about the hinge by the angle that lowers 2.1 by value x MNS
        (a value below 0 leaves the teeth shut: the chin's soft tissue rises instead, see
        ExactAxes.soft_chin). A sent thrust_jaw puts
        2.1 exactly at its value along z: the condyles glide by what the turn's own swing lacks;
        one not sent (or `sent` None: the values as they are) translates the jaw by its value on
        top of the natural swing. shift_jaw translates it sideways."""
        if self.hinge is None:
            t = self._motion.jaw(v)
            return JawMotion(np.eye(3), t, 0.0, t)
        opening = v[OPEN_JAW - 1]
        theta = self.hinge.opening_angle(float(opening) * self.face.fapu.MNS) if opening > 0 else 0.0
        shift = self._units[THRUST_JAW - 1] * v[THRUST_JAW - 1] + self._units[SHIFT_JAW - 1] * v[SHIFT_JAW - 1]
        r = rotation(self.hinge.axis, theta) if theta else np.eye(3)
        if theta and sent is not None and sent[THRUST_JAW - 1]:
            # The turn alone swings 2.1 back (and its y is already exact): the glide in depth
            # makes up the difference to where thrust_jaw puts it.
            chin = self.hinge.chin - self.hinge.pivot
            swing = (r @ chin - chin)[2]
            shift = shift.copy()
            shift[2] -= swing
        t = shift + self.hinge.pivot - r @ self.hinge.pivot
        return JawMotion(r, t, theta, shift)

    def turn_skin(self, buffer: np.ndarray, jaw: JawMotion, v: np.ndarray) -> None:
        """The skin takes its share of the jaw's motion (a rotational blend), in place."""
        if self.skin is not None and (jaw.angle or v[THRUST_JAW - 1] or v[SHIFT_JAW - 1]):
            kernels.turn_share(buffer, self.skin.idx, self.skin.share, self.hinge.pivot, self.hinge.axis,
                               jaw.angle, jaw.shift)

    def carry(self, jaw: JawMotion) -> None:
        """Place the lower teeth and gum, and the lower rows of "teeth" parts, on the jaw."""
        for out, neutral in self.lower_teeth:
            np.copyto(out, neutral)
            kernels.affine(out, jaw.rotation, jaw.translation)
        for row in self.rows:
            np.copyto(row.out, row.neutral)
            row.out[row.lower] = row.neutral[row.lower] @ jaw.rotation.T + jaw.translation
