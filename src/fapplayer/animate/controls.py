"""Controls beyond the feature points: second-level samples, lid margins and folds, FDP followers."""
from __future__ import annotations

import numpy as np

from ..face import FaceModel
from ..geometry import farthest_points
from ..meshgraph import boundary_vertices


def nearest_index(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    return np.array([int(np.argmin(np.linalg.norm(points - q, axis=1))) for q in targets], int)


def mirror_points(points: np.ndarray, mid_x: float) -> np.ndarray:
    return points * np.array([-1.0, 1.0, 1.0]) + np.array([2.0 * mid_x, 0.0, 0.0])


def mirror_sample(points: np.ndarray, count: int, avoid: np.ndarray, min_gap: float, mid_x: float) -> np.ndarray:
    """Well-spread sample indices, mirror-symmetric about x = mid_x when the points are.

    Sampled on the face's left half, then each pick's mirror image (the nearest point to it) is
    added, so that a symmetric face gets symmetric controls and left/right FAPs stay mirror
    images of each other. A region on one side only is sampled as it is (its partner on the
    other side mirrors it, see build_rig).
    """
    left = np.flatnonzero(points[:, 0] >= mid_x)
    if len(left) in (0, len(points)):
        return farthest_points(points, count, avoid, min_gap)
    pick = left[farthest_points(points[left], max(1, count // 2), avoid, min_gap)]
    return np.unique(np.concatenate([pick, clear_of(points, nearest_index(points, mirror_points(points[pick], mid_x)),
                                                    avoid, min_gap)]))


def clear_of(points: np.ndarray, pick: np.ndarray, avoid: np.ndarray, min_gap: float) -> np.ndarray:
    """The picks at least min_gap from every point of `avoid` (a mirror image found on an
    asymmetric face may land on a control, or on a welded copy of one)."""
    if not len(avoid) or not len(pick):
        return pick
    gap = np.min(np.linalg.norm(points[pick, None, :] - np.asarray(avoid)[None], axis=2), axis=1)
    return pick[gap >= min_gap]


#: Derived controls (lid margins, folds, followers, linings) are named "<feature point>~<vertex index>".
MARGIN_MARK = "~"


def control_root(cid: str) -> str:
    """The feature point a control id belongs to ("3.1~2850" -> "3.1", "3.1" -> "3.1")."""
    return cid.split(MARGIN_MARK)[0]


def is_derived(cid: str) -> bool:
    """Whether a control id names a derived control (a vertex that follows its feature point)."""
    return MARGIN_MARK in cid


LID_POINTS = {"l_upper_eyelid": ("3.1", "3.3"), "l_lower_eyelid": ("3.3", "3.1"),
              "r_upper_eyelid": ("3.2", "3.4"), "r_lower_eyelid": ("3.4", "3.2")}


#: Width of the columns across an eye in which the visible margin is the extreme lid vertex,
#: as a share of the eye's width (corner to corner).
MARGIN_COLUMN = 0.04


def lid_margins(face: FaceModel, names: list[str], slices: dict[str, slice], rest: np.ndarray,
                regions: dict[str, np.ndarray], welded) -> tuple[dict[str, np.ndarray], list[str]]:
    """The visible margin of each lid region, as indices into rest, and a warning per lid without one.

    In order of preference: the face's own "<side>_<upper|lower>_lid_margin" region (the ICT head
    carries them); else the margin seen from the front: in columns across the eye, the lid
    region's lowest vertex (upper lid) or highest (lower lid). Not the mesh border: on a
    sculpted head the skin runs on past the visible margin into the lid's inner side before a
    socket is stitched on (ICT's by 0.26 cm), and a lid may have no border at all; where the
    eye slit is a hole cut at the margin, the two agree. The border (the region's vertices on
    its part's mesh border) is the fallback when the front view finds fewer than two.
    """
    given: dict[str, np.ndarray] = {}
    for n in names:
        for r, idx in face.parts[n].regions.items():
            if r.endswith("_lid_margin") and len(idx):
                given[r] = np.concatenate([given.get(r, np.zeros(0, int)), slices[n].start + np.asarray(idx, int)])
    border: dict[str, np.ndarray] = {}
    out: dict[str, np.ndarray] = {}
    missing = []
    for region, (point, _other) in LID_POINTS.items():
        if region not in regions:
            continue
        name = region.replace("eyelid", "lid_margin")
        if name in given:
            out[region] = welded(given[name])
            continue
        idx = welded(front_margin(rest, regions[region], upper="upper" in region))
        f = face.feature_points.get(point)
        if len(idx) < 2 and f is not None and f.part in slices:
            if f.part not in border:
                border[f.part] = slices[f.part].start + boundary_vertices(face.parts[f.part].faces)
            idx = np.intersect1d(regions[region], border[f.part])
        if len(idx) >= 2:
            out[region] = idx
        else:
            missing.append(region)
    warnings = []
    if missing:
        warnings.append(f"face {face.name!r}: no lid margin found for {', '.join(missing)}; those lids close "
                        "by DFFD from their lid point alone (give a '<lid>_lid_margin' region in the FDP)")
    return out, warnings


def front_margin(rest: np.ndarray, region: np.ndarray, upper: bool) -> np.ndarray:
    """A lid region's margin seen from the front: its extreme vertex in each column across the eye."""
    region = np.asarray(region, int)
    if len(region) < 2:
        return np.zeros(0, int)
    x = rest[region, 0]
    width = float(np.ptp(x))
    if width <= 0:
        return np.zeros(0, int)
    column = np.minimum(((x - x.min()) / (MARGIN_COLUMN * width)).astype(int), int(1 / MARGIN_COLUMN) - 1)
    y = rest[region, 1]
    out = []
    for c in np.unique(column):
        members = np.flatnonzero(column == c)
        out.append(region[members[np.argmin(y[members]) if upper else np.argmax(y[members])]])
    return np.unique(out)


def lid_margin_controls(face: FaceModel, rest: np.ndarray, regions: dict[str, np.ndarray],
                        margins: dict[str, np.ndarray], fp: dict[str, np.ndarray], own: dict[str, int],
                        warnings: list[str]) -> dict[str, tuple[int, float]]:
    """Extra first-level controls along each lid's visible margin: {"3.1~i": (vertex i, gain)}.

    One lid point cannot shape a closing lid: interpolated from 3.1 and the fixed eye corners,
    the margin between them lags and the lid closes in a W. So every margin vertex (lid_margins)
    follows the lid FAP in proportion to the local opening: gain = (upper margin - lower margin
    at its x) / (3.1.y - 3.3.y), and at 1024 the whole margin reaches the other lid, as 3.1 does.
    """
    out: dict[str, tuple[int, float]] = {}
    for region, (point, other) in LID_POINTS.items():
        if region not in margins or point not in own or other not in fp:
            continue
        idx = margins[region]
        other_region = region.replace("upper", "@").replace("lower", "upper").replace("@", "lower")
        facing = margins.get(other_region, np.zeros(0, int))
        height = fp[point][1] - fp[other][1]
        if len(facing) < 2 or height == 0:
            warnings.append(f"face {face.name!r}: {region}: no facing lid margin; its margin follows "
                            f"{point} as DFFD interpolates it")
            continue
        order = np.argsort(rest[facing, 0])
        across = np.interp(rest[idx, 0], rest[facing[order], 0], rest[facing[order], 1])
        gain = np.clip((rest[idx, 1] - across) / height, 0.0, 1.5)
        for i, g in zip(idx, gain):
            if i != own[point] and g > 0 and not np.array_equal(rest[i], rest[own[point]]):
                out[f"{point}{MARGIN_MARK}{int(i)}"] = (int(i), float(g))
    return out


#: The upper lid's skin below its crease moves with its margin as a sheet up to about half way
#: to the crease (3.13) and folds above it: a row of controls at LID_FOLD of that height follows
#: each margin control by LID_FOLD_SHARE of its gain (the sculpted eyeLookDown and eyeWide move the
#: lid's skin 0.95-1.15 as far as 3.1 up to half way, 0.2-0.4 at three quarters, 0.05 at the crease).
LID_FOLD = 0.5
LID_FOLD_SHARE = 1.0
#: The lid points whose margin controls follow them (LID_POINTS' own points).
LID_ROOTS = ("3.1", "3.2", "3.3", "3.4")
#: A lid margin closes by its local opening (so that it meets the other lid everywhere) but opens
#: more evenly, the tarsal plate lifting as one: its gain g becomes g ** LID_OPENING (the sculpted
#: eyeWide and eyeLookUp move margin vertices of gain 0.3, 0.47, 0.59, 0.7, 0.79, 0.88 by 0.45-0.54,
#: 0.67, 0.78, 0.87, 0.95, 1.0 of their lid point).
LID_OPENING = 0.5


def opening_gain(gain: float) -> float:
    """A lid control's gain as its lid opens, from its gain as it closes."""
    return float(min(gain, 1.0) ** LID_OPENING) if gain < 1.0 else float(gain)


#: Upper lid point -> its crease.
CREASES = {"3.1": "3.13", "3.2": "3.14"}


def lid_fold_controls(face: FaceModel, slices: dict[str, slice], rest: np.ndarray, margin: dict[str, tuple[int, float]],
                      fp: dict[str, np.ndarray]) -> dict[str, tuple[int, float]]:
    """Extra first-level controls on each upper lid's skin, LID_FOLD of the way from each margin
    control up to the crease: {"3.1~i": (vertex i, gain)}, the frontmost skin vertex there."""
    out: dict[str, tuple[int, float]] = {}
    taken = {i for i, _ in margin.values()}
    for point, crease in CREASES.items():
        f = face.feature_points.get(point)
        if f is None or crease not in fp or point not in fp or f.part not in slices:
            continue
        part = slices[f.part]
        skin = rest[part]
        rise = LID_FOLD * (fp[crease][1] - fp[point][1])
        reach = 0.25 * abs(rise)
        below = [(fp[point], 1.0)] + [(rest[i], gain) for cid, (i, gain) in margin.items()
                                      if control_root(cid) == point]
        for at, gain in below:  # the lid point's own column too
            target = at + np.array([0.0, rise, 0.0])
            near = np.flatnonzero((np.abs(skin[:, 0] - target[0]) < reach) & (np.abs(skin[:, 1] - target[1]) < reach))
            if not len(near):
                continue
            k = part.start + int(near[np.argmax(skin[near, 2])])
            if k in taken:
                continue
            taken.add(k)
            out[f"{point}{MARGIN_MARK}{k}"] = (k, gain * LID_FOLD_SHARE)
    return out


def follower_controls(face: FaceModel, slices: dict[str, slice], own: dict[str, int]) -> dict[str, tuple[int, float]]:
    """Deformed vertices the FDP says follow a feature point (Song's mouth cavity follows 2.2 and
    2.3): extra first-level controls that move exactly as their point, {"2.2~i": (i, 1.0)}."""
    out = {}
    for fid, f in face.feature_points.items():
        if fid not in own:
            continue
        for part, vertex in f.followers:
            if part in slices and part != f.part:
                i = slices[part].start + int(vertex)
                out[f"{fid}{MARGIN_MARK}{i}"] = (i, 1.0)
    return out


#: How far behind an inner-lip point (MNS0) the mouth's lining follows it as one piece.
LINING_DEPTH = 0.25
#: The inner-lip points whose lining follows them (the corners' too: Song's mouth cavity beside a
#: corner drawn in for /u/ stayed behind and came through the cheek).
LINED_POINTS = ("2.2", "2.3", "2.6", "2.7", "2.8", "2.9", "2.4", "2.5")


def lining_controls(face: FaceModel, slices: dict[str, slice], rest: np.ndarray, own: dict[str, int],
                    weld: np.ndarray) -> tuple[dict[str, tuple[int, float]], set[str]]:
    """The mouth's lining just behind each inner-lip point follows it: {"2.3~i": (i, 1.0)}, and
    which of them lie beside their point rather than behind it (a coarse cavity's rim).

    A lip is a body: when its edge moves (FAP 5 lowers 2.3 by 0.4 cm in the fear profile) the
    lining behind it must go along, or the edge turns over the lining and the lip rolls out,
    showing its inner side. The lining vertex is the mouth-cavity vertex (a part whose region
    "mouth_cavity" is set) nearest the point moved LINING_DEPTH MNS0 back, if it lies within that
    depth of it or of the point (a coarse cavity's rim beside a corner); points the FDP already
    gives followers (Song's cavity) are left to them. A rim beside its point is not the lip's
    body: it follows the skin at its own place (Lips.follow_skin), not the point."""
    cavity = np.zeros(len(rest), bool)
    for n, sl in slices.items():
        idx = face.parts[n].regions.get("mouth_cavity")
        if idx is not None and len(idx):
            cavity[sl.start + np.asarray(idx, int)] = True
    if not cavity.any():
        return {}, set()
    candidates = np.flatnonzero(cavity)
    depth = LINING_DEPTH * face.fapu.MNS * 1024.0
    out, beside = {}, set()
    for fid in LINED_POINTS:
        f = face.feature_points.get(fid)
        if fid not in own or f is None or f.followers:
            continue
        p = rest[own[fid]]
        target = p - np.array([0.0, 0.0, depth])
        k = candidates[int(np.argmin(np.linalg.norm(rest[candidates] - target, axis=1)))]
        behind = np.linalg.norm(rest[k] - target) <= depth
        if (behind or np.linalg.norm(rest[k] - p) <= depth) and weld[k] != weld[own[fid]]:
            out[f"{fid}{MARGIN_MARK}{int(k)}"] = (int(k), 1.0)
            if not behind:
                beside.add(f"{fid}{MARGIN_MARK}{int(k)}")
    return out, beside
