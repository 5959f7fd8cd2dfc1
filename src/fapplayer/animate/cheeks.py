"""The cheeks: a puff inflates the cheek as a dome, not as a bump round its feature point.

A puff FAP (39, 40) moves 5.1 (5.2) out along x; beyond what the mouth's corner carries it
(openaxes' puff rule), the cheek is puffed, and openaxes moves the point along the skin's
normal. The DFFD alone would spread that only to the point's natural neighbours: the cheekbone
(5.3), the corner and the jaw line pin it, and the cheek shows a lump. Air inflates the whole
buccal region: here every skin vertex within PUFF_REACH MW0 of the point along the skin (none on
the lips, lids or skull) takes w x the point's bulge per unit puff along its own normal, with w =
smoothstep(1 - d / reach), faded in over PUFF_EDGE MW0 from the lips and lids and NOSE_EDGE
from the nose's wings and base. So the sent axis stays exact, the field's value at
every first-level control is taken off that control's displacement before the DFFD: at each
control, DFFD plus field is the control's own displacement; between them the field gives the
dome's shape and the DFFD what the controls add or hold.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..face import FaceModel
from ..geometry import smoothstep
from ..meshgraph import geodesic
from .anatomy import skin_graph
from .openaxes import OpenAxes
from .rig import Rig

#: How far along the skin from its feature point a puffed cheek bulges, in MW0.
PUFF_REACH = 0.9
#: Over how much of MW0 along the skin the dome fades into the regions that do not inflate.
PUFF_EDGE = 0.25
#: Over how much of MW0 along the skin it fades into the nose's wings and base, which do not inflate.
NOSE_EDGE = 0.45
#: The nose's points whose skin does not inflate with the cheek (wings, base).
NOSE = ("9.1", "9.2", "9.4", "9.5", "9.15")
#: Regions that do not inflate with the cheek.
STILL = ("upper_lip", "lower_lip", "l_upper_eyelid", "l_lower_eyelid", "r_upper_eyelid", "r_lower_eyelid")


@dataclass(frozen=True)
class Dome:
    """One cheek's field: its puff (index into OpenAxes.puffs), the vertices it moves and their
    displacement per unit of puff, and the same at the first-level controls."""

    puff: int
    idx: np.ndarray
    shift: np.ndarray  # (len(idx), 3)
    controls: np.ndarray
    control_shift: np.ndarray  # (len(controls), 3)


class Cheeks:
    """The puffed cheeks' domes of one face, set up once."""

    def __init__(self, face: FaceModel, rig: Rig, open_axes: OpenAxes):
        self.open_axes = open_axes
        self.domes: list[Dome] = []
        self._dq = np.zeros((len(rig.controls), 3))
        puffs = open_axes.puffs
        if not puffs or not len(rig.rest):
            return
        graph, weld = skin_graph(face, rig.parts, rig.slices, rig.rest, lengths=True)
        normals = np.concatenate([face.parts[n].vertex_normals() for n in rig.parts])  # unit already
        still = np.zeros(len(rig.rest), bool)
        for r in STILL:
            if r in rig.regions:
                still[rig.regions[r]] = True
        for n in rig.parts:
            if "mouth_cavity" in face.parts[n].regions:
                still[rig.slices[n]] = True
        still |= rig.skull_factor == 0
        reach = PUFF_REACH * face.fapu.MW * 1024.0
        edge = PUFF_EDGE * face.fapu.MW * 1024.0
        # The nose's wings and base (on the cartilage and the maxilla) do not inflate either.
        nose = np.asarray([rig.control_vertex[p] for p in NOSE if p in rig.control_vertex], int)
        fade = np.ones(len(weld))
        for sources, width in ((weld[still], edge), (weld[nose], NOSE_EDGE * face.fapu.MW * 1024.0)):
            if len(sources):
                d = geodesic(graph, np.unique(sources), width)[weld]
                fade *= smoothstep(np.where(np.isfinite(d), d, width) / width)
        control_vertex = np.full(len(rig.controls), -1)
        for j, cid in enumerate(rig.control_ids):
            i = rig.control_vertex.get(cid)
            if i is not None:
                control_vertex[rig.control_of[j]] = i
        with_vertex = np.flatnonzero(control_vertex >= 0)
        for k, p in enumerate(puffs):
            centre = rig.control_vertex.get(p.point)
            if centre is None:
                continue
            d = geodesic(graph, [int(weld[centre])], reach)[weld]
            w = np.where(np.isfinite(d) & ~still, smoothstep(1.0 - d / reach), 0.0)
            # The skin fades into what stays (the lips' edge, the lids) over PUFF_EDGE, so the
            # dome has no step there.
            w *= fade
            # The point's own bulge per unit puff: lateral 1 (its FAP's axis) and the normal's
            # (y, z) as openaxes gives it; elsewhere the same size along the local normal.
            size = float(np.linalg.norm(np.array([1.0, *p.ratio[1:]])))
            shift = w[:, None] * normals * size
            idx = np.flatnonzero(w > 1e-4)
            controls = with_vertex[w[control_vertex[with_vertex]] > 1e-4]
            self.domes.append(Dome(k, idx, shift[idx], controls, shift[control_vertex[controls]]))

    def excess(self, v: np.ndarray, sent: np.ndarray | None) -> list[float]:
        """Each dome's puff this frame (openaxes.OpenAxes.puff_excess)."""
        return [self.open_axes.puff_excess(self.open_axes.puffs[d.puff], v, sent) for d in self.domes]

    def before_dffd(self, dq: np.ndarray, excess: list[float]) -> np.ndarray:
        """The controls' displacements less the domes' field at them (dq itself when no cheek is puffed)."""
        if not any(excess):
            return dq
        out = self._dq
        np.copyto(out, dq)
        for d, e in zip(self.domes, excess):
            if e:
                out[d.controls] -= e * d.control_shift
        return out

    def bulge(self, buffer: np.ndarray, excess: list[float]) -> None:
        """Add the domes' field to the deformed vertices (in place)."""
        for d, e in zip(self.domes, excess):
            if e:
                buffer[d.idx] += e * d.shift
