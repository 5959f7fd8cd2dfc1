"""Anatomy for the axes FAPs leave open (openaxes.py): the directions anatomy gives, on real heads;
the package data it reads says where its shares come from."""
from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
from conftest import fap_values, named_animator

from fapplayer.animate import Animator
from fapplayer.animate.openaxes import load_constants

values = fap_values


@pytest.fixture(scope="module", params=["ict", "song"])
def anim(request) -> Animator:
    return named_animator(request.param)


def moved(anim: Animator, v: np.ndarray, fid: str, sent=None) -> np.ndarray:
    return anim.pose(v, sent=sent).feature_point(fid) - anim.face.feature_point(fid)


def test_a_corner_slides_round_the_teeth(anim):
    out = moved(anim, values(f6=200.0), "2.4")  # stretched out: back
    back = moved(anim, values(f6=-200.0), "2.4")  # drawn in (o, u): forward
    step = 200.0 * anim.face.fapu.MW
    assert out[2] < -0.2 * step and back[2] > 0.2 * step
    # Out, it wraps round the dental arch: further back than the skin's slope brings it in.
    assert -out[2] - back[2] > 0.9 * load_constants()["corner_back"] * step > 0.0
    # The lips between follow their corner (a band), the midline points stay on the midline.
    side = moved(anim, values(f6=200.0, f53=200.0), "2.6")
    assert 0.1 * step < side[0] < step
    assert abs(moved(anim, values(f6=200.0, f7=200.0), "2.2")[0]) < 1e-9


def test_a_pushed_lip_goes_forward_as_a_body_and_a_rolled_one_rolls(anim):
    c = load_constants()
    mns = anim.face.fapu.MNS
    step = 300.0 * mns
    for push, mid, outer, side in ((16, "2.3", "8.2", "2.8"), (17, "2.2", "8.1", "2.6")):
        v = values(**{f"f{push}": 300.0})
        assert moved(anim, v, mid)[2] == pytest.approx(step, rel=1e-9)
        assert moved(anim, v, outer)[2] == pytest.approx(c["lip_outer_push"] * step, rel=0.05)
        assert moved(anim, v, side)[2] > 0.5 * step  # the whole lip, not its middle alone
        assert moved(anim, v, "2.4")[2] > 0.1 * step  # the corners come along (o, u, a pucker)
        drawn = values(**{f"f{push}": -300.0})
        assert moved(anim, drawn, outer)[2] == pytest.approx(-c["lip_outer"] * step, rel=0.05)
    # Both pushed: the lips protrude as a whole, neither side point beyond twice the middle.
    both = values(f16=300.0, f17=300.0)
    for p in ("2.6", "2.8", "8.5", "8.7"):
        assert 0.5 * step < moved(anim, both, p)[2] < 1.5 * step, p


def test_the_cheek_beside_the_mouth_goes_with_its_corner_and_a_puff_bulges_along_the_skin(anim):
    c = load_constants()
    mns, mw, es = anim.face.fapu.MNS, anim.face.fapu.MW, anim.face.fapu.ES
    up = moved(anim, values(f59=300.0), "5.1")  # the outer corner raised (a smile)
    assert up[1] == pytest.approx(c["cheek_corner"] * 300.0 * mns, rel=0.05)
    out = moved(anim, values(f53=200.0), "5.1")  # stretched out: carried out and back round the face
    assert out[0] == pytest.approx(c["cheek_side"] * 200.0 * mw, rel=0.05) and out[2] < 0
    for k, cheek, sign in ((39, "5.1", 1.0), (40, "5.2", -1.0)):
        puff = moved(anim, values(**{f"f{k}": 200.0}), cheek)
        assert sign * puff[0] == pytest.approx(200.0 * es, rel=1e-9)  # its own axis, exactly
        assert puff[2] > 0.3 * 200.0 * es  # and forward: a cheek puffs out along its normal
        # A cheek the corner carries out is not puffed: no bulge beyond the corner's slide.
        carried = values(**{f"f{k}": 200.0 * c["cheek_side"] * mw / es, f"f{k + 14}": 200.0})
        assert moved(anim, carried, cheek)[2] < 0


def test_a_puffed_cheek_inflates_as_a_dome_that_leaves_the_lips_and_nose(anim):
    es, mw = anim.face.fapu.ES, anim.face.fapu.MW
    rest = anim.rig.rest
    pose = anim.pose(values(f39=150.0))
    skin = np.concatenate([pose.parts[n] for n in anim.rig.parts]) - rest
    point = moved(anim, values(f39=150.0), "5.1")
    assert point[0] == pytest.approx(150.0 * es, rel=1e-9)  # still exact on its axis
    centre = anim.face.feature_point("5.1")
    out = skin @ np.array([1.0, 0.0, 0.0])
    ring = (np.linalg.norm(rest - centre, axis=1) > 0.2 * mw * 1024) & (np.linalg.norm(rest - centre, axis=1) < 0.35 * mw * 1024)
    ring &= (rest[:, 2] > centre[2] - 0.5 * mw * 1024) & (rest[:, 0] > centre[0])  # on the cheek, out from it
    assert np.median(out[ring]) > 0.6 * point[0]  # the cheek around it goes out too, not a lump
    lips = np.concatenate([anim.rig.regions[r] for r in ("upper_lip", "lower_lip") if r in anim.rig.regions])
    assert np.abs(skin[lips]).max() < 0.35 * np.linalg.norm(point)
    assert np.linalg.norm(moved(anim, values(f39=150.0), "9.1")) < 1e-9  # the nose's wing stays
    # The other side and the still face are untouched.
    assert np.abs(moved(anim, values(f39=150.0), "5.2")).max() < 1e-9


def test_the_mouth_shifts_as_a_whole_only_when_both_corners_do(anim):
    mw = anim.face.fapu.MW
    shift = moved(anim, values(f6=150.0, f7=-150.0, f53=150.0, f54=-150.0), "2.2")  # both to the face's left
    assert shift[0] > 0.5 * 150.0 * mw
    # The lips' side points go with it as a body, not only their band's share of their corner.
    for q in ("2.6", "2.7", "8.5", "8.6", "2.8", "2.9"):
        if q in anim.face.feature_points:
            assert moved(anim, values(f6=150.0, f7=-150.0, f53=150.0, f54=-150.0), q)[0] > 0.7 * shift[0], q
    # The nose's base over the lip goes part of the way; stretched both ways, it stays.
    share = load_constants()["nose_shift"]
    for nose in ("9.15", "9.5", "9.4"):
        if nose in anim.face.feature_points:
            base = moved(anim, values(f6=150.0, f7=-150.0, f53=150.0, f54=-150.0), nose)
            assert base[0] > 0.8 * share * shift[0] > 0.0, nose
            assert abs(moved(anim, values(f6=150.0, f7=150.0, f53=150.0, f54=150.0), nose)[0]) < 0.1 * base[0], nose


def test_a_brow_slides_on_the_forehead_spreads_as_it_rises_and_is_drawn_in_as_it_falls(anim):
    ens = anim.face.fapu.ENS
    up = moved(anim, values(f33=300.0), "4.3")
    assert up[1] == pytest.approx(300.0 * ens, rel=1e-9)
    assert up[0] > 0.1 * 300.0 * ens  # out (the face's left)
    if anim.face.name.startswith("ICT"):
        assert up[2] < -0.1 * 300.0 * ens  # back, along ICT's forehead (Song's rises forward there)
    # Falling, drawn in by the corrugator: the inner end (4.1) as far as it falls, the middle
    # (4.3) part of that, the outer end (4.5) not at all.
    fall = 300.0 * ens * load_constants()["brow_draw"]
    assert moved(anim, values(f31=-300.0), "4.1")[0] < -0.7 * fall  # (short of it where the brows meet)
    assert -0.8 * fall < moved(anim, values(f33=-300.0), "4.3")[0] < -0.2 * fall
    assert abs(moved(anim, values(f35=-300.0), "4.5")[0]) < 0.1 * fall


def test_the_lids_follow_the_gaze(anim):
    if not anim.rig.margins:
        pytest.skip("no lid margins")
    look_left = moved(anim, values(f23=20000.0), "3.1")  # yaw > 0: the eye turns to the face's left
    assert look_left[0] > 0.0
    down = moved(anim, values(f25=20000.0), "3.1")  # pitch > 0: the gaze goes down
    assert down[1] < 0.0
    # Sent, the lid's own FAP decides its height: 0 is 0 whatever the gaze.
    sent = np.zeros(68, bool)
    sent[[18, 24]] = True
    assert moved(anim, values(f25=20000.0), "3.1", sent=sent)[1] == pytest.approx(0.0, abs=1e-9)


def test_points_no_fap_moves_follow_their_neighbours(anim):
    share = load_constants()["nose_base"]
    mns = anim.face.fapu.MNS
    for nose, lip, k in (("9.15", "8.1", 51), ("9.5", "8.5", 55), ("9.4", "8.6", 56)):
        if nose in anim.face.feature_points:  # an upper lip raised lifts the nose's base with it
            up = moved(anim, values(**{f"f{k}": -200.0}), nose)
            assert up[1] == pytest.approx(share * 200.0 * mns, rel=1e-6), nose
    ens, dorsum = anim.face.fapu.ENS, load_constants()["nose_dorsum"]
    for q in ("9.12", "9.13", "9.14"):
        if q in anim.face.feature_points and "9.3" in anim.face.feature_points:  # the nose's skin with its tip
            assert moved(anim, values(f63=100.0), q)[1] == pytest.approx(dorsum * 100.0 * ens, rel=1e-6), q
            assert abs(moved(anim, values(f64=100.0), q)[0]) < 0.2 * 100.0 * ens, q  # the bone does not bend
    if "3.9" not in anim.face.feature_points:
        pytest.skip("no point 3.9")
    rise = moved(anim, values(f21=200.0, f41=200.0), "3.9")
    assert rise[1] > 0.3 * 200.0 * anim.face.fapu.IRISD
    assert rise[2] > 0.1 * rise[1]  # on the eyeball's front, what rises comes forward


def test_a_squeezed_lower_lid_draws_the_cheek_in_but_one_that_follows_the_gaze_up_does_not(anim):
    fps = anim.face.feature_points
    if "3.9" not in fps and "5.3" not in fps:
        pytest.skip("no point 3.9 nor 5.3")
    for p in ("3.9", "5.3"):
        if p not in fps:
            continue
        squint = moved(anim, values(f21=200.0), p)  # the lower lid closes, the upper one stays
        assert squint[0] < -0.1 * 200.0 * anim.face.fapu.IRISD, p  # in towards the nose (the face's -x)
        look_up = moved(anim, values(f21=200.0, f19=-300.0), p)  # both lids go up with the gaze
        assert abs(look_up[0]) < 0.02 * abs(squint[0]), p


def test_the_ear_moves_as_a_body(anim):
    ens = anim.face.fapu.ENS
    fps = anim.face.feature_points
    others = [q for q in ("10.3", "10.5", "10.7", "10.9") if q in fps]
    if "10.1" not in fps or not others:
        pytest.skip("no ear points")
    for q in others:  # raised at its top, the whole ear rises
        assert moved(anim, values(f65=100.0), q)[1] == pytest.approx(100.0 * ens, rel=1e-6), q


def test_the_shares_say_where_they_come_from():
    doc = json.loads(resources.files("fapplayer.animate").joinpath("data", "open_axes.json").read_text())
    assert len(doc["source"]["sha256"]) == 64 and doc["source"]["expressions"] == 36
    for name, entry in doc["constants"].items():
        # A fitted share is one of the grid the fitter tried; any other says why it is what it is.
        assert (entry["value"] in entry["grid"]) if entry["fitted"] else entry["why"], name
    assert doc["figures"]["mean_family_held_out"] >= doc["figures"]["mean_fitted"] - 1e-9
