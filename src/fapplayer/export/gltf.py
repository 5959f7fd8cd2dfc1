"""glTF 2.0 binary (.glb) over numpy: a document built in memory, written as JSON plus one BIN chunk.

Our own because the libraries at hand fall short for animation (measured: trimesh writes no
morph targets or animations; pygltflib 1.16.5 writes `byteOffset: 0` on sparse accessors
without a buffer view, which the Khronos validator rejects, 50 errors on a round trip; gltflib
is unmaintained since 2022). The writer covers what the exporter needs: accessors (dense and
sparse), meshes with morph targets, skins, nodes, cameras, materials with embedded images, and
animations. `read_glb` reads such a file back (any .glb whose buffers are in its BIN chunk),
for round trips and for `sample.py`.
"""
from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field

import numpy as np

GLB_MAGIC = 0x46546C67  # "glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942

#: glTF component types by numpy dtype, and back.
COMPONENT = {np.dtype(np.int8): 5120, np.dtype(np.uint8): 5121, np.dtype(np.int16): 5122,
             np.dtype(np.uint16): 5123, np.dtype(np.uint32): 5125, np.dtype(np.float32): 5126}
DTYPE = {v: k for k, v in COMPONENT.items()}
#: Accessor types by number of components.
TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
WIDTH = {v: k for k, v in TYPE.items()}
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
LINEAR = 9729


class GltfError(ValueError):
    """A .glb that this reader cannot read."""


@dataclass
class Gltf:
    """A glTF document being built: `json` is the glTF JSON, `blob` the BIN chunk so far."""

    json: dict = field(default_factory=lambda: {"asset": {"version": "2.0"}})
    blob: bytearray = field(default_factory=bytearray)

    def _add(self, key: str, item: dict) -> int:
        items = self.json.setdefault(key, [])
        items.append(item)
        return len(items) - 1

    def view(self, data: bytes, target: int | None = None, align: int = 4) -> int:
        """A bufferView over `data`, appended to the BIN chunk at an `align`-byte boundary."""
        self.blob.extend(b"\0" * (-len(self.blob) % align))
        item = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target is not None:
            item["target"] = target
        self.blob.extend(data)
        return self._add("bufferViews", item)

    def accessor(self, array: np.ndarray, *, target: int | None = None, normalized: bool = False,
                 bounds: bool = False) -> int:
        """An accessor over `array` (count,) or (count, width) of a glTF component type."""
        a = np.ascontiguousarray(array)
        width = 1 if a.ndim == 1 else a.shape[1]
        item = {"bufferView": self.view(a.tobytes(), target, max(4, a.dtype.itemsize)),
                "componentType": COMPONENT[a.dtype], "count": int(a.shape[0]), "type": TYPE[width]}
        if normalized:
            item["normalized"] = True
        if bounds:
            self._bounds(item, a.reshape(len(a), width))
        return self._add("accessors", item)

    def sparse_accessor(self, count: int, indices: np.ndarray, values: np.ndarray) -> int:
        """A float VEC3 accessor of `count` zeros but at `indices` (increasing), where it holds `values`."""
        idx = np.asarray(indices)
        if len(idx) == 0:
            # No buffer view and no sparse part: all zeros (glTF 2.0, 3.6.2.3).
            item = {"componentType": 5126, "count": int(count), "type": "VEC3", "min": [0.0] * 3, "max": [0.0] * 3}
            return self._add("accessors", item)
        if np.any(np.diff(idx) <= 0):
            raise ValueError("sparse indices must increase strictly")
        kind = np.uint16 if count <= 65535 else np.uint32
        v = np.ascontiguousarray(values, dtype=np.float32)
        item = {"componentType": 5126, "count": int(count), "type": "VEC3",
                "sparse": {"count": int(len(idx)),
                           "indices": {"bufferView": self.view(idx.astype(kind).tobytes()),
                                       "componentType": COMPONENT[np.dtype(kind)]},
                           "values": {"bufferView": self.view(v.tobytes())}}}
        # The bounds are those of the whole accessor, zeros included (when some are left).
        full = v if len(idx) == count else np.concatenate([v, np.zeros((1, 3), np.float32)])
        self._bounds(item, full)
        return self._add("accessors", item)

    @staticmethod
    def _bounds(item: dict, a: np.ndarray) -> None:
        item["min"] = [float(x) for x in a.min(axis=0)]
        item["max"] = [float(x) for x in a.max(axis=0)]

    def image(self, png: bytes, mime: str = "image/png") -> int:
        """An image embedded in the BIN chunk."""
        return self._add("images", {"bufferView": self.view(png), "mimeType": mime})

    def texture(self, image: int, sampler: dict | None = None) -> int:
        """A texture of `image` with its sampler (default: linear filtering, no mipmaps)."""
        samplers = self.json.setdefault("samplers", [])
        spec = sampler or {"magFilter": LINEAR, "minFilter": LINEAR}
        if spec not in samplers:
            samplers.append(spec)
        return self._add("textures", {"sampler": samplers.index(spec), "source": image})

    def add(self, key: str, item: dict) -> int:
        """Any other top-level item (meshes, nodes, skins, materials, cameras, animations, scenes)."""
        return self._add(key, item)

    def glb(self) -> bytes:
        """The document as a .glb: header, JSON chunk (space-padded), BIN chunk (zero-padded)."""
        doc = dict(self.json)
        blob = bytes(self.blob) + b"\0" * (-len(self.blob) % 4)
        if blob:
            doc["buffers"] = [{"byteLength": len(blob)}]
        text = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode("utf-8")
        text += b" " * (-len(text) % 4)
        chunks = struct.pack("<II", len(text), CHUNK_JSON) + text
        if blob:
            chunks += struct.pack("<II", len(blob), CHUNK_BIN) + blob
        return struct.pack("<III", GLB_MAGIC, 2, 12 + len(chunks)) + chunks


@dataclass
class Glb:
    """A .glb read back: its JSON and its BIN chunk, with accessors decoded on demand."""

    json: dict
    blob: bytes
    _decoded: dict = field(default_factory=dict, repr=False)

    def view_bytes(self, index: int) -> bytes:
        """The bytes of bufferView `index`."""
        v = self.json["bufferViews"][index]
        start = v.get("byteOffset", 0)
        return self.blob[start:start + v["byteLength"]]

    def accessor(self, index: int) -> np.ndarray:
        """Accessor `index` as an array (count,) or (count, width), sparse values applied, normalized ints
        as floats (decoded once; do not write to it)."""
        if index not in self._decoded:
            self._decoded[index] = self._decode(index)
        return self._decoded[index]

    def _decode(self, index: int) -> np.ndarray:
        a = self.json["accessors"][index]
        dtype, width, count = DTYPE[a["componentType"]], WIDTH[a["type"]], a["count"]
        if "bufferView" in a:
            view = self.json["bufferViews"][a["bufferView"]]
            stride = view.get("byteStride", dtype.itemsize * width)
            raw = self.view_bytes(a["bufferView"])
            offset = a.get("byteOffset", 0)
            rows = np.ndarray((count, width), dtype=dtype, buffer=raw, offset=offset, strides=(stride, dtype.itemsize))
            out = np.array(rows)
        else:
            out = np.zeros((count, width), dtype)
        if "sparse" in a:
            s = a["sparse"]
            idx = np.frombuffer(self.view_bytes(s["indices"]["bufferView"]), DTYPE[s["indices"]["componentType"]],
                                s["count"], s["indices"].get("byteOffset", 0))
            vals = np.frombuffer(self.view_bytes(s["values"]["bufferView"]), dtype, s["count"] * width,
                                 s["values"].get("byteOffset", 0)).reshape(-1, width)
            out[idx.astype(np.int64)] = vals
        if a.get("normalized"):
            out = out.astype(np.float64) / float(np.iinfo(dtype).max)
        return out[:, 0] if width == 1 else out


def read_glb(data: bytes) -> Glb:
    """Parse a .glb's header and chunks."""
    if len(data) < 20:
        raise GltfError("too short for a .glb")
    magic, version, length = struct.unpack_from("<III", data)
    if magic != GLB_MAGIC or version != 2:
        raise GltfError("not a glTF 2.0 binary (.glb)")
    if length > len(data):
        raise GltfError(f"the header says {length} bytes, the file has {len(data)}")
    at, doc, blob = 12, None, b""
    while at + 8 <= length:
        size, kind = struct.unpack_from("<II", data, at)
        body = data[at + 8:at + 8 + size]
        if kind == CHUNK_JSON:
            doc = json.loads(body.decode("utf-8"))
        elif kind == CHUNK_BIN:
            blob = body
        at += 8 + size + (-size % 4)
    if doc is None:
        raise GltfError("no JSON chunk")
    return Glb(doc, blob)
