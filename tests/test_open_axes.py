"""Anatomy for the axes FAPs leave open (openaxes.py): the directions anatomy gives, on real heads;
the package data it reads says where its shares come from."""
from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
from conftest import named_face

from fapplayer.animate import Animator
from fapplayer.animate.openaxes import load_constants

_CACHE: dict[str, Animator] = {}


@pytest.fixture(scope="module", params=["ict", "song"])
def anim(request) -> Animator:
    if request.param not in _CACHE:
        _CACHE[request.param] = Animator(named_face(request.param))
    return _CACHE[request.param]


def values(**faps: float) -> np.ndarray:
    v = np.zeros(68)
    for k, value in faps.items():
        v[int(k[1:]) - 1] = value
    return v


def moved(anim: Animator, v: np.ndarray, fid: str, sent=None) -> np.ndarray:
    return anim.pose(v, sent=sent).feature_point(fid) - anim.face.feature_point(fid)


def test_a_corner_slides_round_the_teeth(anim):
    out = moved(anim, values(f6=200.0), "2.4")  # stretched out: back
    back = moved(anim, values(f6=-200.0), "2.4")  # drawn in (o, u): forward
    step = 200.0 * anim.face.fapu.MW
    assert out[2] < -0.2 * step and back[2] > 0.2 * step
    # The lips between follow their corner (a band), the midline points stay on the midline.
    side = moved(anim, values(f6=200.0, f53=200.0), "2.6")
    assert 0.1 * step < side[0] < step
    assert abs(moved(anim, values(f6=200.0, f7=200.0), "2.2")[0]) < 1e-9


def test_the_mouth_shifts_as_a_whole_only_when_both_corners_do(anim):
    mw = anim.face.fapu.MW
    shift = moved(anim, values(f6=150.0, f7=-150.0, f53=150.0, f54=-150.0), "2.2")  # both to the face's left
    assert shift[0] > 0.5 * 150.0 * mw


def test_a_brow_slides_on_the_forehead_spreads_as_it_rises_and_is_drawn_in_as_it_falls(anim):
    ens = anim.face.fapu.ENS
    up = moved(anim, values(f33=300.0), "4.3")
    assert up[1] == pytest.approx(300.0 * ens, rel=1e-9)
    assert up[0] > 0.1 * 300.0 * ens  # out (the face's left)
    if anim.face.name.startswith("ICT"):
        assert up[2] < -0.1 * 300.0 * ens  # back, along ICT's forehead (Song's rises forward there)
    down = moved(anim, values(f33=-300.0), "4.3")
    assert down[0] < -0.5 * 300.0 * ens  # in, towards the midline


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
    if "3.9" not in anim.face.feature_points:
        pytest.skip("no point 3.9")
    rise = moved(anim, values(f21=200.0, f41=200.0), "3.9")
    assert rise[1] > 0.3 * 200.0 * anim.face.fapu.IRISD


def test_the_shares_say_where_they_come_from():
    doc = json.loads(resources.files("fapplayer.animate").joinpath("data", "open_axes.json").read_text())
    assert len(doc["source"]["sha256"]) == 64 and doc["source"]["expressions"] == 36
    constants = load_constants()
    for name, entry in doc["constants"].items():
        assert constants[name] == entry["value"]
        assert entry["fitted"] or entry["why"], name
    assert doc["figures"]["mean_family_held_out"] >= doc["figures"]["mean_fitted"] - 1e-9
