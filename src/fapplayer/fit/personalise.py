"""Personalisation from photos in three calls, for `fapplayer fit` and the personalisation page:

    photos = find_points(front_image, side_image)        # or read_points(...) for given files
    result = personalise(photos)                         # the fitted, textured head
    result.save("me.glb")                                # + me.fdp.json, me.front.json, me.side.json

`Photos` holds the pictures and what was found on them (feature points with their confidence,
the face mesh, the side photo's facing, both silhouettes and cameras); a page moves points in
`photos.front.points` / `photos.side.points` (marking them "given") and calls `personalise`
again, with `dffd=False` for a quick preview and `texture=False` to skip the texture.
"""
from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import FaceFormatError
from ..face.io.fdpjson import coordinates, read_json, read_point_json
from ..face.model import FaceModel
from .cameras import Camera, photo_camera
from .landmarks import MESH_POINTS, PhotoPoints

if TYPE_CHECKING:
    from PIL import Image


@dataclass
class Photos:
    """A front photo and, if given, a side photo, with the points on them."""

    front_image: object  # PIL RGB image
    front: PhotoPoints
    side_image: object | None = None
    side: PhotoPoints | None = None
    front_camera: Camera | None = None
    side_camera: Camera | None = None
    front_silhouette: np.ndarray | None = None  # (h, w) bool: the head against the background (None: not looked for)
    side_silhouette: np.ndarray | None = None
    warnings: list[str] = field(default_factory=list)
    paths: tuple[str | None, str | None] = (None, None)  # the front and side photos' files, when read from files

    def inputs(self) -> dict[str, str | None]:
        """The files these photos and their given points came from, by what they are (for check_outputs)."""
        return {"the front photo": self.paths[0], "the side photo": self.paths[1],
                "the front photo's given points": self.front.source,
                "the side photo's given points": self.side.source if self.side is not None else None}

    def face_mask(self) -> np.ndarray | None:
        """(h, w) bool on the front photo: the face's skin (landmarks.face_pixels: the texture
        takes only these pixels), or None without the face mesh."""
        from .landmarks import face_pixels

        if self.front.mesh is None:
            return None
        return face_pixels(self.front_image, self.front.mesh)


def front_outline(photos: Photos) -> np.ndarray:
    """The front photo's silhouette: the one `photos` holds, else found (profile.silhouette)."""
    from .profile import silhouette

    return photos.front_silhouette if photos.front_silhouette is not None else silhouette(photos.front_image)


def given_points(points: dict, mesh: np.ndarray | None = None, facing: float | None = None) -> PhotoPoints:
    """Points a person gave or corrected ({"2.1": (u, v), ...}): full confidence."""
    points = {k: np.asarray(v, float) for k, v in points.items()}
    return PhotoPoints(points, {k: "given" for k in points}, mesh=mesh, facing=facing)


def find_points(front_image: Image.Image, side_image: Image.Image | None = None, *,
                front_path: str | Path | None = None, side_path: str | Path | None = None,
                front_given: PhotoPoints | None = None, side_given: PhotoPoints | None = None,
                focal: float | None = None) -> Photos:
    """The points on the photos: found (the photos extra; the side photo's from its
    silhouette), unless given; their cameras (EXIF, `focal` in pixels, or the default lens) and
    silhouettes. A photo with no face, two faces or a turned face is a FaceFormatError naming its path."""
    from .profile import silhouette

    warnings = []
    if front_given is None:
        from .landmarks import front_points

        front, _ = front_points(front_image, front_path)
        warnings += front.warnings
    else:
        front = front_given
    side, side_mask = None, None if side_image is None else silhouette(side_image)
    if side_image is not None:
        if side_given is None:
            from .landmarks import LandmarkerMissing, refuse_front_face
            from .profile import side_points

            try:
                refuse_front_face(side_image, side_path)
            except LandmarkerMissing:
                pass  # the profile's own points need no model; only this check does
            side, _ = side_points(side_image, side_path, mask=side_mask)
            warnings += side.warnings
        else:
            side = side_given
    # The front photo's silhouette is looked for only by --head-outline (personalise, head_outline).
    return Photos(front_image, front, side_image, side, photo_camera(front_image, focal),
                  None if side_image is None else photo_camera(side_image, focal), None, side_mask, warnings,
                  tuple(None if p is None else str(p) for p in (front_path, side_path)))


@dataclass
class Personal:
    """A head personalised from photos: the textured face, the fit (photos.PhotoFit), the photos."""

    face: FaceModel
    fit: object
    photos: Photos

    @property
    def warnings(self) -> list[str]:
        """What the photos and the fit warned of, each once."""
        return list(dict.fromkeys(self.photos.warnings + self.fit.warnings))

    def points_json(self, view: str) -> dict:
        """The points of one photo ("front" or "side") as `read_points` reads them: the front's as
        given or found (with the face mesh), the side's where the fitted head's profile lies."""
        if view == "front":
            return self.photos.front.as_json()
        side = self.photos.side
        placed = PhotoPoints({**side.points, **self.fit.side_points} if self.fit.side_points else dict(side.points),
                             {**side.confidence, **{k: "fitted" for k in self.fit.side_points}},
                             facing=side.facing)
        return placed.as_json()

    def save(self, mesh_path: str | Path, fdp_path: str | Path | None = None, *, points: bool = True) -> list[Path]:
        """Write the head (.glb, .gltf or .obj) and its JSON FDP, and, with `points`, the photos'
        points beside it as STEM.front.json and STEM.side.json; returns the paths written."""
        views = (["front", "side"] if self.photos.side is not None else ["front"]) if points else []
        outputs = FitOutputs.beside(mesh_path, fdp_path, views)
        return outputs.write(self.face, {view: self.points_json(view) for view in views}, self.photos.inputs())


@dataclass
class FitOutputs:
    """What a fit writes in one commit: the head, its FDP and the points of each photo beside it."""

    mesh: Path
    fdp: Path | None = None
    points: dict[str, Path] = field(default_factory=dict)  # view -> STEM.VIEW.json

    @classmethod
    def beside(cls, mesh: str | Path, fdp: str | Path | None, views: Sequence[str]) -> FitOutputs:
        """The outputs of `fapplayer fit -o MESH [--fdp-out FDP]`: the point files of `views` beside the mesh."""
        mesh = Path(mesh)
        stem = mesh.with_name(mesh.stem)
        return cls(mesh, Path(fdp) if fdp else None, {v: Path(f"{stem}.{v}.json") for v in views})

    def files(self) -> dict[str, Path]:
        """Every file, by the option or the photo that names it (for check_outputs)."""
        from ..face.io.export import face_files

        named = {("-o" if what == "the mesh" else "--fdp-out" if what == "the FDP" else what): path
                 for what, path in face_files(self.mesh, self.fdp).items()}
        return {**named, **{f"the {v} photo's points": p for v, p in self.points.items()}}

    def write(self, face: FaceModel, points: Mapping[str, dict],
              inputs: Mapping[str, str | Path | None] | None = None) -> list[Path]:
        """Write `face` and each view's points (JSON as read_points reads it) in one commit, after
        checking every output at once (an FDP named like a points file would be lost under it)
        and against `inputs` (the photos, their given points: none is written over); returns the
        mesh, the FDP and the points files."""
        from ..face.io import write_face
        from ..files import check_outputs, one_commit, write_text

        check_outputs(self.files(), inputs or {})
        with one_commit():  # the head and the points it was fitted to: all new, or none
            written = list(write_face(face, self.mesh, self.fdp))
            for view, path in self.points.items():
                write_text(path, json.dumps(points[view], indent=1) + "\n")
                written.append(path)
        return written


def read_landmarks(path: str | Path) -> dict[str, np.ndarray]:
    """A landmark file: JSON {"2.1": [u, v], ...} in pixels (optionally under "landmarks")."""
    return read_point_json(path, 2, what="landmark", key="landmarks")


def read_mesh_landmarks(path: str | Path) -> np.ndarray | None:
    """The face mesh's landmarks a points file may hold ("mesh": [[u, v], ... 468]), or None."""
    doc = read_json(Path(path), "landmark")  # read_landmarks has read it already: no new error here
    if not isinstance(doc, dict) or "mesh" not in doc:
        return None
    mesh = doc["mesh"]
    rows = [coordinates(p, 2) for p in mesh] if isinstance(mesh, list) else None
    if rows is None or len(rows) != MESH_POINTS or any(r is None for r in rows):
        raise FaceFormatError(f"mesh: expected {MESH_POINTS} pixel positions [u, v] (the face mesh's landmarks)",
                              path)
    return np.array(rows)


def read_photo(path: str | Path) -> Image.Image:
    """A photo as an RGB PIL image, upright as its EXIF orientation says (a missing, unreadable or
    too large file is an error); its EXIF is kept."""
    from PIL import ImageOps

    from ..images import open_image

    image = open_image(Path(path), "photo", FaceFormatError)  # bounded before decoding
    # A phone stores an upright photo sideways with an orientation tag: the face is found upright.
    # The EXIF stays, less that tag (the focal length is cameras.photo_camera's; a turn keeps the diagonal).
    return ImageOps.exif_transpose(image).convert("RGB")


def read_points(path: str | Path) -> PhotoPoints:
    """A points file (STEM.front.json, STEM.side.json, or {"2.1": [u, v], ...}) as given points."""
    points = read_landmarks(path)  # says what is wrong with the file, first
    doc = read_json(Path(path), "landmark")
    facing = doc.get("facing") if isinstance(doc, dict) and doc.get("facing") in (1, -1) else None
    return replace(given_points(points, read_mesh_landmarks(path), facing), source=str(path))


def personalise(photos: Photos, *, face: FaceModel | None = None, modes: np.ndarray | None = None,
                identity: bool = True,
                head_outline: bool = False, dffd: bool = True, texture: bool = True, name: str | None = None
                ) -> Personal:
    """The head fitted to the photos (photos.fit_photos) and textured from them (texture.py).

    `face` defaults to the built-in head, with its 100 identity modes unless `identity` is False
    (or `modes` gives others); `head_outline`: the photos show the head's whole outline (short or
    no hair, a plain background), so the side outline is used all round and the front one too."""
    from .photos import fit_photos
    from .texture import photo_texture

    if face is None:
        from ..heads import default_face

        face = default_face()
        if modes is None and identity:
            from .identity import ict_identity_modes_100

            modes = ict_identity_modes_100()
    result = fit_photos(face, photos.front, photos.side, modes=modes, name=name,
                        front_camera=photos.front_camera, side_camera=photos.side_camera,
                        side_silhouette=photos.side_silhouette,
                        front_silhouette=front_outline(photos) if head_outline else None,
                        head_outline=head_outline, dffd=dffd)
    textured = result.face
    if texture:
        textured = photo_texture(result.face, result.pair, photos.front_image, photos.side_image,
                                 front_mask=photos.face_mask(), side_mask=photos.side_silhouette)
    return Personal(textured, result, photos)
