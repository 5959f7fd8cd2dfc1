"""VRML97 reader for the subset face models are written in.

Supported: Transform and Group trees (translation, rotation, scale, center, scaleOrientation,
applied to the coordinates), Shape with Appearance (Material diffuseColor and transparency,
ImageTexture url) and IndexedFaceSet geometry (coord, coordIndex with polygons, texCoord,
texCoordIndex, ccw; normals are read and ignored because the renderer shades from the mesh),
DEF/USE. Scene furniture (Viewpoint, lights, NavigationInfo, WorldInfo, Background, Fog) is
skipped. Anything else is a FaceFormatError naming the file, the line and what was found: a
face silently missing a part is worse than a refusal.

Texture rows: VRML puts the (s, t) origin at the image's bottom-left, and the Xface-era tools
that wrote these models stored TGA rows top first while leaving the header's origin flag at
"bottom-left" (their readers ignored it). Honouring the flag shows Song's face upside down (eyes
where the chin is; checked with pixels), so TGA rows are taken in stored order, top first.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import FaceFormatError
from ...geometry import rotation
from ..axes import apply, mirrors
from .meshfile import MeshFile, load_texture
from .vrmlsyntax import MAX_DEPTH, Node, Parser
from ..model import FacePart

# Scenes whose DEF/USE expansion holds more shapes or vertices than these are refused like an
# XML entity bomb (face models hold tens of parts); nesting is bounded by vrmlsyntax.MAX_DEPTH.
MAX_SHAPES = 10_000
MAX_VERTICES = 5_000_000
GUNZIP_LIMIT = 512 * 1024 * 1024


def _gunzip(raw: bytes, path: Path) -> bytes:
    import gzip
    import io
    import zlib

    try:
        with gzip.GzipFile(fileobj=io.BytesIO(raw)) as fh:
            data = fh.read(GUNZIP_LIMIT + 1)
    except (OSError, EOFError, zlib.error) as exc:
        raise FaceFormatError(f"cannot unpack the gzipped VRML file ({exc})", path) from None
    if len(data) > GUNZIP_LIMIT:
        raise FaceFormatError(f"the gzipped VRML file unpacks to more than {GUNZIP_LIMIT >> 20} MB", path)
    return data


# -- geometry ---------------------------------------------------------------------------------
def _rotation(axis_angle: np.ndarray) -> np.ndarray:
    """An SFRotation (axis x y z, angle) as a matrix."""
    return rotation(axis_angle[:3], float(axis_angle[3]))


def transform_matrix(node_fields: dict) -> np.ndarray:
    """4x4 matrix of a VRML Transform: T C R SR S -SR -C (VRML97 §6.52)."""
    def translate(v):
        m = np.eye(4)
        m[:3, 3] = v
        return m

    def linear(a):
        m = np.eye(4)
        m[:3, :3] = a
        return m

    t = node_fields.get("translation", np.zeros(3))
    c = node_fields.get("center", np.zeros(3))
    r = _rotation(node_fields.get("rotation", np.array([0, 0, 1, 0.0])))
    sr = _rotation(node_fields.get("scaleOrientation", np.array([0, 0, 1, 0.0])))
    s = np.diag(node_fields.get("scale", np.ones(3)))
    return translate(t) @ translate(c) @ linear(r) @ linear(sr) @ linear(s) @ linear(sr.T) @ translate(-np.asarray(c))


def _polygons_to_triangles(index: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Fan-triangulate a -1 separated index list: (triangle corner positions in `index` (t, 3),
    polygon boundaries, number of polygons with fewer than 3 corners that were dropped)."""
    index = np.asarray(index)
    if len(index) and index[-1] != -1:
        index = np.append(index, -1)  # the last polygon may omit its terminator
    ends = np.flatnonzero(index == -1)
    starts = np.concatenate([[0], ends[:-1] + 1]) if len(ends) else np.zeros(0, int)
    sizes = ends - starts
    keep = sizes >= 3
    dropped = int(np.count_nonzero(~keep & (sizes > 0)))
    starts, sizes = starts[keep], sizes[keep]
    n_tri = sizes - 2
    first = np.repeat(starts, n_tri)
    offset = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    corners = np.stack([first, first + offset, first + offset + 1], axis=1)
    return corners, ends, dropped


@dataclass
class _Context:
    matrix: np.ndarray
    group_name: str | None


def _shape_part(p: Parser, shape: Node, ctx: _Context, name: str, mesh: MeshFile) -> FacePart | None:
    geom = shape.fields.get("geometry")
    if geom is None:
        return None
    where = f"shape {name} (line {shape.line})"
    coord = geom.fields.get("coord")
    if coord is None or "point" not in coord.fields:
        raise FaceFormatError(f"{where}: IndexedFaceSet has no coord Coordinate point list", p.path, geom.line)
    points = coord.fields["point"]
    coord_index = np.asarray(geom.fields.get("coordIndex", np.zeros(0, np.int64)))
    corners, ends, dropped = _polygons_to_triangles(coord_index)
    flat = np.append(coord_index, -1) if len(coord_index) and coord_index[-1] != -1 else coord_index
    faces = flat[corners] if len(corners) else np.zeros((0, 3), np.int64)
    line = geom.field_lines.get("coordIndex", geom.line)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(points)):
        bad = faces[(faces < 0) | (faces >= len(points))][0]
        raise FaceFormatError(
            f"{where}: coordIndex {bad} is out of range (the Coordinate has {len(points)} points)", p.path, line
        )
    if dropped:
        mesh.warnings.append(f"{p.path}:{line}: {name}: {dropped} polygon(s) with fewer than 3 corners skipped")

    uv = uv_faces = None
    tex_coord = geom.fields.get("texCoord")
    if tex_coord is not None:
        uv = np.asarray(tex_coord.fields.get("point", np.zeros((0, 2))), float)
        tc_index = np.asarray(geom.fields.get("texCoordIndex", np.zeros(0, np.int64)))
        tline = geom.field_lines.get("texCoordIndex", geom.line)
        if len(tc_index):
            tflat = np.append(tc_index, -1) if tc_index[-1] != -1 else tc_index
            if len(tflat) != len(flat) or not np.array_equal(np.flatnonzero(tflat == -1), np.flatnonzero(flat == -1)):
                raise FaceFormatError(
                    f"{where}: texCoordIndex must have the same polygons as coordIndex "
                    f"({len(tflat)} entries vs {len(flat)})", p.path, tline)
            uv_faces = tflat[corners] if len(corners) else np.zeros((0, 3), np.int64)
        else:  # VRML: no texCoordIndex means texCoord is indexed by coordIndex
            uv_faces = faces.copy()
        if len(uv_faces) and (uv_faces.min() < 0 or uv_faces.max() >= len(uv)):
            bad = uv_faces[(uv_faces < 0) | (uv_faces >= len(uv))][0]
            raise FaceFormatError(
                f"{where}: texCoordIndex {bad} is out of range (the TextureCoordinate has {len(uv)} points)",
                p.path, tline)

    if not geom.fields.get("ccw", True):
        faces = faces[:, ::-1]
        uv_faces = None if uv_faces is None else uv_faces[:, ::-1]
    vertices = apply(ctx.matrix, points)
    if mirrors(ctx.matrix):  # a mirroring transform turns the winding inside out
        faces = faces[:, ::-1]
        uv_faces = None if uv_faces is None else uv_faces[:, ::-1]

    color = (0.8, 0.8, 0.8, 1.0)
    texture = None
    appearance = shape.fields.get("appearance")
    if appearance is not None:
        material = appearance.fields.get("material")
        if material is not None:
            rgb = material.fields.get("diffuseColor", np.array([0.8, 0.8, 0.8]))
            alpha = 1.0 - float(material.fields.get("transparency", 0.0))
            color = (float(rgb[0]), float(rgb[1]), float(rgb[2]), alpha)
        image = appearance.fields.get("texture")
        if image is not None:
            urls = image.fields.get("url", [])
            if not urls:
                mesh.warnings.append(f"{p.path}:{image.line}: {name}: ImageTexture without url; using the material colour")
            else:
                candidates = [p.path.parent / u for u in urls]
                found = next((c for c in candidates if c.is_file()), candidates[0])
                texture = load_texture(found, owner=p.path, item=f"part {name} (line {image.line})",
                                       warnings=mesh.warnings, tga_stored_top_down=True)
    return FacePart(name=name, role="other", vertices=vertices, faces=faces, uv=uv, uv_faces=uv_faces,
                    texture=texture, color=color)


def _walk(p: Parser, nodes: list[Node], ctx: _Context, mesh: MeshFile, shapes: list, extent: dict) -> None:
    for node in nodes:
        if node.type in ("Transform", "Group"):
            matrix = ctx.matrix @ transform_matrix(node.fields) if node.type == "Transform" else ctx.matrix
            children = node.fields.get("children", [])
            group_name = node.name if node.name is not None and extent[id(node)][0] == 1 else ctx.group_name
            _walk(p, children, _Context(matrix, group_name), mesh, shapes, extent)
        elif node.type == "Shape":
            shapes.append((node, ctx))


def _extent(roots: list[Node]) -> dict[int, tuple[int, int, int]]:
    """(shapes, vertices, depth) of each node's subtree as the scene expands it, by id(node).

    Memoised and iterative: linear in the file's nodes however often USE repeats them, so a
    DEF/USE bomb is measured before it is expanded.
    """
    memo: dict[int, tuple[int, int, int]] = {}
    stack = [(node, False) for node in roots]
    while stack:
        node, ready = stack.pop()
        if id(node) in memo:
            continue
        children = node.fields.get("children", []) if node.type in ("Transform", "Group") else []
        if not ready:
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in memo)
            continue
        if node.type == "Shape":
            geom = node.fields.get("geometry")
            coord = geom.fields.get("coord") if geom is not None else None
            memo[id(node)] = (1, len(coord.fields.get("point", ())) if coord is not None else 0, 1)
        else:
            kids = [memo[id(c)] for c in children]
            memo[id(node)] = (sum(k[0] for k in kids), sum(k[1] for k in kids), 1 + max((k[2] for k in kids), default=0))
    return memo


def _check_extent(path: Path, roots: list[Node], extent: dict) -> None:
    shapes = sum(extent[id(n)][0] for n in roots)
    vertices = sum(extent[id(n)][1] for n in roots)
    depth = max((extent[id(n)][2] for n in roots), default=0)
    if depth > MAX_DEPTH:
        raise FaceFormatError(f"the scene nests more than {MAX_DEPTH} levels deep once DEF/USE is expanded", path)
    if shapes > MAX_SHAPES or vertices > MAX_VERTICES:
        raise FaceFormatError(
            f"the scene expands (through DEF/USE) to {_count(shapes)} shapes and {_count(vertices)} vertices, "
            f"beyond the limits of {MAX_SHAPES:,} shapes and {MAX_VERTICES:,} vertices", path)


def _count(n: int) -> str:
    return f"{n:,}" if n < 10 ** 12 else f"about 10^{len(str(n)) - 1}"


def read_vrml(path: str | Path) -> MeshFile:
    """Read a VRML97 face model into parts named after their DEF names (the Transform's when it
    holds a single shape, else the Shape's or the geometry's)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise FaceFormatError(f"cannot read the VRML file ({exc.strerror})", path) from None
    if raw[:2] == b"\x1f\x8b":  # gzipped, as .wrz and .wrl.gz files are (told by content, not name)
        raw = _gunzip(raw, path)
    text = raw.decode("utf-8", errors="replace")
    first = text.split("\n", 1)[0].strip()
    if not first.startswith("#VRML V2.0"):
        raise FaceFormatError(f"expected the VRML97 header '#VRML V2.0 utf8', found {first[:40]!r}", path, 1)
    parser = Parser(text, path)
    parser.pos = len(text.split("\n", 1)[0])
    roots = parser.scene()
    mesh = MeshFile(path=path, parts={})
    shapes: list[tuple[Node, _Context]] = []
    extent = _extent(roots)
    _check_extent(path, roots, extent)
    with np.errstate(over="ignore", invalid="ignore"):  # transforms that overflow: read_mesh names the vertex
        _walk(parser, roots, _Context(np.eye(4), None), mesh, shapes, extent)
        _add_parts(parser, shapes, mesh)
    if not mesh.parts:
        raise FaceFormatError("no IndexedFaceSet geometry found", path)
    return mesh


def _add_parts(parser: Parser, shapes: list, mesh: MeshFile) -> None:
    for k, (shape, ctx) in enumerate(shapes):
        geom = shape.fields.get("geometry")
        candidates = [shape.name, ctx.group_name, geom.name if geom is not None else None, f"shape{k + 1}"]
        name = next(c for c in candidates if c is not None)
        base, n = name, 2
        while name in mesh.parts:
            name, n = f"{base}_{n}", n + 1
        part = _shape_part(parser, shape, ctx, name, mesh)
        if part is None:
            continue
        mesh.parts[name] = part
        coord = geom.fields.get("coord")
        for alias in (shape.name, geom.name, coord.name if coord is not None else None):
            if alias is not None and alias != name:
                mesh.aliases.setdefault(alias, name)
