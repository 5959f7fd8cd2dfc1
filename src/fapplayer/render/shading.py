"""The CPU half of drawing a frame: deformed vertices -> the vertex buffer the GPU is sent.

Per part: smooth normals on the unsplit mesh, the three-point lighting of lighting.py, and the
interleaved float32 layout of the part's pyrender primitive (position, [uv,] rgba). Nothing here
touches OpenGL, so a player can shade the next frame in another thread while the GL thread
draws this one (the kernels release the GIL).
"""
from __future__ import annotations

import numpy as np

from ..face.model import FacePart
from .kernels import vertex_faces, vertex_normals
from .lighting import ROLE_FINISH, ThreePointLighting, srgb_to_linear


def is_textured(part: FacePart) -> bool:
    """Whether the part is drawn with its texture (it has one, and texture coordinates)."""
    return part.texture is not None and part.render_arrays().uv is not None


def part_alpha(part: FacePart) -> float:
    """The part's colour alpha (1 when its colour has none)."""
    color = np.asarray(part.color, float)
    return float(color[3]) if len(color) > 3 else 1.0


class PartShading:
    """One FacePart's vertex buffer, made from its positions each frame.

    `shade` returns a new array every time, so a buffer handed to the GL thread is never written
    again; the scratch arrays for normals are reused, so one thread at a time shades a part.
    """

    def __init__(self, part: FacePart, lighting: ThreePointLighting, origin: np.ndarray | None = None):
        arrays = part.render_arrays()
        self.name = part.name
        self.lighting = lighting
        self.finish = ROLE_FINISH.get(part.role, ROLE_FINISH["other"])
        self.textured = is_textured(part)
        self.albedo = np.ones(3) if self.textured else srgb_to_linear(np.asarray(part.color, float)[:3])
        self.alpha = part_alpha(part)
        # pyrender draws blended meshes far to near by node position, so a mesh's node sits at
        # its centre (`origin`, by default the part's) and its buffer holds positions relative to that.
        if origin is None:
            origin = part.vertices.mean(axis=0) if len(part.vertices) else np.zeros(3)
        self.origin = np.asarray(origin, float)
        self.n_vertices = len(part.vertices)
        self.vertex_index = np.asarray(arrays.vertex_index, dtype=np.int64)
        self.faces = np.ascontiguousarray(part.faces, dtype=np.int64)
        self.pointer, self.incident = vertex_faces(self.faces, self.n_vertices)
        self._face_normals = np.zeros((len(self.faces), 3))
        self._normals = np.zeros((self.n_vertices, 3))
        self._light = np.zeros((8, self.n_vertices))
        width = 3 + (2 if self.textured else 0) + 4
        self._template = np.zeros((len(self.vertex_index), width), dtype=np.float32)
        if self.textured:
            self._template[:, 3:5] = arrays.uv
        self._template[:, -1] = self.alpha
        self._last: np.ndarray | None = None  # the positions last shaded, to skip parts that did not move
        self.neutral = self.shade(part.vertices)

    def shade(self, vertices: np.ndarray) -> np.ndarray | None:
        """The interleaved buffer (r, 7 or 9) float32 for positions (n, 3); None if they did not change."""
        v = np.ascontiguousarray(vertices, dtype=np.float64)
        if v.shape != (self.n_vertices, 3):
            raise ValueError(f"part {self.name!r}: expected ({self.n_vertices}, 3) positions, got {v.shape}")
        if self._last is not None and np.array_equal(v, self._last):
            return None
        # Normals come from the unsplit mesh so that uv seams do not show as creases.
        vertex_normals(v, self.faces, self.pointer, self.incident, self._face_normals, self._normals)
        out = self._template.copy()
        self.lighting.shade_into(v, self._normals, self.vertex_index, self.origin, self.albedo, self.finish,
                                 out, out.shape[1] - 4, self._light)
        if self._last is None:
            self._last = v.copy()
        else:
            np.copyto(self._last, v)
        return out
