"""The project's JSON FDP format (docs/fdp-json.md): read it, and write it for a FaceModel."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ...errors import FaceFormatError, read_input
from ...files import write_bytes
from ..axes import parse_axes
from .fdp import FdpEntry, FdpSpec, fapu_from_distances
from ..model import FaceModel

FORMAT = "fapplayer-fdp"
VERSION = 1
#: An FDP, targets or landmark file holds a few hundred numbers (regions a few per vertex).
MAX_JSON_BYTES = 256 << 20
_KEYS = {"format", "version", "name", "mesh", "axes", "fapu", "roles", "feature_points", "regions"}


def read_json(path: Path, what: str):
    """The parsed JSON of an input file (bounded read), or one FaceFormatError line naming `what`."""
    data = read_input(path, FaceFormatError, f"a {what} file (JSON)", limit=MAX_JSON_BYTES)
    try:
        return json.loads(data.decode("utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:  # a binary or non-UTF-8 file is not JSON either
        line = getattr(exc, "lineno", None)
        raise FaceFormatError(f"not valid JSON ({getattr(exc, 'msg', exc)})", path, line) from None
    except RecursionError:  # json's parser recurses per level: refuse, as the stack cannot hold it
        raise FaceFormatError("JSON nested too deeply (arrays or objects within each other ~1000 levels and more)",
                              path) from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise FaceFormatError(f"not usable JSON ({exc})", path) from None


MAX_COORDINATE = 1e9  # larger than any face in any unit (pixels, mm); far from float overflow when squared


def coordinates(value, dims: int) -> np.ndarray | None:
    """`value` as `dims` floats when it is a list of that many real numbers (not booleans), each
    finite and within ±MAX_COORDINATE; else None."""
    if isinstance(value, np.ndarray):
        value = value.tolist() if value.dtype.kind in "iuf" else None
    if not isinstance(value, (list, tuple)) or len(value) != dims:
        return None
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return None
    if not all(abs(v) <= MAX_COORDINATE for v in value):  # ints compared exactly: no overflow, NaN fails too
        return None
    return np.array([float(v) for v in value])


def _short(value, limit: int = 60) -> str:
    """repr(value), cut to `limit` characters (a 400-digit number need not be shown whole)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _int(value, path, item) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (isinstance(value, float) and not math.isfinite(value)) \
            or value != int(value):
        raise FaceFormatError(f"{item}: expected a vertex number, found {value!r}", path)
    return int(value)


def _vertex_ref(value, path, item) -> tuple[str, int]:
    if not isinstance(value, dict) or set(value) - {"part", "vertex"} or not {"part", "vertex"} <= set(value):
        raise FaceFormatError(f"{item}: expected {{\"part\": name, \"vertex\": number}}, found {value!r}", path)
    if not isinstance(value["part"], str):
        raise FaceFormatError(f"{item}.part: expected a part name, found {value['part']!r}", path)
    return value["part"], _int(value["vertex"], path, item + ".vertex")


def _entry(fp_id: str, value, path) -> FdpEntry:
    item = f"feature_points.{fp_id}"
    if isinstance(value, list):
        position = coordinates(value, 3)
        if position is None:
            raise FaceFormatError(f"{item}: expected [x, y, z] (numbers within ±{MAX_COORDINATE:g}), "
                                  f"found {_short(value)}", path)
        return FdpEntry(fp_id, position=position, where=item)
    if not isinstance(value, dict):
        raise FaceFormatError(f"{item}: expected {{\"part\", \"vertex\"}} or [x, y, z], found {value!r}", path)
    followers = value.get("followers", [])
    if not isinstance(followers, list):
        raise FaceFormatError(f"{item}.followers: expected a list, found {followers!r}", path)
    part, vertex = _vertex_ref({k: v for k, v in value.items() if k != "followers"}, path, item)
    return FdpEntry(
        fp_id, part=part, vertex=vertex, where=item,
        followers=[_vertex_ref(f, path, f"{item}.followers[{i}]") for i, f in enumerate(followers)],
    )


def read_fdp_json(path: str | Path) -> FdpSpec:
    """Read a JSON FDP file (errors name the file and the item)."""
    path = Path(path)
    doc = read_json(path, "FDP")
    if not isinstance(doc, dict):
        raise FaceFormatError("expected a JSON object at the top", path)
    if doc.get("format", FORMAT) != FORMAT:
        raise FaceFormatError(f"format: expected {FORMAT!r}, found {doc['format']!r}", path)
    if doc.get("version", VERSION) != VERSION:
        raise FaceFormatError(f"version: expected {VERSION}, found {doc['version']!r}", path)
    unknown = set(doc) - _KEYS
    if unknown:
        raise FaceFormatError(f"unknown key(s) {', '.join(sorted(unknown))} (expected {', '.join(sorted(_KEYS))})", path)
    points = doc.get("feature_points", {})
    if not isinstance(points, dict):
        raise FaceFormatError("feature_points: expected an object {\"2.1\": ...}", path)
    spec = FdpSpec(path=path, entries=[_entry(str(k), v, path) for k, v in points.items()])
    spec.name = doc.get("name")
    spec.mesh = doc.get("mesh")
    if "axes" in doc:
        spec.axes = parse_axes(doc["axes"], path=path)
    if "fapu" in doc:
        if not isinstance(doc["fapu"], dict):
            raise FaceFormatError("fapu: expected {\"ES0\": ..., \"IRISD0\": ..., ...}", path)
        spec.fapu = fapu_from_distances(doc["fapu"], path=path, item="fapu")
    roles = doc.get("roles", {})
    if not isinstance(roles, dict) or not all(isinstance(v, str) for v in roles.values()):
        raise FaceFormatError("roles: expected {\"part name\": \"role\"}", path)
    spec.roles = dict(roles)
    regions = doc.get("regions", {})
    if not isinstance(regions, dict):
        raise FaceFormatError("regions: expected {\"part name\": {\"region\": [vertices]}}", path)
    for part, named in regions.items():
        if not isinstance(named, dict):
            raise FaceFormatError(f"regions.{part}: expected {{\"region\": [vertices]}}", path)
        spec.regions[part] = {}
        for region, idx in named.items():
            if not isinstance(idx, list):
                raise FaceFormatError(f"regions.{part}.{region}: expected a list of vertex numbers", path)
            spec.regions[part][region] = np.array([_int(i, path, f"regions.{part}.{region}") for i in idx], np.int64)
    return spec


def read_point_json(path: str | Path, dims: int, *, what: str, key: str) -> dict[str, np.ndarray]:
    """A JSON file of feature points {"2.1": [..dims numbers..], ...}, optionally under `key`."""
    from ...mpeg4 import FEATURE_POINTS

    path = Path(path)
    doc = read_json(path, what)
    if isinstance(doc, dict) and isinstance(doc.get(key), dict):
        doc = doc[key]
    shape = "[" + ", ".join("xyz"[:dims] if dims == 3 else "uv") + "]"
    if not isinstance(doc, dict):
        raise FaceFormatError(f"expected a JSON object {{\"2.1\": {shape}, ...}}", path)
    out = {}
    for k, v in doc.items():
        if k not in FEATURE_POINTS:
            raise FaceFormatError(f"{k!r} is not an MPEG-4 feature point (2.1 ... 11.6)", path)
        value = coordinates(v, dims)
        if value is None:
            raise FaceFormatError(f"{k}: expected {shape} (numbers within ±{MAX_COORDINATE:g}), found {_short(v)}", path)
        out[k] = value
    return out


def fdp_document(face: FaceModel, *, mesh: str | None = None) -> dict:
    """The JSON FDP object describing `face` (its parts as named in the mesh written with it)."""
    points = {}
    for fp_id, fp in face.feature_points.items():
        if fp.part is not None:
            entry = {"part": fp.part, "vertex": int(fp.vertex)}
            if fp.followers:
                entry["followers"] = [{"part": p, "vertex": int(v)} for p, v in fp.followers]
        else:
            entry = [float(x) for x in fp.position]
        points[fp_id] = entry
    doc = {"format": FORMAT, "version": VERSION, "name": face.name}
    if mesh is not None:
        doc["mesh"] = mesh
    # Always written: a reloaded face then has these very units (estimated ones included).
    if face.fapu is not None:
        doc["fapu"] = {unit + "0": face.fapu.unit(unit) * 1024.0 for unit in ("ES", "IRISD", "ENS", "MNS", "MW")}
    doc["roles"] = {name: part.role for name, part in face.parts.items()}
    doc["feature_points"] = points
    regions = {name: {r: [int(i) for i in idx] for r, idx in part.regions.items()}
               for name, part in face.parts.items() if part.regions}
    if regions:
        doc["regions"] = regions
    return doc


def write_fdp_json(face: FaceModel, path: str | Path, *, mesh: str | None = None) -> Path:
    """Write `face`'s FDP as JSON (to a temporary file, then renamed into place)."""
    text = json.dumps(fdp_document(face, mesh=mesh), indent=1) + "\n"
    return write_bytes(path, text.encode("utf-8"))
