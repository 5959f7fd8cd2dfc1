"""The packaged ICT head: numbering, parts and roles, feature points, regions, seams, lids, lashes."""
from __future__ import annotations

import numpy as np
import pytest

from fapplayer.heads import ict
from fapplayer.mpeg4 import FEATURE_POINTS

MIRROR = np.array([-1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def head():
    return ict.ict_head()


@pytest.fixture(scope="module")
def anim(head):
    from fapplayer.animate import Animator
    return Animator(head)


def test_numbering_round_trips_and_keeps_ict_positions(head):
    mesh = ict.ict_mesh()
    for name, part in head.parts.items():
        numbers = ict.ict_number(name, np.arange(len(part.vertices)))
        np.testing.assert_array_equal(part.vertices, mesh.vertices[numbers])
        for k in (0, len(numbers) // 2, len(numbers) - 1):
            owner, vertex = ict.ict_part_vertex(int(numbers[k]))
            assert ict.ict_number(owner, vertex) == numbers[k]
    # Every ICT vertex has one owner, and the skin is ICT's own numbering.
    owned = [ict.ict_part_vertex(n) for n in range(0, ict.N_VERTICES, 97)]
    assert all(head.parts[p].vertices.shape[0] > v for p, v in owned)
    assert ict.ict_part_vertex(1234) == ("skin", 1234)
    assert ict.ict_number("mouth_socket", 0) == ict.ICT_PIECES["mouth_socket"][0]
    with pytest.raises(KeyError):
        ict.ict_part_vertex(ict.N_VERTICES)


def test_parts_and_roles(head):
    roles = {n: p.role for n, p in head.parts.items()}
    assert roles["skin"] == roles["mouth_socket"] == roles["l_eye_socket"] == "skin"
    assert roles["upper_gum"] == roles["upper_teeth"] == "upper_teeth"
    assert roles["lower_gum"] == roles["lower_teeth"] == "lower_teeth"
    assert roles["tongue"] == "tongue" and roles["l_lashes"] == roles["r_lashes"] == "lash"
    assert {roles[f"l_{k}"] for k in ("sclera", "iris", "pupil")} == {"left_eye"}
    for k in ("lacrimal_fluid", "eye_blend", "eye_occlusion", "cornea"):
        assert roles[f"l_{k}"] == roles[f"r_{k}"] == "hidden"
    # The gums split: the upper gum above the bite, the lower one and the tongue below it.
    bite = 0.5 * (head.parts["upper_teeth"].vertices[:, 1].min() + head.parts["lower_teeth"].vertices[:, 1].max())
    assert np.median(head.parts["upper_gum"].vertices[:, 1]) > bite > np.median(head.parts["lower_gum"].vertices[:, 1])
    assert head.parts["tongue"].vertices[:, 1].max() < bite
    # Every ICT triangle is in one part, as two of a quad or one of a triangle.
    assert sum(len(p.faces) for p in head.parts.values()) == len(ict.ict_mesh().triangles)


def test_all_84_feature_points_and_the_fapu(head):
    assert list(head.feature_points) == list(FEATURE_POINTS)
    free = [k for k, fp in head.feature_points.items() if fp.part is None]
    assert sorted(free) == ["11.5", "7.1"]
    u = {k: head.fapu.unit(k) * 1024 for k in ("ES", "IRISD", "ENS", "MNS", "MW")}
    # An adult's proportions, in cm: pupils ~6.5 apart, mouth ~5 wide.
    assert 6.0 < u["ES"] < 7.2 and 4.5 < u["MW"] < 5.5 and 0.8 < u["IRISD"] < 1.3
    assert 4.0 < u["ENS"] < 5.2 and 1.5 < u["MNS"] < 2.5
    assert head.fapu_source == "measured" and not head.warnings


def test_left_and_right_points_mirror_each_other(head):
    pairs = [(a, b) for a, b in (("2.4", "2.5"), ("2.6", "2.7"), ("2.8", "2.9"), ("2.11", "2.12"), ("2.13", "2.14"),
                                 ("3.1", "3.2"), ("3.3", "3.4"), ("3.5", "3.6"), ("3.7", "3.12"), ("3.11", "3.8"),
                                 ("3.9", "3.10"), ("3.13", "3.14"), ("4.1", "4.2"), ("4.3", "4.4"), ("4.5", "4.6"),
                                 ("5.1", "5.2"), ("5.3", "5.4"), ("6.3", "6.4"), ("8.3", "8.4"), ("8.5", "8.6"),
                                 ("8.7", "8.8"), ("8.10", "8.9"), ("9.1", "9.2"), ("9.5", "9.4"), ("9.7", "9.6"),
                                 ("9.13", "9.14"), ("10.1", "10.2"), ("10.3", "10.4"), ("10.5", "10.6"),
                                 ("10.7", "10.8"), ("10.9", "10.10"), ("11.3", "11.2"))]
    for left, right in pairs:
        p, q = head.feature_point(left), head.feature_point(right)
        assert p[0] > 0 > q[0], (left, right)
        assert np.linalg.norm(p - q * MIRROR) < 0.02, (left, right)  # ICT is symmetric to 0.05 mm
    for mid in ("2.1", "2.2", "2.3", "2.10", "7.1", "8.1", "8.2", "9.3", "9.12", "9.15", "11.1", "11.4", "11.6"):
        assert abs(head.feature_point(mid)[0]) < 1e-3, mid


def test_lip_points_lie_on_the_lips_and_the_regions_split_at_the_slit(head):
    skin = head.parts["skin"]
    fps = head.feature_points
    upper, lower = skin.regions["upper_lip"], skin.regions["lower_lip"]
    assert not set(upper) & set(lower)
    for p in ("2.2", "2.6", "2.7", "8.1", "8.5", "8.6", "8.9", "8.10"):
        assert fps[p].vertex in upper, p
    for p in ("2.3", "2.8", "2.9", "8.2", "8.7", "8.8"):
        assert fps[p].vertex in lower, p
    # The slit is where the mouth socket is stitched on: its chains are the regions' inner edges.
    assert set(skin.regions["mouth_slit_upper"]) <= set(upper) | {fps["2.4"].vertex, fps["2.5"].vertex} | set(
        skin.regions["mouth_slit_upper"][[0, -1]])
    assert set(skin.regions["mouth_slit_lower"][1:-1]) <= set(lower)
    socket = set(ict.ict_number("mouth_socket", np.arange(len(head.parts["mouth_socket"].vertices))).tolist())
    slit = np.concatenate([skin.regions["mouth_slit_upper"], skin.regions["mouth_slit_lower"]])
    assert set(slit.tolist()) <= socket  # skin numbers are ICT numbers
    # Lips touch at the inner contour: 2.2 over 2.3, 0.8 mm apart; the outer contour outside it.
    gap = fps["2.2"].position[1] - fps["2.3"].position[1]
    assert 0.0 < gap < 0.15
    assert fps["8.1"].position[1] > fps["2.2"].position[1] and fps["8.2"].position[1] < fps["2.3"].position[1]
    assert fps["8.3"].position[0] > fps["2.4"].position[0] > fps["2.6"].position[0] > 0


def test_lid_points_sit_on_the_visible_margin_not_the_socket_border(head):
    skin = head.parts["skin"]
    fps = head.feature_points
    numbers = ict.ict_number("l_eye_socket", np.arange(len(head.parts["l_eye_socket"].vertices)))
    border = set(numbers[numbers < len(skin.vertices)].tolist())  # the skin vertices it is stitched to
    for point, region, below, (lo, hi) in (("3.1", "l_upper_lid_margin", True, (0.15, 0.4)),
                                           ("3.3", "l_lower_lid_margin", False, (0.05, 0.3))):
        v = fps[point].vertex
        assert v in skin.regions[region] and v not in border
        # The border at the same x lies past the margin (MANIFEST: about 0.26 cm on the upper lid).
        b = np.array(sorted(border))
        b = b[(skin.vertices[b, 1] > fps["3.5"].position[1]) == below]
        near = b[np.argmin(np.abs(skin.vertices[b, 0] - fps[point].position[0]))]
        past = skin.vertices[near, 1] - fps[point].position[1]
        assert lo < (past if below else -past) < hi, (point, past)
    # 3.1 is the lowest point of the upper lid seen from the front, at the pupil's x.
    assert abs(fps["3.1"].position[0] - fps["3.5"].position[0]) < 0.1
    assert fps["3.1"].position[1] > fps["3.5"].position[1] > fps["3.3"].position[1]
    assert fps["3.13"].position[1] > fps["3.1"].position[1] and fps["3.9"].position[1] < fps["3.3"].position[1]


def test_seams_stay_closed_and_sockets_follow_when_deformed(anim, head):
    v = np.zeros(68)
    v[2], v[18], v[5] = 700.0, 600.0, 200.0  # open jaw, close left lid, stretch a lip corner
    pose = anim.pose(v)
    skin = pose.parts["skin"]
    for name in ("mouth_socket", "l_eye_socket", "r_eye_socket"):
        numbers = ict.ict_number(name, np.arange(len(head.parts[name].vertices)))
        shared = numbers < len(skin)
        np.testing.assert_array_equal(pose.parts[name][shared], skin[numbers[shared]], err_msg=name)
    # The mouth socket's floor rides with the jaw and stays behind the lower teeth.
    floor = head.parts["mouth_socket"].regions["jaw"]
    drop = 700.0 * head.fapu.MNS
    moved = head.parts["mouth_socket"].vertices[floor, 1] - pose.parts["mouth_socket"][floor, 1]
    assert np.median(moved) > 0.5 * drop


def test_lashes_follow_their_lids_and_hidden_parts_are_not_drawn(anim, head):
    v = np.zeros(68)
    v[18] = 1024.0  # close the left upper lid
    pose = anim.pose(v)
    lash = pose.parts["l_lashes"] - head.parts["l_lashes"].vertices
    upper = head.parts["l_lashes"].vertices[:, 1] > head.feature_point("3.5")[1]
    assert np.median(lash[upper, 1]) < -0.5 * head.fapu.IRISD * 1024  # the upper lashes came down with it
    lower = head.parts["l_lashes"].vertices[:, 1] < head.feature_point("3.3")[1]
    assert np.abs(lash[lower]).max() < 0.1 * head.fapu.IRISD * 1024  # the lower ones stayed
    np.testing.assert_array_equal(pose.parts["r_lashes"], head.parts["r_lashes"].vertices)
    from fapplayer.render import Renderer
    with Renderer(head, (64, 48)) as r:
        assert not {n for n, p in head.parts.items() if p.role == "hidden"} & set(r.parts)


def test_lashes_are_strands_with_gaps_not_a_band(head):
    alpha = np.asarray(head.parts["l_lashes"].texture)[..., 3].astype(float) / 255
    assert head.parts["r_lashes"].texture is head.parts["l_lashes"].texture  # one image, one draw batch
    # Sample the texture where each side's cards are: along the card a third of the way from the
    # root, strands (nearly opaque) alternate with clear gaps.
    h, w = alpha.shape
    for name in ("l_lashes", "r_lashes"):
        part = head.parts[name]
        arrays = part.render_arrays()
        cols = np.clip((arrays.uv[:, 0] * w).astype(int), 0, w - 1)
        rows = np.clip(((1 - arrays.uv[:, 1]) * h).astype(int), 0, h - 1)
        covered = alpha[rows, cols]
        assert covered.max() > 0.8 and np.mean(covered < 0.05) > 0.3, name
    upper_share = np.mean(alpha[: h // 2] > 0.3)  # the upper lid's cards sit at the top of the image
    lower_share = np.mean(alpha[h // 2:] > 0.3)
    assert 0.03 < upper_share < 0.5 and lower_share < 0.6 * upper_share


def test_pupil_dilation_keeps_the_limbus(anim, head):
    v = np.zeros(68)
    v[28] = 300.0
    pose = anim.pose(v)
    centre, _ = anim.eyes["l"]
    pupil, iris = head.parts["l_pupil"], head.parts["l_iris"]
    axis = pupil.vertices.mean(axis=0) - centre
    axis /= np.linalg.norm(axis)

    def rho(p):
        rel = p - centre
        return np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)

    grown = 2 * (rho(pose.parts["l_pupil"]).max() - rho(pupil.vertices).max())
    assert grown == pytest.approx(300.0 * head.fapu.IRISD, rel=1e-6)
    assert rho(pose.parts["l_iris"]).max() == pytest.approx(rho(iris.vertices).max(), rel=1e-9)


def test_every_texel_of_the_painted_skin_lies_on_its_triangle():
    """The albedo is a function of each texel's 3D point: edge texels (whose centres lie just
    outside their triangle) once got weights summing to more than 1, and points off the surface
    (specks of lip colour on the skin)."""
    from fapplayer.heads.ict.look import texel_points

    vertices = np.array([[10.0, 5.0, 8.0], [14.0, 5.5, 8.5], [11.0, 9.0, 7.0], [15.0, 9.5, 7.5]])
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    uv = np.array([[0.1, 0.1], [0.8, 0.15], [0.2, 0.9], [0.9, 0.85]])
    _, _, points = texel_points(vertices, faces, uv, faces, (64, 64))
    normal = np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])
    off_plane = np.abs((points - vertices[0]) @ normal) / np.linalg.norm(normal)
    assert len(points) > 1000 and off_plane.max() < 1e-9  # a flat quad (v3 = v1 + v2 - v0)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    assert np.all((points >= lo - 1e-9) & (points <= hi + 1e-9))
