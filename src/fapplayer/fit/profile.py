"""Feature points found on a side photo (a 90-degree profile) from the head's silhouette.

No shipped landmark model sees a face at 90 degrees (MediaPipe's stops near 80), but the profile
curve shows the midline points themselves. The head is cut from the background (the background's
colour is the median of the photo's border; a pixel is the head when its colour is farther from it
than four times the border's median spread (the head may touch the border), and at least 10 levels; holes filled; the largest piece
kept). Row by row, the
curve is how far the head reaches forward. The face is on the side whose curve has the sharpest
bump (the nose). Down from the nose tip (9.3, the most forward point of the middle of the head),
the curve's alternating hollows and bumps are the nose's base (9.15), the upper lip (8.1), the
lips' meeting line (2.2, 2.3), the lower lip (8.2), the chin's hollow and the chin boss (2.10);
the bottom of the chin (2.1) is where the outline under the chin turns past 45 degrees, and the
top of the skull (11.4) is the silhouette's top (hair included: a low confidence).
"""
from __future__ import annotations

import numpy as np

from ..errors import FaceFormatError
from .landmarks import PhotoPoints, apply_offsets, calibration

#: Bumps and hollows smaller than this share of the head's depth are noise.
PROMINENCE = 0.004
SMOOTH = 0.003  # the curve's smoothing, a share of the head's depth (Gaussian sigma)
#: Found on the curve but given only once calibrated (tools/calibrate_landmarks.py): the chin's
#: most forward point lies about 2 cm below the built-in head's 2.10, and 2.1 is as far off.
UNRELIABLE = ("2.10", "2.1")


def silhouette(image) -> np.ndarray:
    """(h, w) bool: the head (and whatever touches it) cut from a plain background."""
    from scipy import ndimage

    rgb = np.asarray(image.convert("RGB"), float)
    h, w = rgb.shape[:2]
    m = max(2, int(0.02 * min(h, w)))
    border = np.concatenate([rgb[:m].reshape(-1, 3), rgb[-m:].reshape(-1, 3), rgb[:, :m].reshape(-1, 3),
                             rgb[:, -m:].reshape(-1, 3)])
    distance = np.linalg.norm(rgb - np.median(border, axis=0), axis=2)
    if np.ptp(distance) < 1e-9:
        return np.zeros((h, w), bool)
    # The background's own spread sets the cut (Otsu's threshold over the whole photo would split
    # skin from hair, a darker and farther colour, instead of head from background).
    border_distance = np.linalg.norm(border - np.median(border, axis=0), axis=1)
    mask = distance > max(4.0 * float(np.median(border_distance)), 10.0)
    mask = ndimage.binary_opening(mask, iterations=1)
    labels, n = ndimage.label(mask)
    if n == 0:
        return mask
    biggest = 1 + int(np.argmax(ndimage.sum(mask, labels, index=np.arange(1, n + 1))))
    return ndimage.binary_fill_holes(labels == biggest)


def _extrema(curve: np.ndarray, prominence: float) -> list[tuple[int, str]]:
    """(row, "bump" | "hollow") of `curve` in order, each standing out by `prominence`."""
    from scipy.signal import find_peaks

    bumps, _ = find_peaks(curve, prominence=prominence)
    hollows, _ = find_peaks(-curve, prominence=prominence)
    return sorted([(int(i), "bump") for i in bumps] + [(int(i), "hollow") for i in hollows])


def profile_frame(points: dict[str, np.ndarray], facing: float):
    """Side photo pixels -> the profile's frame: origin at the nose tip, x forward, y down, unit
    the nose tip's distance to 8.2."""
    origin, x_axis, unit = _profile_axes(points, facing)
    return lambda uv: np.array([(np.asarray(uv) - origin) @ x_axis, (np.asarray(uv) - origin)[1]]) / unit


def _profile_axes(points, facing):
    origin = np.asarray(points["9.3"], float)
    unit = float(np.linalg.norm(np.asarray(points["8.2"], float) - origin))
    return origin, np.array([facing, 0.0]), unit


def side_points(image, path=None, *, calibrated: bool = True, mask: np.ndarray | None = None
                ) -> tuple[PhotoPoints, float]:
    """(points on the profile, facing: +1 when the face looks towards +u on the photo, else -1);
    `mask`: the photo's silhouette when it is known already (it takes seconds on a phone's photo)."""
    from scipy.ndimage import gaussian_filter1d

    mask = silhouette(image) if mask is None else mask
    rows = np.flatnonzero(mask.any(axis=1))
    if len(rows) < 20:
        raise FaceFormatError("expected a head in profile against a plain background, found no silhouette", path)
    top = int(rows[0])
    cols = np.arange(mask.shape[1])
    left = np.where(mask.any(axis=1), np.argmax(mask, axis=1), -1).astype(float)
    right = np.where(mask.any(axis=1), mask.shape[1] - 1 - np.argmax(mask[:, ::-1], axis=1), -1).astype(float)
    depth = float(np.max(right[rows] - left[rows]))  # the head's largest extent front to back, pixels
    band = rows[(rows > top + 0.3 * depth) & (rows < top + 1.1 * depth)]
    if len(band) < 10:
        raise FaceFormatError("expected a whole head in profile, found a silhouette too short for a face", path)

    def curve(side):
        forward = -left if side < 0 else right
        return gaussian_filter1d(forward[band], max(1.0, SMOOTH * depth))

    def bumpiness(c):
        # at the nose's height only (the nape and the shoulders make bumps of their own lower down)
        wide = gaussian_filter1d(c, 0.05 * depth)
        nose_rows = band < top + 0.75 * depth
        return float(np.max((c - wide)[nose_rows]))

    facing = 1.0 if bumpiness(curve(1)) > bumpiness(curve(-1)) else -1.0
    c = curve(facing)
    nose = int(np.argmax(c))
    features = [(i, kind) for i, kind in _extrema(c, PROMINENCE * depth) if i > nose]
    names = {}
    expected = [("hollow", "9.15"), ("bump", "8.1"), ("hollow", "2.2"), ("bump", "8.2")]
    k = 0
    for i, kind in features:
        if k < len(expected) and kind == expected[k][0]:
            if expected[k][1]:
                names[expected[k][1]] = i
            k += 1
    warnings = []
    if "8.2" in names:  # the chin: the hollow under the lower lip, then the chin's most forward point
        start = names["8.2"] + 1
        hollow = start + int(np.argmin(c[start: start + max(2, int(0.08 * depth))]))
        reach = c[hollow: hollow + max(2, int(0.12 * depth))]
        if len(reach) > 2 and np.argmax(reach) > 0:
            names["2.10"] = hollow + int(np.argmax(reach))
    if "2.10" in names:
        start = names["2.10"]
        stop = min(len(c), start + int(0.2 * depth))
        below = c[start:stop]
        neck = start + int(np.argmin(below)) if len(below) else start
        window = np.arange(start, max(neck, start + 1))
        names["2.1"] = int(window[np.argmax(c[window] - c[start] + (window - start))])
    missing = [fp for fp in ("9.15", "8.1", "2.2", "8.2") if fp not in names]
    if missing:
        warnings.append(f"the profile curve did not show {', '.join(missing)}")

    def point(i):
        row = band[i]
        return np.array([c[i] if facing > 0 else -c[i], float(row)])

    points = {"9.3": point(nose)}
    confidence = {"9.3": "A"}
    table = calibration().get("profile", {}) if calibrated else {}
    for fp, i in names.items():
        if fp in UNRELIABLE and calibrated and fp not in table:
            continue
        points[fp] = point(i)
        confidence[fp] = "B" if fp != "2.1" else "C"
    if "2.2" in points:
        points["2.3"] = points["2.2"].copy()
        confidence["2.3"] = confidence["2.2"]
    top_cols = cols[mask[top]]
    points["11.4"] = np.array([float(top_cols.mean()), float(top)])
    confidence["11.4"] = "C"
    if table and "8.2" in points:
        origin, x_axis, unit = _profile_axes(points, facing)
        # x along the face's facing, y down the photo whichever way the face looks
        down = np.array([0.0, 1.0])
        apply_offsets(points, {k: d for k, d in table.items() if k != "9.3"}, origin, x_axis, unit, down)
        if "9.3" in table:  # the origin's own offset moves it last
            apply_offsets(points, {"9.3": table["9.3"]}, origin, x_axis, unit, down)
    return PhotoPoints(points, confidence, {}, 1.0, 0.0, warnings, facing=facing), facing
