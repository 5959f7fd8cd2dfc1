"""Animator on real faces: exactness at feature points, region isolation, rigid parts, streams."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import named_face, shared_path
from fapplayer.animate import Animator
from fapplayer.animate.lowlevel import JAW_CARRIED, LEFT_RIGHT
from fapplayer.geometry import rotation
from fapplayer.errors import MissingFeaturePointsError
from fapplayer.mpeg4 import FAPS
from fapplayer.mpeg4.profiles import EXPRESSION_TABLE, VISEME_TABLE
from fapplayer.stream import FapStream

UPPER_LIP_POINTS = ("2.2", "2.6", "2.7", "8.1", "8.5", "8.6")
LOWER_LIP_POINTS = ("2.3", "2.8", "2.9", "8.2", "8.7", "8.8")


def load(name: str):
    return named_face(name)


_CACHE: dict[str, Animator] = {}


@pytest.fixture(scope="module", params=["ict", "song"])
def anim(request) -> Animator:
    """One Animator per face for the whole module (the DFFD set-up is the expensive part)."""
    if request.param not in _CACHE:
        _CACHE[request.param] = Animator(load(request.param))
    return _CACHE[request.param]


@pytest.fixture(scope="module")
def symmetric() -> Animator:
    """The symmetric test head: mirror-exact, for the tests that need it."""
    if "symmetric" not in _CACHE:
        _CACHE["symmetric"] = Animator(load("symmetric"))
    return _CACHE["symmetric"]


def one(k: int, value: float) -> np.ndarray:
    v = np.zeros(68)
    v[k - 1] = value
    return v


def moved(anim: Animator, pose) -> dict[str, np.ndarray]:
    """Per part, how far each vertex moved from neutral."""
    return {n: np.linalg.norm(pose.parts[n] - p.vertices, axis=1) for n, p in anim.face.parts.items()}


def region(anim: Animator, name: str) -> np.ndarray:
    return anim.rig.regions[name]


def deformed_motion(anim: Animator, pose) -> np.ndarray:
    rest = anim.rig.rest
    out = np.concatenate([pose.parts[n] for n in anim.rig.parts])
    return np.linalg.norm(out - rest, axis=1)


def translation_faps(anim: Animator) -> list[int]:
    return [k for k in anim.animatable_faps if FAPS[k - 1].kind == "translation"]


#: Points whose FAPs anatomy moves off their axis too (openaxes.py, bounded by 1.5x the step):
#: the jaw turns (the chin swings back), corners slide round the teeth, lids slide round the
#: eyeball, brows slide on the forehead and spread, a rising cheekbone bunches forward, a puffed
#: cheek bulges along its normal.
OFF_AXIS_POINTS = {"2.1", "2.4", "2.5", "8.3", "8.4", "3.1", "3.2", "3.3", "3.4", "4.1", "4.2", "4.3", "4.4",
                   "4.5", "4.6", "5.1", "5.2", "5.3", "5.4"}


#: Inner-lip FAPs whose positive values close lips that touch at neutral: tested opening.
CLOSING_LIP_FAPS = {4, 5, 8, 9, 10, 11}


def test_every_translation_fap_puts_its_point_exactly_at_value_times_fapu(anim):
    faps = translation_faps(anim)
    assert len(faps) >= 40
    for k in faps:
        f = FAPS[k - 1]
        # A squeeze of 200 would draw an inner brow past half its room (brows.py stops it).
        value = -200.0 if k in CLOSING_LIP_FAPS else 50.0 if k in (37, 38) else 200.0
        pose = anim.pose(one(k, value))
        direction = np.asarray(f.direction, float)
        step = value * anim.face.fapu.unit(f.fapu)  # signed
        d = pose.feature_point(f.feature_point) - anim.face.feature_point(f.feature_point)
        assert d @ direction == pytest.approx(step, rel=1e-9), (k, f.name, d)
        step = abs(step)
        off = d - (d @ direction) * direction
        if f.feature_point in OFF_AXIS_POINTS:
            assert np.linalg.norm(off) < 1.5 * step, (k, f.name, d)
        else:
            assert np.linalg.norm(off) <= 1e-9 * step, (k, f.name, d)


def test_open_jaw_lowers_chin_and_lower_lip_and_leaves_upper_lip_and_nose(anim):
    pose = anim.pose(one(3, 600.0))
    drop = 600.0 * anim.face.fapu.MNS
    fps = anim.face.feature_points
    chin = pose.feature_point("2.1") - anim.face.feature_point("2.1")
    assert chin[1] == pytest.approx(-drop, rel=1e-9) and abs(chin[0]) < 1e-9 * drop
    for p in JAW_CARRIED:
        if p in fps:
            assert pose.feature_point(p)[1] < anim.face.feature_point(p)[1] - 0.5 * drop, p
    lower = np.mean([np.linalg.norm(pose.feature_point(p) - anim.face.feature_point(p)) for p in LOWER_LIP_POINTS if p in fps])
    for p in UPPER_LIP_POINTS + tuple(f"9.{i}" for i in range(1, 16)):
        if p in fps and fps[p].part in anim.rig.slices:
            assert np.linalg.norm(pose.feature_point(p) - anim.face.feature_point(p)) < 0.05 * lower, p
    motion = deformed_motion(anim, pose)
    # Every upper-lip vertex, not just the feature points.
    assert motion[region(anim, "upper_lip")].max() < 0.05 * lower
    assert np.median(motion[region(anim, "lower_lip")]) > 0.5 * lower
    # The lower teeth ride on the jaw, the upper ones stay.
    r, t = anim.jaw_transform(one(3, 600.0))
    for part in anim.face.parts_with_role("lower_teeth"):
        np.testing.assert_allclose(pose.parts[part.name], part.vertices @ r.T + t, atol=1e-9)
    for part in anim.face.parts_with_role("upper_teeth"):
        np.testing.assert_array_equal(pose.parts[part.name], part.vertices)


def test_an_upper_lip_fap_does_not_move_the_lower_lip(anim):
    pose = anim.pose(one(4, -300.0))  # lower_t_midlip < 0 raises the upper lip
    step = 300.0 * anim.face.fapu.MNS
    motion = deformed_motion(anim, pose)
    assert motion[region(anim, "lower_lip")].max() < 0.05 * step
    assert motion[region(anim, "upper_lip")].max() == pytest.approx(step, rel=1e-9)


def test_a_lip_fap_leaves_skull_and_neck_in_place(anim):
    pose = anim.pose(one(51, -300.0))
    step = 300.0 * anim.face.fapu.MNS
    mouth = anim.face.feature_point("8.1")
    far = np.linalg.norm(anim.rig.rest - mouth, axis=1) > 1024 * anim.face.fapu.MW
    assert far.sum() > 0.3 * len(far)
    assert deformed_motion(anim, pose)[far].max() < 0.01 * step


def test_one_eyelid_does_not_move_the_other(anim):
    pose = anim.pose(one(19, 512.0))
    step = 512.0 * anim.face.fapu.IRISD
    motion = deformed_motion(anim, pose)
    for other in ("r_upper_eyelid", "r_lower_eyelid"):
        assert motion[region(anim, other)].max() < 1e-3 * step, other
    assert motion[region(anim, "l_lower_eyelid")].max() < 0.05 * step


def test_left_and_right_faps_are_mirror_images_on_the_symmetric_head(symmetric):
    from fapplayer.heads.symmetric.head import mirror_vertex_index

    anim = symmetric
    for left, right in LEFT_RIGHT:
        if left not in anim.animatable_faps or FAPS[left - 1].kind != "translation":
            continue
        pa = {n: p.copy() for n, p in anim.pose(one(left, 150.0)).parts.items()}
        pb = anim.pose(one(right, 150.0)).parts
        for name in anim.face.parts:
            other, index = mirror_vertex_index(name)
            mirrored = pb[other][index] * np.array([-1.0, 1.0, 1.0])
            np.testing.assert_allclose(pa[name], mirrored, atol=1e-9, err_msg=f"FAP {left}/{right} part {name}")


def test_held_values_and_one_pose_per_frame(anim):
    values = np.zeros((3, 68))
    mask = np.zeros((3, 68), bool)
    values[0, 2], mask[0, 2] = 400, True  # open_jaw sent in frame 0 only
    values[2, 2], mask[2, 2] = 0, True
    stream = FapStream.from_values(values, mask=mask, fps=10.0, frame_numbers=[0, 1, 5])
    poses = [{n: p.copy() for n, p in pose.parts.items()} for pose in anim.frames(stream)]
    assert len(poses) == 3
    reference = anim.pose(one(3, 400.0)).parts
    for n in reference:
        np.testing.assert_array_equal(poses[0][n], reference[n])
        np.testing.assert_array_equal(poses[1][n], reference[n])
        np.testing.assert_array_equal(poses[2][n], anim.face.parts[n].vertices)
    times = [p.time for p in anim.frames(stream)]
    assert times == [0.0, 0.1, 0.5]


def test_frames_can_pose_only_the_frames_asked_for(anim):
    """Skipped frames still hold their values: frame 1 (nothing sent) shows frame 0's open jaw."""
    values = np.zeros((4, 68))
    mask = np.zeros((4, 68), bool)
    values[0, 2], mask[0, 2] = 400, True
    values[3, 2], mask[3, 2] = 100, True
    stream = FapStream.from_values(values, mask=mask, fps=10.0)
    every = [{n: p.copy() for n, p in pose.parts.items()} for pose in anim.frames(stream)]
    picked = [(pose.frame_number, {n: p.copy() for n, p in pose.parts.items()})
              for pose in anim.frames(stream, only=[1, 3])]
    assert [number for number, _ in picked] == [1, 3]
    for (number, parts), full in zip(picked, (every[1], every[3])):
        for n in parts:
            np.testing.assert_array_equal(parts[n], full[n])


def test_high_level_profiles_and_low_level_add(anim):
    hl = {"viseme_select1": 10, "viseme_select2": 0, "viseme_blend": 63,
          "expression_select1": 1, "expression_intensity1": 63}
    low = one(19, 300.0)
    combined = anim.pose(low, hl).parts
    combined = {n: p.copy() for n, p in combined.items()}
    direct = anim.pose(low + VISEME_TABLE[10] + EXPRESSION_TABLE[1]).parts
    for n in direct:
        np.testing.assert_allclose(combined[n], direct[n], atol=1e-12)


def test_symmetric_fill_and_lip_coupling_act_on_streams_and_are_reported_once(anim):
    values = np.zeros((2, 68))
    mask = np.zeros((2, 68), bool)
    values[:, 5], mask[:, 5] = 100, True  # stretch_l_cornerlip only
    stream = FapStream.from_values(values, mask=mask)
    before = len(anim.warnings)
    last = [ {n: p.copy() for n, p in pose.parts.items()} for pose in anim.frames(stream)][-1]
    both = one(6, 100.0) + one(7, 100.0) + one(53, 100.0) + one(54, 100.0)
    for n, p in anim.pose(both).parts.items():
        np.testing.assert_allclose(last[n], p, atol=1e-12)
    new = anim.warnings[before:]
    assert sum("symmetric fill" in w for w in new) == 1 and sum("lip coupling" in w for w in new) == 2
    list(anim.frames(stream))
    assert len(anim.warnings) == before + len(new)
    anim.symmetric_fill = anim.lip_coupling = False
    try:
        last = [{n: p.copy() for n, p in pose.parts.items()} for pose in anim.frames(stream)][-1]
    finally:
        anim.symmetric_fill = anim.lip_coupling = True
    for n, p in anim.pose(one(6, 100.0)).parts.items():
        np.testing.assert_array_equal(last[n], p)


def _head_share(anim: Animator) -> dict[str, np.ndarray]:
    """Per part, the share of a head turn each vertex takes (1 off the neck)."""
    share = anim.neck_share
    return {n: share[anim.rig.slices[n]] if n in anim.rig.slices else np.ones(len(p.vertices))
            for n, p in anim.face.parts.items()}


def test_head_rotation_is_rigid_about_7_1_above_the_neck(anim):
    pose = anim.pose(one(49, 20000.0))  # head_yaw 0.2 rad to the face's left
    r = rotation(FAPS[48].direction, 0.2)
    pivot = anim.pivot
    for name, part in anim.face.parts.items():
        head = _head_share(anim)[name] == 1.0
        np.testing.assert_allclose(pose.parts[name][head], (part.vertices[head] - pivot) @ r.T + pivot, atol=1e-9,
                                   err_msg=name)
    nose = anim.face.feature_point("9.3")
    assert pose.feature_point("9.3")[0] > nose[0] + 0.1 * np.linalg.norm(nose - pivot)
    np.testing.assert_allclose(pose.feature_point("7.1"), pivot, atol=1e-12)


def test_head_rotation_comes_after_the_deformation(anim):
    v = one(3, 400.0) + one(48, 10000.0)
    jaw = {n: p.copy() for n, p in anim.pose(one(3, 400.0)).parts.items()}
    both = anim.pose(v)
    r = rotation(FAPS[47].direction, 0.1)
    for name in jaw:
        head = _head_share(anim)[name] == 1.0
        np.testing.assert_allclose(both.parts[name][head], (jaw[name][head] - anim.pivot) @ r.T + anim.pivot, atol=1e-9)


def test_eyeball_turns_about_its_centre_and_the_other_eye_stays(anim):
    pose = anim.pose(one(23, 20000.0) + one(25, -10000.0))  # left eye: look left and up
    centre, radius = anim.eyes["l"]
    pupil = pose.feature_point("3.5")
    neutral = anim.face.feature_point("3.5")
    assert np.linalg.norm(pupil - centre) == pytest.approx(np.linalg.norm(neutral - centre), rel=1e-12)
    assert pupil[0] > neutral[0] and pupil[1] > neutral[1]
    for part in anim.face.parts_with_role("left_eye"):
        d = np.linalg.norm(pose.parts[part.name] - centre, axis=1)
        np.testing.assert_allclose(d, np.linalg.norm(part.vertices - centre, axis=1), rtol=1e-12)
    for part in anim.face.parts_with_role("right_eye"):
        np.testing.assert_array_equal(pose.parts[part.name], part.vertices)


def _triangles(anim: Animator, pose, regions: tuple[str, ...] | None = None) -> np.ndarray:
    """(t, 3, 3) triangles of the deformed skin (optionally only those touching `regions`)."""
    out = []
    for name in anim.rig.parts:
        part = anim.face.parts[name]
        faces = part.faces
        if regions is not None:
            sl = anim.rig.slices[name]
            keep = np.zeros(len(part.vertices), bool)
            for r in regions:
                idx = anim.rig.regions.get(r, np.zeros(0, int))
                keep[idx[(idx >= sl.start) & (idx < sl.stop)] - sl.start] = True
            faces = faces[keep[faces].any(axis=1)]
        out.append(pose.parts[name][faces])
    return np.concatenate(out)


def _ray_hits(origins: np.ndarray, direction, tri: np.ndarray) -> np.ndarray:
    """(m,) distance along `direction` to the nearest triangle hit from each origin (inf: none)."""
    d = np.asarray(direction, float)
    lo, hi = origins.min(axis=0), origins.max(axis=0)
    box = np.all((tri.max(axis=1)[:, :2] >= lo[:2]) & (tri.min(axis=1)[:, :2] <= hi[:2]), axis=1)
    tri = tri[box]  # the rays are along z: only triangles over the origins' footprint matter
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-15
    e1, e2, p, det, v0 = e1[ok], e2[ok], p[ok], det[ok], tri[ok, 0]
    best = np.full(len(origins), np.inf)
    for i, o in enumerate(origins):  # Moller-Trumbore, vectorised over triangles
        s = o - v0
        u = np.einsum("ij,ij->i", s, p) / det
        q = np.cross(s, e1)
        w = (q @ d) / det
        t = np.einsum("ij,ij->i", e2, q) / det
        hit = (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0)
        if hit.any():
            best[i] = t[hit].min()
    return best


def test_closing_an_eyelid_covers_the_iris_and_no_eye_pokes_through(anim):
    centre, radius = anim.eyes["l"]
    eye = np.concatenate([p.vertices for p in anim.face.parts_with_role("left_eye")])
    front = eye[(eye[:, 2] - centre[2]) > 0.8 * radius]
    forward = np.array([0.0, 0.0, 1.0])
    seen_open = np.isinf(_ray_hits(front, forward, _triangles(anim, anim.pose(np.zeros(68)))))
    assert seen_open.sum() > 10, "part of the eye is visible with the lids open"
    for value in (512.0, 1024.0):
        pose = anim.pose(one(19, value))
        lids = _triangles(anim, pose, ("l_upper_eyelid", "l_lower_eyelid"))
        # No lid surface just behind an eye vertex that no skin covers: the eye never comes out
        # through the lid. (A sculpted lid's inner side, hidden behind its margin, may dip into
        # the eyeball: ICT's does by 0.02 cm at rest.)
        behind = _ray_hits(front, -forward, lids) < 0.5 * radius
        uncovered = np.isinf(_ray_hits(front, forward, _triangles(anim, pose)))
        assert not np.any(behind & uncovered), f"eye pokes through the lid at close_t_l_eyelid={value}"
    closed = _triangles(anim, anim.pose(one(19, 1024.0)))
    iris = np.concatenate([p.vertices for p in anim.face.parts_with_role("left_eye")
                           if "iris" in p.name or "pupil" in p.name] or [front])
    iris = iris[(iris[:, 2] - centre[2]) > 0.8 * radius]
    visible = np.isinf(_ray_hits(iris, forward, closed))
    assert visible.mean() < 0.02, f"{visible.mean():.0%} of the iris still shows with the lid closed"


def test_feature_points_are_read_from_the_deformed_mesh(anim):
    pose = anim.pose(one(5, 100.0))
    fp = anim.face.feature_points["2.3"]
    np.testing.assert_array_equal(pose.feature_point("2.3"), pose.parts[fp.part][fp.vertex])
    with pytest.raises(MissingFeaturePointsError):
        pose.feature_point("12.1")


def test_unsupported_faps_are_reported_once(anim):
    missing = [k for k in range(3, 69) if k not in anim.animatable_faps]
    if not missing:
        pytest.skip("this face animates every FAP")
    before = len(anim.warnings)
    anim.pose(one(missing[0], 100.0))
    anim.pose(one(missing[0], 100.0))
    assert len(anim.warnings) == before + 1 and f"FAP {missing[0]}" in anim.warnings[-1]


def test_buffers_are_reused_between_frames(anim):
    a = anim.pose(one(3, 100.0)).parts
    b = anim.pose(one(3, 200.0)).parts
    for n in a:
        assert np.shares_memory(a[n], b[n])


@pytest.mark.parametrize("name", ["xface_anger.fap", "xface_joy.fap", "xface_test.fap", "vreng_anger.fap",
                                  "vreng_eyes.fap", "crystal_basic_emotion.fap", "greta_au_interpolation_2.fap"])
def test_real_streams_play_frame_by_frame(name):
    from fapplayer.stream import read_fap

    anim = _CACHE.get("song") or _CACHE.setdefault("song", Animator(load("song")))
    stream = read_fap(shared_path("streams", name))
    count = 0
    for pose in anim.frames(stream):
        for part in pose.parts.values():
            assert np.isfinite(part).all()
        count += 1
    assert count == stream.n_frames


def test_pupil_dilation_grows_the_pupil_by_value_times_irisd(symmetric):
    anim = symmetric
    pupil = anim.face.parts["l_pupil"]
    centre = pupil.vertices.mean(axis=0)
    width = lambda v: np.ptp(v[:, 0])  # noqa: E731
    pose = anim.pose(one(29, 200.0))
    grown = width(pose.parts["l_pupil"]) - width(pupil.vertices)
    assert grown == pytest.approx(200.0 * anim.face.fapu.IRISD, rel=1e-9)
    np.testing.assert_allclose(pose.parts["l_pupil"].mean(axis=0)[:2], centre[:2], atol=1e-9)
    np.testing.assert_array_equal(pose.parts["r_pupil"], anim.face.parts["r_pupil"].vertices)


def test_tongue_rolls_its_borders_up_and_rides_on_the_jaw(anim):
    tongue = anim.face.parts_with_role("tongue")[0]
    pose = anim.pose(one(47, 20000.0))  # 0.2 rad, "concave upward"
    fps = anim.face.feature_points
    for p in ("6.3", "6.4"):
        if p in fps and fps[p].part == tongue.name:
            assert pose.feature_point(p)[1] > anim.face.feature_point(p)[1]
    jaw = anim.pose(one(3, 500.0))
    r, t = anim.jaw_transform(one(3, 500.0))
    np.testing.assert_allclose(jaw.parts[tongue.name], tongue.vertices @ r.T + t, atol=1e-9)


def test_lower_teeth_follow_thrust_and_shift_of_the_jaw(anim):
    v = one(14, 200.0) + one(15, 300.0)
    u = anim.face.fapu
    expect = np.array([-300.0 * u.MW, 0.0, 200.0 * u.MNS])  # shift_jaw is "right" (-x)
    pose = anim.pose(v)
    for part in anim.face.parts_with_role("lower_teeth"):
        np.testing.assert_allclose(pose.parts[part.name] - part.vertices, np.broadcast_to(expect, part.vertices.shape),
                                   atol=1e-9)


def test_regions_derived_from_feature_points_match_the_symmetric_heads_own(symmetric):
    from fapplayer.animate.regions import derive_regions

    rig, face = symmetric.rig, symmetric.face
    normals = np.concatenate([face.parts[n].vertex_normals() for n in rig.parts])
    points = {k: rig.rest[i] for k, i in rig.control_vertex.items() if "~" not in k}
    derived = derive_regions(rig.rest, normals, points, face, symmetric.eyes)
    for name, other in (("upper_lip", "lower_lip"), ("lower_lip", "upper_lip"),
                        ("l_upper_eyelid", "l_lower_eyelid"), ("l_lower_eyelid", "l_upper_eyelid")):
        mine, given, wrong = (set(x.tolist()) for x in (derived[name], rig.regions[name], rig.regions[other]))
        assert len(mine & given) >= 0.3 * len(given), name
        assert len(mine & wrong) <= 0.08 * len(mine), f"{name} takes vertices of {other}"


def test_song_regions_put_each_feature_point_on_its_side():
    anim = _CACHE.get("song") or _CACHE.setdefault("song", Animator(load("song")))
    assert "upper_lip" in anim.rig.derived_regions
    where = {}
    for r, idx in anim.rig.regions.items():
        for i in idx:
            where[int(i)] = r
    side = {p: where.get(anim.rig.control_vertex[p]) for p in ("2.2", "8.1", "2.3", "8.2", "3.1", "3.3", "3.2", "3.4")}
    assert side == {"2.2": "upper_lip", "8.1": "upper_lip", "2.3": "lower_lip", "8.2": "lower_lip",
                    "3.1": "l_upper_eyelid", "3.3": "l_lower_eyelid", "3.2": "r_upper_eyelid", "3.4": "r_lower_eyelid"}


def test_a_face_with_nothing_to_deform_is_one_error():
    from dataclasses import replace

    from fapplayer.errors import FaceFormatError

    face = named_face("symmetric")
    rigid = {n: (replace(p, role="other") if p.role == "skin" else p) for n, p in face.parts.items()}
    with pytest.raises(FaceFormatError, match="expected a part with the role 'skin' to animate"):
        Animator(replace(face, parts=rigid))
