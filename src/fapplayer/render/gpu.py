"""pyrender objects for face parts whose vertices change every frame.

This module imports pyrender, which binds PyOpenGL's platform: the backend is chosen first.

pyrender uploads a primitive's vertex data once, when the primitive enters a GL context, into one
interleaved buffer (positions, texture coordinates, colours); assigning `primitive.positions`
afterwards changes only the Python copy. `StreamedPrimitive` is given each moved part's new
interleaved rows (made by shading.py) and re-sends just those rows with glBufferSubData at the
moment pyrender binds the primitive for drawing (the context is current then). The index buffer,
the vertex array object and the textures stay resident. Parts that pyrender would draw alike
(same texture, blending and culling) share one primitive, a `GpuBatch`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .backend import ensure_backend

ensure_backend()  # imported directly (not through Renderer): the default backend, before pyrender

import pyrender  # noqa: E402 - must follow the backend choice
from OpenGL.GL import (  # noqa: E402
    GL_ARRAY_BUFFER,
    GL_COLOR_ATTACHMENT0,
    GL_DEPTH_ATTACHMENT,
    GL_DEPTH_COMPONENT24,
    GL_DRAW_FRAMEBUFFER,
    GL_FRONT,
    GL_LINEAR,
    GL_MAX_RENDERBUFFER_SIZE,
    GL_MAX_VIEWPORT_DIMS,
    GL_READ_FRAMEBUFFER,
    GL_RENDERBUFFER,
    GL_RGBA,
    GL_RGBA8,
    GL_UNSIGNED_BYTE,
    glBindBuffer,
    glBindFramebuffer,
    glBindRenderbuffer,
    glBufferSubData,
    glDeleteFramebuffers,
    glDeleteRenderbuffers,
    glFinish,
    glFlush,
    glFramebufferRenderbuffer,
    glGenFramebuffers,
    glGenRenderbuffers,
    glGetIntegerv,
    glReadBuffer,
    glReadPixels,
    glRenderbufferStorage,
)

from ..face.model import FacePart  # noqa: E402
from .kernels import shrink_half, shrink_two_thirds  # noqa: E402
from .shading import PartShading  # noqa: E402
from .surfaces import has_transparency, single_sided  # noqa: E402

#: Drawing size over picture size that read-back can shrink (an area mean each).
SHRINKS = (1, 1.5, 2)
#: Drawings a renderer keeps: one can be read back while the next is drawn (Renderer.drawings).
DRAWINGS = 2


class StreamedPrimitive(pyrender.Primitive):
    """A triangle primitive whose interleaved vertex buffer is re-sent, a run of rows at a time (`send`)."""

    def __init__(self, interleaved: np.ndarray, has_uv: bool, *, blended: bool = False, **kwargs):
        self.blended = blended
        super().__init__(
            positions=interleaved[:, 0:3],
            texcoord_0=interleaved[:, 3:5] if has_uv else None,
            color_0=interleaved[:, -4:],
            **kwargs,
        )
        self.row_bytes = interleaved.shape[1] * interleaved.itemsize
        self._pending = {0: interleaved}  # first row -> rows to send before the next draw
        self.upload_seconds = 0.0  # time spent in glBufferSubData, for the benchmark's split

    @property
    def is_transparent(self) -> bool:
        """Whether pyrender must draw this after the opaque primitives: a blended one always.

        pyrender2 0.2.2's Texture never finds its own transparency (its source setter caches
        False), so a blended, textured primitive passed for opaque and was drawn among the opaque
        ones by distance: eyelashes drawn before the skin behind them kept their clear texels'
        depth, and the background showed through them (the eye opening in profile)."""
        return self.blended or super().is_transparent

    def send(self, first_row: int, rows: np.ndarray) -> None:
        """Send `rows` (same layout, never written afterwards) from row `first_row` on, before the next draw."""
        self._pending[first_row] = rows

    def _add_to_context(self):
        super()._add_to_context()
        # pyrender's first buffer is the interleaved vertex buffer, filled from the attributes
        # given at construction: what is pending is sent over it on first use.
        self._vertex_buffer = self._buffers[0]

    def _bind(self):
        super()._bind()
        if self._pending:
            t0 = time.perf_counter()
            glBindBuffer(GL_ARRAY_BUFFER, self._vertex_buffer)
            for first_row, rows in self._pending.items():
                glBufferSubData(GL_ARRAY_BUFFER, first_row * self.row_bytes, rows.nbytes, rows)
            self._pending = {}
            self.upload_seconds += time.perf_counter() - t0


def texture_of(part: FacePart, drawing_side: int = 0) -> tuple[pyrender.Texture | None, bool]:
    """The part's texture for pyrender, and whether it has real transparency.

    A texture at most twice `drawing_side` (the drawing's larger side, in pixels) is sampled
    without mipmaps: a face's texture wraps the whole head, so where it is seen it is shrunk
    about 2:1 at most, which the supersampled drawing averages; trilinear filtering cost 8 to
    11 % of the ICT head's frame on llvmpipe. Larger textures keep mipmaps.
    """
    if part.texture is None:
        return None, False
    image = part.texture
    has_alpha = has_transparency(image)
    pixels = np.asarray(image.convert("RGBA" if has_alpha else "RGB"), dtype=np.uint8)
    sampler = pyrender.Sampler(magFilter=GL_LINEAR, minFilter=GL_LINEAR) if max(image.size) <= 2 * drawing_side else None
    if not has_alpha and (pixels.shape[1] * 3) % 4:
        # pyrender uploads with OpenGL's default 4-byte row alignment: RGB rows of another
        # length would be read skewed (stripes). Opaque RGBA rows are always aligned.
        alpha = np.full(pixels.shape[:2] + (1,), 255, dtype=np.uint8)
        return pyrender.Texture(source=np.concatenate([pixels, alpha], axis=2), source_channels="RGBA",
                                sampler=sampler), False
    # pyrender flips rows on upload, so GL's t = 0 is the image's bottom row: exactly the
    # FacePart convention (uv origin at the image's bottom-left, image the right way up).
    return pyrender.Texture(source=pixels, source_channels="RGBA" if has_alpha else "RGB", sampler=sampler), has_alpha


def part_material(texture: pyrender.Texture | None, blend: bool, culled: bool) -> pyrender.MetallicRoughnessMaterial:
    """A material that only carries the texture, blending and culling: colour and light come per vertex."""
    return pyrender.MetallicRoughnessMaterial(
        baseColorFactor=(1.0, 1.0, 1.0, 1.0),
        baseColorTexture=texture,
        alphaMode="BLEND" if blend else "OPAQUE",
        doubleSided=not culled,
    )


def far_to_near(faces: np.ndarray, positions: np.ndarray, camera_position: np.ndarray) -> np.ndarray:
    """Triangles reordered from the farthest to the nearest (seen from the camera).

    Blended triangles write depth even where their texture is clear: drawn near-first, a clear
    strand of hair would hide the hair behind it. The view is fixed for a renderer and faces move
    little, so one ordering at start-up holds.
    """
    centres = positions[faces].mean(axis=1)
    distance = np.linalg.norm(centres - np.asarray(camera_position, float), axis=1)
    return faces[np.argsort(-distance, kind="stable")]


@dataclass(frozen=True)
class DrawKey:
    """What a part's primitive needs from pyrender; parts with equal keys are drawn as one primitive."""

    texture: int | None  # id() of the texture image, shared by the parts that use it (both irises)
    blend: bool
    culled: bool


def draw_key(part: FacePart, textured: bool, alpha: float, inside_seen: bool = False) -> DrawKey:
    """The key of a part drawn with (`textured`) or without its texture, at colour alpha `alpha`;
    `inside_seen`: its inside can be seen (surfaces.seen_inside), so its back faces are drawn."""
    blend = bool(textured and has_transparency(part.texture)) or alpha < 1.0
    return DrawKey(id(part.texture) if textured else None, blend, single_sided(part, blend, inside_seen))


def draw_batches(keys: dict[str, DrawKey]) -> list[list[str]]:
    """Part names grouped by key, in the order of their first part.

    pyrender's own work is about 0.35 ms of CPU per primitive and frame (binding, uniforms,
    state), as much as drawing a few thousand triangles on llvmpipe: the ICT head's 19 drawn
    parts make 5 primitives.
    """
    groups: dict[DrawKey, list[str]] = {}
    for name, key in keys.items():
        groups.setdefault(key, []).append(name)
    return list(groups.values())


class GpuBatch:
    """FaceParts of one DrawKey on the GPU: one streamed primitive, its material and texture.

    Each part's rows of the vertex buffer come from its PartShading and are re-sent alone when
    it moves; every part's positions are relative to the batch's `origin` (its node's position).
    """

    def __init__(self, parts: list[FacePart], shadings: list[PartShading], key: DrawKey, drawing_side: int = 0):
        texture, _ = texture_of(parts[0], drawing_side) if key.texture is not None else (None, False)
        self.names = [part.name for part in parts]
        self.first_row, faces, row = {}, [], 0
        for part, shading in zip(parts, shadings):
            self.first_row[part.name] = row
            faces.append(np.asarray(part.render_arrays().faces, dtype=np.int64) + row)
            row += len(shading.vertex_index)
        faces = np.concatenate(faces)
        if key.blend:
            positions = np.concatenate([p.vertices[s.vertex_index] for p, s in zip(parts, shadings)])
            faces = far_to_near(faces, positions, shadings[0].lighting.camera_position)
        neutral = np.concatenate([shading.neutral for shading in shadings])
        self.primitive = StreamedPrimitive(neutral, key.texture is not None, blended=key.blend,
                                           indices=faces.astype(np.uint32),
                                           material=part_material(texture, key.blend, key.culled))
        self.mesh = pyrender.Mesh([self.primitive], name="+".join(self.names))

    def show(self, name: str, interleaved: np.ndarray) -> None:
        """Draw the next frames with this vertex buffer for part `name` (from its PartShading)."""
        self.primitive.send(self.first_row[name], interleaved)


class TimedRenderer(pyrender.Renderer):
    """pyrender.Renderer that draws the picture supersampled, reads back only its colour, and times the read-back.

    Antialiasing: pyrender draws offscreen into a 4x multisampled framebuffer. On llvmpipe that
    doubles the time of every frame at any image size (measured on the ICT head: 56 ms a frame
    against 26 ms single-sampled, at 640x480 and at 160x120 alike), because multisampled
    triangles leave the rasteriser's fast paths. Drawing single-sampled at a larger size and
    averaging down costs far less, and smooths textures as well as edges. At 1.5 times the
    width and height (each 3x3 block of the drawing becomes 2x2 pixels) a frame cost about 0.75
    of one drawn at twice the size, paired in one run (benchmarks/bench_antialias.py), for a
    picture 42 dB PSNR from it; 2x is kept for odd sizes, which 3:2 cannot divide. So
    `_main_fb_ms`, where pyrender's offscreen pass draws, is a plain framebuffer of the
    drawing's size here (and `_main_fb`, pyrender's resolved copy, the same one); there are two
    (`DRAWINGS`), so that one can be read back while the next is drawn. The drawing is read back
    whole and shrunk on the CPU (`shrink`, which needs no GL and so can run in another thread;
    kernels.py: about 1 ms for 3:2 at 640x480, 0.2 ms for 2:1): GL's own linear blit cost 5 ms
    of CPU on llvmpipe, which draws it as a textured quad, and could not make a 3:2 area mean.

    Read-back: pyrender's also reads and linearises the depth buffer (a few ms a frame at
    640x480 on a software rasteriser), which a video never uses, and there is no flag to skip
    it. Colour is asked for as RGBA, the framebuffer's own layout: asked for RGB, Mesa repacks
    every pixel (2.4 to 8 ms more CPU a frame at 640x480). Rows come bottom first, as GL stores
    them; `shrink` turns them the right way up.
    """

    def __init__(self, width: int, height: int, supersampling: float = 1):
        if supersampling not in SHRINKS:
            raise ValueError(f"supersampling is one of {', '.join(map(str, SHRINKS))}, got {supersampling!r}")
        if supersampling == 1.5 and (width % 2 or height % 2):
            supersampling = 2  # 3:2 needs even sizes
        # The largest drawing GL allows (llvmpipe: 16384, so any picture up to 8192 pixels wide is
        # supersampled); past it the picture is drawn at its own size.
        limit = min(int(glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE)), *(int(d) for d in glGetIntegerv(GL_MAX_VIEWPORT_DIMS)))
        factor = supersampling if max(width, height) * supersampling <= limit else 1
        self.slot = 0
        self._slots: list[tuple[int, int, int]] = []  # (framebuffer, colour, depth) of each drawing
        self.deferred = False  # True: a draw only starts the rasteriser, and read_drawing() collects it
        super().__init__(int(width * factor), int(height * factor))
        self.supersampling = factor
        self.picture_size = (int(width), int(height))
        self.readback_seconds = 0.0

    def _configure_main_framebuffer(self):
        drawing = (self.viewport_width, self.viewport_height)
        if self._slots and self._main_fb_dims == drawing:
            return
        self._delete_main_framebuffer()
        for _ in range(DRAWINGS):
            colour, depth = (int(name) for name in glGenRenderbuffers(2))
            for name, layout in ((colour, GL_RGBA8), (depth, GL_DEPTH_COMPONENT24)):
                glBindRenderbuffer(GL_RENDERBUFFER, name)
                glRenderbufferStorage(GL_RENDERBUFFER, layout, *drawing)
            self._slots.append((_framebuffer(colour, depth), colour, depth))
        self._main_fb_dims = drawing
        self.use_slot(self.slot)

    def _delete_main_framebuffer(self):
        for framebuffer, colour, depth in getattr(self, "_slots", []):
            glDeleteFramebuffers(1, [framebuffer])
            glDeleteRenderbuffers(2, [colour, depth])
        self._slots = []
        self._main_fb = self._main_fb_ms = self._main_cb = self._main_db = self._main_cb_ms = self._main_db_ms = None
        self._main_fb_dims = (None, None)

    def use_slot(self, slot: int) -> None:
        """Draw the next frames into drawing `slot` (0 or 1), and read back from it."""
        self.slot = slot
        if self._slots:
            self._main_fb_ms = self._main_fb = self._slots[slot][0]

    def _read_main_framebuffer(self, scene, flags):
        if flags & (pyrender.RenderFlags.DEPTH_ONLY | pyrender.RenderFlags.RGBA):
            raise ValueError("this renderer reads back colour only (RGB), never depth or alpha")
        if self.deferred:
            glFlush()  # the rasteriser starts on this drawing; read_drawing() collects it later
            return None, None
        glFinish()  # the rasteriser's work counts as drawing, not as read-back
        return self.read_colour(), None

    def read_drawing(self, slot: int | None = None) -> np.ndarray:
        """Drawing `slot` (default: the current one) as read back: (H, W, 4) RGBA at the drawing's size, bottom row first."""
        t0 = time.perf_counter()
        try:
            glBindFramebuffer(GL_READ_FRAMEBUFFER, self._slots[self.slot if slot is None else slot][0])
            return read_rgba(*self._main_fb_dims)
        finally:
            self.readback_seconds += time.perf_counter() - t0

    def shrink(self, drawing: np.ndarray) -> np.ndarray:
        """The picture of a drawing from `read_drawing` (or `read_color_buf`): (h, w, 3) uint8 RGB, top row first.

        CPU work only, into a new array (or a view of `drawing`, drawn at the picture's size): it
        may run in any thread, after the drawing's slot is reused.
        """
        if self.supersampling == 1:
            return drawing[::-1, :, :3]  # GL's rows run bottom to top: a view turns them, without a copy
        width, height = self.picture_size
        if self.supersampling == 2:
            picture = np.empty((height, width, 4), dtype=np.uint8)
            shrink_half(drawing.view(np.uint32)[..., 0], picture.view(np.uint32)[..., 0])
            return picture[::-1, :, :3]
        return shrink_two_thirds(drawing, np.empty((height, width, 3), dtype=np.uint8))

    def read_colour(self, slot: int | None = None) -> np.ndarray:
        """The picture in drawing `slot` (default: the current one), read and shrunk: (h, w, 3) RGB, top row first."""
        return self.shrink(self.read_drawing(slot))

    def read_color_buf(self) -> np.ndarray:
        """The window-system buffer (backends without framebuffer objects): RGBA, bottom row first."""
        glFinish()
        t0 = time.perf_counter()
        try:
            glBindFramebuffer(GL_READ_FRAMEBUFFER, 0)
            glReadBuffer(GL_FRONT)
            return read_rgba(self.viewport_width, self.viewport_height)
        finally:
            self.readback_seconds += time.perf_counter() - t0


def _framebuffer(colour: int, depth: int) -> int:
    """A new framebuffer object with these renderbuffers attached (depth 0: none)."""
    framebuffer = int(glGenFramebuffers(1))
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, framebuffer)
    glFramebufferRenderbuffer(GL_DRAW_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour)
    if depth:
        glFramebufferRenderbuffer(GL_DRAW_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth)
    return framebuffer


def read_rgba(width: int, height: int) -> np.ndarray:
    """The bound read framebuffer as a new (height, width, 4) uint8 array, bottom row first."""
    # Read into an array of our own: left to allocate, PyOpenGL copies the pixels once more into
    # a bytes object (a 2.7 MB copy a frame at 960x720, in the drawing thread).
    pixels = np.empty((height, width, 4), dtype=np.uint8)
    glReadPixels(0, 0, width, height, GL_RGBA, GL_UNSIGNED_BYTE, pixels)
    return pixels
