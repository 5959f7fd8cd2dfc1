"""The DFFD set-up of one face: which points control which skin, built once per face.

- First level: the face's feature points on deformable parts (skin and "other" parts such as a
  mouth cavity or eyelashes; eyes, teeth and tongue move rigidly and are not in the DFFD).
- Second level: skin vertices sampled per region (upper lip, lower lip, jaw, each eyelid) and,
  more sparsely, over the rest of the skin.
- Grouping keeps regions apart, because DFFD sees positions, not connectivity: a region's
  second-level controls are driven only by the feature points that belong to it and its
  neighbours (REGION_SOURCES), and a region's vertices are driven only by the controls that
  are not on the opposite side of a gap (REGION_EXCLUDES): the upper lip never follows a
  lower-lip or jaw point, the lower lip never an upper-lip or nose point, one eyelid never the
  other lid or the other eye.
- The mouth's inside is not the face's outside: controls on the mouth cavity (a socket's floor
  riding the jaw, its roof staying with the skull) drive only the cavity, never the chin's or the
  cheeks' skin a few millimetres away in space (and round the lips along the skin); the lining
  that follows an inner-lip point moves as the lip does and may.
- Fixed: a bounding lattice around every part, so far parts (skull, neck) stay put.
- Extra first-level controls (controls.py): lid-margin vertices that follow their lid FAP in
  proportion to the local opening, a row on each upper lid's skin half way to its crease that
  follows the margin below it (the lid moves as a sheet and folds under the crease), and FDP
  followers on deformed parts.
- Skin just outside a region blends from the region's field to the free one (_blend_bands).

Faces that carry no regions (loaded meshes) get them derived (regions.derive_regions).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import dffd
from ..errors import FaceFormatError
from ..face import FaceModel
from ..geometry import smoothstep
from ..meshgraph import weld_ids
from .anatomy import skull_factors
from .controls import (LID_ROOTS, LINED_POINTS, clear_of, control_root, follower_controls, is_derived,
                       lid_fold_controls, lid_margin_controls, lid_margins, lining_controls, opening_gain,
                       mirror_points, mirror_sample, nearest_index)
from .lowlevel import NOT_SKIN
from .regions import (CHEEKS, CORNERS, EARS, JAW, L_BROW, L_LOWER_LID, L_UPPER_LID, LEFT_EYE, LOWER_LIP, NOSE,
                      R_BROW, R_LOWER_LID, R_UPPER_LID, REGIONS, RIGHT_EYE, UPPER_LIP, derive_regions)

#: Roles the DFFD deforms (role "other", hair and accessories, is rigid with the head).
DEFORMED_ROLES = ("skin",)

#: Which feature points drive a region's second-level controls.
REGION_SOURCES = {
    "upper_lip": UPPER_LIP | CORNERS | NOSE | CHEEKS,
    "lower_lip": LOWER_LIP | CORNERS | JAW,
    "jaw": JAW | LOWER_LIP | CORNERS | CHEEKS | EARS,
    "l_upper_eyelid": L_UPPER_LID | {"3.7", "3.11"},
    "l_lower_eyelid": L_LOWER_LID | {"3.7", "3.11", "5.1", "5.3"},
    "r_upper_eyelid": R_UPPER_LID | {"3.8", "3.12"},
    "r_lower_eyelid": R_LOWER_LID | {"3.8", "3.12", "5.2", "5.4"},
}
#: Which feature points may never drive a region's vertices.
REGION_EXCLUDES = {
    "upper_lip": LOWER_LIP | JAW,
    "lower_lip": UPPER_LIP | NOSE,
    "jaw": UPPER_LIP | NOSE,
    "l_upper_eyelid": L_LOWER_LID | RIGHT_EYE | L_BROW | R_BROW,
    "l_lower_eyelid": L_UPPER_LID | RIGHT_EYE | R_BROW,
    "r_upper_eyelid": R_LOWER_LID | LEFT_EYE | L_BROW | R_BROW,
    "r_lower_eyelid": R_UPPER_LID | LEFT_EYE | L_BROW,
}
#: Regions whose second-level controls a region's vertices may also use (they move together).
REGION_SHARES = {"lower_lip": ("jaw",), "jaw": ("lower_lip",)}
#: Second-level samples per region, and over the rest of the deformed vertices.
SAMPLES = {"upper_lip": 28, "lower_lip": 28, "jaw": 24, "rest": 72}
LID_SAMPLES = 12



@dataclass
class Rig:
    """The DFFD of one face: concatenated deformed vertices, controls, groups, engine."""

    parts: list[str]  # deformed parts, in the order their vertices are concatenated
    slices: dict[str, slice]
    rest: np.ndarray  # (n, 3)
    control_ids: tuple[str, ...]  # feature points that drive the first level
    control_of: np.ndarray  # (len(control_ids),) index of each one's first-level control
    controls: np.ndarray  # (k, 3) first-level controls (coincident feature points merged)
    second: np.ndarray  # (s, 3) second-level controls (extra to the first level)
    second_region: list[str]  # region each second-level control was sampled from
    regions: dict[str, np.ndarray]  # region -> indices into rest
    derived_regions: list[str]  # regions derived geometrically (the face did not carry them)
    control_vertex: dict[str, int]  # feature point id -> index into rest of its own vertex
    gains: dict[str, float]  # lid-margin controls ("3.1~vertex") -> share of their lid point's motion
    deformer: object = None  # dffd.Deformer, its vertex matrix with the blend bands (_blend_bands) folded in
    warnings: list[str] = None  # what the rig could not place (lid controls), one line each
    margins: dict[str, np.ndarray] = None  # lid region -> its visible margin (indices into rest)
    skull_factor: np.ndarray = None  # (n,) share of its DFFD motion each vertex keeps (anatomy)
    opening_gains: dict[str, float] = None  # lid controls -> their gain as their lid opens (FAP below 0)
    rim_anchors: dict[str, int] = None  # lining controls beside their point -> the skin vertex (rest index) they move with


def _rim_anchors(face: FaceModel, names: list[str], slices: dict[str, slice], rest: np.ndarray,
                 inside: np.ndarray, rims: dict[str, int]) -> dict[str, int]:
    """Each lining control beside its point (id -> its vertex) -> the nearest vertex of the outer
    skin (`inside`: the cavity's vertices, _cavity_vertices)."""
    if not rims:
        return {}
    outer = ~inside
    for name in names:
        if face.parts[name].role != "skin":
            outer[slices[name]] = False
    candidates = np.flatnonzero(outer)
    if not len(candidates):
        return {}
    return {cid: int(candidates[np.argmin(np.linalg.norm(rest[candidates] - rest[i], axis=1))]) for cid, i in rims.items()}


def _cavity_vertices(face: FaceModel, names: list[str], slices: dict[str, slice], weld: np.ndarray) -> np.ndarray:
    """(n,) bool: the deformed vertices lining the inside of the mouth (a "mouth_cavity" region)."""
    out = np.zeros(len(weld), bool)
    for name in names:
        idx = face.parts[name].regions.get("mouth_cavity")
        if idx is not None and len(idx):
            out[slices[name].start + np.asarray(idx, int)] = True
    # Where the cavity is stitched to the outer skin (at the lips) both copies are one vertex:
    # it is the skin's, or the seam would open.
    outside = np.unique(weld[~out])
    out &= ~np.isin(weld, outside)
    return out


def _inside_sources(face: FaceModel, names: list[str], slices: dict[str, slice], rest: np.ndarray,
                    control_ids: list[str], control_of: np.ndarray, control_vertex: dict[str, int],
                    second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(inside, source): the cavity's vertices (bool, rest) and the controls on it (bool, first
    level then second) that may drive only the cavity. The lining that follows an inner-lip point
    moves as the lip does and may drive the outer skin too; a corner's lining, which may sit
    below or beside it, drives only the cavity (Song's pulled the skin beside the corner into a
    dent)."""
    inside = _cavity_vertices(face, names, slices, weld_ids(rest))
    source = np.zeros(len(np.unique(control_of)) + len(second), bool)
    for j, cid in enumerate(control_ids):
        i = control_vertex.get(cid)
        root = control_root(cid)
        if i is not None and inside[i] and not (is_derived(cid) and root in LINED_POINTS and root not in CORNERS):
            source[control_of[j]] = True
    if len(second):
        from scipy.spatial import cKDTree
        source[len(source) - len(second):] = inside[cKDTree(rest).query(second)[1]]
    return inside, source


#: Width of the blend outside a region, as a fraction of the mouth width MW0.
BLEND_WIDTH = 0.2


def _blend_bands(rest: np.ndarray, regions: dict[str, np.ndarray], control_vertex: dict[str, int],
                 region_sources: dict[str, np.ndarray], taken: np.ndarray, scale: float) -> list[dffd.BlendBand]:
    """The band of skin just outside each isolated region, blending into the region's field.

    A vertex at distance d outside region r takes the share a_r = smoothstep(1 - d / width) of
    the field r's own vertices feel (r's controls only) and the rest from the free field: so
    the region's isolation fades out over `width` instead of ending in a crease. The Deformer
    folds the bands into its vertex matrix at set-up, so a frame pays nothing for them.
    Feature points and other controls' own vertices keep their rows, so they still land exactly.
    """
    from scipy.spatial import cKDTree

    width = BLEND_WIDTH * scale
    free = ~taken
    free[list(control_vertex.values())] = False
    bands = []
    for r, sources in region_sources.items():
        d, _ = cKDTree(rest[regions[r]]).query(rest, distance_upper_bound=width)
        near = np.flatnonzero(free & (d < width))
        if len(near):
            t = 1.0 - d[near] / width
            bands.append(dffd.BlendBand(targets=near, shares=smoothstep(t), sources=sources))
    return bands


def _claim_regions(face: FaceModel, names: list[str], slices: dict[str, slice], rest: np.ndarray,
                   fp: dict[str, np.ndarray], eyes: dict[str, tuple[np.ndarray, float]]):
    """(regions, derived, taken, welded): the face's regions (derived where it carries none),
    each holding every copy of its welded vertices and no vertex another region claimed first
    (REGIONS order); `taken` marks the claimed vertices; `welded(idx)` all copies of idx."""
    regions: dict[str, np.ndarray] = {}
    for n in names:
        for r, idx in face.parts[n].regions.items():
            if r in REGIONS and len(idx):
                regions[r] = np.concatenate([regions.get(r, np.zeros(0, int)), slices[n].start + np.asarray(idx, int)])
    derived = []
    if any(r not in regions for r in REGIONS):
        normals = np.concatenate([face.parts[n].vertex_normals() for n in names])
        for r, idx in derive_regions(rest, normals, fp, face, eyes).items():
            if r not in regions:
                regions[r] = idx
                derived.append(r)
    # Vertices at one position (a seam split by material, a socket stitched on with its own copy
    # of the border) are welded: each region takes all the copies of its vertices, so every copy
    # gets the same DFFD weights and the seam cannot open.
    weld = weld_ids(rest)

    def welded(idx: np.ndarray) -> np.ndarray:
        return np.flatnonzero(np.isin(weld, np.unique(weld[np.asarray(idx, int)])))

    regions = {r: welded(idx) for r, idx in regions.items()}
    # A vertex belongs to one region at most (the first in REGIONS order claims it).
    taken = np.zeros(len(rest), bool)
    for r in REGIONS:
        if r in regions:
            idx = np.unique(regions[r])
            regions[r] = idx[~taken[idx]]
            taken[regions[r]] = True
    return regions, derived, taken, welded


def _fold_skull(face: FaceModel, rig: Rig, rig_warnings: list[str]) -> None:
    """The skull does not stretch and the upper forehead does not follow the brows: their rows of
    the vertex matrix are scaled down once here (anatomy.skull_factors), so a frame pays nothing."""
    factor, warning = skull_factors(face, rig.rest, rig.parts, rig.slices, rig.regions, list(rig.control_vertex.values()))
    if warning:
        rig_warnings.append(f"face {face.name!r}: {warning}")
    if np.any(factor != 1.0):
        from scipy.sparse import diags
        d = rig.deformer
        scaled = (diags(factor) @ d.vertex_matrix).tocsr()
        scaled.eliminate_zeros()
        scaled.sum_duplicates()
        scaled.sort_indices()
        rig.deformer = dffd.Deformer(d.rest, scaled, d.second_matrix)
    rig.skull_factor = factor


def build_rig(face: FaceModel, eyes: dict[str, tuple[np.ndarray, float]], cache: bool = True) -> Rig:
    """Set up the two-level DFFD of `face` (eyes: the eyeball spheres, for deriving lid regions)."""
    names = [n for n, p in face.parts.items() if p.role in DEFORMED_ROLES]
    if not names:  # nothing to deform: a face whose every part is rigid, hidden or a lash
        raise FaceFormatError(f"face {face.name!r}: expected a part with the role 'skin' to animate, found "
                              + ", ".join(f"{n} ({p.role})" for n, p in face.parts.items()))
    slices, start = {}, 0
    for n in names:
        slices[n] = slice(start, start + len(face.parts[n].vertices))
        start = slices[n].stop
    rest = np.concatenate([face.parts[n].vertices for n in names]) if names else np.zeros((0, 3))

    control_ids, positions, control_vertex = [], [], {}
    for fid, f in face.feature_points.items():
        if fid in NOT_SKIN:
            continue
        if f.part is not None and f.vertex is not None:
            if f.part not in slices:
                continue
            i = slices[f.part].start + int(f.vertex)
            control_vertex[fid] = i
            positions.append(rest[i])
        else:
            positions.append(np.asarray(f.position, float))
        control_ids.append(fid)
    positions = np.array(positions, float).reshape(-1, 3)
    fp = dict(zip(control_ids, positions))

    regions, derived, taken, welded = _claim_regions(face, names, slices, rest, fp, eyes)
    gains = {}
    margins, rig_warnings = lid_margins(face, names, slices, rest, regions, welded)
    extra = lid_margin_controls(face, rest, regions, margins, fp, control_vertex, rig_warnings)
    extra.update(lid_fold_controls(face, slices, rest, extra, fp))
    extra.update(follower_controls(face, slices, control_vertex))
    lining, beside = lining_controls(face, slices, rest, control_vertex, weld_ids(rest))
    extra.update(lining)
    for lid_id, (i, gain) in extra.items():
        control_ids.append(lid_id)
        control_vertex[lid_id] = i
        positions = np.vstack([positions, rest[i]])
        gains[lid_id] = gain
    # Feature points at one position (Song's inner and outer lip corners are one vertex) are
    # one control: DFFD cannot move one point two ways.
    controls, control_of = np.unique(positions, axis=0, return_inverse=True)
    control_of = control_of.reshape(-1)
    members = [[control_root(control_ids[j]) for j in np.flatnonzero(control_of == c)]
               for c in range(len(controls))]

    midline = [fp[p][0] for p in ("2.1", "2.2", "2.3", "8.1", "8.2", "9.3", "9.15", "11.1", "11.4") if p in fp]
    mid_x = float(np.median(midline)) if midline else float(np.median(controls[:, 0])) if len(controls) else 0.0
    scale = face.fapu.MW * 1024.0
    min_gap = 0.04 * scale
    second, second_region, picked = [], [], {}
    for r in REGIONS + ("rest",):
        idx = regions.get(r) if r != "rest" else np.flatnonzero(~taken)
        if idx is None or not len(idx):
            continue
        want = SAMPLES.get(r, LID_SAMPLES)
        partner = "l_" + r[2:] if r.startswith("r_") else None
        if partner in picked:  # the right lid mirrors the left one's controls
            pick = clear_of(rest[idx], np.unique(nearest_index(rest[idx], mirror_points(picked[partner], mid_x))),
                            controls, min_gap)
        else:
            pick = mirror_sample(rest[idx], want, controls, min_gap if r != "rest" else 2 * min_gap, mid_x)
        picked[r] = rest[idx[pick]]
        second.extend(rest[idx[pick]])
        second_region.extend([r] * len(pick))
    second = np.array(second, float).reshape(-1, 3)

    k = len(controls)
    second_groups, vertex_groups, region_sources = [], [], {}
    sregion = np.array(second_region, dtype=object)
    # The mouth's inside is not the face's outside: a control on the cavity lies a few mm behind
    # the chin's or the cheek's skin in space but far from it along the skin, so it never drives
    # skin outside the cavity (a socket floor riding the jaw held the chin still while the lower
    # lip was pulled down).
    inside, inside_source = _inside_sources(face, names, slices, rest, control_ids, control_of, control_vertex, second)

    def split(groups: list, targets: np.ndarray, sources: np.ndarray, target_inside: np.ndarray) -> np.ndarray:
        """Targets outside the cavity take no source on it; returns the outside targets' sources."""
        out, within = targets[~target_inside], targets[target_inside]
        outside_sources = sources[~inside_source[sources]]
        if len(out):
            groups.append(dffd.ControlGroup(targets=out, sources=outside_sources))
        if len(within):
            groups.append(dffd.ControlGroup(targets=within, sources=sources))
        return outside_sources

    for r in REGIONS:
        own = np.flatnonzero(sregion == r)
        if len(own):
            src = np.flatnonzero([not REGION_SOURCES[r].isdisjoint(m) for m in members])
            split(second_groups, own, src, inside_source[k + own])
        if r in regions and len(regions[r]):
            first = np.flatnonzero([REGION_EXCLUDES[r].isdisjoint(m) for m in members])
            shared = np.flatnonzero(np.isin(sregion, (r,) + REGION_SHARES.get(r, ())))
            region_sources[r] = split(vertex_groups, regions[r], np.concatenate([first, k + shared]), inside[regions[r]])
    if inside_source.any():  # the rest of the skin, outside the cavity, likewise
        rest_second = np.flatnonzero((sregion == "rest") & ~inside_source[k:])
        if len(rest_second):
            second_groups.append(dffd.ControlGroup(targets=rest_second, sources=np.flatnonzero(~inside_source[:k])))
        free_outside = np.flatnonzero(~taken & ~inside)
        if len(free_outside):
            vertex_groups.append(dffd.ControlGroup(targets=free_outside, sources=np.flatnonzero(~inside_source)))

    everything = np.concatenate([p.vertices for p in face.parts.values()])
    lattice = dffd.bounding_lattice(everything)
    rig = Rig(names, slices, rest, tuple(control_ids), control_of, controls, second, second_region, regions,
              derived, control_vertex, gains, warnings=rig_warnings, margins=margins,
              opening_gains={c: opening_gain(g) for c, g in gains.items() if control_root(c) in LID_ROOTS},
              rim_anchors=_rim_anchors(face, names, slices, rest, inside, {c: control_vertex[c] for c in sorted(beside)}))
    bands = _blend_bands(rest, regions, control_vertex, region_sources, taken, scale)
    rig.deformer = dffd.Deformer.build(rest, controls, second, lattice, second_groups=second_groups,
                                       vertex_groups=vertex_groups, blend_bands=bands, cache=cache)
    _fold_skull(face, rig, rig_warnings)
    return rig
