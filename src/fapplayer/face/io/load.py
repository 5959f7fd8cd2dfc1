"""`load_face`: one entry point over the mesh formats and FDP formats (like trimesh's `load`)."""
from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ...errors import FaceFormatError, check_input
from ...mpeg4.fapu import Fapu
from .. import axes as _axes
from .fdp import FdpSpec, attach, check_roles
from .meshfile import MeshFile
from ..model import FaceModel, resolve_fapu
from ..roles import guess_role, is_mouth_cavity


def _vrml(path: Path) -> MeshFile:
    from .vrml import read_vrml
    return read_vrml(path)


def _obj(path: Path) -> MeshFile:
    from .obj import read_obj
    return read_obj(path)


def _trimesh(path: Path) -> MeshFile:
    from .trimeshio import read_trimesh
    return read_trimesh(path)


#: Mesh file suffixes and the reader of each (readers import their module on first use).
MESH_READERS: dict[str, Callable[[Path], MeshFile]] = {
    ".wrl": _vrml, ".vrml": _vrml, ".wrz": _vrml, ".wrl.gz": _vrml, ".vrml.gz": _vrml,
    ".obj": _obj,
    ".ply": _trimesh, ".off": _trimesh, ".glb": _trimesh, ".gltf": _trimesh, ".stl": _trimesh,
}


def mesh_suffix(path: Path) -> str:
    """The format suffix of a mesh path, two-part for compressed files ("head.wrl.gz" -> ".wrl.gz")."""
    suffixes = [s.lower() for s in path.suffixes[-2:]]
    if len(suffixes) == 2 and "".join(suffixes) in MESH_READERS:
        return "".join(suffixes)
    return path.suffix.lower()


def read_mesh(path: str | Path) -> MeshFile:
    """The parts of a mesh file, by its suffix, each with finite vertices."""
    mesh = _read_mesh(Path(path))
    for name, part in mesh.parts.items():
        n = len(part.vertices)
        if len(part.faces) and (part.faces.min() < 0 or part.faces.max() >= n):  # every format: glTF's indices too
            k = int(part.faces.max()) if part.faces.max() >= n else int(part.faces.min())
            raise FaceFormatError(f"part {name}: a triangle uses vertex {k}, out of range (the part has {n} vertices)",
                                  path)
        bad = ~np.isfinite(part.vertices).all(axis=1)
        if bad.any():  # the readers name the line where they can; this catches every format (and overflow)
            k = int(np.argmax(bad))
            raise FaceFormatError(f"part {name}: vertex {k} is not finite, found {part.vertices[k].tolist()}", path)
    empty = [name for name, part in mesh.parts.items() if not _has_area(part)]
    if len(empty) == len(mesh.parts):
        raise FaceFormatError("the mesh has no faces with any area (points, lines or flat triangles only): "
                              "nothing to render", path)
    for name in empty:
        mesh.warnings.append(f"{path}: part {name} has no faces with any area, skipped")
        del mesh.parts[name]
    return mesh


def _has_area(part) -> bool:
    if len(part.faces) == 0:
        return False
    tri = part.vertices[part.faces]
    return bool(np.any(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).any(axis=1)))


def _read_mesh(path: Path) -> MeshFile:
    if not path.is_file():
        raise FaceFormatError("face model not found" if not path.exists() else "not a file", path)
    suffix = mesh_suffix(path)
    reader = MESH_READERS.get(suffix)
    if reader is None:
        raise FaceFormatError(f"unknown face model format {suffix or '(no suffix)'!r} "
                              f"(expected {', '.join(MESH_READERS)})", path)
    return reader(path)


def read_fdp(path: str | Path) -> FdpSpec:
    """An FDP file, Xface XML or the project's JSON, told apart by content."""
    path = Path(path)
    check_input(path, FaceFormatError, "an FDP file")
    # Not blocking: a pipe put in the file's place since the check gives no bytes, not a hang.
    with open(path, "rb", opener=lambda p, flags: os.open(p, flags | os.O_NONBLOCK)) as fh:
        try:
            head = (fh.read(512) or b"").lstrip(b"\xef\xbb\xbf \t\r\n")
        except BlockingIOError:
            head = b""
    if head.startswith(b"<"):
        from .xfdp import read_xfdp
        return read_xfdp(path)
    if head.startswith(b"{"):
        from .fdpjson import read_fdp_json
        return read_fdp_json(path)
    raise FaceFormatError("expected an Xface XML .fdp or a JSON FDP file, found neither", path)


def fdp_candidates(mesh_path: str | Path) -> list[Path]:
    """Where `load_face` looks for a mesh's FDP when none is given, in order: STEM.fdp.json, STEM.fdp."""
    mesh_path = Path(mesh_path)
    stem = mesh_path.name[: len(mesh_path.name) - len(mesh_suffix(mesh_path))]
    return [mesh_path.with_name(stem + suffix) for suffix in (".fdp.json", ".fdp")]


def fdp_beside(mesh_path: str | Path) -> Path | None:
    """The FDP file `load_face` takes for a mesh when none is given (STEM.fdp.json, STEM.fdp), if any."""
    return next((c for c in fdp_candidates(mesh_path) if c.is_file()), None)


def _first_of_each(sources: list[tuple[str, Path]]) -> list[tuple[str, Path]]:
    """`sources` with each path once (a texture several parts share), in order."""
    seen: set[Path] = set()
    out = []
    for what, path in sources:
        if path not in seen:
            seen.add(path)
            out.append((what, path))
    return out


def load_face(mesh_path: str | Path, fdp_path: str | Path | None = None, *, axes=None,
              roles: dict[str, str] | None = None, name: str | None = None) -> FaceModel:
    """Load a face: mesh parts, their roles, feature points and FAPU, in the neutral-face frame.

    Without `fdp_path`, an FDP beside the mesh with the same stem (`head.fdp.json`, `head.fdp`)
    is used; with none the face has no feature points (it renders but cannot animate). `axes`
    (see `axes.parse_axes`) overrides the FDP's; `roles` overrides guesses and the FDP's.
    """
    mesh_path = Path(mesh_path)
    mesh = read_mesh(mesh_path)
    absent = list(mesh.absent)
    if fdp_path is not None:
        fdp_path = Path(fdp_path)
    else:
        fdp_path = fdp_beside(mesh_path)
        # an FDP that appears beside the mesh later (or one looked for first) changes the face
        candidates = fdp_candidates(mesh_path)
        absent += candidates[: candidates.index(fdp_path) if fdp_path in candidates else len(candidates)]
    spec = read_fdp(fdp_path) if fdp_path is not None else None
    warnings = list(mesh.warnings)

    if spec is not None and spec.roles:  # formats like glTF may not keep part order; the FDP does
        order = [n for n in (mesh.part_name(k) for k in spec.roles) if n is not None]
        mesh.parts = {k: mesh.parts[k] for k in dict.fromkeys(order + list(mesh.parts))}
    part_roles = {k: guess_role(k) for k in mesh.parts}
    if spec is not None:
        part_roles.update(check_roles(spec.roles, mesh, spec.path))
    if roles:
        part_roles.update(check_roles(roles, mesh, mesh_path))
    for k, part in mesh.parts.items():
        part.role = part_roles[k]
        if is_mouth_cavity(k) and part.role == "skin" and "mouth_cavity" not in part.regions:
            part.regions["mouth_cavity"] = np.arange(len(part.vertices))
    if spec is not None:
        for part, named in spec.regions.items():
            pname = mesh.part_name(part)
            if pname is None:
                raise FaceFormatError(f"regions: part {part!r} is not in {mesh_path.name}", spec.path)
            n = len(mesh.parts[pname].vertices)
            for region, idx in named.items():
                if len(idx) and (idx.min() < 0 or idx.max() >= n):
                    raise FaceFormatError(
                        f"regions.{part}.{region}: vertex {idx[(idx < 0) | (idx >= n)][0]} is out of range "
                        f"(part {pname} has {n} vertices)", spec.path)
                mesh.parts[pname].regions[region] = idx

    points = attach(spec, mesh, part_roles) if spec is not None else {}
    if spec is None:
        warnings.append(f"{mesh_path}: no FDP file: the face has no feature points and cannot be animated")

    matrix = _axes.parse_axes(axes, path=mesh_path) if axes is not None else (spec.axes if spec else None)
    if matrix is not None:
        flip = _axes.mirrors(matrix)
        for part in mesh.parts.values():
            part.vertices = _axes.apply(matrix, part.vertices)
            if flip:
                part.faces = part.faces[:, ::-1].copy()
                if part.uv_faces is not None:
                    part.uv_faces = part.uv_faces[:, ::-1].copy()
        for fp in points.values():
            fp.position = _axes.apply(matrix, fp.position[None])[0]

    face_name = name or (spec.name if spec is not None and spec.name else mesh_path.stem)
    given = spec.fapu if spec is not None else None
    if given is not None and matrix is not None:  # the file's distances are in model units
        s = abs(float(np.linalg.det(matrix[:3, :3]))) ** (1.0 / 3.0)
        given = Fapu(ES=given.ES * s, IRISD=given.IRISD * s, ENS=given.ENS * s, MNS=given.MNS * s, MW=given.MW * s)
    face = FaceModel(face_name, mesh.parts, points, fapu=None, warnings=warnings,
                     sources=_first_of_each([("the mesh", mesh_path)] + ([("the FDP", fdp_path)] if fdp_path else [])
                                            + mesh.sources), absent=list(dict.fromkeys(absent)))
    face.fapu, face.fapu_source, fapu_warnings = resolve_fapu(face, given)
    face.warnings.extend(fapu_warnings)
    return face
