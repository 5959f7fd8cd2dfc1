"""The mouth's lining on a coarse cavity (the Song head's 71-vertex throat): its rim beside a lip
corner moves with the outer skin there when the corner goes out (joy: following the corner, the
rim came out through the cheek at three-quarter view) and with the corner when it goes in (/u/:
left behind, it came through the cheek as a red triangle)."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_path

from fapplayer.animate import Animator
from fapplayer.animate.controls import control_root
from fapplayer.face.io import load_face
from fapplayer.heads import default_face

JOY = {"expression_select1": 1}


@pytest.fixture(scope="module")
def song():
    return Animator(load_face(shared_path("faces", "song", "song.WRL"), shared_path("faces", "song", "song.fdp")))


def _moved(animator: Animator, highlevel: dict[str, int]) -> np.ndarray:
    """The deformed vertices' displacement (rig order) for a FAP 1/FAP 2 frame, before the head turns."""
    pose = animator.pose(np.zeros(68), highlevel)
    rig = animator.rig
    return np.concatenate([pose.parts[p] for p in rig.parts]) - rig.rest


def test_only_a_rim_beside_its_corner_follows_the_skin(song):
    assert set(song.rig.rim_anchors) == {"2.4~3155", "2.5~3138"}
    # The built-in head's lining lies behind its lip points: it follows them as a body.
    assert Animator(default_face()).rig.rim_anchors == {}


def _control(rig, cid: str) -> int:
    return int(rig.control_of[rig.control_ids.index(cid)])


@pytest.mark.parametrize("corner", ["2.4", "2.5"])
def test_rim_goes_out_with_the_skin_and_in_with_the_corner(song, corner):
    rig = song.rig
    cid = next(c for c in rig.rim_anchors if c.startswith(corner + "~"))
    rim, skin = _control(rig, cid), rig.rim_anchors[cid]
    out = np.sign(rig.controls[_control(rig, corner)][0] - rig.controls[_control(rig, "2.1")][0])
    for step, lateral in (((out, 1.0, -1.0), "out"), ((-out, 0.0, 1.0), "in")):
        dq = np.zeros((len(rig.controls), 3))
        dq[[_control(rig, c) for c in rig.control_ids if control_root(c) == corner]] = step
        song.lips.follow_skin(dq)
        at_skin = rig.deformer.deform(dq)[skin] - rig.rest[skin]
        assert 0 < abs(at_skin[0]) < 1  # the skin there goes part of the corner's way
        # Out, the rim goes no further than the skin at its place; in, as far as the corner.
        assert dq[rim, 0] == pytest.approx(at_skin[0] if lateral == "out" else step[0], abs=1e-12)
        assert dq[rim, 1] == pytest.approx(at_skin[1], abs=1e-12)
        assert dq[rim, 2] == pytest.approx(min(step[2], at_skin[2]), abs=1e-12)


@pytest.mark.parametrize("corner", ["2.4", "2.5"])
def test_rim_stays_short_of_the_corner_in_joy(song, corner):
    rig = song.rig
    cid = next(c for c in rig.rim_anchors if c.startswith(corner + "~"))
    rim, point = rig.control_vertex[cid], rig.control_vertex[corner]
    out = np.sign(rig.rest[point, 0] - rig.rest[rig.control_vertex["2.1"], 0])
    joy = _moved(song, JOY)
    assert out * joy[point, 0] > 1.0  # the corner goes out in joy (Song's units: MW0 25)...
    assert out * joy[rim, 0] < 0.9 * out * joy[point, 0]  # ...the rim beside it less far
