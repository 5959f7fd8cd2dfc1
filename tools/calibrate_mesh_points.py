"""Where MediaPipe's 468 face-mesh landmarks lie on the built-in head's skin (fit/data/mediapipe_on_ict.npz).

    PYTHONPATH=src python tools/calibrate_mesh_points.py [--identities 8]

The neutral head and `--identities` random ICT identities (100 modes, w ~ N(0, 1), seeds 5000
on: not the benchmark's 1000-1007) are rendered front-on (512x512). On each render the face
mesh's landmarks are found, and each landmark's pixel is cast into the head: the first surface
it meets (an eye, a lash or the skin), then the nearest point of the skin to that. Carried back
to the neutral head through its triangle, the points of all renders are averaged, and the
landmark is the nearest skin point to the mean; its spread (RMS distance of the renders' points
from the mean, in eye distances) says how firmly the landmark keeps to one place of the head
from person to person (the face's outline slides with the shape: a larger spread, less weight
in the fit). Needs the photos extra. Written to a temporary name, then renamed.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))

from PIL import Image  # noqa: E402

from fapplayer.files import atomic_path  # noqa: E402
from fapplayer.fit import ict_identity_modes_100  # noqa: E402
from fapplayer.fit.landmarks import front_points  # noqa: E402
from fapplayer.fit.surface import closest_points, pixel_hits  # noqa: E402
from fapplayer.heads import default_face  # noqa: E402
from fapplayer.render import Renderer  # noqa: E402
from fapplayer.render.camera import project  # noqa: E402

OUT = HERE.parent / "src" / "fapplayer" / "fit" / "data" / "mediapipe_on_ict.npz"
SIZE = (512, 512)
MESH_POINTS = 468


def landmarks_on(face):
    """(landmark pixels (468, 2), skin triangle, barycentric, hit) on a front render of `face`."""
    with Renderer(face, SIZE, view="front") as renderer:
        image, pose = Image.fromarray(renderer.render()), renderer.camera_pose
    _, mesh = front_points(image, calibrated=False)
    pixels = mesh.points[:MESH_POINTS, :2]
    corners_px, corners_depth, corners_xyz = [], [], []
    for part in face.parts.values():
        if part.role == "hidden" or len(part.faces) == 0:
            continue
        v = part.vertices
        px = project(v, pose, SIZE)
        depth = -((v - pose[:3, 3]) @ pose[:3, :3])[:, 2]
        corners_px.append(px[part.faces])
        corners_depth.append(depth[part.faces])
        corners_xyz.append(v[part.faces])
    corners_px, corners_depth, corners_xyz = (np.concatenate(a) for a in (corners_px, corners_depth, corners_xyz))
    tri, bary, _ = pixel_hits(pixels, corners_px, corners_depth)
    hit = tri >= 0
    points = np.einsum("nk,nkc->nc", bary[hit], corners_xyz[tri[hit]])
    skin = face.parts["skin"]
    on_tri, on_bary = np.full(MESH_POINTS, -1), np.zeros((MESH_POINTS, 3))
    on_tri[hit], on_bary[hit], _ = closest_points(skin.vertices, skin.faces, points)
    return on_tri, on_bary, hit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--identities", type=int, default=8)
    args = parser.parse_args()
    head, modes = default_face(), ict_identity_modes_100()
    skin = head.parts["skin"]
    es = float(np.linalg.norm(head.feature_point("3.5") - head.feature_point("3.6")))
    neutral_points = []
    for i in range(args.identities + 1):
        face = head
        if i:
            w = np.random.default_rng(5000 + i).standard_normal(100)
            face = head.deformed({k: p.vertices + np.tensordot(w, modes[k], axes=1) for k, p in head.parts.items()})
        tri, bary, hit = landmarks_on(face)
        # the same triangle and weights on the neutral head: the same place of the face
        where = np.full((MESH_POINTS, 3), np.nan)
        where[hit] = np.einsum("nk,nkc->nc", bary[hit], skin.vertices[skin.faces[tri[hit]]])
        neutral_points.append(where)
        print(f"render {i}: {hit.sum()} of {MESH_POINTS} landmarks on the head", flush=True)
    stack = np.stack(neutral_points)  # (renders, 468, 3)
    seen = np.isfinite(stack[..., 0]).sum(axis=0)
    valid = seen >= max(2, (len(stack) + 1) // 2)
    mean = np.nanmean(np.where(valid[None, :, None], stack, 0.0), axis=0)
    spread = np.sqrt(np.nanmean(np.sum((stack - mean) ** 2, axis=2), axis=0)) / es
    spread[~valid] = np.inf
    triangle, bary, _ = closest_points(skin.vertices, skin.faces, mean)
    triangle[~valid] = -1
    print(f"{valid.sum()} landmarks placed; spread median {np.median(spread[valid]):.3f}, "
          f"90th percentile {np.percentile(spread[valid], 90):.3f}, largest {spread[valid].max():.3f} eye distances")
    with atomic_path(OUT) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, triangle=triangle.astype(np.int32), bary=bary.astype(np.float32),
                                spread=spread.astype(np.float32), skin_vertices=np.int32(len(skin.vertices)),
                                skin_faces=np.int32(len(skin.faces)))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
