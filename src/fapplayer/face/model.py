"""FaceModel: named mesh parts, MPEG-4 feature points and FAPU, in the neutral-face frame.

The frame is the standard's: x to the face's left (the viewer's right), y up, z forward (the
face looks along +z). Loaders convert into it; everything downstream assumes it.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from ..mpeg4.fapu import Fapu

#: What a part is, which decides how animation moves it: "skin" deforms (DFFD); the eyes turn
#: about their centres; upper teeth (and gum) stay with the skull, lower ones ride on the jaw;
#: "teeth" holds both rows (each connected piece goes with the row on its side of the bite); the
#: tongue bends; a "lash" follows the skin vertex it grows from; "other" (hair, accessories) is
#: rigid with the head; "hidden" is rigid with the head and never drawn (shading shells, a cornea).
ROLES = ("skin", "left_eye", "right_eye", "upper_teeth", "lower_teeth", "teeth", "tongue", "lash", "other",
         "hidden")


@dataclass
class RenderArrays:
    """A part split for rendering: one render vertex per distinct (vertex, uv) pair."""

    vertex_index: np.ndarray  # (r,) int: render vertex -> FacePart vertex
    uv: np.ndarray | None  # (r, 2) float, or None
    faces: np.ndarray  # (t, 3) int into render vertices


@dataclass
class FacePart:
    """One triangle mesh of a face, with its look and role."""

    name: str
    role: str
    vertices: np.ndarray  # (n, 3) float64, neutral positions in the face frame
    faces: np.ndarray  # (t, 3) int64 into vertices
    uv: np.ndarray | None = None  # (u, 2) texture coordinates, origin at the image's bottom-left
    uv_faces: np.ndarray | None = None  # (t, 3) into uv; None: uv is per vertex (u == n)
    texture: object | None = None  # PIL.Image, the right way up (row 0 is the top of the image)
    color: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)  # used when no texture
    # Named vertex sets that help animation keep regions apart ("upper_lip", "lower_lip",
    # "l_upper_eyelid", ...). The built-in head fills them; loaded faces may leave them empty.
    regions: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"part {self.name!r}: role {self.role!r} is not one of {ROLES}")
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64).reshape(-1, 3)

    def vertex_normals(self) -> np.ndarray:
        """(n, 3) area-weighted unit normals of the neutral mesh (+z for vertices in no triangle).

        The renderer computes the same normals every frame with a compiled kernel
        (render/kernels.vertex_normals); tests/test_render.py holds the two to agree.
        """
        tri = self.vertices[self.faces]
        face_normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normals = np.zeros_like(self.vertices)
        for corner in range(3):
            np.add.at(normals, self.faces[:, corner], face_normals)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        unit = np.divide(normals, length, out=np.zeros_like(normals), where=length >= 1e-300)
        unit[length[:, 0] < 1e-300] = (0.0, 0.0, 1.0)
        return unit

    def render_arrays(self) -> RenderArrays:
        """Split vertices so that each render vertex has one uv (seams keep their vertex index)."""
        if self.uv is None:
            return RenderArrays(np.arange(len(self.vertices)), None, self.faces.copy())
        if self.uv_faces is None:
            return RenderArrays(np.arange(len(self.vertices)), np.asarray(self.uv, float), self.faces.copy())
        pairs = np.stack([self.faces.ravel(), np.asarray(self.uv_faces).ravel()], axis=1)
        unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
        return RenderArrays(
            vertex_index=unique[:, 0].copy(),
            uv=np.asarray(self.uv, float)[unique[:, 1]],
            faces=inverse.reshape(-1, 3).astype(np.int64),
        )


@dataclass
class FeaturePoint:
    """An MPEG-4 feature point ("2.1") on a face: a vertex of a part, or a free position."""

    id: str
    position: np.ndarray  # (3,) neutral position in the face frame
    part: str | None = None  # the part whose vertex *is* the feature point
    vertex: int | None = None
    # Other (part, vertex) pairs that follow this feature point (e.g. 2.3 on the lower teeth).
    followers: list[tuple[str, int]] = field(default_factory=list)


@dataclass
class FaceModel:
    """A face: parts, feature points and FAPU, ready for animation."""

    name: str
    parts: dict[str, FacePart]
    feature_points: dict[str, FeaturePoint]
    fapu: Fapu  # the units animation uses
    fapu_source: str = "measured"  # "measured" from the feature points, or "file"
    warnings: list[str] = field(default_factory=list)
    # The files it was loaded from, as (what, path): the mesh, its FDP, material libraries,
    # textures, buffers (face.io.load_face fills it); and the files loading looked for and did
    # not find (an FDP beside the mesh, a missing texture). A command's inputs: no output may be
    # one of them; and what a batch's resume compares, so that an edited texture renders again.
    sources: list = field(default_factory=list)
    absent: list = field(default_factory=list)

    def input_files(self) -> dict[str, object]:
        """Every file the face was read from (`sources`), by what it is to the user, for
        files.check_outputs: one entry a file, even for two textures of one name in two folders."""
        out: dict[str, object] = {}
        for what, path in self.sources:
            key = f"the face's {what.removeprefix('the ')}"
            out[key if key not in out else f"{key} ({path})"] = path
        return out

    def feature_point(self, fp_id: str) -> np.ndarray:
        """Neutral position of feature point `fp_id` ("3.5")."""
        return self.feature_points[fp_id].position

    def parts_with_role(self, role: str) -> list[FacePart]:
        """The parts of one role, in model order."""
        return [p for p in self.parts.values() if p.role == role]

    def bounds(self) -> np.ndarray:
        """(2, 3) min and max corner over all parts."""
        allv = np.concatenate([p.vertices for p in self.parts.values()])
        return np.stack([allv.min(axis=0), allv.max(axis=0)])

    def positions(self) -> dict[str, np.ndarray]:
        """Every feature point's neutral position by id."""
        return {k: fp.position for k, fp in self.feature_points.items()}

    def deformed(self, vertices: Mapping[str, np.ndarray], positions: Mapping[str, np.ndarray] | None = None,
                 *, name: str | None = None) -> "FaceModel":
        """A new face with parts moved to `vertices` (parts not given keep theirs); feature points
        on vertices follow them, free ones take `positions`; FAPU are measured again."""
        parts = {k: replace(p, vertices=np.asarray(vertices.get(k, p.vertices), float).copy(),
                            regions=dict(p.regions)) for k, p in self.parts.items()}
        points = {}
        for k, fp in self.feature_points.items():
            if fp.part is not None:
                pos = parts[fp.part].vertices[fp.vertex].copy()
            else:
                pos = np.asarray((positions or {}).get(k, fp.position), float).copy()
            points[k] = replace(fp, position=pos, followers=list(fp.followers))
        face = FaceModel(name or self.name, parts, points, self.fapu, "measured", [])
        face.fapu, face.fapu_source, face.warnings = resolve_fapu(face, None, fallback=self.fapu)
        return face


# Typical adult proportions of the FAPU distances to the eye separation (pupils ~63 mm, iris
# ~12 mm, pupil line to nose bottom ~43 mm, nose to mouth ~21 mm, mouth ~50 mm). Used only to
# estimate units a face's feature points cannot measure, always with a warning.
_TYPICAL_RATIO = {"ES": 1.0, "IRISD": 0.19, "ENS": 0.68, "MNS": 0.33, "MW": 0.79}
_HEAD_BREADTH_TO_ES = 0.42  # eye separation / head breadth, for a face with no usable points
FAPU_TOLERANCE = 0.05  # file and measured FAPU further apart than this are reported


def resolve_fapu(face: FaceModel, given: Fapu | None, *, fallback: Fapu | None = None) -> tuple[Fapu, str, list[str]]:
    """(fapu, source, warnings) for `face`: the file's FAPU when `given`, compared with what
    the feature points measure; else the measurement, with unmeasurable units estimated (from
    `fallback` scaled to the measured ones, or from typical proportions) and reported."""
    from ..mpeg4.fapu import FAPU_DEFINITIONS, measure_units

    points = face.positions()
    warnings: list[str] = []
    measured = measure_units(points)
    if given is not None:
        for unit, value in measured.items():
            ref = given.unit(unit)
            if abs(value - ref) > FAPU_TOLERANCE * ref:
                d = FAPU_DEFINITIONS[unit]
                warnings.append(
                    f"face {face.name!r}: FAPU {unit} from the file ({ref * 1024:.4g} = {d.neutral_distance}) and "
                    f"measured {d.first}-{d.second} ({value * 1024:.4g}) differ by "
                    f"{abs(value - ref) / ref:.0%}; using the file's")
        return given, "file", warnings
    if len(measured) == len(FAPU_DEFINITIONS):
        return Fapu(**measured), "measured", warnings
    missing = [u for u in FAPU_DEFINITIONS if u not in measured]
    if fallback is not None:
        ratio = {u: fallback.unit(u) for u in FAPU_DEFINITIONS}
        how = "the original face's proportions"
    else:
        ratio = dict(_TYPICAL_RATIO)
        how = "typical human proportions"
    if measured:
        scale = float(np.median([measured[u] / ratio[u] for u in measured]))
    else:
        skin = [p.vertices for p in face.parts.values() if p.role == "skin"] or [p.vertices for p in face.parts.values()]
        allv = np.concatenate(skin)
        breadth = float(allv[:, 0].max() - allv[:, 0].min())
        scale = _HEAD_BREADTH_TO_ES * breadth / 1024.0 / ratio["ES"] if fallback is None else 1.0
        how += " and the head's breadth" if fallback is None else ""
    units = {u: measured.get(u, ratio[u] * scale) for u in FAPU_DEFINITIONS}
    need = sorted({p for u in missing for p in FAPU_DEFINITIONS[u].points if p not in points})
    warnings.append(
        f"face {face.name!r}: FAPU {', '.join(missing)} estimated from {how} "
        f"(feature point(s) {', '.join(need) or 'in the wrong order'} missing)")
    return Fapu(**units), "measured", warnings
