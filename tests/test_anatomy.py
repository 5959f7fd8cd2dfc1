"""Anatomy on real heads: the jaw's hinge, lids over the eyeball, the skull and the neck."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import named_face
from fapplayer.animate import Animator
from fapplayer.animate.anatomy import JawHinge
from fapplayer.animate.kernels import affine, turn_share
from fapplayer.geometry import axis_angle, rotation
from fapplayer.mpeg4.faps import fap_values

_CACHE: dict[str, Animator] = {}


def load(name: str):
    return named_face(name)


def animator(name: str) -> Animator:
    if name not in _CACHE:
        _CACHE[name] = Animator(load(name))
    return _CACHE[name]


@pytest.fixture(scope="module", params=["ict", "song"])
def anim(request) -> Animator:
    return animator(request.param)


def values(**faps: float) -> np.ndarray:
    """FAP values from f3=..., f19=... keywords."""
    return fap_values({int(k[1:]): v for k, v in faps.items()})


def skin(anim: Animator, pose) -> np.ndarray:
    return np.concatenate([pose.parts[n] for n in anim.rig.parts])


def test_turn_share_affine_and_axis_angle_agree_with_rotation():
    rng = np.random.default_rng(1)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    p, pivot, shift = rng.normal(size=(5, 3)), rng.normal(size=3), rng.normal(size=3)
    share = np.linspace(-1.0, 1.0, 5)
    out = p.copy()
    turn_share(out, np.arange(5), share, pivot, axis, 0.7, shift)
    for i, w in enumerate(share):
        np.testing.assert_allclose(out[i], rotation(axis, w * 0.7) @ (p[i] - pivot) + pivot + w * shift, atol=1e-12)
    out = p.copy()
    affine(out, rotation(axis, 0.7), shift)
    np.testing.assert_allclose(out, p @ rotation(axis, 0.7).T + shift, atol=1e-12)
    angle, got = axis_angle(rotation(axis, 0.7))
    assert angle == pytest.approx(0.7) and np.allclose(got, axis)


def test_opening_angle_drops_the_chin_exactly():
    hinge = JawHinge(np.array([0.0, 1.0, 2.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, -7.5, 10.0]))
    for drop in (0.0, 0.3, 1.5, 3.0):
        theta = hinge.opening_angle(drop)
        assert theta >= 0.0
        chin = rotation(hinge.axis, theta) @ (hinge.chin - hinge.pivot) + hinge.pivot
        assert chin[1] - hinge.chin[1] == pytest.approx(-drop, abs=1e-12)


def test_open_jaw_moves_the_chin_along_minus_y_by_value_times_mns(anim):
    for value in (150.0, 600.0, 1200.0):
        d = anim.pose(values(f3=value)).feature_point("2.1") - anim.face.feature_point("2.1")
        assert d[1] == pytest.approx(-value * anim.face.fapu.MNS, rel=1e-9)
        assert abs(d[0]) < 1e-12


def test_the_mandible_is_rigid_under_open_jaw(anim):
    """Bone side: lower teeth and gum and the tongue keep their distances. (The skin on the jaw
    is not bone: its points the jaw carries get the chin's drop plus their own FAPs, exact.py.)"""
    pose = anim.pose(values(f3=900))
    parts = anim.face.parts_with_role("lower_teeth") + anim.face.parts_with_role("tongue")
    a = np.concatenate([p.vertices for p in parts])
    b = np.concatenate([pose.parts[p.name] for p in parts])
    pick = np.random.default_rng(0).choice(len(a), size=min(400, len(a)), replace=False)
    da = np.linalg.norm(a[pick, None] - a[None, pick], axis=2)
    db = np.linalg.norm(b[pick, None] - b[None, pick], axis=2)
    np.testing.assert_allclose(db, da, atol=1e-9)
    # and it did move: the chin by 900 MNS
    assert np.abs(b - a).max() > 800 * anim.face.fapu.MNS
    # The skin that rides fully turns with it but for what the lip and chin points' own axes
    # take back: within a fifth of the drop of the rigid turn.
    full = np.flatnonzero(anim.jaw_share == 1.0)
    assert len(full) > 50
    r, t = anim.jaw_transform(values(f3=900))
    rigid = anim.rig.rest[full] @ r.T + t
    off = np.linalg.norm(skin(anim, pose)[full] - rigid, axis=1)
    assert np.median(off) < 0.2 * 900 * anim.face.fapu.MNS


def test_upper_lip_moves_under_5_percent_of_the_lower_lip_under_open_jaw(anim):
    motion = np.linalg.norm(skin(anim, anim.pose(values(f3=900))) - anim.rig.rest, axis=1)
    upper, lower = anim.rig.regions["upper_lip"], anim.rig.regions["lower_lip"]
    assert motion[upper].mean() < 0.05 * motion[lower].mean()
    assert motion[upper].max() < 0.05 * np.median(motion[lower])


def test_the_skin_over_the_jaw_fades_into_cheeks_and_neck(anim):
    share = anim.jaw_share
    assert share.min() >= 0.0 and share.max() <= 1.0
    partial = (share > 0.05) & (share < 0.95)
    assert partial.sum() > 100  # a fade, not a cut
    # The skull, the eyes' lids and the neck's base do not follow the jaw.
    for r in ("l_upper_eyelid", "r_lower_eyelid", "upper_lip"):
        assert share[anim.rig.regions[r]].max() == 0.0, r
    base = anim.rig.rest[:, 1] < anim.rig.rest[:, 1].min() + 0.05 * np.ptp(anim.rig.rest[:, 1])
    assert share[base].max() == 0.0


def test_lips_stop_where_they_meet(anim):
    pose = anim.pose(values(f4=400, f5=400))  # both inner midpoints driven into each other
    assert pose.feature_point("2.2")[1] >= pose.feature_point("2.3")[1] - 1e-9
    pose = anim.pose(values(f4=400))  # the upper lip alone stops at the lower one
    np.testing.assert_allclose(pose.feature_point("2.2")[1], anim.face.feature_point("2.3")[1], atol=1e-9)
    np.testing.assert_allclose(pose.feature_point("2.3"), anim.face.feature_point("2.3"), atol=1e-9)


def _margins(anim: Animator, side: str) -> tuple[np.ndarray, np.ndarray]:
    return anim.rig.margins[f"{side}_upper_eyelid"], anim.rig.margins[f"{side}_lower_eyelid"]


def _lid_gap(anim: Animator, pose, side: str) -> np.ndarray:
    """Upper margin's height over the lower margin at its x, along the inner 80 % of the eye."""
    up, lo = _margins(anim, side)
    s = skin(anim, pose)
    order = np.argsort(s[lo, 0])
    x = s[up, 0]
    lo_x = s[lo[order], 0]
    inside = (x > lo_x.min() + 0.1 * np.ptp(lo_x)) & (x < lo_x.max() - 0.1 * np.ptp(lo_x))
    return s[up[inside], 1] - np.interp(x[inside], lo_x, s[lo[order], 1])


def test_a_closing_lid_meets_the_opposite_lid_without_crossing(anim):
    if not anim.rig.margins:
        pytest.skip("no lid margins on this face")
    neutral = _lid_gap(anim, anim.pose(np.zeros(68)), "l")
    gap = _lid_gap(anim, anim.pose(values(f19=1024)), "l")
    iris = 1024 * anim.face.fapu.IRISD
    assert np.median(neutral) > 0.3 * iris
    assert np.abs(gap).max() < 0.1 * iris  # met along the margin
    for v in (values(f19=1500), values(f19=900, f21=600), values(f19=2000, f21=2000)):
        assert _lid_gap(anim, anim.pose(v), "l").min() > -0.1 * iris  # never through
        assert anim.pose(v).feature_point("3.1")[1] >= anim.pose(v).feature_point("3.3")[1] - 1e-9


@pytest.mark.parametrize("faps", [dict(f19=1024, f20=1024), dict(f19=-400, f21=-300), dict(f23=25000, f25=-15000),
                                  dict(f19=1024, f21=1024, f24=-20000)])
def test_no_lid_vertex_enters_the_eyeball(anim, faps):
    pose = anim.pose(values(**faps))
    s = skin(anim, pose)
    for side, (centre, radius) in anim.eyes.items():
        lids = np.unique(np.concatenate([anim.rig.regions.get(f"{side}_{w}_eyelid", np.zeros(0, int))
                                         for w in ("upper", "lower")]))
        front = lids[anim.rig.rest[lids, 2] > centre[2]]
        rest = np.linalg.norm(anim.rig.rest[front] - centre, axis=1)
        now = np.linalg.norm(s[front] - centre, axis=1)
        assert np.all(now >= np.minimum(rest, radius) * (1 - 1e-9)), (side, faps)


def test_lids_slide_round_the_eyeball():
    anim = animator("ict")
    centre, radius = anim.eyes["l"]
    up, _ = _margins(anim, "l")
    pose = anim.pose(values(f19=800))
    s = skin(anim, pose)
    rest = anim.rig.rest
    rho0 = np.hypot(*(rest[up] - centre)[:, 1:].T)
    rho = np.hypot(*(s[up] - centre)[:, 1:].T)
    near = rho0 < 1.2 * radius
    assert near.sum() > 5
    np.testing.assert_allclose(rho[near], rho0[near], rtol=0.02)


def test_lashes_follow_the_lids():
    anim = animator("ict")
    pose = anim.pose(values(f19=1024))
    lash = anim.face.parts["l_lashes"]
    upper = lash.vertices[:, 1] > anim.face.feature_point("3.1")[1]  # the upper lid's lashes
    drop = lash.vertices[upper, 1] - pose.parts["l_lashes"][upper, 1]
    assert np.median(drop) > 0.5 * 1024 * anim.face.fapu.IRISD


def test_lashes_tip_with_their_lid_round_the_eyeball():
    from fapplayer.animate.kernels import ride_lid

    anim = animator("ict")
    lash = anim.face.parts["l_lashes"].vertices
    upper = lash[:, 1] > anim.face.feature_point("3.1")[1]
    # Each lash vertex grows from the nearest lid margin vertex, on the left eyeball.
    from scipy.spatial import cKDTree

    margins = np.unique(np.concatenate(list(anim.rig.margins.values())))
    anchor = margins[cKDTree(anim.rig.rest[margins]).query(lash)[1]]
    anchor_rest, offset, centre = anim.rig.rest[anchor], lash - anim.rig.rest[anchor], anim.eyes["l"][0]
    # An unmoved lid vertex leaves its lashes where they are (a neutral pose is bit-exact apart).
    out = np.empty_like(lash)
    ride_lid(anim.rig.rest.copy(), anchor, anchor_rest, offset, lash, centre, out)
    np.testing.assert_array_equal(out, lash)
    pose = anim.pose(values(f19=1024))
    now, skin_now = pose.parts["l_lashes"], skin(anim, pose)
    # Each lash vertex keeps its distance from the lid vertex it grows from...
    tip = np.linalg.norm(offset, axis=1) > 0.5 * np.linalg.norm(offset, axis=1).max()
    np.testing.assert_allclose(np.linalg.norm(now - skin_now[anchor], axis=1), np.linalg.norm(offset, axis=1), rtol=1e-9)
    # ...and the offset turns about the eyeball's horizontal axis by the angle its lid vertex went
    # round it: a closing upper lid tips its lashes' ends down and back, not only down.
    def angle(points):
        rel = points - centre
        return np.arctan2(rel[:, 1], rel[:, 2])
    lid_turn = angle(skin_now[anchor]) - angle(anchor_rest)
    offset_now = now - skin_now[anchor]
    lash_turn = np.arctan2(offset_now[:, 1], offset_now[:, 2]) - np.arctan2(offset[:, 1], offset[:, 2])
    sel = upper & tip
    assert np.median(-lid_turn[sel]) > 0.3  # the lid closed by a good angle (radians, downwards)
    np.testing.assert_allclose(lash_turn[sel], lid_turn[sel], atol=1e-9)
    translated = lash + skin_now[anchor] - anchor_rest  # where plain translation would put them
    assert np.median(now[sel, 2] - translated[sel, 2]) < -0.05 * np.linalg.norm(offset[sel], axis=1).mean()


def test_brows_move_the_skin_above_them_less_and_less_up_to_the_hairline(anim):
    fp = anim.face.positions()
    pose = anim.pose(values(f31=300, f32=300, f33=300, f34=300, f35=300, f36=300))
    step = 300 * anim.face.fapu.ENS
    motion = np.linalg.norm(skin(anim, pose) - anim.rig.rest, axis=1)
    top = max(fp[p][1] for p in ("4.1", "4.2", "4.3", "4.4", "4.5", "4.6"))
    hair = fp["11.1"][1] if "11.1" in fp else anim.rig.rest[:, 1].max()
    y = anim.rig.rest[:, 1]
    assert motion[y >= hair].max() < 1e-9 * step + 1e-12  # the scalp stays
    upper = (y > top + 0.5 * (hair - top)) & (y < hair)
    assert motion[upper].max() < 0.6 * step  # the upper forehead follows less than half way
    just_above = (anim.rig.rest[:, 1] > top) & (anim.rig.rest[:, 1] < top + 0.1 * (hair - top))
    assert motion[just_above].max() > 0.3 * step


def test_ict_skull_vertices_stay_unless_a_fap_moves_them():
    anim = animator("ict")
    skull = np.concatenate([anim.rig.slices[n].start + anim.face.parts[n].regions["skull"]
                            for n in anim.rig.parts if "skull" in anim.face.parts[n].regions])
    factor = anim.rig.skull_factor
    held = skull[factor[skull] == 0.0]
    assert len(held) > 0.8 * len(skull)
    for v in (values(f31=400, f33=400, f35=400), values(f61=300, f63=300), values(f39=300, f41=300)):
        motion = np.linalg.norm(skin(anim, anim.pose(v)) - anim.rig.rest, axis=1)
        assert motion[held].max() == 0.0


def test_the_neck_base_stays_when_the_head_turns(anim):
    rest = anim.rig.rest
    base = rest[:, 1] < rest[:, 1].min() + 0.02 * np.ptp(rest[:, 1])
    for v in (values(f49=30000), values(f48=15000, f50=-10000)):
        s = skin(anim, anim.pose(v))
        assert np.abs(s[base] - rest[base]).max() < 1e-9
    # It twists: a neck vertex half way up keeps its distance from the turning axis.
    s = skin(anim, anim.pose(values(f49=30000)))
    mid = (anim.neck_share > 0.3) & (anim.neck_share < 0.7)
    assert mid.sum() > 10
    d0 = np.hypot(rest[mid, 0] - anim.pivot[0], rest[mid, 2] - anim.pivot[2])
    d1 = np.hypot(s[mid, 0] - anim.pivot[0], s[mid, 2] - anim.pivot[2])
    np.testing.assert_allclose(d1, d0, rtol=1e-9)
    np.testing.assert_allclose(s[mid, 1], rest[mid, 1], atol=1e-9)


def test_other_parts_turn_rigidly_with_the_head():
    anim = animator("song")
    others = [p for p in anim.face.parts.values() if p.role in ("other", "upper_teeth", "left_eye")]
    assert others
    r = rotation([0.0, 1.0, 0.0], 0.3)
    pose = anim.pose(values(f49=30000))
    for p in others:
        np.testing.assert_allclose(pose.parts[p.name], (p.vertices - anim.pivot) @ r.T + anim.pivot, atol=1e-9)


def test_mirror_faps_mirror_with_the_anatomy_on_the_symmetric_head():
    from fapplayer.heads.symmetric.head import mirror_vertex_index

    anim = animator("symmetric")
    assert anim.hinge is not None
    pose = anim.pose(values(f3=700, f14=100))
    for name, out in pose.parts.items():
        other, index = mirror_vertex_index(name)
        np.testing.assert_allclose(out, pose.parts[other][index] * np.array([-1.0, 1.0, 1.0]), atol=1e-9,
                                   err_msg=name)


def test_a_face_without_a_hinge_falls_back_to_a_translating_jaw_with_one_warning():
    face = load("symmetric")
    for p in ("10.1", "10.2", "10.7", "10.8", "10.9", "10.10", "2.13", "2.14"):
        face.feature_points.pop(p, None)
    anim = Animator(face)
    assert anim.hinge is None
    assert sum("hinge" in w for w in anim.warnings) == 1
    pose = anim.pose(values(f3=500))
    drop = 500 * face.fapu.MNS
    np.testing.assert_allclose(pose.feature_point("2.1") - face.feature_point("2.1"), [0.0, -drop, 0.0], atol=1e-9)
    for part in face.parts_with_role("lower_teeth"):
        np.testing.assert_allclose(pose.parts[part.name] - part.vertices,
                                   np.broadcast_to([0.0, -drop, 0.0], part.vertices.shape), atol=1e-9)


def test_inner_brows_drawn_together_never_meet_and_fold_the_skin_between(anim):
    from fapplayer.animate.brows import BROW_MIN_GAP

    fp = anim.face.positions()
    gap0 = fp["4.1"][0] - fp["4.2"][0]
    for squeeze in (100.0, 400.0, 2000.0):
        pose = anim.pose(values(f37=squeeze, f38=squeeze, f31=-150, f32=-150))
        gap = pose.feature_point("4.1")[0] - pose.feature_point("4.2")[0]
        assert BROW_MIN_GAP * gap0 - 1e-9 <= gap < gap0, squeeze
    # Two furrows between them: skin there goes back into the face.
    s = skin(anim, anim.pose(values(f37=400.0, f38=400.0)))
    between = anim.brows.furrow_idx
    assert len(between) > 5
    assert (s[between, 2] - anim.rig.rest[between, 2]).min() < -0.05 * gap0


def test_the_upper_lid_moves_as_a_sheet_and_folds_under_its_crease():
    # The ICT head carries its crease points (3.13, 3.14): its lid's skin half way up moves with
    # the margin, the crease itself stays (what the sculpted eyeLookDown and eyeWide do).
    from fapplayer.animate.controls import LID_FOLD, MARGIN_MARK

    anim = animator("ict")
    rig, face = anim.rig, anim.face
    lid, crease = face.feature_point("3.1"), face.feature_point("3.13")
    folds = [c for c in rig.control_ids if c.startswith("3.1" + MARGIN_MARK)
             and rig.rest[rig.control_vertex[c]][1] > lid[1] + 0.3 * LID_FOLD * (crease[1] - lid[1])]
    assert folds  # a row above the margin
    pose = anim.pose(values(f19=300.0))
    step = 300.0 * face.fapu.IRISD
    above = min(folds, key=lambda c: abs(rig.rest[rig.control_vertex[c]][0] - lid[0]))
    i = rig.control_vertex[above]
    moved = skin(anim, pose)[i] - rig.rest[i]
    assert moved[1] < -0.8 * step  # down with the lid
    assert abs(pose.feature_point("3.13")[1] - crease[1]) < 0.3 * step


def _mid_margin_control(rig, lid: str = "3.1") -> tuple[float, int]:
    """(closing gain, control) of one of a left lid's margin controls part way to the corner."""
    from fapplayer.animate.controls import control_root, is_derived

    j = next(j for j, c in enumerate(rig.control_ids)
             if is_derived(c) and control_root(c) == lid and 0.3 < rig.gains[c] < 0.7)
    return rig.gains[rig.control_ids[j]], int(rig.control_of[j])


def test_a_lid_margin_closes_by_its_local_opening_and_opens_more_evenly():
    # Closing, each margin control meets the other lid (gain: its local opening); opening, the
    # tarsal plate lifts as one (gain ** LID_OPENING, what the sculpted eyeWide does).
    from fapplayer.animate.controls import opening_gain

    anim = animator("ict")
    step = 300.0 * anim.face.fapu.IRISD
    gain, c = _mid_margin_control(anim.rig)
    assert opening_gain(gain) > gain + 0.1
    closing = anim.motion.displacements(values(f19=300.0))[c]
    opening = anim.motion.displacements(values(f19=-300.0))[c]
    assert closing[1] == pytest.approx(-gain * step, rel=1e-6)
    assert opening[1] == pytest.approx(opening_gain(gain) * step, rel=1e-6)


def test_an_upper_lid_going_down_with_the_gaze_moves_as_evenly_as_it_opens():
    # Both lids down (the lower one opening): the shared part is the gaze's, the margin moves
    # with its opening gain; a blink (the lower lid rising) closes by the local opening still.
    from fapplayer.animate.controls import opening_gain

    anim = animator("ict")
    step = 200.0 * anim.face.fapu.IRISD
    gain, c = _mid_margin_control(anim.rig)
    dq = anim.motion.displacements(values(f19=200.0, f21=-200.0)).copy()
    anim.lids.follow_gaze(values(f19=200.0, f21=-200.0), dq)
    assert dq[c, 1] == pytest.approx(-opening_gain(gain) * step, rel=1e-6)
    dq = anim.motion.displacements(values(f19=200.0, f21=200.0)).copy()
    anim.lids.follow_gaze(values(f19=200.0, f21=200.0), dq)
    assert dq[c, 1] == pytest.approx(-gain * step, rel=1e-6)
    # The lower lid rising with an opening upper one (the gaze goes up) likewise.
    gain, c = _mid_margin_control(anim.rig, "3.3")
    dq = anim.motion.displacements(values(f21=200.0, f19=-200.0)).copy()
    anim.lids.follow_gaze(values(f21=200.0, f19=-200.0), dq)
    assert dq[c, 1] == pytest.approx(opening_gain(gain) * step, rel=1e-6)
