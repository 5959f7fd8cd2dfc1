"""Where the camera and the lights go: framed on a face's feature points, in the face frame.

The face frame is the standard's (x to the face's left, y up, the face looks along +z). A view is
a yaw of the camera about the vertical axis through the face; pyrender cameras and directional
lights look along their own -z.
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry import rotation
from ..options import VIEWS
FIELD_OF_VIEW = math.radians(25.0)  # a long-ish lens: portrait perspective, little distortion
MARGIN = 0.18  # free space around the framed points, as a share of their extent


def rotation_y(degrees: float) -> np.ndarray:
    """(3, 3) rotation about +y."""
    return rotation((0.0, 1.0, 0.0), math.radians(degrees))


def frame_points(points: np.ndarray, view: str, aspect: float) -> tuple[np.ndarray, float]:
    """Camera pose (4, 4) and distance that frame `points` (m, 3) for a view and image aspect."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}: expected one of {', '.join(VIEWS)}")
    rot = rotation_y(VIEWS[view])
    pts = np.asarray(points, float)
    origin = pts.mean(axis=0)
    local = (pts - origin) @ rot  # in the camera's axes (columns of rot)
    lo, hi = local.min(axis=0), local.max(axis=0)
    centre = origin + rot @ np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])
    half_h = max((hi[1] - lo[1]) / 2, 1e-9) * (1 + MARGIN)
    half_w = max((hi[0] - lo[0]) / 2, 1e-9) * (1 + MARGIN)
    tan = math.tan(FIELD_OF_VIEW / 2)
    distance = max(half_h / tan, half_w / (tan * aspect)) + hi[2]
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = centre + rot @ np.array([0.0, 0.0, distance])
    return pose, float(distance)


def project(points: np.ndarray, pose: np.ndarray, size: tuple[int, int], yfov: float = FIELD_OF_VIEW) -> np.ndarray:
    """(m, 2) pixel positions (column, row) of points seen by the camera at `pose` (vertical field
    of view `yfov`, radians) in a picture of `size`."""
    width, height = size
    local = (np.asarray(points, float) - pose[:3, 3]) @ pose[:3, :3]  # camera axes; it looks along -z
    tan = math.tan(yfov / 2)
    x = local[:, 0] / (-local[:, 2] * tan * width / height)
    y = local[:, 1] / (-local[:, 2] * tan)
    return np.stack([(x + 1) * width / 2, (1 - y) * height / 2], axis=1)

def three_point_lights(camera_pose: np.ndarray) -> list[tuple[str, np.ndarray, float]]:
    """Key, fill and rim light: (name, unit direction towards the light, intensity), set by the camera."""
    rot = camera_pose[:3, :3]
    specs = [
        # name, direction towards the light in camera axes (right, up, towards camera), intensity
        ("key", (-0.8, 0.7, 1.0), 0.78),  # high on the camera's left: the modelling light
        ("fill", (1.0, 0.1, 0.9), 0.30),  # low on the right: softens the key's shading
        ("rim", (0.3, 0.8, -1.0), 0.40),  # behind and above: separates the head from the background
    ]
    lights = []
    for name, d, intensity in specs:
        direction = rot @ np.asarray(d, float)
        lights.append((name, direction / np.linalg.norm(direction), intensity))
    return lights
