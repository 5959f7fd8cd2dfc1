"""PLY, OFF, STL, GLB and glTF faces through trimesh, keeping the file's vertex order.

Loading with `process=False` keeps every vertex where the file put it, so FDP vertex numbers
mean what they meant to the file's author. A scene becomes one part per placed geometry (its
scene-graph transform applied); texture visuals become uv + a right-way-up image, since
trimesh already uses the same convention (uv origin at the image's bottom-left).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FaceFormatError, check_input, read_input
from ...images import open_image
from .meshfile import MeshFile, rgb_or_rgba
from ..model import FacePart


def _image_of(material):
    for attr in ("baseColorTexture", "image"):
        image = getattr(material, attr, None)
        if image is not None:
            return image
    return None


def _color_of(mesh) -> tuple[float, float, float, float]:
    visual = mesh.visual
    material = getattr(visual, "material", None)
    rgba = None
    if material is not None:
        rgba = getattr(material, "baseColorFactor", None)
        if rgba is None:
            rgba = getattr(material, "diffuse", None)
    elif visual.kind in ("face", "vertex"):
        rgba = visual.main_color
    if rgba is None:
        return (0.8, 0.8, 0.8, 1.0)
    rgba = np.asarray(rgba, float).ravel()
    if rgba.max() > 1.0:
        rgba = rgba / 255.0
    if len(rgba) == 3:
        rgba = np.append(rgba, 1.0)
    return tuple(float(c) for c in rgba[:4])


#: The largest mesh file (and each file a glTF refers to) handed to trimesh.
MAX_MESH_BYTES = 1 << 30


def _check_content(path: Path) -> None:
    """Refuse a file whose first bytes are not its suffix's format (trimesh would guess at them,
    and for random bytes report a missing optional module instead)."""
    suffix = path.suffix.lower()
    check_input(path, FaceFormatError, "a mesh file", limit=MAX_MESH_BYTES)
    try:
        with open(path, "rb") as fh:
            head = fh.read(512)
        size = path.stat().st_size
    except OSError as exc:
        raise FaceFormatError(f"cannot read the mesh ({exc.strerror})", path) from None
    text = head.lstrip()
    if suffix == ".off":
        first = text.split(None, 1)[0] if text.split() else b""
        if not first.endswith(b"OFF"):  # OFF, COFF, NOFF, STOFF, 4OFF...
            raise FaceFormatError(f"not an OFF file: expected 'OFF' first, found {_shown(head)}", path, 1)
    elif suffix == ".ply":
        if not head.startswith(b"ply"):
            raise FaceFormatError(f"not a PLY file: expected 'ply' first, found {_shown(head)}", path, 1)
    elif suffix == ".glb":
        if not head.startswith(b"glTF"):
            raise FaceFormatError(f"not a GLB file: expected the magic 'glTF' first, found {_shown(head)}", path)
    elif suffix == ".stl":
        binary = size >= 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little")
        ascii_text = text.startswith(b"solid") and head.isascii()
        if not (binary or ascii_text):
            raise FaceFormatError("not an STL file: neither ASCII ('solid ...') nor binary "
                                  f"(84 + 50 x triangles bytes; this one has {size})", path)


def _shown(head: bytes) -> str:
    word = head.lstrip()[:16]
    return repr(word.decode("ascii")) if word.isascii() and word.decode("ascii").isprintable() else "binary data"


def gltf_references(path: Path) -> list[tuple[str, Path]]:
    """The files a .gltf or .glb refers to by URI (buffers, images), as (what, path); data: URIs are not files."""
    import json
    import struct
    from urllib.parse import unquote

    suffix = path.suffix.lower()
    if suffix not in (".gltf", ".glb"):
        return []
    try:
        if suffix == ".glb":  # the JSON chunk only: the binary one may be large
            check_input(path, FaceFormatError, "a glTF file", limit=MAX_MESH_BYTES)
            with open(path, "rb") as fh:
                head = fh.read(20)
                if len(head) < 20 or head[:4] != b"glTF":
                    return []  # _check_content says what is wrong
                length, kind = struct.unpack_from("<II", head, 12)
                if kind != 0x4E4F534A:  # "JSON"
                    return []
                data = fh.read(min(length, MAX_MESH_BYTES))
        else:
            data = read_input(path, FaceFormatError, "a glTF file", limit=MAX_MESH_BYTES)
        doc = json.loads(data.decode("utf-8"))
    except (ValueError, UnicodeDecodeError, RecursionError, struct.error):
        return []  # not JSON: trimesh's reading reports it
    found = []
    for key, what in (("buffers", "buffer"), ("images", "image")):
        entries = doc.get(key) if isinstance(doc, dict) else None
        for entry in entries if isinstance(entries, list) else []:
            uri = entry.get("uri") if isinstance(entry, dict) else None
            if isinstance(uri, str) and uri and not uri.startswith("data:"):
                found.append((f"{what} {uri}", path.parent / unquote(uri)))
    return found


def read_trimesh(path: str | Path) -> MeshFile:
    """Read a mesh file trimesh understands into parts (one per scene geometry instance)."""
    import trimesh

    path = Path(path)
    _check_content(path)
    mesh_file = MeshFile(path=path, parts={})
    for what, ref in gltf_references(path):
        if not ref.exists():
            raise FaceFormatError(f"the {what} it refers to is not there ({ref})", path)
        check_input(ref, FaceFormatError, f"the {what} of {path.name}", limit=MAX_MESH_BYTES)
        if what.startswith("image"):  # bounded before trimesh decodes it (and would drop it silently)
            open_image(ref, f"texture {ref.name!r}", FaceFormatError, header_only=True)
        mesh_file.sources.append((what, ref))
    try:
        scene = trimesh.load_scene(path, process=False)
    except Exception as exc:  # trimesh raises many types for broken files; the user needs one
        raise FaceFormatError(f"cannot read the mesh ({type(exc).__name__}: {exc})", path) from None
    nodes = list(scene.graph.nodes_geometry)
    uses: dict[str, int] = {}
    for node in nodes:
        uses[scene.graph[node][1]] = uses.get(scene.graph[node][1], 0) + 1
    for node in nodes:
        matrix, geom_name = scene.graph[node]
        mesh = scene.geometry[geom_name]
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            mesh_file.warnings.append(f"{path}: {node}: not a triangle mesh ({type(mesh).__name__}), skipped")
            continue
        name = geom_name if uses[geom_name] == 1 else node
        if name == path.name:  # a single-mesh file: trimesh names the mesh after the file
            name = path.stem
        vertices = np.asarray(mesh.vertices, float) @ matrix[:3, :3].T + matrix[:3, 3]
        faces = np.asarray(mesh.faces, np.int64)
        if np.linalg.det(matrix[:3, :3]) < 0:
            faces = faces[:, ::-1]
        uv = texture = None
        visual = mesh.visual
        if visual.kind == "texture" and getattr(visual, "uv", None) is not None and len(visual.uv) == len(vertices):
            uv = np.asarray(visual.uv, float)[:, :2]
            image = _image_of(visual.material)
            if image is not None:
                texture = rgb_or_rgba(image)
            else:
                mesh_file.warnings.append(f"{path}: {name}: texture coordinates but no readable image; using the material colour")
        mesh_file.parts[name] = FacePart(name=name, role="other", vertices=vertices, faces=faces, uv=uv,
                                         texture=texture, color=_color_of(mesh))
        for alias in (node, geom_name):
            if alias != name:
                mesh_file.aliases.setdefault(alias, name)
    if not mesh_file.parts:
        raise FaceFormatError("no triangle meshes in the file", path)
    return mesh_file
