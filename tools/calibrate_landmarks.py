"""Measure how the found feature points differ from the built-in head's own (fit/data/landmark_calibration.json).

    PYTHONPATH=src python tools/calibrate_landmarks.py

The face mesh's landmarks and the profile curve's bumps are not placed exactly where the built-in
head's rig puts its feature points (MediaPipe's landmark 1 is a little above ICT's 9.3, the
chin's most forward point is below its 2.10). The neutral head is rendered front-on and in
profile (512x512), the points are found on the renders, and each point's offset from the head's
own point, projected, is stored in the photo's face-aligned frame: on the front, in eye distances
(origin between the pupils, x along the eye line, y down); on the side, in nose-tip-to-8.2
distances (origin at the nose tip, x forward, y down). fit/landmarks.py and fit/profile.py
subtract them, so that a found point means what the head's point means.
Needs the photos extra. Written to a temporary name, then renamed.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))

from PIL import Image  # noqa: E402

from fapplayer.heads import default_face  # noqa: E402
from fapplayer.fit import landmarks, profile  # noqa: E402
from fapplayer.files import atomic_path  # noqa: E402
from fapplayer.render import Renderer  # noqa: E402
from fapplayer.render.camera import project  # noqa: E402

OUT = HERE.parent / "src" / "fapplayer" / "fit" / "data" / "landmark_calibration.json"


def main() -> None:
    head = default_face()
    result = {}
    for view in ("front", "profile"):
        with Renderer(head, (512, 512), view=view) as renderer:
            image, pose = Image.fromarray(renderer.render()), renderer.camera_pose
        if view == "front":
            found, _ = landmarks.front_points(image, calibrated=False)
        else:
            found, facing = profile.side_points(image, calibrated=False)
        true = {k: project(head.feature_point(k)[None], pose, (512, 512))[0] for k in found.points}
        frame = landmarks.face_frame(found.points) if view == "front" else profile.profile_frame(found.points, facing)
        result[view] = {k: np.round(frame(found.points[k]) - frame(true[k]), 4).tolist() for k in sorted(found.points)}
        worst = max(result[view].items(), key=lambda kv: np.hypot(*kv[1]))
        print(f"{view}: {len(found.points)} points, largest offset {worst[0]} {np.hypot(*worst[1]):.3f}")
    with atomic_path(OUT) as tmp:
        tmp.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
