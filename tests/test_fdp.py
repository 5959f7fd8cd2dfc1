"""FDP files (Xface XML and the project's JSON) on meshes: points, FAPU, axes, roles, errors."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import Delaunay

from fapplayer.errors import FaceFormatError
from fapplayer.face.io import load_face
from fapplayer.face.io.fdpjson import write_fdp_json

# A small face: the points that measure every FAPU plus a few more (x left, y up, z forward).
POINTS = {
    "3.5": (30, 0, 10), "3.6": (-30, 0, 10), "3.1": (30, 5, 10), "3.3": (30, -5, 10),
    "3.2": (-30, 5, 10), "3.4": (-30, -5, 10), "9.15": (0, -40, 12), "2.2": (0, -60, 12),
    "2.3": (0, -61, 12), "8.3": (25, -60, 11), "8.4": (-25, -60, 11), "2.1": (0, -90, 8),
}
FAPU0 = {"ES0": 60.0, "IRISD0": 10.0, "ENS0": 40.0, "MNS0": 20.0, "MW0": 50.0}
EXTRA = [(60, 40, 0), (-60, 40, 0), (60, -100, 0), (-60, -100, 0), (0, 60, 5)]


def write_obj(path, points, transform=lambda v: v):
    verts = np.array(list(points.values()) + EXTRA, float)
    tri = Delaunay(verts[:, :2]).simplices
    lines = [f"v {x} {y} {z}" for x, y, z in transform(verts)] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in tri]
    path.write_text("o skin\n" + "\n".join(lines) + "\n")
    return path


def write_json(path, doc):
    path.write_text(json.dumps(doc))
    return path


def vertex_points():
    return {k: {"part": "skin", "vertex": i} for i, k in enumerate(POINTS)}


def test_measured_fapu_from_a_full_set(tmp_path):
    face = load_face(write_obj(tmp_path / "f.obj", POINTS), write_json(tmp_path / "f.json", {"feature_points": vertex_points()}))
    assert face.fapu_source == "measured" and not face.warnings
    for unit, dist in FAPU0.items():
        assert face.fapu.unit(unit[:-1]) * 1024 == pytest.approx(dist)


def test_file_fapu_compared_and_warned_beyond_5_percent(tmp_path):
    obj = write_obj(tmp_path / "f.obj", POINTS)
    fapu = dict(FAPU0, MW0=50 * 1.04)  # 4 %: quiet
    face = load_face(obj, write_json(tmp_path / "a.json", {"feature_points": vertex_points(), "fapu": fapu}))
    assert face.fapu_source == "file" and face.fapu.MW * 1024 == pytest.approx(52) and not face.warnings
    fapu = dict(FAPU0, MW0=50 * 1.06, ES0=40)  # 6 % and 50 %: one warning each
    face = load_face(obj, write_json(tmp_path / "b.json", {"feature_points": vertex_points(), "fapu": fapu}))
    assert [w.split("FAPU ")[1][:3] for w in face.warnings] == ["ES ", "MW "]


def test_partial_points_estimate_the_rest_with_one_warning(tmp_path):
    points = {k: v for k, v in vertex_points().items() if k != "9.15"}
    face = load_face(write_obj(tmp_path / "f.obj", POINTS), write_json(tmp_path / "f.json", {"feature_points": points}))
    assert face.fapu.ES * 1024 == pytest.approx(60) and face.fapu.MW * 1024 == pytest.approx(50)
    assert len(face.warnings) == 1 and "ENS, MNS estimated" in face.warnings[0] and "9.15" in face.warnings[0]
    assert 0 < face.fapu.ENS and 0 < face.fapu.MNS


def test_positions_axes_and_roles(tmp_path):
    # the same face written Z-up looking along -y: model (x, y, z) = face (x, -z, y)
    obj = write_obj(tmp_path / "f.obj", POINTS, lambda v: np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1))
    doc = {"feature_points": dict(vertex_points(), **{"7.1": [0, 20, -50]}), "axes": "x,z,-y", "roles": {"skin": "other"}}
    face = load_face(obj, write_json(tmp_path / "f.json", doc))
    np.testing.assert_allclose(face.feature_point("3.5"), POINTS["3.5"])
    np.testing.assert_allclose(face.feature_point("7.1"), [0, -50, -20])  # positions are model coordinates too
    assert face.fapu.ENS * 1024 == pytest.approx(40)
    assert face.parts["skin"].role == "other"
    assert face.feature_points["7.1"].part is None


def test_json_round_trip_keeps_points_followers_roles_regions(tmp_path):
    obj = write_obj(tmp_path / "f.obj", POINTS)
    pts = vertex_points()
    pts["2.3"]["followers"] = [{"part": "skin", "vertex": 14}]
    face = load_face(obj, write_json(tmp_path / "f.json", {"feature_points": pts, "fapu": FAPU0, "name": "small",
                                                           "regions": {"skin": {"upper_lip": [6, 7]}}}))
    write_fdp_json(face, tmp_path / "again.json", mesh="f.obj")
    again = load_face(obj, tmp_path / "again.json")
    assert again.name == "small" and again.fapu == face.fapu and again.fapu_source == "file"
    assert again.feature_points["2.3"].followers == [("skin", 14)]
    np.testing.assert_array_equal(again.parts["skin"].regions["upper_lip"], [6, 7])
    for k, fp in face.feature_points.items():
        np.testing.assert_array_equal(again.feature_point(k), fp.position)


XFDP = """<?xml version="1.0" ?>
<xfdp><head><fapu ES0="60" IRISD0="10" ENS0="40" MNS0="20" MW0="50" />
<translation x="0" y="0" z="-2500" /><rotation axis_x="0" axis_y="0" axis_z="0" axis_angle="0" /></head>
<fdp name="3.5" index="0" affects="skin-FACES"><indices>0 1 2 </indices><influence weight="0.1" fap="22" type="RaisedCosInfluenceSph" /></fdp>
<fdp name="2.3" index="8" affects="skin"><indices>8</indices></fdp>
<fdp name="2.3" index="2" affects="teeth_lower"><indices>2</indices></fdp>
{extra}</xfdp>
"""


def test_xfdp_skin_entry_wins_others_follow(tmp_path):
    face = load_face(_obj_with_teeth(tmp_path), _xfdp(tmp_path, ""))
    fp = face.feature_points["2.3"]
    assert (fp.part, fp.vertex, fp.followers) == ("skin", 8, [("teeth_lower", 2)])
    assert face.parts["teeth_lower"].role == "lower_teeth"
    assert face.fapu_source == "file" and face.fapu.ES * 1024 == 60


def _obj_with_teeth(tmp_path):
    obj = write_obj(tmp_path / "f.obj", POINTS)  # "skin-FACES" in the FDP finds part "skin"
    obj.write_text(obj.read_text() + "o teeth_lower\nv 0 -62 9\nv 1 -62 9\nv 0 -63 9\nf 18 19 20\n")
    return obj


def _xfdp(tmp_path, extra):
    path = tmp_path / "f.fdp"
    path.write_text(XFDP.replace("{extra}", extra))
    return path


@pytest.mark.parametrize("extra, message, line", [
    ('<fdp name="2.99" index="1" affects="skin-FACES"></fdp>\n', "'2.99' is not an MPEG-4 feature point", "line 7"),
    ('<fdp name="2.1" index="500" affects="skin-FACES"></fdp>\n', "vertex 500 is out of range", "line 7"),
    ('<fdp name="2.1" index="1" affects="ears"></fdp>\n', "part 'ears' is not in", "line 7"),
    ('<fdp name="2.1" index="x" affects="skin-FACES"></fdp>\n', "index='x' is not a number", None),
    ('<fdp name="2.1" index="1" affects="skin-FACES">\n', "not well-formed XML", None),
])
def test_xfdp_errors_name_file_and_item(tmp_path, extra, message, line):
    obj = _obj_with_teeth(tmp_path)
    path = _xfdp(tmp_path, extra)
    with pytest.raises(FaceFormatError, match=message) as info:
        load_face(obj, path)
    assert info.value.path.startswith(str(path))
    if line:
        assert line in info.value.reason


@pytest.mark.parametrize("doc, message", [
    ({"feature_points": {"3.5": {"part": "skin", "vertex": 99}}}, r"feature_points\.3\.5.*vertex 99 is out of range"),
    ({"feature_points": {"3.5": [1, 2]}}, r"feature_points\.3\.5: expected \[x, y, z\]"),
    ({"feature_points": {"12.1": [1, 2, 3]}}, "'12.1' is not an MPEG-4 feature point"),
    ({"feature_points": {}, "roles": {"skin": "hair"}}, r"roles\.skin: 'hair' is not a role"),
    ({"feature_points": {}, "fapu": {"ES0": 1}}, "IRISD0 is missing"),
    ({"feature_points": {}, "axes": "x,x,z"}, "named twice"),
    ({"feature_points": {}, "colour": 1}, "unknown key"),
])
def test_json_errors_name_file_and_item(tmp_path, doc, message):
    obj = write_obj(tmp_path / "f.obj", POINTS)
    path = write_json(tmp_path / "bad.json", doc)
    with pytest.raises(FaceFormatError, match=message) as info:
        load_face(obj, path)
    assert info.value.path == str(path)


def test_missing_files(tmp_path):
    obj = write_obj(tmp_path / "f.obj", POINTS)
    with pytest.raises(FaceFormatError, match="nope.fdp: no such file"):
        load_face(obj, tmp_path / "nope.fdp")
    with pytest.raises(FaceFormatError, match="face model not found"):
        load_face(tmp_path / "nope.obj")
    (tmp_path / "bad.json").write_text("{ not json")
    with pytest.raises(FaceFormatError, match="not valid JSON") as info:
        load_face(obj, tmp_path / "bad.json")
    assert info.value.line == 1


def test_a_partial_face_animates_what_its_points_allow_and_warns_once_for_the_rest(tmp_path):
    from fapplayer.animate import Animator

    face = load_face(write_obj(tmp_path / "f.obj", POINTS), write_json(tmp_path / "f.json", {"feature_points": vertex_points()}))
    anim = Animator(face)
    faps = anim.animatable_faps
    assert 3 in faps and 4 in faps and 48 in faps  # jaw (2.1), lower lip (2.2), head (skin)
    assert 31 not in faps and 23 not in faps  # no eyebrow point 4.1, no eyeball part
    values = np.zeros(68)
    values[[30, 22]] = 100  # FAP 31 raise_l_i_eyebrow, FAP 23 yaw_l_eyeball
    for _ in range(3):
        anim.pose(values)
    said = [w for w in anim.warnings if "cannot show it" in w]
    assert len(said) == 2 and any("FAP 31 raise_l_i_eyebrow" in w and "4.1" in w for w in said)
