"""The project's MPEG-4 tables against the cross-checked reference CSVs, field by field."""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from conftest import shared_path

from fapplayer.errors import FaceFormatError, MissingFeaturePointsError
from fapplayer.mpeg4 import (AU, EXPRESSIONS, FAP_GROUPS, FAPS, FAPU_DEFINITIONS, FEATURE_POINTS,
                             HIGHLEVEL_FIELDS, HIGHLEVEL_NAMES, VISEMES, Fapu, fap_info, measure_fapu)

AXES = {"x": 0, "y": 1}


def rows(name):
    with open(shared_path("reference", name), newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def parse_range(text):
    lo, hi = text.split()[0].split("..")
    return int(lo), int(hi)


def rotate(v, axis, angle):
    """Rodrigues: v turned right-handedly about the unit axis."""
    v, k = np.asarray(v, float), np.asarray(axis, float)
    return v * math.cos(angle) + np.cross(k, v) * math.sin(angle) + k * k.dot(v) * (1 - math.cos(angle))


def test_numbering_and_lookup():
    assert [f.number for f in FAPS] == list(range(1, 69))
    assert fap_info(3) is fap_info("open_jaw") is FAPS[2]
    with pytest.raises(KeyError):
        fap_info(69)
    with pytest.raises(KeyError):
        fap_info("open_mouth")


@pytest.mark.parametrize("field", ["name", "description", "fapu", "uni_bi", "positive_direction",
                                   "fap_group", "feature_point", "quant_step", "range"])
def test_fap_table_matches_reference(field):
    for row in rows("fap_table.csv"):
        f = fap_info(int(row["fap"]))
        na = row["fapu"] == "na"
        if field == "name":
            assert f.name == row["name"]
        elif field == "description" and not na:  # FAP 1/2: ours name every sub-field
            assert f.description == row["description"]
        elif field == "fapu":
            assert f.fapu == (None if na else row["fapu"]), f.number
        elif field == "uni_bi":
            assert f.bidirectional == (None if na else row["uni_bi"] == "B"), f.number
        elif field == "positive_direction":
            assert f.positive_motion == (None if na else row["positive_direction"]), f.number
        elif field == "fap_group":
            assert f.group == int(row["fap_group"]), f.number
        elif field == "feature_point":
            expected = tuple(row["feature_point"].split(" (")[0].split(";")) if row["feature_point"] else ()
            assert f.feature_points == expected, f.number
            assert f.feature_point == (expected[0] if expected else None)
        elif field == "quant_step":
            assert f.quant_step == int(row["quant_step"]), f.number
        elif field == "range":
            assert f.range == parse_range(row["i_frame_quantized_range"]), f.number


def test_translation_directions_match_xface_vectors():
    """Xface's direction vectors are in the same face frame; they differ only where listed."""
    for row in rows("fap_table.csv"):
        f = fap_info(int(row["fap"]))
        if f.kind != "translation":
            continue
        xface = tuple(float(t) for t in row["xface_direction_vector"].split())
        if f.number in (19, 20):  # disagreements.csv: Xface 1.0 tilts the upper lids forward
            assert xface == (0, -1, 0.5) and f.direction == (0.0, -1.0, 0.0)
        else:
            assert f.direction == xface, f.number


def test_kinds_units_and_directions_are_consistent():
    for f in FAPS:
        if f.kind == "highlevel":
            assert f.number in (1, 2) and f.direction is None and f.fapu is None
        elif f.kind == "rotation":
            assert f.fapu == "AU"
        elif f.kind == "scale":
            assert f.number in (29, 30) and f.direction is None
        else:
            assert f.kind == "translation" and f.fapu != "AU"
        if f.direction is not None:
            assert np.linalg.norm(f.direction) == pytest.approx(1.0)
    assert {f.number for f in FAPS if f.kind == "rotation"} == {23, 24, 25, 26, 47, 48, 49, 50}


MOTION = {"down": (0, -1, 0), "up": (0, 1, 0), "left": (1, 0, 0), "right": (-1, 0, 0)}


@pytest.mark.parametrize("number", [23, 24, 25, 26, 48, 49, 50])
def test_rotation_axes_follow_the_positive_motion(number):
    """A small positive turn moves the gaze (pitch, yaw) or the top of the head (roll) the
    standard's way: head_pitch > 0 bows the head, head_yaw > 0 turns it to its left, head_roll > 0
    tips it to its right."""
    f = fap_info(number)
    probe = (0, 1, 0) if f.name.endswith("roll") else (0, 0, 1)
    moved = rotate(probe, f.direction, 1e-3) - np.asarray(probe, float)
    assert np.dot(moved / np.linalg.norm(moved), MOTION[f.positive_motion]) > 0.999


def test_tongue_roll_curls_the_left_border_up():
    f = fap_info("tongue_roll")
    moved = rotate((1, 0, 0), f.direction, 1e-3)
    assert moved[1] > 0 and f.bidirectional is False and f.range == (0, 300)


def test_value_range_is_quantized_range_times_step():
    assert fap_info("yaw_l_eyeball").value_range == (-153600, 153600)  # Greta's editor's bounds
    assert fap_info("open_jaw").value_range == (0, 4320)


def test_fap_groups_match_reference():
    for row in rows("fap_groups.csv"):
        first, last = (int(t) for t in row["faps"].split("-"))
        assert FAP_GROUPS[int(row["group"])] == (first, last, row["content"])
        assert first - 1 == int(row["mask_index_start(0-based)"])
        assert {f.group for f in FAPS[first - 1:last]} == {int(row["group"])}


def test_feature_points_match_reference():
    ref = rows("feature_points.csv")
    assert list(FEATURE_POINTS) == [r["fp"] for r in ref]
    for r in ref:
        fp = FEATURE_POINTS[r["fp"]]
        assert fp.id == r["fp"] and fp.group == int(r["group"])
        assert fp.faps == tuple(int(t) for t in r["moved_by_faps"].split()), fp.id
        assert fp.description == r["description"]


def test_every_fap_point_is_a_feature_point():
    for f in FAPS:
        for p in f.feature_points:
            assert f.number in FEATURE_POINTS[p].faps


def test_fapu_definitions_match_reference():
    ref = {r["fapu"]: r for r in rows("fapu.csv")}
    assert set(ref) == set(FAPU_DEFINITIONS) | {"AU"}
    for name, d in FAPU_DEFINITIONS.items():
        assert d.neutral_distance == ref[name]["neutral_distance"]
        formula = ref[name]["definition_feature_points"].split(":")[0].split(" (")[0]
        (a, b) = [t.strip() for t in formula.split(" - ")]
        assert (d.first, d.second) == (a.rsplit(".", 1)[0], b.rsplit(".", 1)[0]), name
        assert d.axis == AXES[a.rsplit(".", 1)[1]] == AXES[b.rsplit(".", 1)[1]]
    assert AU == float(ref["AU"]["unit_value"].split()[0]) == Fapu(1, 1, 1, 1, 1).AU


def test_measure_fapu():
    pts = {"3.1": (3, 10, 0), "3.3": (3, 9, 0), "3.5": (3, 9.5, 1), "3.6": (-3, 9.5, 1),
           "9.15": (0, 5.5, 2), "2.2": (0, 3.5, 1), "8.3": (2.5, 3, 0), "8.4": (-2.5, 3, 0)}
    u = measure_fapu(pts)
    assert (u.IRISD, u.ES, u.ENS, u.MNS, u.MW, u.AU) == (1 / 1024, 6 / 1024, 4 / 1024, 2 / 1024, 5 / 1024, 1e-5)
    assert measure_fapu({k: np.array(v) for k, v in pts.items()}) == u
    with pytest.raises(FaceFormatError, match="ES0"):  # a face modelled with x to its right
        measure_fapu({k: (-x, y, z) for k, (x, y, z) in pts.items()})
    partial = {k: v for k, v in pts.items() if k not in ("9.15", "8.4")}
    partial["3.1"] = (np.nan, 10, 0)
    with pytest.raises(MissingFeaturePointsError) as e:
        measure_fapu(partial)
    message = str(e.value)
    assert all(p in message for p in ("3.1", "8.4", "9.15", "ENS", "MNS", "MW", "IRISD"))


def test_visemes_match_reference():
    ref = rows("visemes.csv")
    assert [v.number for v in VISEMES] == list(range(15)) == [int(r["viseme_select"]) for r in ref]
    for v, r in zip(VISEMES, ref):
        assert v.name == r["name"]
        text = r["phonemes_SAMPA"]
        phonemes = () if text.startswith("none") else tuple(t.strip().split(" (")[0] for t in text.split(","))
        assert v.phonemes == phonemes, v.name
        assert v.examples == tuple(t.strip() for t in r["example_words"].split(",") if t.strip())


def test_expressions_match_reference():
    ref = rows("expressions.csv")
    assert [(e.number, e.name, e.description) for e in EXPRESSIONS] == \
        [(int(r["expression_select"]), r["name"], r["description"]) for r in ref]


def test_highlevel_fields_match_reference():
    ref = rows("highlevel_fields.csv")
    ours = [f for fap in (1, 2) for f in HIGHLEVEL_FIELDS[fap]]
    assert [f.name for f in ours] == [r["field"] for r in ref] == list(HIGHLEVEL_NAMES)
    for f, r in zip(ours, ref):
        assert f.fap == int(r["fap"])
        assert HIGHLEVEL_FIELDS[f.fap].index(f) + 1 == int(r["order_in_value_line"])
        lo, hi = (0, 1) if r["range"] == "0/1" else parse_range(r["range"])
        assert (f.minimum, f.maximum) == (lo, hi)


# Each disagreement the reference lists, and the reading we take. A new row without a check fails,
# so a disagreement cannot slip in unreviewed.
def _reads(text):
    from fapplayer.stream import parse_fap
    return parse_fap(text).values


DISAGREEMENT_CHECKS = {
    ("19", "FAPU"): lambda r: fap_info(19).fapu == "IRISD",  # standard; Xface's index range is a bug
    ("23", "range"): lambda r: fap_info(23).range == (-1200, 1200),  # quantized; x128 = Greta
    ("24", "range"): lambda r: fap_info(24).range == (-1200, 1200),
    ("25", "range"): lambda r: fap_info(25).range == (-900, 900),
    ("26", "range"): lambda r: fap_info(26).range == (-900, 900),
    ("23-26", "range"): lambda r: fap_info(25).value_range == (-115200, 115200),
    ("29", "coverage"): lambda r: fap_info(29).name == "dilate_l_pupil",  # in the standard
    ("30", "coverage"): lambda r: fap_info(30).name == "dilate_r_pupil",
    ("47", "direction"): lambda r: fap_info(47).positive_motion == "concave upward",
    ("47", "range"): lambda r: fap_info(47).range == (0, 300),
    ("47", "uni/bi + dir"): lambda r: fap_info(47).bidirectional is False,
    ("67", "feature point"): lambda r: fap_info(67).feature_point == "10.3",  # Greta copied 65's label
    ("68", "feature point"): lambda r: fap_info(68).feature_point == "10.4",
    ("67-68", "feature point"): lambda r: FEATURE_POINTS["10.3"].faps == (67,),
    ("41-42", "uni/bi"): lambda r: fap_info(41).bidirectional is False is fap_info(42).bidirectional,
    ("19-20", "direction vector"): lambda r: fap_info(19).direction == (0, -1, 0) == fap_info(20).direction,
    ("1", "mapping"): lambda r: VISEMES[7].phonemes == ("s", "z") and VISEMES[4].phonemes == ("t", "d"),
    ("1", "semantics"): lambda r: HIGHLEVEL_FIELDS[1][2].name == "viseme_blend",  # 63 = viseme 1 alone
    ("1", "file format"): lambda r: len(HIGHLEVEL_FIELDS[1]) == 4,  # reader also takes Greta's 1 token
    ("2", "file format"): lambda r: len(HIGHLEVEL_FIELDS[2]) == 6,
    ("2", "order"): lambda r: [f.name for f in HIGHLEVEL_FIELDS[2][:4]] == [
        "expression_select1", "expression_intensity1", "expression_select2", "expression_intensity2"],
    # 68 or 69 flags, versions 2.0-2.2, float fps and values (more in tests/test_stream*.py)
    ("-", "file format"): lambda r: _reads("2.0 x 29.97 1\n" + "0 " * 66 + "1 0 0\n0 -154.8\n")[0, 66] == -154.8,
    ("-", "FAPU"): lambda r: {d.name: d.points for d in FAPU_DEFINITIONS.values()} == {
        "IRISD": ("3.1", "3.3"), "ES": ("3.5", "3.6"), "ENS": ("3.5", "9.15"), "MNS": ("9.15", "2.2"),
        "MW": ("8.3", "8.4")} and AU == 1e-5,
    ("13", "phoneme label"): lambda r: VISEMES[13].phonemes == ("Q",),
    ("48-50", "application"): lambda r: all(fap_info(n).feature_point == "7.1" for n in (48, 49, 50)),
    ("4-13/51-60", "interpolation"): lambda r: _lip_copies_when_one_side_is_missing(),
}


def _lip_copies_when_one_side_is_missing() -> bool:
    """The reading chosen: an inner-lip FAP k (4-13) and its outer one k + 47 (51-60) copy each
    other when only one of them is sent, both ways (Xface copies 12->59 and 13->60 one way only)."""
    from fapplayer.animate.lowlevel import fill_plan

    for k in range(4, 14):
        for sent_one, missing in ((k, k + 47), (k + 47, k)):
            sent = np.zeros(68, bool)
            sent[sent_one - 1] = True
            plan = fill_plan(sent, symmetric_fill=False, lip_coupling=True)
            if [(t, s) for t, s, _ in plan] != [(missing, sent_one)]:
                return False
    both = np.zeros(68, bool)
    both[[3, 50]] = True  # 4 and 51 both sent: nothing is copied
    return fill_plan(both, symmetric_fill=False, lip_coupling=True) == []


def test_every_disagreement_has_a_chosen_reading():
    for r in rows("disagreements.csv"):
        key = (r["fap"], r["field"])
        assert key in DISAGREEMENT_CHECKS, f"unreviewed disagreement {key}: {r}"
        assert DISAGREEMENT_CHECKS[key](r), f"our table does not take the reading we chose for {key}"


def test_one_definition_of_the_fap_count_and_full_weight():
    """N_FAPS and FULL are the standard's own numbers, and the streams and profiles use them."""
    from fapplayer import mpeg4
    from fapplayer.stream import model as stream
    from fapplayer.mpeg4.profiles import EXPRESSION_TABLE

    assert mpeg4.N_FAPS == 68 == len(mpeg4.FAPS) == EXPRESSION_TABLE.shape[1]
    assert stream.N_FAPS is mpeg4.N_FAPS
    full = {f.name: f.maximum for f in mpeg4.HIGHLEVEL_FIELDS[1] + mpeg4.HIGHLEVEL_FIELDS[2]}
    assert mpeg4.FULL == 63 == full["viseme_blend"] == full["expression_intensity1"] == full["expression_intensity2"]
