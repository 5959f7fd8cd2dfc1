"""The standard's axes, exact (issue 24): a sent FAP defines its point's displacement along its own
axis, alone or combined; the jaw glides so that 2.1 lands where 3, 14 and 15 put it; what the jaw
carries gets the chin's motion plus its own FAPs; anatomy decides only the rest."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import fap_values, named_animator

from fapplayer.animate import Animator
from fapplayer.animate.exact import sent_faps
from fapplayer.animate.openaxes import load_constants
from fapplayer.mpeg4 import FAPS
from fapplayer.stream import FapStream

values = fap_values


@pytest.fixture(scope="module", params=["ict", "song"])
def anim(request) -> Animator:
    return named_animator(request.param)


def moved(anim: Animator, pose, fid: str) -> np.ndarray:
    return pose.feature_point(fid) - anim.face.feature_point(fid)


def test_without_a_mask_the_faps_that_are_not_0_are_sent():
    v = values(f3=10, f14=-5)
    assert np.flatnonzero(sent_faps(v)).tolist() == [2, 13]
    mask = np.zeros(68, bool)
    mask[13] = True
    assert np.flatnonzero(sent_faps(v, mask)).tolist() == [13]


def test_a_sent_thrust_puts_the_chin_exactly_where_3_and_14_say(anim):
    mns = anim.face.fapu.MNS
    for drop, thrust in ((1000.0, -500.0), (1362.0, -1404.0), (400.0, 300.0)):
        d = moved(anim, anim.pose(values(f3=drop, f14=thrust)), "2.1")
        np.testing.assert_allclose(d, [0.0, -drop * mns, thrust * mns], atol=1e-9)
    # thrust sent at 0: the chin goes straight down; not sent: it swings back about the hinge.
    sent = np.zeros(68, bool)
    sent[[2, 13]] = True
    d = moved(anim, anim.pose(values(f3=1000.0), sent=sent), "2.1")
    np.testing.assert_allclose(d, [0.0, -1000.0 * mns, 0.0], atol=1e-9)
    d = moved(anim, anim.pose(values(f3=1000.0)), "2.1")
    assert d[1] == pytest.approx(-1000.0 * mns, rel=1e-9) and d[2] < -0.3 * 1000.0 * mns


def test_what_the_jaw_carries_gets_the_chins_drop_plus_its_own_faps_not_the_levers(anim):
    mns = anim.face.fapu.MNS
    follow = load_constants()["chin_follow"]
    for v in (values(f3=800.0), values(f3=800.0, f5=-150.0, f52=60.0), values(f3=1200.0, f14=-600.0, f5=-300.0),
              values(f3=800.0, f18=40.0, f52=-100.0)):
        pose = anim.pose(v)
        chin = moved(anim, pose, "2.1")
        for fid, own in (("2.3", 5), ("8.2", 52), ("2.8", 10), ("8.7", 57), ("2.10", 18)):
            if fid not in anim.face.feature_points:
                continue
            d = moved(anim, pose, fid)
            # Its own FAP when sent; else anatomy's share on top of the chin's (the chin's boss
            # follows the outer lower lip), never the jaw's lever.
            extra = v[own - 1] if v[own - 1] or fid != "2.10" else follow * v[52 - 1]
            assert d[1] == pytest.approx(chin[1] + extra * mns, abs=1e-9), (fid, v[[2, 13, own - 1]])


def test_a_sent_corner_keeps_its_place_on_its_axes_when_the_jaw_opens(anim):
    sent = np.zeros(68, bool)
    sent[[2, 5, 11]] = True  # open_jaw, stretch_l_cornerlip, raise_l_cornerlip
    for x, y in ((0.0, 0.0), (80.0, -120.0)):
        pose = anim.pose(values(f3=1000.0, f6=x, f12=y), sent=sent)
        d = moved(anim, pose, "2.4")
        unit = anim.face.fapu
        assert d[0] == pytest.approx(x * unit.MW, abs=1e-9) and d[1] == pytest.approx(y * unit.MNS, abs=1e-9)


def test_open_jaw_below_0_raises_the_chin_and_leaves_the_teeth_shut(anim):
    pose = anim.pose(values(f3=-300.0))
    np.testing.assert_allclose(moved(anim, pose, "2.1"), [0.0, 300.0 * anim.face.fapu.MNS, 0.0], atol=1e-9)
    for part in anim.face.parts_with_role("lower_teeth"):
        np.testing.assert_array_equal(pose.parts[part.name], part.vertices)


def test_a_stream_sends_a_fap_from_its_first_frame_on(anim):
    frames = np.zeros((4, 68))
    mask = np.zeros((4, 68), bool)
    frames[:, 2], mask[0, 2] = 900.0, True  # open_jaw from frame 0
    frames[2:, 13], mask[2, 13] = -200.0, True  # thrust_jaw from frame 2, then held
    stream = FapStream.from_values(frames, mask=mask, fps=10.0)
    mns = anim.face.fapu.MNS
    chin = [moved(anim, pose, "2.1") for pose in anim.frames(stream)]
    assert chin[0][2] < -0.3 * 900.0 * mns and chin[1][2] == pytest.approx(chin[0][2], abs=1e-12)
    for d in chin[2:]:
        np.testing.assert_allclose(d, [0.0, -900.0 * mns, -200.0 * mns], atol=1e-9)


def test_lips_meet_and_never_cross(anim):
    rng = np.random.default_rng(24)
    lip_faps = [4, 5, 8, 9, 10, 11, 51, 52, 55, 56, 57, 58, 16, 17, 3, 14, 12, 13, 59, 60]
    pairs = [(a, b) for a, b in (("2.2", "2.3"), ("2.7", "2.9"), ("2.6", "2.8")) if a in anim.face.feature_points]
    for _ in range(60):
        v = np.zeros(68)
        pick = rng.choice(lip_faps, size=rng.integers(1, 8), replace=False)
        for k in pick:
            bidirectional = FAPS[k - 1].bidirectional
            v[k - 1] = rng.uniform(-500.0 if bidirectional else 0.0, 700.0)
        pose = anim.pose(v)
        for up, lo in pairs:
            assert pose.feature_point(up)[1] >= pose.feature_point(lo)[1] - 1e-9, (up, lo, pick)
