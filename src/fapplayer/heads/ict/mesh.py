"""The ICT head's mesh and parts: ICT-FaceKit's neutral "Face Model Light" (MIT, USC Institute for Creative
Technologies; `data/ICT-FaceKit-LICENSE.txt`), shipped as `data/ict_head.npz`.

`ict_head()` returns it as a FaceModel in centimetres, in the standard's frame (x to the face's
left, y up, z forward), ICT's quads split into triangles (a, b, c), (a, c, d). Its parts, each
a set of ICT vertex numbers (see `ict_number` / `ict_part_vertex`):

  skin [skin]            face + back of the head, ears and neck (ICT 0-11248): one mesh, so
                         their seam cannot crack
  mouth_socket [skin]    inside of the lips and cheeks (11248-13294) + the 74 lip vertices it is
                         stitched to (ICT numbers of the skin): welded to the skin by the rig
  l_eye_socket, r_eye_socket [skin]  (13294-13678, 13678-14062) + the lid vertices they share
  upper_gum [upper_teeth], lower_gum [lower_teeth], tongue [tongue]: ICT's one gums-and-tongue
                         mesh (14062-17039) split by its uv islands (the tongue's top; the
                         palate, uvula and upper gums; the lower gums and the floor of the
                         mouth); the two islands joining upper and lower at the back and the
                         throat wall are cut at the bite's height
  upper_teeth [upper_teeth] (17039-19247), lower_teeth [lower_teeth] (19247-21451)
  l_sclera, l_iris, l_pupil [left_eye] and r_*: the eyeball's sclera without its cornea, and
                         the front of ICT's iris mesh cut at the pupil's and the limbus's
                         angles about the eye's axis (the axis: from the sphere fitted to the
                         sclera to the middle of the cornea's bulge)
  l_eye_inside [left_eye]: the back of the iris mesh, inside the sclera, dark, seen from inside
                         through the iris's pupil hole
  l_cornea, r_cornea [hidden]: the cornea (ICT draws it transparent)
  l_lacrimal_fluid, l_eye_blend, l_eye_occlusion, r_* [hidden]: ICT's shading shells
  l_lashes, r_lashes [lash]: eyelash strips, which follow the lid vertex they grow from

Feature points and regions come from `rig.py`, the look from `look.py`, the built face from `build.py`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

from ...face.model import FaceModel
from ...meshgraph import components

#: ICT's pieces: name -> (first vertex, end vertex, first face, end face), half-open, as ICT
#: numbers them (MANIFEST of ../shared/faces/ict; the face order follows the vertex order).
ICT_PIECES = {
    "face": (0, 9409, 0, 9230),
    "head_and_neck": (9409, 11248, 9230, 11144),
    "mouth_socket": (11248, 13294, 11144, 13226),
    "l_eye_socket": (13294, 13678, 13226, 13630),
    "r_eye_socket": (13678, 14062, 13630, 14034),
    "gums_and_tongue": (14062, 17039, 14034, 17006),
    "upper_teeth": (17039, 19247, 17006, 19250),
    "lower_teeth": (19247, 21451, 19250, 21496),
    "l_sclera": (21451, 22221, 21496, 22296),
    "l_iris": (22221, 23021, 22296, 23094),
    "r_sclera": (23021, 23791, 23094, 23894),
    "r_iris": (23791, 24591, 23894, 24692),
    "l_lacrimal_fluid": (24591, 24795, 24692, 24855),
    "r_lacrimal_fluid": (24795, 24999, 24855, 25018),
    "l_eye_blend": (24999, 25023, 25018, 25033),
    "r_eye_blend": (25023, 25047, 25033, 25048),
    "l_eye_occlusion": (25047, 25199, 25048, 25176),
    "r_eye_occlusion": (25199, 25351, 25176, 25304),
    "l_lashes": (25351, 26035, 25304, 25844),
    "r_lashes": (26035, 26719, 25844, 26384),
}
N_VERTICES = 26719
HIDDEN = ("lacrimal_fluid", "eye_blend", "eye_occlusion")
#: The eye's cuts, as angles (degrees) about its axis: the pupil's edge and the limbus (where
#: the sclera's cornea bulge begins).
PUPIL_ANGLE = 9.0
LIMBUS_ANGLE = 25.0
CORNEA_BULGE = 1.02  # sclera vertices this much farther out than the fitted ball are the cornea


@dataclass(frozen=True)
class IctMesh:
    """The packaged arrays: ICT's vertices, triangles, uvs and landmarks, in ICT's numbering."""

    vertices: np.ndarray  # (26719, 3) float64 cm
    triangles: np.ndarray  # (t, 3) ICT vertex numbers
    uv: np.ndarray  # (u, 2)
    uv_triangles: np.ndarray  # (t, 3)
    triangle_face: np.ndarray  # (t,) the ICT face (quad or triangle) each triangle comes from
    landmarks: np.ndarray  # (68,) iBUG order
    rigid: np.ndarray  # ICT's skull-rigid vertices (for anatomy: what never moves with the face)


@cache
def ict_mesh() -> IctMesh:
    """The packaged ICT mesh (read once per process)."""
    with resources.files(__package__).joinpath("data/ict_head.npz").open("rb") as fh, np.load(fh) as d:
        quads, uv_quads = d["quads"].astype(np.int64), d["uv_quads"].astype(np.int64)
        quad = quads[:, 3] >= 0
        tri = np.concatenate([quads[:, [0, 1, 2]], quads[quad][:, [0, 2, 3]]])
        uv_tri = np.concatenate([uv_quads[:, [0, 1, 2]], uv_quads[quad][:, [0, 2, 3]]])
        face_of = np.concatenate([np.arange(len(quads)), np.flatnonzero(quad)])
        order = np.argsort(face_of, kind="stable")  # the two triangles of a quad side by side
        mesh = IctMesh(d["vertices"].astype(np.float64), tri[order], d["uv"].astype(np.float64), uv_tri[order],
                       face_of[order], d["landmarks"].astype(np.int64), d["rigid"].astype(np.int64))
    for a in (mesh.vertices, mesh.triangles, mesh.uv, mesh.uv_triangles):
        a.flags.writeable = False
    return mesh


def piece_triangles(mesh: IctMesh, piece: str) -> np.ndarray:
    """Indices of the triangles of one of ICT_PIECES."""
    _, _, f0, f1 = ICT_PIECES[piece]
    return np.flatnonzero((mesh.triangle_face >= f0) & (mesh.triangle_face < f1))


@dataclass
class PartSpec:
    """A part in the making: its triangles (indices into the mesh's), role, colour."""

    name: str
    role: str
    triangles: np.ndarray
    color: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)
    own: tuple[int, int] = (0, 0)  # the ICT range of the piece it is cut from (it owns vertices there)
    inward: bool = False  # seen from inside: its triangles' winding is reversed


def _uv_islands(mesh: IctMesh, triangles: np.ndarray) -> list[np.ndarray]:
    """Triangles grouped by uv island (connected through shared uv corners)."""
    t = mesh.uv_triangles[triangles]
    tl = components(t, len(mesh.uv))[t[:, 0]]
    return [triangles[tl == k] for k in np.unique(tl)]


def _split_gums(mesh: IctMesh) -> dict[str, np.ndarray]:
    """Triangles of the upper gum, lower gum and tongue.

    The uv islands are whole anatomical pieces: the tongue is the largest island inside the
    lower arch (within 0.8 of the lower teeth's half-width, between their lowest point and the
    bite); islands wholly above the bite (upper teeth's lowest point and lower teeth's highest, their
    mean) go with the skull, wholly below with the jaw; islands spanning both (the throat wall,
    the pieces behind the last molars) are cut there, triangle by triangle (centroid).
    """
    v = mesh.vertices
    upper = v[ICT_PIECES["upper_teeth"][0]:ICT_PIECES["upper_teeth"][1]]
    lower = v[ICT_PIECES["lower_teeth"][0]:ICT_PIECES["lower_teeth"][1]]
    bite = 0.5 * (upper[:, 1].min() + lower[:, 1].max())
    half_arch = lower[:, 0].max()
    out = {"upper_gum": [], "lower_gum": [], "tongue": []}
    islands = _uv_islands(mesh, piece_triangles(mesh, "gums_and_tongue"))

    def inside_arch(tris):
        p = v[np.unique(mesh.triangles[tris])]
        return np.abs(p[:, 0]).max() < 0.8 * half_arch and p[:, 1].max() < bite and p[:, 1].min() > lower[:, 1].min()

    # The tongue's top: inside the lower arch, below the bite, the largest such island.
    candidates = [k for k, tris in enumerate(islands) if inside_arch(tris)]
    tongue = max(candidates, key=lambda k: len(islands[k]))
    for k, tris in enumerate(islands):
        if k == tongue:
            out["tongue"].append(tris)
            continue
        y = v[mesh.triangles[tris]][:, :, 1].mean(axis=1)
        out["upper_gum"].append(tris[y >= bite])
        out["lower_gum"].append(tris[y < bite])
    return {k: np.sort(np.concatenate(t)) for k, t in out.items()}


def eye_axis(sclera: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """(centre, radius, unit axis) of an ICT eyeball from its sclera vertices.

    The ball is fitted to the sclera without its cornea (vertices within 4 % of the first fit's
    radius); the axis points from the centre to the mean direction of the cornea's bulge.
    """
    from ...geometry import fit_sphere

    c, r = fit_sphere(sclera)
    d = np.linalg.norm(sclera - c, axis=1)
    c, r = fit_sphere(sclera[d < r * 1.04])
    rel = sclera - c
    d = np.linalg.norm(rel, axis=1)
    bulge = d > r * CORNEA_BULGE
    axis = (rel[bulge] / d[bulge, None]).mean(axis=0)
    return c, float(r), axis / np.linalg.norm(axis)


def _angles(points: np.ndarray, centre: np.ndarray, axis: np.ndarray) -> np.ndarray:
    rel = points - centre
    return np.degrees(np.arccos(np.clip(rel @ axis / np.linalg.norm(rel, axis=1), -1.0, 1.0)))


COLORS = {
    "mouth_socket": (0.55, 0.25, 0.25, 1.0),
    "eye_socket": (0.80, 0.52, 0.50, 1.0),
    "upper_gum": (0.80, 0.42, 0.43, 1.0),
    "lower_gum": (0.80, 0.42, 0.43, 1.0),
    "tongue": (0.78, 0.42, 0.42, 1.0),
    "teeth": (0.93, 0.90, 0.82, 1.0),
    "sclera": (0.93, 0.91, 0.88, 1.0),
    "iris": (0.36, 0.47, 0.55, 1.0),
    "pupil": (0.02, 0.02, 0.03, 1.0),
    "lashes": (0.12, 0.09, 0.08, 1.0),
    "skin": (0.82, 0.62, 0.52, 1.0),
}


def _range(piece: str) -> tuple[int, int]:
    return ICT_PIECES[piece][0], ICT_PIECES[piece][1]


@cache
def part_specs() -> tuple[PartSpec, ...]:
    """The parts of the ICT head, in model order, cut from the packaged mesh (made once per process)."""
    return tuple(_make_specs(ict_mesh()))


def _make_specs(mesh: IctMesh) -> list[PartSpec]:
    v = mesh.vertices
    skin = np.concatenate([piece_triangles(mesh, "face"), piece_triangles(mesh, "head_and_neck")])
    specs = [PartSpec("skin", "skin", skin, COLORS["skin"], (0, _range("head_and_neck")[1]))]
    specs.append(PartSpec("mouth_socket", "skin", piece_triangles(mesh, "mouth_socket"), COLORS["mouth_socket"],
                          _range("mouth_socket")))
    for side in "lr":
        piece = f"{side}_eye_socket"
        specs.append(PartSpec(piece, "skin", piece_triangles(mesh, piece), COLORS["eye_socket"], _range(piece)))
    roles = {"upper_gum": "upper_teeth", "lower_gum": "lower_teeth", "tongue": "tongue"}
    for name, tris in _split_gums(mesh).items():
        specs.append(PartSpec(name, roles[name], tris, COLORS[name], _range("gums_and_tongue")))
    for name in ("upper_teeth", "lower_teeth"):
        specs.append(PartSpec(name, name, piece_triangles(mesh, name), COLORS["teeth"], _range(name)))
    for side in "lr":
        role = "left_eye" if side == "l" else "right_eye"
        sclera_range, iris_range = _range(f"{side}_sclera"), _range(f"{side}_iris")
        centre, _, axis = eye_axis(v[slice(*sclera_range)])
        sclera = piece_triangles(mesh, f"{side}_sclera")
        cornea = _angles(v[mesh.triangles[sclera]].mean(axis=1), centre, axis) < LIMBUS_ANGLE
        specs.append(PartSpec(f"{side}_sclera", role, sclera[~cornea], COLORS["sclera"], sclera_range))
        iris = piece_triangles(mesh, f"{side}_iris")
        a = _angles(v[mesh.triangles[iris]].mean(axis=1), centre, axis)
        front = a < LIMBUS_ANGLE + 4.0  # the iris reaches a little under the sclera's cut edge
        specs.append(PartSpec(f"{side}_iris", role, iris[(a >= PUPIL_ANGLE) & front], COLORS["iris"], iris_range))
        specs.append(PartSpec(f"{side}_pupil", role, iris[a < PUPIL_ANGLE], COLORS["pupil"], iris_range))
        specs.append(PartSpec(f"{side}_cornea", "hidden", sclera[cornea], own=sclera_range))
        # The iris mesh is a ball with a hole at the pupil: its back, seen from inside through
        # the hole, is the dark of the pupil (wound inwards, so it is drawn from inside).
        specs.append(PartSpec(f"{side}_eye_inside", role, iris[~front], COLORS["pupil"], iris_range, inward=True))
    for side in "lr":
        for piece in HIDDEN:
            name = f"{side}_{piece}"
            specs.append(PartSpec(name, "hidden", piece_triangles(mesh, name), own=_range(name)))
        name = f"{side}_lashes"
        specs.append(PartSpec(name, "lash", piece_triangles(mesh, name), COLORS["lashes"], _range(name)))
    return specs


@cache
def _numbering() -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """(part -> ICT number of each of its vertices, owner part index and vertex per ICT number).

    A part's vertices are the ones its triangles use: first those it owns, in ICT order, then
    the ones it borrows across a stitched border (the mouth socket's lip vertices belong to the
    skin). A vertex belongs to the first part, in part order, that uses it within the ICT range
    of the piece the part is cut from.
    """
    mesh = ict_mesh()
    owner = np.full(N_VERTICES, -1, np.int64)
    owner_vertex = np.full(N_VERTICES, -1, np.int64)
    out = {}
    for k, spec in enumerate(part_specs()):
        used = np.unique(mesh.triangles[spec.triangles])
        lo, hi = spec.own
        mine = (used >= lo) & (used < hi) & (owner[used] < 0)
        numbers = np.concatenate([used[mine], used[~mine]])
        owner[used[mine]] = k
        owner_vertex[used[mine]] = np.arange(int(mine.sum()))
        numbers.flags.writeable = False
        out[spec.name] = numbers
    return out, owner, owner_vertex


def part_numbers() -> dict[str, np.ndarray]:
    """Part name -> the ICT vertex number of each of its vertices (read-only arrays)."""
    return _numbering()[0]


def ict_number(part: str, vertex) -> np.ndarray | int:
    """The ICT vertex number of `vertex` (an int or an array) of the default head's `part`.

    The inverse is `ict_part_vertex`. Data made for ICT's topology (its landmarks, its identity
    modes, a mesh with its numbering) reaches the parts through these two functions.
    """
    numbers = _numbering()[0]
    if part not in numbers:
        raise KeyError(f"the ICT head has no part {part!r} (parts: {', '.join(numbers)})")
    out = numbers[part][np.asarray(vertex)]
    return int(out) if np.ndim(out) == 0 else out


def ict_part_vertex(number: int) -> tuple[str, int]:
    """(part, vertex) of ICT vertex `number` in the part that owns it (`ict_number`'s inverse).

    A vertex on a stitched border is used by two parts (a lip vertex by the skin and the mouth
    socket); it is owned by the part whose ICT range holds it, and that part is returned.
    """
    numbers, owner, owner_vertex = _numbering()
    number = int(number)
    if not 0 <= number < N_VERTICES or owner[number] < 0:
        raise KeyError(f"ICT vertex {number} is in no part of the head (numbers run 0..{N_VERTICES - 1})")
    return list(numbers)[owner[number]], int(owner_vertex[number])


def ict_vertices(parts: dict[str, np.ndarray] | None = None, face: FaceModel | None = None) -> np.ndarray:
    """(26719, 3) positions in ICT's numbering, gathered from a face's parts (default: the neutral)."""
    out = ict_mesh().vertices.copy()
    if face is not None:
        parts = {k: p.vertices for k, p in face.parts.items()}
    for name, v in (parts or {}).items():
        out[part_numbers()[name]] = v
    return out
