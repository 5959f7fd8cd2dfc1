"""Wavefront OBJ (+ MTL) faces, read and written with the file's own vertex numbering.

trimesh re-indexes OBJ vertices (one per position/uv pair), which would break FDP vertex
numbers, so OBJ has its own small reader: `v`/`vt` stay separate (uv per corner), polygons are
fan-triangulated, `o`/`g` (and a material change inside one) start a part. A part's vertices are
the `v` its faces use, in file order; a file with a single part keeps every `v`, so its vertex
numbers are the file's (0-based), as does a part whose `v` lines form one block after its
`o`/`g` line (what exporters, and `write_obj`, write). A file without `o`/`g` lines names its
parts by material (`usemtl`). Parts stitched to each other (a face whose faces use another
part's border vertices) each get their own copy of the shared vertices: the rig welds copies at
one position, so they move as one, and rendering keeps each part's own.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...errors import FaceFormatError, read_input
from ...files import write_bytes
from .meshfile import MeshFile, load_texture
from ..model import FaceModel, FacePart


def _statements(lines: list[str]):
    """(line number from 1, keyword, words) of each line that is not blank or a comment (OBJ and MTL alike)."""
    for number, line in enumerate(lines, 1):
        words = line.split("#", 1)[0].split()
        if words:
            yield number, words[0], words


#: An OBJ of a few million vertices, and its material library (a few lines a material).
MAX_OBJ_BYTES, MAX_MTL_BYTES = 1 << 30, 16 << 20


def _read_mtl(path: Path, owner: Path, mesh: MeshFile) -> dict[str, dict]:
    materials: dict[str, dict] = {}
    current = None
    if not path.exists():
        mesh.warnings.append(f"{owner}: material library {path.name} not found; using flat colours")
        mesh.absent.append(path)
        return materials
    mesh.sources.append((f"material library {path.name}", path))
    data = read_input(path, FaceFormatError, "a material library (MTL)", limit=MAX_MTL_BYTES)
    lines = data.decode("utf-8", errors="replace").splitlines()
    for number, key, words in _statements(lines):
        try:
            if key == "newmtl":
                current = materials.setdefault(" ".join(words[1:]), {"line": number})
            elif current is None:
                continue
            elif key == "Kd" and len(words) >= 4:
                current["Kd"] = tuple(float(w) for w in words[1:4])
            elif key == "d" and len(words) >= 2:
                current["d"] = float(words[1])
            elif key == "Tr" and len(words) >= 2:
                current["d"] = 1.0 - float(words[1])
            elif key == "map_Kd" and len(words) >= 2:
                current["map_Kd"] = words[-1]  # options (-s, -o ...) come before the file name
        except ValueError:
            raise FaceFormatError(f"expected numbers after {key!r}, found {' '.join(words[1:])!r}", path, number) from None
    return materials


def read_obj(path: str | Path) -> MeshFile:
    """Read an OBJ file (and its MTL and textures) into parts."""
    path = Path(path)
    lines = read_input(path, FaceFormatError, "an OBJ file", limit=MAX_OBJ_BYTES).decode("utf-8", errors="replace").splitlines()
    mesh = MeshFile(path=path, parts={})
    positions: list[list[float]] = []
    uvs: list[list[float]] = []
    groups: dict[tuple[str, str | None], dict] = {}
    materials: dict[str, dict] = {}
    group, material = "mesh", None
    named = False  # any o/g statement: parts are named by group (and material); else by material
    blocks: dict[str, list[int]] = {}  # group -> [first v, end v) of the v lines written under it
    broken: set[str] = set()  # groups whose v lines are not one block

    def index(word: str, count: int, number: int, what: str) -> int:
        i = int(word)
        i = i - 1 if i > 0 else count + i  # OBJ counts from 1; negative counts back from the end
        if not 0 <= i < count:
            raise FaceFormatError(f"face {what} index {word} is out of range ({count} defined so far)", path, number)
        return i

    for number, key, words in _statements(lines):
        try:
            if key == "v":
                positions.append([float(w) for w in words[1:4]])
                if len(positions[-1]) != 3:
                    raise ValueError
                if not all(map(math.isfinite, positions[-1])):
                    raise FaceFormatError(f"expected finite numbers after 'v', found {' '.join(words[1:4])!r}",
                                          path, number)
                block = blocks.setdefault(group, [len(positions) - 1, len(positions) - 1])
                if block[1] != len(positions) - 1:
                    broken.add(group)
                block[1] = len(positions)
            elif key == "vt":
                uvs.append([float(w) for w in words[1:3]])
                if len(uvs[-1]) != 2:
                    raise ValueError
                if not all(map(math.isfinite, uvs[-1])):
                    raise FaceFormatError(f"expected finite numbers after 'vt', found {' '.join(words[1:3])!r}",
                                          path, number)
            elif key == "f":
                corners = [w.split("/") for w in words[1:]]
                if len(corners) < 3:
                    raise FaceFormatError(f"a face needs 3 corners, found {len(corners)}", path, number)
                v = [index(c[0], len(positions), number, "vertex") for c in corners]
                has_t = [len(c) > 1 and c[1] != "" for c in corners]
                if any(has_t) and not all(has_t):
                    raise FaceFormatError("some corners of the face have texture coordinates and some not", path, number)
                t = [index(c[1], len(uvs), number, "texture") for c in corners] if has_t[0] else None
                g = groups.setdefault((group, material), {"v": [], "t": [], "line": number})
                for j in range(1, len(v) - 1):  # fan
                    g["v"].append((v[0], v[j], v[j + 1]))
                    g["t"].append(None if t is None else (t[0], t[j], t[j + 1]))
            elif key in ("o", "g"):
                group = " ".join(words[1:]) or "mesh"
                named = True
            elif key == "usemtl":
                material = " ".join(words[1:])
            elif key == "mtllib":
                materials.update(_read_mtl(path.parent / " ".join(words[1:]), path, mesh))
        except FaceFormatError:
            raise  # already says where and what (a FaceFormatError is a ValueError too)
        except ValueError:
            raise FaceFormatError(f"expected numbers after {key!r}, found {' '.join(words[1:])!r}", path, number) from None

    if not groups:
        raise FaceFormatError("no faces in the OBJ file", path)
    vertices = np.asarray(positions, float).reshape(-1, 3)
    uv_all = np.asarray(uvs, float).reshape(-1, 2)
    names = {}
    for g, m in groups:
        if not named and m is not None:
            names[(g, m)] = m
        else:
            names[(g, m)] = g if sum(1 for gg, _ in groups if gg == g) == 1 else f"{g}_{m}"
    single = len(groups) == 1
    for key, g in groups.items():
        name = names[key]
        faces = np.asarray(g["v"], np.int64)
        block = blocks.get(key[0])
        one_material = sum(1 for gg, _ in groups if gg == key[0]) == 1
        if single:
            used = np.arange(len(vertices))
        elif block and one_material and key[0] not in broken and block[0] <= faces.min() and faces.max() < block[1]:
            used = np.arange(block[0], block[1])
        else:
            used = np.unique(faces)
        remap = np.full(len(vertices), -1, np.int64)
        remap[used] = np.arange(len(used))
        uv = uv_faces = None
        if any(t is None for t in g["t"]):
            if not all(t is None for t in g["t"]):
                raise FaceFormatError(f"part {name}: some faces have texture coordinates and some not", path, g["line"])
        else:
            tfaces = np.asarray(g["t"], np.int64)
            tused = np.unique(tfaces)
            tremap = np.full(len(uv_all), -1, np.int64)
            tremap[tused] = np.arange(len(tused))
            uv, uv_faces = uv_all[tused], tremap[tfaces]
        mat = materials.get(key[1] or "", {})
        rgb = mat.get("Kd", (0.8, 0.8, 0.8))
        texture = None
        if "map_Kd" in mat:
            texture = load_texture(path.parent / mat["map_Kd"], owner=path, item=f"part {name} (material {key[1]})",
                                   mesh=mesh)
        mesh.parts[name] = FacePart(name=name, role="other", vertices=vertices[used], faces=remap[faces],
                                    uv=uv, uv_faces=uv_faces, texture=texture,
                                    color=(*map(float, rgb), float(mat.get("d", 1.0))))
    return mesh


def write_obj(face: FaceModel, path: str | Path) -> list[Path]:
    """Write `face` as OBJ + MTL + one PNG per texture; returns the files written.

    Each part is one `o` with its own material, so `read_obj` gives back the same parts with
    the same vertex numbers.
    """
    path = Path(path)
    stem = path.stem
    obj = [f"# {face.name}: written by fapplayer", f"mtllib {stem}.mtl"]
    mtl = []
    written = []
    base_v = base_t = 0
    for k, (name, part) in enumerate(face.parts.items()):
        mat = f"m{k}_{name}".replace(" ", "_")
        r, g, b, a = part.color
        mtl += [f"newmtl {mat}", f"Kd {r:.6g} {g:.6g} {b:.6g}", f"d {a:.6g}"]
        if part.texture is not None:
            tex_name = f"{stem}_{k}.png"
            import io
            buf = io.BytesIO()
            part.texture.save(buf, format="PNG")
            written.append(write_bytes(path.with_name(tex_name), buf.getvalue()))
            mtl.append(f"map_Kd {tex_name}")
        obj += [f"o {name}", f"usemtl {mat}"]
        obj += [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in part.vertices]
        uv_faces = None
        if part.uv is not None:
            obj += [f"vt {u:.17g} {v:.17g}" for u, v in part.uv]
            uv_faces = part.uv_faces if part.uv_faces is not None else part.faces
        for j, tri in enumerate(part.faces + base_v + 1):
            if uv_faces is None:
                obj.append("f %d %d %d" % tuple(tri))
            else:
                t = uv_faces[j] + base_t + 1
                obj.append("f %d/%d %d/%d %d/%d" % (tri[0], t[0], tri[1], t[1], tri[2], t[2]))
        base_v += len(part.vertices)
        base_t += 0 if part.uv is None else len(part.uv)
    written.append(write_bytes(path.with_name(stem + ".mtl"), ("\n".join(mtl) + "\n").encode()))
    written.append(write_bytes(path, ("\n".join(obj) + "\n").encode()))
    return written
