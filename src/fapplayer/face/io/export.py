"""Writing a face: its mesh (GLB/glTF through trimesh, or OBJ + MTL + PNG) and its JSON FDP."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from ...errors import FaceFormatError, OutputError, read_input
from ...files import check_outputs, one_commit, same_file, write_bytes
from .fdpjson import write_fdp_json
from ..model import FaceModel


def split_for_file(face: FaceModel) -> FaceModel:
    """The face with every part's vertices split per uv (formats with one uv per vertex) and the
    feature points, followers and regions renumbered to match; unused vertices are kept."""
    parts, first = {}, {}
    for name, part in face.parts.items():
        arrays = part.render_arrays()
        index = arrays.vertex_index
        unused = np.setdiff1d(np.arange(len(part.vertices)), index)
        index = np.concatenate([index, unused])
        uv = None
        if arrays.uv is not None:
            uv = np.concatenate([arrays.uv, np.zeros((len(unused), 2))])
        # the first split copy stands for the original vertex (its twins share its position)
        lookup = np.full(len(part.vertices), -1, np.int64)
        original, first_copy = np.unique(index, return_index=True)
        lookup[original] = first_copy
        first[name] = lookup
        regions = {r: np.flatnonzero(np.isin(index, idx)) for r, idx in part.regions.items()}
        parts[name] = replace(part, vertices=part.vertices[index], faces=arrays.faces, uv=uv, uv_faces=None,
                              regions=regions)
    points = {}
    for k, fp in face.feature_points.items():
        vertex = None if fp.part is None else int(first[fp.part][fp.vertex])
        followers = [(p, int(first[p][v])) for p, v in fp.followers]
        points[k] = replace(fp, position=fp.position.copy(), vertex=vertex, followers=followers)
    return replace(face, parts=parts, feature_points=points, warnings=list(face.warnings))


def _write_gltf(face: FaceModel, path: Path) -> None:
    import trimesh
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    scene = trimesh.Scene()
    for name, part in face.parts.items():
        rgba = np.round(np.asarray(part.color) * 255).astype(np.uint8)
        if part.texture is not None and part.uv is not None:
            material = PBRMaterial(name=name, baseColorTexture=part.texture, baseColorFactor=[255, 255, 255, rgba[3]],
                                   metallicFactor=0.0, roughnessFactor=0.8)
            visual = TextureVisuals(uv=part.uv, material=material)
        else:
            visual = TextureVisuals(material=PBRMaterial(name=name, baseColorFactor=rgba, metallicFactor=0.0,
                                                         roughnessFactor=0.8))
        mesh = trimesh.Trimesh(part.vertices, part.faces, visual=visual, process=False)
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    data = scene.export(file_type="glb" if path.suffix.lower() == ".glb" else "gltf")
    if isinstance(data, dict):  # .gltf: a JSON file plus buffers and images beside it
        # trimesh names the side files gltf_buffer_N.bin whatever the mesh: prefixed with its
        # stem, a second face written into the folder no longer replaces the first one's buffers
        import json

        renamed = {name: f"{path.stem}_{name}" for name in data if not name.endswith(".gltf")}
        for name, blob in data.items():
            if name.endswith(".gltf"):
                doc = json.loads(blob)
                for key in ("buffers", "images"):
                    for entry in doc.get(key, []):
                        if entry.get("uri") in renamed:
                            entry["uri"] = renamed[entry["uri"]]
                write_bytes(path, json.dumps(doc).encode())
            else:
                write_bytes(path.with_name(renamed[name]), blob)
    else:
        write_bytes(path, data)


def _obj(face: FaceModel, path: Path) -> FaceModel:
    from .obj import write_obj
    write_obj(face, path)
    return face


def _gltf(face: FaceModel, path: Path) -> FaceModel:
    written = split_for_file(face)
    _write_gltf(written, path)
    return written


#: Mesh file suffixes and the writer of each; a writer returns the face as written (glTF keeps
#: one uv per vertex, so its parts are split at seams), which the FDP file then describes.
MESH_WRITERS: dict[str, Callable[[FaceModel, Path], FaceModel]] = {".obj": _obj, ".glb": _gltf, ".gltf": _gltf}


def face_files(mesh_path: str | Path, fdp_path: str | Path | None = None) -> dict[str, Path]:
    """Every file `write_face` may write for these names (the side files as %d patterns), by what it is."""
    mesh_path = Path(mesh_path)
    files = {"the mesh": mesh_path,
             "the FDP": Path(fdp_path) if fdp_path is not None else mesh_path.with_name(mesh_path.stem + ".fdp.json")}
    suffix = mesh_path.suffix.lower()
    if suffix == ".obj":
        files["the material library"] = mesh_path.with_name(mesh_path.stem + ".mtl")
        files["the textures"] = mesh_path.with_name(mesh_path.stem + "_%d.png")
    elif suffix == ".gltf":  # trimesh's gltf_buffer_N.bin, prefixed with the stem (_write_gltf)
        files["the buffers"] = mesh_path.with_name(mesh_path.stem + "_gltf_buffer_%d.bin")
    return files


def _check_fdp_owner(fdp_path: Path, mesh_path: Path) -> None:
    """Refuse to replace a JSON FDP that numbers another mesh still beside it: `fit -o me.glb` after
    `fit -o me.obj` wrote its me.fdp.json over the OBJ's, and me.obj no longer loaded (the two
    formats number vertices differently)."""
    import json

    if not fdp_path.is_file():
        return
    try:
        owner = json.loads(read_input(fdp_path, OutputError, "a JSON FDP", limit=1 << 26)).get("mesh")
    except (OutputError, ValueError, AttributeError, RecursionError):
        return  # not one of ours: the check of the outputs already allows replacing it
    if not isinstance(owner, str):
        return
    other = fdp_path.parent / owner
    if not same_file(other, mesh_path) and other.is_file():
        raise OutputError(f"holds the feature points of {owner}, which is still there and would no longer load: "
                          f"give --fdp-out another name (or remove {owner} first)", fdp_path)


def write_face(face: FaceModel, mesh_path: str | Path, fdp_path: str | Path | None = None) -> tuple[Path, Path]:
    """Write `face` as a mesh file (by suffix: .glb, .gltf, .obj) and its JSON FDP (default: beside
    the mesh as STEM.fdp.json, which `load_face` finds on its own); returns both paths."""
    mesh_path = Path(mesh_path)
    fdp_path = face_files(mesh_path, fdp_path)["the FDP"]
    suffix = mesh_path.suffix.lower()
    writer = MESH_WRITERS.get(suffix)
    if writer is None:
        raise FaceFormatError(f"cannot write faces as {suffix or '(no suffix)'!r} "
                              f"(expected {', '.join(MESH_WRITERS)})", mesh_path)
    check_outputs(face_files(mesh_path, fdp_path))
    _check_fdp_owner(fdp_path, mesh_path)
    try:
        mesh_ref = str(mesh_path.resolve().relative_to(fdp_path.resolve().parent))
    except ValueError:
        mesh_ref = str(mesh_path.resolve())
    with one_commit():  # the mesh, its textures or buffers and its FDP: all new, or none
        written = writer(face, mesh_path)
        write_fdp_json(written, fdp_path, mesh=mesh_ref)
    return mesh_path, fdp_path

