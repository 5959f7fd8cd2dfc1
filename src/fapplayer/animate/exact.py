"""The standard's axes, exact: a sent FAP defines its feature point's displacement along its own
axis, alone or combined, and anatomy decides only what no sent FAP defines.

"Sent" is the stream's mask (a FAP transmitted in this frame or held from an earlier one, or
filled from its partner by the fill options, or given by a FAP 1/FAP 2 profile); a caller that
gives no mask sends the FAPs whose value is not 0 (`sent_faps`).

Per frame, after the controls' displacements are known (the FAPs, the anatomy of the open axes)
and the jaw's motion: each control is taken to where it will end after the jaw
turns the skin by its share (a control on the chin turns fully, one on the cheek in part, one on
the upper lip not at all), its sent axes are set exactly, the lips' stops act there, and the
control's displacement before the turn is solved back from it. So the chin lands where 3, 14 and
15 put it, and a point the jaw carries gets on its own axes just the chin's displacement plus its
own FAPs (the lower-lip and chin FAPs are relative to the jaw), never the extra drop the jaw's
lever would give a lip ahead of the chin; where its own FAP is not sent, the chin's displacement
plus what anatomy adds (the chin's boss following a lip pulled down, which would otherwise fold
over it); a corner sent up stays up however far the jaw opens.
"""
from __future__ import annotations

import numpy as np

from ..mpeg4 import FAPS, N_FAPS
from . import kernels
from .controls import control_root
from .fap_numbers import JAW_FAPS, OPEN_JAW
from .jaw import Jaw, JawMotion
from .lowlevel import JAW_CARRIED
from .rig import Rig


def sent_faps(values: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(68,) bool: the mask where given, else the FAPs whose value is not 0."""
    if mask is None:
        return np.asarray(values) != 0
    return np.asarray(mask, bool).reshape(N_FAPS).copy()


def _axis(direction) -> int:
    return int(np.argmax(np.abs(direction)))


class ExactAxes:
    """Which axes of which first-level control the sent FAPs define, set up once per face."""

    def __init__(self, rig: Rig, jaw: Jaw, shares: np.ndarray | None, fapu):
        n = len(rig.controls)
        self.rest = rig.controls
        # axis_faps[c, a, k]: FAP k+1 defines axis a of control c when sent (its own FAP, or for
        # a point the jaw carries the jaw's FAP on an axis the point has a FAP of its own on).
        axis_faps = np.zeros((n, 3, N_FAPS), bool)
        jaw_faps = np.zeros((n, 3, N_FAPS), bool)
        carried = np.zeros(n, bool)
        jaw_axis = {_axis(FAPS[k - 1].direction): k for k in JAW_FAPS}
        for j, cid in enumerate(rig.control_ids):
            c, root = int(rig.control_of[j]), control_root(cid)
            own = [f for f in FAPS if f.kind == "translation" and f.feature_point == root]
            for f in own:
                axis_faps[c, _axis(f.direction), f.number - 1] = True
            if root in JAW_CARRIED:
                carried[c] = True
                for f in own:
                    a = _axis(f.direction)
                    if a in jaw_axis and f.number != jaw_axis[a]:
                        jaw_faps[c, a, jaw_axis[a] - 1] = True
        self._n_axes = n * 3
        self._own_rows, self._own_faps = np.nonzero(axis_faps.reshape(n * 3, N_FAPS))
        # A point the jaw carries whose own FAP on an axis is not sent still goes exactly as far as
        # the chin on it (the jaw's lever gives it no more), with anatomy's share on top.
        self._jaw_rows, self._jaw_faps = np.nonzero(jaw_faps.reshape(n * 3, N_FAPS))
        self.carried = carried
        # The jaw's share at each control that has a vertex (0 for free controls and without a hinge).
        self.share = np.zeros(n)
        if shares is not None and jaw.hinge is not None:
            for j, cid in enumerate(rig.control_ids):
                i = rig.control_vertex.get(cid)
                if i is not None:
                    self.share[int(rig.control_of[j])] = shares[i]
        self.turned = np.flatnonzero(self.share > 0)
        self.hinge = jaw.hinge
        self._soft = np.asarray(FAPS[OPEN_JAW - 1].direction, float) * fapu.unit(FAPS[OPEN_JAW - 1].fapu)
        self._final = np.zeros((n, 3))
        self._target = np.zeros((n, 3))
        self._no_shift = np.zeros(3)

    def _sent(self, sent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # The few (axis, FAP) pairs as index arrays: a bool matrix product cast both to float a frame.
        own = np.zeros(self._n_axes, bool)
        own[self._own_rows[sent[self._own_faps]]] = True
        jaw = np.zeros(self._n_axes, bool)
        jaw[self._jaw_rows[sent[self._jaw_faps]]] = True
        own = own.reshape(-1, 3)
        return own, jaw.reshape(-1, 3) & ~own

    def chin_motion(self, jaw: JawMotion, v: np.ndarray) -> np.ndarray:
        """(3,) the chin's (2.1's) displacement this frame: where the jaw's turn takes it, and
        with the teeth shut its soft tissue's (soft_chin). Zero without a hinge: the jaw's
        translation is then in the controls' displacements already."""
        if self.hinge is None:
            return np.zeros(3)
        chin = self.hinge.chin
        return jaw.rotation @ chin + jaw.translation - chin + self.soft_chin(v)

    def soft_chin(self, v: np.ndarray) -> np.ndarray:
        """(3,) the chin's soft tissue's displacement with the teeth shut: raised by open_jaw
        below 0 over a hinge (the turn cannot close the jaw further). The points the jaw carries
        take it on their own axes through the chin's motion; the DFFD spreads it."""
        if self.hinge is None or v[OPEN_JAW - 1] >= 0:
            return np.zeros(3)
        return self._soft * min(v[OPEN_JAW - 1], 0.0)

    def final(self, dq: np.ndarray, jaw: JawMotion, out: np.ndarray) -> np.ndarray:
        """Where each control ends after the skin's jaw turn: rest + dq, turned by its share
        (kernels.turn_share, as Jaw.turn_skin turns the skin)."""
        np.add(self.rest, dq, out=out)
        if self.hinge is not None and len(self.turned) and (jaw.angle or jaw.shift.any()):
            kernels.turn_share(out, self.turned, self.share[self.turned], self.hinge.pivot, self.hinge.axis,
                               jaw.angle, jaw.shift)
        return out

    def before_turn(self, final: np.ndarray, jaw: JawMotion, out: np.ndarray) -> np.ndarray:
        """The displacements (before the turn) that put the controls at `final`: the share of the
        shift taken off, then the turn undone."""
        if self.hinge is not None and len(self.turned) and (jaw.angle or jaw.shift.any()):
            np.copyto(out, final)
            share = self.share[self.turned]
            out[self.turned] -= share[:, None] * jaw.shift
            kernels.turn_share(out, self.turned, share, self.hinge.pivot, self.hinge.axis, -jaw.angle, self._no_shift)
            out -= self.rest
        else:
            np.subtract(final, self.rest, out=out)
        return out

    def resolve(self, dq: np.ndarray, own: np.ndarray, v: np.ndarray, sent: np.ndarray, jaw: JawMotion,
                stop=None) -> np.ndarray:
        """Set every control's sent axes exactly (in place on dq, the displacements before the
        jaw's turn): `own`, its own FAPs' displacement (PointMotion's), plus the chin's for a
        point the jaw carries; anatomy's additions in dq stay on the other axes.
        `stop(final, jaw, dq, exact)`, if given, then acts on the final positions (the lips'
        stops; dq still the displacements before exactness, exact the sent axes).
        Returns the (controls, 3) final positions."""
        by_own, by_jaw = self._sent(sent)
        exact = by_own | by_jaw
        final = self.final(dq, jaw, self._final)
        target = self._target
        np.add(self.rest, own, out=target)
        if self.carried.any():
            target[self.carried] += self.chin_motion(jaw, v)
        # Where only the jaw's FAP defines the axis, anatomy's additions (dq beyond own) stay.
        target[by_jaw] += (dq - own)[by_jaw]
        final[exact] = target[exact]
        if stop is not None:
            stop(final, jaw, dq, exact)
        self.before_turn(final, jaw, dq)
        return final
