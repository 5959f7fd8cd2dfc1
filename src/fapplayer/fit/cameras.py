"""A photo's camera, and how a fitted head projects into a front and a side photo.

Photos are perspective pictures: a point nearer the camera looks larger (a nose at 70 cm, 12 cm
nearer than the ears, by 17 %). Each photo has a pinhole `Camera` (focal length in pixels,
principal point at the picture's centre). A measured pixel is taken back to where an
orthographic camera would have seen it, by the depth the fit gives the point,

    u_orthographic = c + (u - c) (1 - depth / focal)

(depth towards the camera from the plane through the head's centre, in pixels at that plane);
the fit (photos.py) works in the front photo's orthographic pixels, "pixel space"
q = (u, -v, depth towards the front camera). A focal length comes from the photo's EXIF (35 mm
equivalent), or is given, or defaults to DEFAULT_FOCAL times the picture's diagonal.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from PIL import Image

#: A photo's focal length when neither its EXIF nor the caller gives one, times its diagonal in
#: pixels: 2.0 is an 87 mm lens on 35 mm film, a portrait lens (a phone's main camera is 0.6,
#: its portrait mode about 1.2-1.8).
DEFAULT_FOCAL = 2.0
FILM_DIAGONAL_MM = 43.27  # 35 mm film's diagonal: a 35-mm-equivalent focal length over it is focal / diagonal


@dataclass(frozen=True)
class Camera:
    """A photo's pinhole camera, in its pixels: focal length (None: orthographic) and principal point."""

    focal: float | None
    centre: tuple[float, float]

    def orthographic(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels (n, 2) of points at `depth` (n,) towards the camera from the reference plane,
        where an orthographic camera with the reference plane's scale would see them."""
        uv = np.asarray(uv, float).reshape(-1, 2)
        if self.focal is None:
            return uv
        c = np.asarray(self.centre, float)
        return c + (uv - c) * (1.0 - np.asarray(depth, float).reshape(-1, 1) / self.focal)

    def perspective(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """`orthographic`'s inverse: where the camera sees points an orthographic one sees at `uv`."""
        uv = np.asarray(uv, float).reshape(-1, 2)
        if self.focal is None:
            return uv
        c = np.asarray(self.centre, float)
        return c + (uv - c) / (1.0 - np.asarray(depth, float).reshape(-1, 1) / self.focal)


def photo_camera(image: Image.Image, focal: float | None = None) -> Camera:
    """The camera of a photo (a PIL image): `focal` (pixels) if given, else from its EXIF
    (FocalLengthIn35mmFilm), else DEFAULT_FOCAL times its diagonal; the centre is the picture's."""
    width, height = image.size
    diagonal = float(np.hypot(width, height))
    if focal is None:
        try:
            exif = image.getexif().get_ifd(0x8769)  # the Exif IFD
            f35 = float(exif.get(0xA405) or 0)  # FocalLengthIn35mmFilm
        except Exception:  # no or broken EXIF: the default lens
            f35 = 0.0
        focal = f35 / FILM_DIAGONAL_MM * diagonal if f35 > 0 else DEFAULT_FOCAL * diagonal
    return Camera(float(focal), (width / 2.0, height / 2.0))


@dataclass(frozen=True)
class PixelViews:
    """Where pixel-space points q = (u, -v, depth) fall on the two photos: the cameras, the side
    photo's view of pixel space (sideview.SideView) and the planes through the head's centre
    each camera's depth is taken from (q_z = depth for the front, q_x = across for the side)."""

    front_camera: Camera
    side_camera: Camera | None = None
    view: object | None = None
    depth: float = 0.0
    across: float = 0.0

    def front(self, q: np.ndarray) -> np.ndarray:
        """(n, 2) pixel (u, v) on the front photo of pixel-space points (n, 3)."""
        q = np.asarray(q, float).reshape(-1, 3)
        return self.front_camera.perspective(np.stack([q[:, 0], -q[:, 1]], axis=1), q[:, 2] - self.depth)

    def side(self, q: np.ndarray) -> np.ndarray:
        """(n, 2) pixel (u, v) on the side photo of pixel-space points (n, 3) (there must be a view)."""
        q = np.asarray(q, float).reshape(-1, 3)
        flat = self.view.pixels(q)
        if self.side_camera is None:
            return flat
        return self.side_camera.perspective(flat, -self.view.sign * self.view.a * (q[:, 0] - self.across))

    def front_eye(self, height: int | None = None) -> np.ndarray:
        """(3,) the front camera's centre in pixel space (an orthographic one 1000 `height`s away,
        or 1000 pixels without a height)."""
        focal = self.front_camera.focal or 1000.0 * (height or 1)
        cu, cv = self.front_camera.centre
        return np.array([cu, -cv, self.depth + focal])

    def side_axes(self) -> np.ndarray:
        """(3, 3) the side camera's right, up and back (towards it) in pixel space, as columns."""
        view = self.view
        right = np.array([0.0, 0.0, view.sign]) * np.cos(view.theta) + np.array([0.0, 1.0, 0.0]) * np.sin(view.theta)
        up = np.array([0.0, 1.0, 0.0]) * np.cos(view.theta) - np.array([0.0, 0.0, view.sign]) * np.sin(view.theta)
        return np.stack([right, up, np.cross(right, up)], axis=1)

    def side_eye(self, height: int | None = None) -> np.ndarray:
        """(3,) the side camera's centre in pixel space (an orthographic one 1000 `height`s away,
        or 1000 pixels without a height)."""
        camera = self.side_camera or Camera(None, (0.0, 0.0))
        focal = camera.focal or 1000.0 * (height or 1)
        m0 = self.view.back(np.asarray(camera.centre, float)[None])[0]
        return np.array([self.across, -m0[1], self.view.sign * m0[0]]) + self.side_axes()[:, 2] * focal / self.view.a


@dataclass(frozen=True)
class PhotoPair:
    """How face-frame points project into the two photos (pixels, origin top-left, v down)."""

    scale: float  # pixel space q -> face p = scale * rotation @ q + translation
    rotation: np.ndarray
    translation: np.ndarray
    front_camera: Camera = Camera(None, (0.0, 0.0))
    side_camera: Camera | None = None
    view: object | None = None  # sideview.SideView: where the side photo sees pixel space
    depth: float = 0.0  # q_z of the plane through the head's centre (the front camera's reference)
    across: float = 0.0  # q_x of the plane through the head's centre (the side camera's reference)

    def pixel_space(self, points: np.ndarray) -> np.ndarray:
        """Face-frame points (n, 3) in pixel space q = (u, -v, depth), orthographic."""
        return (np.asarray(points, float).reshape(-1, 3) - self.translation) @ self.rotation / self.scale

    @property
    def views(self) -> PixelViews:
        """How pixel space projects into the two photos."""
        return PixelViews(self.front_camera, self.side_camera, self.view, self.depth, self.across)

    def front(self, points: np.ndarray) -> np.ndarray:
        """(n, 2) pixel (u, v) of face-frame points on the front photo."""
        return self.views.front(self.pixel_space(points))

    def side(self, points: np.ndarray) -> np.ndarray:
        """(n, 2) pixel (u, v) of face-frame points on the side photo (there must be one)."""
        return self.views.side(self.pixel_space(points))

    def front_camera_pose(self, height: int) -> tuple[np.ndarray, float]:
        """(pose (4, 4) in the face frame, vertical field of view in radians) of the front photo's
        camera, for a picture `height` pixels high: a render with it lies over the photo (an
        orthographic camera is taken as one 1000 photo heights away)."""
        focal = self.front_camera.focal or 1000.0 * height
        pose = np.eye(4)
        pose[:3, :3] = self.rotation
        pose[:3, 3] = self.scale * self.rotation @ self.views.front_eye(height) + self.translation
        return pose, 2.0 * float(np.arctan(height / 2.0 / focal))

    def side_camera_pose(self, height: int) -> tuple[np.ndarray, float]:
        """(pose (4, 4) in the face frame, vertical field of view in radians) of the side photo's
        camera, for a picture `height` pixels high (an orthographic one 1000 heights away)."""
        focal = (self.side_camera.focal if self.side_camera else None) or 1000.0 * height
        views = self.views
        pose = np.eye(4)
        # the camera's axes in pixel space: right = the side photo's u, up = its -v, back = towards the camera
        pose[:3, :3] = self.rotation @ views.side_axes()
        pose[:3, 3] = self.scale * self.rotation @ views.side_eye(height) + self.translation
        return pose, 2.0 * float(np.arctan(height / 2.0 / focal))

    def front_view(self) -> np.ndarray:
        """Unit direction, in the face frame, from the head towards the front camera."""
        d = self.rotation @ np.array([0.0, 0.0, 1.0])
        return d / np.linalg.norm(d)

    def side_view(self) -> np.ndarray:
        """Unit direction, in the face frame, from the head towards the side camera."""
        d = self.rotation @ np.array([-self.view.sign, 0.0, 0.0])
        return d / np.linalg.norm(d)


