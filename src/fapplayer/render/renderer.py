"""Renderer: one offscreen pyrender context and one scene for a whole stream of poses."""
from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from ..errors import BackendError
from ..face.model import FaceModel
from ..options import DEFAULT_BACKGROUND, VIEWS
from .backend import backend_module, select_backend
from .camera import FIELD_OF_VIEW, frame_points, three_point_lights
from .lighting import ThreePointLighting
from .shading import PartShading, is_textured, part_alpha

T = TypeVar("T")

CHIN_MARGIN = 0.04  # share of the feature points' height kept below the chin
#: A frame counts as drawn when this share of sampled pixels differs from the background.
MIN_DRAWN_SHARE = 0.002


def framing_points(face: FaceModel) -> np.ndarray:
    """The points a camera frames: the head from its lowest feature point (the chin) up.

    Feature points alone would crop the skull and hair (11.x marks only the hairline), and all
    vertices would frame a neck or shoulders; so the feature points decide where the head ends
    below and every vertex above that point counts.
    """
    allv = np.concatenate([p.vertices for p in face.parts.values() if p.role != "hidden"])
    fps = np.array([np.asarray(fp.position, float) for fp in face.feature_points.values()]).reshape(-1, 3)
    if len(fps) < 4:
        return allv
    chin = fps[:, 1].min() - CHIN_MARGIN * np.ptp(fps[:, 1])
    return np.concatenate([fps, allv[allv[:, 1] >= chin]])


@dataclass
class PreparedFrame:
    """Vertex buffers of the parts that changed in one frame (`Renderer.prepare`), and the time it took."""

    buffers: dict[str, np.ndarray]
    seconds: float


class Drawing:
    """One frame as drawn and read back, made into its picture when first asked for, in any thread.

    The drawing is supersampled (gpu.TimedRenderer); shrinking it to the picture is CPU work that
    needs no GL, so `play` asks for the picture in the writer's thread, off the thread that draws.
    """

    def __init__(self, rgba: np.ndarray, shrink: Callable[[np.ndarray], np.ndarray]):
        self._rgba: np.ndarray | None = rgba
        self._shrink = shrink
        self._picture: np.ndarray | None = None
        self._lock = threading.Lock()

    def picture(self) -> np.ndarray:
        """(h, w, 3) uint8 RGB, top row first: a read-only view, the same one at every call."""
        with self._lock:
            if self._picture is None:
                picture = self._shrink(self._rgba)
                picture.flags.writeable = False
                self._picture, self._rgba = picture, None
            return self._picture


class Renderer:
    """Offscreen renderer of one face: `render(parts)` -> (h, w, 3) uint8 RGB (read-only)."""

    def __init__(
        self,
        face: FaceModel,
        size: tuple[int, int] = (640, 480),
        view: str = "front",
        background: tuple[float, float, float] = DEFAULT_BACKGROUND,
        backend: str | None = None,
        drawing: Callable[[int, int, float], object] | None = None,
        camera: tuple[np.ndarray, float] | None = None,
    ):
        """`drawing(width, height, supersampling)` makes the GL side (default gpu.TimedRenderer): benchmarks
        swap it to compare ways of antialiasing. `camera` = (pose (4, 4) in the face frame, vertical
        field of view in radians) replaces the view's framing: a photo's camera, to lay the head over it."""
        width, height = (int(size[0]), int(size[1]))
        if width < 1 or height < 1:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        if view not in VIEWS:
            raise ValueError(f"unknown view {view!r}: expected one of {', '.join(VIEWS)}")
        self.backend = select_backend(backend)
        self.face = face
        self.size = (width, height)
        self.view = view
        self.background = tuple(float(c) for c in background[:3])
        self.frames_rendered = 0  # pictures returned by render()
        self.frames_drawn = 0  # of those, drawn by GL (the rest repeat the last, nothing having moved)
        self._last_drawing: Drawing | None = None
        self._moved = False  # a part was given new positions since the last draw
        self.gl_seconds = 0.0  # everything GL does for a frame: upload, drawing and read-back
        self.update_seconds = 0.0  # normals, lighting and interleaving of changed parts (prepare), on the CPU

        import pyrender  # only now: select_backend() has set PYOPENGL_PLATFORM

        from .gpu import GpuBatch, TimedRenderer, draw_batches, draw_key
        from .surfaces import seen_inside

        self._pyrender = pyrender
        # FLAT: colours arrive lit from the vertices (lighting.py); pyrender only rasterises.
        self.flags = pyrender.RenderFlags.FLAT
        if camera is None:
            pose, distance = frame_points(framing_points(face), view, width / height)
            yfov = FIELD_OF_VIEW
        else:
            pose, yfov = np.asarray(camera[0], float), float(camera[1])
            distance = float(np.linalg.norm(pose[:3, 3] - framing_points(face).mean(axis=0)))
        lights = [(direction, intensity) for _, direction, intensity in three_point_lights(pose)]
        self.lighting = ThreePointLighting(pose[:3, 3], lights)
        # Role "hidden" (shading shells, a cornea) is animated like the rest but never drawn.
        drawn = {name: part for name, part in face.parts.items() if part.role != "hidden"}
        self.hidden = frozenset(face.parts) - frozenset(drawn)
        inside = seen_inside(face)
        keys = {name: draw_key(part, is_textured(part), part_alpha(part), name in inside) for name, part in drawn.items()}
        drawing_side = int(max(width, height) * backend_module(self.backend).SUPERSAMPLING)
        self._shading: dict[str, PartShading] = {}
        self.batches: list[GpuBatch] = []
        self.parts: dict[str, GpuBatch] = {}  # part name -> the batch that draws it
        self.scene = pyrender.Scene(bg_color=(*self.background, 1.0))
        for names in draw_batches(keys):
            parts = [drawn[name] for name in names]
            points = np.concatenate([np.asarray(part.vertices, float).reshape(-1, 3) for part in parts])
            origin = points.mean(axis=0) if len(points) else np.zeros(3)
            shadings = [PartShading(part, self.lighting, origin) for part in parts]
            batch = GpuBatch(parts, shadings, keys[names[0]], drawing_side)
            self.batches.append(batch)
            for name, shading in zip(names, shadings):
                self._shading[name], self.parts[name] = shading, batch
            node_pose = np.eye(4)
            node_pose[:3, 3] = origin  # the buffer holds positions relative to it
            self.scene.add(batch.mesh, name=batch.mesh.name, pose=node_pose)
        camera = pyrender.PerspectiveCamera(
            yfov=yfov, aspectRatio=width / height, znear=distance * 0.05, zfar=distance * 20
        )
        self.camera_pose = pose
        self.yfov = yfov
        self.scene.add(camera, pose=pose)
        self._bg_u8 = np.round(np.asarray(self.background) * 255).astype(np.int16)
        self._platform = None
        self._gl = None
        try:
            # pyrender's OffscreenRenderer would terminate the shared EGL display when closed;
            # the backend module gives a platform that does not, and we drive pyrender.Renderer.
            platform = backend_module(self.backend).create_platform(width, height)
            platform.init_context()
            platform.make_current()
            self._platform = platform
            self._gl = (drawing or TimedRenderer)(width, height, backend_module(self.backend).SUPERSAMPLING)
            self.supersampling = self._gl.supersampling  # the drawing's size over the picture's
        except Exception as exc:  # EGL/OSMesa report a missing device as assertion or GL errors
            if self._platform is not None:
                self._platform.delete_context()
                self._platform = None
            package = backend_module(self.backend).APT_PACKAGE
            raise BackendError(
                f"could not start the {self.backend} offscreen context ({type(exc).__name__}: {exc}); "
                f"is {package} (and a Mesa driver) installed?"
            ) from None

    @property
    def upload_seconds(self) -> float:
        """Time spent sending changed vertex buffers to the GPU."""
        return sum(batch.primitive.upload_seconds for batch in self.batches)

    @property
    def readback_seconds(self) -> float:
        """Time spent reading rendered pixels back from the GPU."""
        return 0.0 if self._gl is None else self._gl.readback_seconds

    def prepare(self, parts: Mapping[str, np.ndarray] | None) -> PreparedFrame:
        """Shade new positions for some parts into vertex buffers, without touching GL.

        May run in another thread than `render` (one preparing thread at a time), as long as
        the prepared frames are rendered in the order they were prepared.
        """
        t0 = time.perf_counter()
        buffers = {}
        for name, vertices in (parts or {}).items():
            if name in self.hidden:
                continue
            if name not in self._shading:
                raise ValueError(f"unknown part {name!r}: the face has {', '.join(self._shading)}")
            buffer = self._shading[name].shade(vertices)
            if buffer is not None:
                buffers[name] = buffer
        return PreparedFrame(buffers, time.perf_counter() - t0)

    def update(self, parts: Mapping[str, np.ndarray] | PreparedFrame | None) -> list[str]:
        """Take new positions (or a prepared frame) for some parts; returns the names of those that changed."""
        frame = parts if isinstance(parts, PreparedFrame) else self.prepare(parts)
        self.update_seconds += frame.seconds
        for name, buffer in frame.buffers.items():
            self.parts[name].show(name, buffer)
            self._moved = True
        return list(frame.buffers)

    def render(self, parts: Mapping[str, np.ndarray] | PreparedFrame | None = None) -> np.ndarray:
        """Draw the face with `parts` deformed (others as last given, neutral at first).

        Returns the picture, (h, w, 3) uint8 RGB top row first: a read-only view of the frame's
        own read-back buffer, never written again (copy it to change it).
        """
        for picture, _ in self.pictures([(parts, None)]):
            return picture

    def pictures(self, frames: Iterable[tuple[Mapping[str, np.ndarray] | PreparedFrame | None, T]]
                 ) -> Iterator[tuple[np.ndarray, T]]:
        """`render` for each (parts, payload) in turn, yielding (picture, payload) in the same order (see `drawings`)."""
        for drawing, payload in self.drawings(frames):
            yield drawing.picture(), payload

    def drawings(self, frames: Iterable[tuple[Mapping[str, np.ndarray] | PreparedFrame | None, T]]
                 ) -> Iterator[tuple[Drawing, T]]:
        """Draw each (parts, payload) in turn, yielding (Drawing, payload) in the same order.

        Each frame is drawn before the one before it is read back, so that a GPU can draw the
        next frame while this thread reads the last. Mesa's software rasteriser gains nothing
        from it: there, reading any drawing waits until everything sent so far is drawn
        (measured on the ICT head at 640x480, 8 paired runs of `play`: 1.03 times the frames a
        second of drawing and reading each frame in turn, within the runs' spread). A frame in
        which nothing moved is not drawn: it gets the drawing before it (streams hold still
        between expressions, during pauses in speech), the camera, lights and scene being fixed.
        """
        if self._gl is None:
            raise BackendError("the renderer is closed")
        pipelined = self._platform.supports_framebuffers()
        waiting: list = []  # payloads of the drawing not yet read back (it, then frames that repeat it)
        slot = self._gl.slot
        for parts, payload in frames:
            self.update(parts)
            if not (self._moved or (self._last_drawing is None and not waiting)):
                if waiting:
                    waiting.append(payload)
                else:
                    self.frames_rendered += 1
                    yield self._last_drawing, payload
                continue
            if pipelined:
                slot = 1 - slot
                self.draw(slot)
                if waiting:
                    yield from self._collect(1 - slot, waiting)
                waiting = [payload]
            else:
                yield from self._collect(None, [payload])
        if waiting:
            yield from self._collect(slot, waiting)

    def draw(self, slot: int) -> None:
        """Start drawing the scene as it now is into drawing `slot` (the rasteriser works on, in its
        threads); `drawings` calls it once for each frame it draws, and only it."""
        self._platform.make_current()
        t0 = time.perf_counter()
        self._gl.use_slot(slot)
        self._gl.deferred = True
        try:
            self._gl.render(self.scene, self.flags | self._pyrender.RenderFlags.OFFSCREEN)
        except Exception as exc:
            raise BackendError(f"rendering frame {self.frames_rendered} failed: {type(exc).__name__}: {exc}") from None
        finally:
            self._gl.deferred = False
        self._moved = False
        self.frames_drawn += 1
        self.gl_seconds += time.perf_counter() - t0

    def _collect(self, slot: int | None, payloads: list) -> Iterator[tuple[Drawing, object]]:
        """The drawing in `slot` (None: draw and read now, without framebuffers) for each payload."""
        t0 = time.perf_counter()
        try:
            if slot is None:
                self._platform.make_current()
                self._gl.render(self.scene, self.flags)
                rgba = self._gl.read_color_buf()
                self._moved = False
                self.frames_drawn += 1
            else:
                self._platform.make_current()
                rgba = self._gl.read_drawing(slot)
        except Exception as exc:
            raise BackendError(f"rendering frame {self.frames_rendered} failed: {type(exc).__name__}: {exc}") from None
        self.gl_seconds += time.perf_counter() - t0
        self._check_drawn(rgba)
        drawing = self._last_drawing = Drawing(rgba, self._gl.shrink)
        for payload in payloads:
            self.frames_rendered += 1
            yield drawing, payload

    def _check_drawn(self, image: np.ndarray) -> None:
        """A drawing (any size, RGB or RGBA) of pure background means the GL backend failed: never pass it on."""
        # About 5000 pixels evenly spread tell a face from an empty frame at any size, for a
        # fraction of a millisecond (this runs on every frame, in the drawing thread).
        step = max(1, int(np.sqrt(image.shape[0] * image.shape[1] / 5000)))
        sample = image[::step, ::step, :3].astype(np.int16)
        drawn = np.abs(sample - self._bg_u8).max(axis=2) > 12
        if drawn.mean() < MIN_DRAWN_SHARE:
            raise BackendError(
                f"frame {self.frames_rendered} came back empty from the {self.backend} backend "
                f"(only background colour, though the face is framed in view)"
            )

    def redraw(self) -> None:
        """Draw the next frame even if nothing moved (benchmarks time the drawing itself)."""
        self._moved = True

    def make_current(self) -> None:
        """Make this renderer's GL context current in the calling thread (before GL calls of one's own)."""
        self._platform.make_current()

    def release(self) -> None:
        """Let another thread draw with this renderer next (its GL context stops being current in this one)."""
        if getattr(self, "_platform", None) is not None:
            self._platform.make_uncurrent()

    def close(self) -> None:
        """Free the GL context (the renderer cannot draw afterwards)."""
        if getattr(self, "_gl", None) is not None:
            self._platform.make_current()
            self._gl.delete()
            self._gl = None
        if getattr(self, "_platform", None) is not None:
            self._platform.delete_context()
            self._platform = None

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
