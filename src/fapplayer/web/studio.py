"""`fapplayer fit --interactive`: the personalisation page (DESIGN §1.3, the user adjusts the points).

The page shows the photos with their feature points, draggable, and the fitted, textured head
in three views. The server (`StudioServer`, on 127.0.0.1 like the viewer's) holds the session
(`Studio`): the face, the photos and their points as found or given, and what the user named to
write. A fit runs in one worker thread, the newest points first (`Fitter`: points posted while a
fit runs wait, and only the last of them is fitted next); the page moves the head itself while
a point moves (preview.py) and takes each finished fit as it comes. Save fits the points the
page holds (or takes that fit when it is the newest), textures the head from the photos and
writes the outputs `fapplayer fit` writes: the mesh, its JSON FDP, and the points of each photo
as STEM.front.json and STEM.side.json, the format --front-landmarks and --side-landmarks read,
each file atomically and none over an input (checked before the page opens).

Routes: / (the page), /static/... (its files), /session.json (photos, points, outputs),
/photo/VIEW.jpg, /mask/VIEW.png (each photo's face weight), /texture/PART.png (the head's own
textures), /topology.bin, POST /fit (JSON points -> the fit's preview, preview.py's format),
POST /save (JSON points -> JSON of what was written), /saved.glb (the mesh last saved).
"""
from __future__ import annotations

import io
import json
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from http import HTTPStatus
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..errors import FapplayerError
from .server import TYPES, LocalServer, Reply, refusal

if TYPE_CHECKING:
    from ..face import FaceModel
    from ..fit.landmarks import PhotoPoints
    from ..fit.personalise import FitOutputs, Photos
    from ..fit.photos import PhotoFit

VIEWS = ("front", "side")
MAX_POINTS_BYTES = 1024 * 1024  # a posted set of points (84 points on two photos are about 4 kB)
PHOTO_SIDE = 2048  # photos larger than this are sent to the page scaled down (the points stay in pixels)
#: A point's confidence once the user moved it on the page, or placed it where the photo had none.
MOVED, ADDED = "moved", "added"


@dataclass
class Photo:
    """One photo of the session: the image, its points as found or given, its face mask."""

    view: str
    path: Path
    image: object  # PIL RGB image
    points: PhotoPoints
    mask: np.ndarray | None = None  # (h, w) bool: the face's pixels, or None (the whole photo)

    def jpeg(self) -> bytes:
        """The photo for the page (at most PHOTO_SIDE pixels a side)."""
        image = self.image
        if max(image.size) > PHOTO_SIDE:
            k = PHOTO_SIDE / max(image.size)
            image = image.resize((round(image.size[0] * k), round(image.size[1] * k)))
        buffer = io.BytesIO()
        image.save(buffer, "JPEG", quality=92)
        return buffer.getvalue()

    def mask_png(self) -> bytes:
        """The weight Save's texture gives each pixel (texture.photo_weight) as a grey PNG, white all over without a mask."""
        from PIL import Image

        from ..fit.texture import photo_weight

        size = self.image.size
        weight = photo_weight(self.mask)
        if weight is None:
            image = Image.new("L", size, 255)
        else:
            image = Image.fromarray(np.round(255 * weight).astype(np.uint8), "L")
        if max(size) > PHOTO_SIDE:
            k = PHOTO_SIDE / max(size)
            image = image.resize((round(size[0] * k), round(size[1] * k)))
        buffer = io.BytesIO()
        image.save(buffer, "PNG")
        return buffer.getvalue()


def posted_points(data: bytes, views: tuple[str, ...]) -> dict[str, dict[str, list[float]]]:
    """Posted points: JSON {"front": {"3.5": [u, v], ...}, "side": {...}}, checked; a bad one is a FapplayerError."""
    from ..mpeg4 import FEATURE_POINTS

    try:
        posted = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FapplayerError(f"expected the points as JSON, found {type(exc).__name__}: {exc}") from None
    except (RecursionError, ValueError) as exc:  # nested ~1000 deep; an integer of more digits than Python converts
        raise FapplayerError(f"expected the points as plain JSON, found {type(exc).__name__}") from None
    if not isinstance(posted, dict):
        raise FapplayerError(f"expected the points as a JSON object, found {type(posted).__name__}")
    out = {}
    for view in views:
        given = posted.get(view) or {}
        if not isinstance(given, dict):
            raise FapplayerError(f"expected the {view} photo's points as an object, found {type(given).__name__}")
        points = {}
        for k, value in given.items():
            if k not in FEATURE_POINTS:
                raise FapplayerError(f"{view} photo: expected an MPEG-4 feature point (2.1 ... 11.6), found {k!r}")
            if not (isinstance(value, list) and len(value) == 2 and all(
                    isinstance(c, (int, float)) and not isinstance(c, bool) and abs(c) < 1e6 and math.isfinite(c)
                    for c in value)):  # the size first: an integer past float's range never reaches isfinite
                raise FapplayerError(f"{view} photo, point {k}: expected [u, v] in pixels, found {value!r}")
            points[k] = [float(value[0]), float(value[1])]
        out[view] = points
    unknown = sorted(set(posted) - set(views))
    if unknown:
        raise FapplayerError(f"expected points of the {' and '.join(views)} photo, found {', '.join(unknown)}")
    return out


def points_key(points: Mapping[str, Mapping[str, list[float]]]) -> str:
    """One string for a set of points (to a hundredth of a pixel, as the point files keep them)."""
    return json.dumps({v: {k: [round(c, 2) for c in uv] for k, uv in sorted(p.items())} for v, p in points.items()},
                      sort_keys=True)


class Studio:
    """The session: the face to fit, the photos and their points, the outputs; fits and saves."""

    def __init__(self, face: FaceModel, photos, paths: Mapping[str, Path | None], outputs: FitOutputs, *,
                 modes: Mapping[str, np.ndarray] | None = None, head_outline: bool = False, name: str | None = None):
        from .preview import topology

        self.face = face
        if head_outline:  # found once for every refit (seconds on a phone's photo)
            from dataclasses import replace

            from ..fit.personalise import front_outline

            photos = replace(photos, front_silhouette=front_outline(photos))
        self.found = photos  # fit.personalise.Photos: the pictures, their points, cameras and silhouettes
        self.photos = {"front": Photo("front", Path(paths["front"]), photos.front_image, photos.front,
                                      photos.face_mask())}
        if photos.side is not None:
            self.photos["side"] = Photo("side", Path(paths["side"]), photos.side_image, photos.side,
                                        photos.side_silhouette)
        self.outputs = outputs
        self.modes = modes
        self.head_outline = head_outline
        self.name = name
        self.topology = topology(face)
        self.work = threading.Lock()  # one fit or save at a time: the machine's cores are few
        self.saving = threading.Lock()  # held through a save: a stopping command waits for it (`finish`)
        self.cache: tuple[str, PhotoFit, float] | None = None  # the newest fit: its points' key, it, its time
        self.saved_key: str | None = None
        self.posted_key: str | None = None
        self.saved_glb: bytes | None = None
        self.on_save: Callable[[dict], None] | None = None  # told what each save wrote (the command prints it)
        self.fitter = Fitter(self)

    def edited(self, points: Mapping[str, Mapping[str, list[float]]]) -> Photos:
        """The session's photos with the page's points (a moved or added point counts as given)."""
        from dataclasses import replace

        views = {}
        for view in self.photos:
            placed = self.photo_points(view, points.get(view, {}))
            views[view] = replace(placed, confidence={k: "given" if c in (MOVED, ADDED) else c
                                                      for k, c in placed.confidence.items()})
        return replace(self.found, front=views["front"], side=views.get("side"))

    @property
    def views(self) -> tuple[str, ...]:
        """The photos' views: ("front",) or ("front", "side")."""
        return tuple(self.photos)

    def start_points(self) -> dict[str, dict[str, list[float]]]:
        """The points as found or given, before any change."""
        return {v: {k: [float(u), float(w)] for k, (u, w) in p.points.points.items()} for v, p in self.photos.items()}

    def session(self) -> dict:
        """What the page starts from: the photos, their points and confidences, the face's points, the outputs."""
        from ..mpeg4 import FEATURE_POINTS

        photos = {}
        for view, photo in self.photos.items():
            found = photo.points
            photos[view] = {"width": photo.image.size[0], "height": photo.image.size[1], "name": photo.path.name,
                            "image": f"photo/{view}.jpg", "mask": f"mask/{view}.png",
                            "confidence": dict(found.confidence), "score": round(float(found.score), 4),
                            "warnings": list(found.warnings)}
        return {"face": self.face.name, "photos": photos, "points": self.start_points(),
                "feature_points": {k: FEATURE_POINTS[k].description for k in self.face.feature_points
                                   if k in FEATURE_POINTS},
                "outputs": {"mesh": str(self.outputs.mesh), "fdp": str(self.outputs.files()["--fdp-out"]),
                            "points": {v: str(p) for v, p in self.outputs.points.items()}}}

    def fit(self, points: Mapping[str, Mapping[str, list[float]]]) -> tuple[PhotoFit, float]:
        """The head fitted to `points` (the newest fit again when the points are its), and its seconds."""
        from ..fit.personalise import personalise

        key = points_key(points)
        with self.work:
            if self.cache is not None and self.cache[0] == key:
                return self.cache[1], self.cache[2]
            start = time.perf_counter()
            fitted = personalise(self.edited(points), face=self.face, modes=self.modes,
                                 head_outline=self.head_outline, texture=False, name=self.name).fit
            seconds = time.perf_counter() - start
            self.cache = (key, fitted, seconds)
            return fitted, seconds

    def preview(self, points: Mapping[str, Mapping[str, list[float]]], generation: int) -> bytes:
        """The page's preview of the fit of `points` (preview.py's format)."""
        from .preview import fit_preview

        fitted, seconds = self.fit(points)
        images = {v: p.image for v, p in self.photos.items()}
        return fit_preview(self.topology, fitted, points, images, generation, seconds)

    def photo_points(self, view: str, points: Mapping[str, list[float]]) -> PhotoPoints:
        """The points of one photo as a point file keeps them: what moved or was added says so."""
        from dataclasses import replace

        found = self.photos[view].points
        confidence = {}
        for k, uv in points.items():
            before = found.points.get(k)
            if before is None:
                confidence[k] = ADDED
            elif np.allclose(before, uv, atol=0.005):
                confidence[k] = found.confidence.get(k, "given")
            else:
                confidence[k] = MOVED
        # whatever else the photo's points hold (the detector's score, its turn) stays as it was
        return replace(found, points={k: np.asarray(uv, float) for k, uv in points.items()}, confidence=confidence,
                       depth={k: v for k, v in found.depth.items() if k in points}, warnings=list(found.warnings))

    def save(self, points: Mapping[str, Mapping[str, list[float]]]) -> dict:
        """Fit `points`, texture the head from the photos, write every output; what was written."""
        with self.saving:
            return self._save(points)

    def finish(self, timeout: float = 120.0) -> bool:
        """Wait for a save under way to end (written, or unwound by a stop signal with its partial
        files removed), so that the process never exits halfway through one; False on timeout."""
        if not self.saving.acquire(timeout=timeout):
            return False
        self.saving.release()
        return True

    def _save(self, points: Mapping[str, Mapping[str, list[float]]]) -> dict:
        from ..files import check_outputs
        from ..fit.texture import photo_texture

        fitted, seconds = self.fit(points)
        check_outputs(self.outputs.files())  # the folder may have changed since the page opened (before the texture)
        photos = self.found  # the pictures and silhouettes: the page's points change neither
        placed = {view: self.photo_points(view, points.get(view, {})) for view in self.views}
        with self.work:
            start = time.perf_counter()
            textured = photo_texture(fitted.face, fitted.pair, photos.front_image, photos.side_image,
                                     front_mask=self.photos["front"].mask,  # the page's points move no mesh landmark
                                     side_mask=photos.side_silhouette)
            paths = self.outputs.write(textured, {view: placed[view].as_json() for view in self.outputs.points},
                                       photos.inputs())
            written = [str(p) for p in paths]
            mesh = paths[0]
            self.saved_glb = mesh.read_bytes() if mesh.suffix.lower() == ".glb" else None
            self.saved_key = points_key(points)
            seconds += time.perf_counter() - start
        moved = {v: sorted(k for k, c in placed[v].confidence.items() if c in (MOVED, ADDED)) for v in self.views}
        result = {"written": written, "warnings": list(dict.fromkeys(fitted.warnings)), "moved": moved,
                  "measured": len(fitted.measured), "seconds": round(seconds, 2),
                  "glb": "saved.glb" if self.saved_glb is not None else None}
        if self.on_save is not None:
            self.on_save(result)
        return result

    def unsaved(self) -> bool:
        """Whether the page posted points since the last save that differ from what was saved."""
        return self.posted_key is not None and self.posted_key != (self.saved_key or points_key(self.start_points()))


class Fitter:
    """One worker thread that fits the newest points posted; `submit` then `wait` for a preview."""

    def __init__(self, studio: Studio):
        self.studio = studio
        self.ready = threading.Condition()
        self.generation = 0
        self.wanted: tuple[int, dict] | None = None
        self.done: tuple[int, bytes | None, FapplayerError | None] | None = None
        self.thread = threading.Thread(target=self._run, name="fapplayer-fit", daemon=True)
        self.thread.start()

    def submit(self, points: dict) -> int:
        """Ask for a fit of `points`; its generation (a fit of newer points answers for it too)."""
        with self.ready:
            self.generation += 1
            self.wanted = (self.generation, points)
            self.ready.notify_all()
            return self.generation

    def wait(self, generation: int, timeout: float | None = None) -> tuple[int, bytes]:
        """(generation, preview) of the first fit of `generation` or newer; its error raises."""
        with self.ready:
            if not self.ready.wait_for(lambda: self.done is not None and self.done[0] >= generation, timeout):
                raise FapplayerError(f"the fit did not finish within {timeout:g} s")
            done, preview, error = self.done
        if error is not None:
            raise error
        return done, preview

    def _run(self) -> None:
        while True:
            with self.ready:
                self.ready.wait_for(lambda: self.wanted is not None)
                generation, points = self.wanted
                self.wanted = None
            preview, error = None, None
            try:
                preview = self.studio.preview(points, generation)
            except FapplayerError as exc:
                error = exc
            except Exception as exc:  # a bug of ours: the page shows one line, the worker goes on
                error = FapplayerError(f"internal error in the fit: {type(exc).__name__}: {exc}")
            with self.ready:
                self.done = (generation, preview, error)
                self.ready.notify_all()


class StudioServer(LocalServer):
    """The personalisation page's server on 127.0.0.1 (routes: see the module's docstring)."""

    name = "fapplayer fit --interactive"

    def __init__(self, studio: Studio, port: int = 0):
        from .page import studio_page

        super().__init__(port)
        self.studio = studio
        self.page = studio_page().encode("utf-8")
        self.topology = studio.topology.packed()
        self.images: dict[str, Reply] = {}
        self.images_lock = threading.Lock()

    def _image(self, key: str, make: Callable[[], Reply]) -> Reply:
        with self.images_lock:
            if key not in self.images:
                self.images[key] = make()
            return self.images[key]

    def _texture(self, name: str) -> Reply | None:
        part = self.studio.face.parts.get(name)
        if name not in self.studio.topology.names or part is None or part.texture is None:
            return None

        def make() -> Reply:
            buffer = io.BytesIO()
            part.texture.save(buffer, "PNG")
            return Reply(HTTPStatus.OK, buffer.getvalue(), "image/png")

        return self._image(f"/texture/{name}.png", make)

    def get(self, path: str, query: dict[str, list[str]]) -> Reply | None:
        """The page, the session, the photos, their masks, the head's textures and topology, the saved mesh."""
        studio = self.studio
        if path in ("/", "/index.html"):
            return Reply(HTTPStatus.OK, self.page, TYPES[".html"])
        if path == "/session.json":
            return Reply(HTTPStatus.OK, json.dumps(studio.session()).encode("utf-8"), "application/json")
        if path == "/topology.bin":
            return Reply(HTTPStatus.OK, self.topology, "application/octet-stream")
        if path == "/saved.glb" and studio.saved_glb is not None:
            return Reply(HTTPStatus.OK, studio.saved_glb, TYPES[".glb"])
        for prefix, suffix, make in (("/photo/", ".jpg", lambda p: Reply(HTTPStatus.OK, p.jpeg(), "image/jpeg")),
                                     ("/mask/", ".png", lambda p: Reply(HTTPStatus.OK, p.mask_png(), "image/png"))):
            if path.startswith(prefix) and path.endswith(suffix):
                photo = studio.photos.get(path[len(prefix):-len(suffix)])
                return None if photo is None else self._image(path, lambda: make(photo))
        if path.startswith("/texture/") and path.endswith(".png"):
            return self._texture(path[len("/texture/"):-len(".png")])
        return None

    def post(self, path: str, query: dict[str, list[str]], length: int, read: Callable[[], bytes]) -> Reply | None:
        """POST /fit and /save, each with the page's points."""
        if path not in ("/fit", "/save"):
            return None
        if not 0 <= length <= MAX_POINTS_BYTES:
            return refusal(HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                           f"error: {length} bytes is more than a set of points of {MAX_POINTS_BYTES // 1024} kB")
        points = posted_points(read(), self.studio.views)
        self.studio.posted_key = points_key(points)
        if path == "/fit":
            generation, preview = self.studio.fitter.wait(self.studio.fitter.submit(points))
            return Reply(HTTPStatus.OK, preview, "application/octet-stream")
        return Reply(HTTPStatus.OK, json.dumps(self.studio.save(points)).encode("utf-8"), "application/json")
