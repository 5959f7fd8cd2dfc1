"""Targets of a fit: a person's feature points, read from a file or given, checked against the face."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import FaceFormatError, MissingFeaturePointsError
from ..face.io.fdpjson import MAX_COORDINATE, coordinates, read_point_json
from ..face.model import FaceModel


def read_targets(path: str | Path) -> dict[str, np.ndarray]:
    """A targets file: JSON {"2.1": [x, y, z], ...} (optionally under "feature_points")."""
    return read_point_json(path, 3, what="targets", key="feature_points")


def parse_targets(face: FaceModel, targets: Mapping[str, object], measured: Mapping[str, object] | None = None
                  ) -> tuple[list[str], np.ndarray, np.ndarray, list[str]]:
    """(ids, goal (m, 3), measured (m, 3) bool, skipped ids) of the targets on points `face` defines."""
    from ..mpeg4 import FEATURE_POINTS

    ids, points, masks, skipped = [], [], [], []
    for fp_id, value in targets.items():
        if fp_id not in FEATURE_POINTS:
            raise FaceFormatError(f"target {fp_id!r} is not an MPEG-4 feature point (2.1 ... 11.6)")
        xyz = coordinates(value, 3)
        if xyz is None:
            raise FaceFormatError(f"target {fp_id}: expected [x, y, z] (numbers within ±{MAX_COORDINATE:g}), "
                                  f"found {value!r}")
        if fp_id not in face.feature_points:
            skipped.append(fp_id)
            continue
        mask = np.ones(3, bool) if measured is None or fp_id not in measured else np.asarray(measured[fp_id], bool)
        if mask.shape != (3,):
            raise ValueError(f"measured[{fp_id!r}] must be three booleans (x, y, z)")
        if not mask.any():
            continue
        ids.append(fp_id)
        points.append(xyz)
        masks.append(mask)
    if len(ids) < 3:
        raise MissingFeaturePointsError(
            f"fitting needs at least 3 targets on feature points the face defines, found {len(ids)}"
            + (f" (the face has none of {', '.join(skipped)})" if skipped else ""))
    points, masks = np.array(points), np.array(masks)
    extent = [np.ptp(points[masks[:, axis], axis]) if masks[:, axis].any() else 0.0 for axis in range(3)]
    if not np.any(extent):
        # No size or orientation to align to: the similarity's scale would be 0 and its inverse infinite.
        x, y, z = points[0]
        raise FaceFormatError(f"expected targets spread over a face, found all {len(ids)} at one point ({x:g}, {y:g}, {z:g})")
    return ids, points, masks, skipped


def eye_separation(face: FaceModel) -> float:
    """The distance between the pupils (3.5, 3.6), or ES0 from the face's FAPU without them."""
    if "3.5" in face.feature_points and "3.6" in face.feature_points:
        d = float(np.linalg.norm(face.feature_point("3.5") - face.feature_point("3.6")))
        if d > 0:
            return d
    return face.fapu.ES * 1024.0
