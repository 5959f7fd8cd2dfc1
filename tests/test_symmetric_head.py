"""The built-in generic head: structure, feature points, symmetry, lips, lids, mesh quality."""
from __future__ import annotations

import numpy as np
import pytest

from fapplayer.heads.symmetric import head as B
from fapplayer.heads.symmetric import shape as S
from fapplayer.face.model import ROLES, FaceModel
from fapplayer.mpeg4 import FEATURE_POINTS, measure_fapu

# Left point -> right point (the standard numbers left/right pairs, not always odd/even).
PAIRS = {
    "2.4": "2.5", "2.6": "2.7", "2.8": "2.9", "2.11": "2.12", "2.13": "2.14",
    "3.1": "3.2", "3.3": "3.4", "3.5": "3.6", "3.7": "3.8", "3.9": "3.10", "3.11": "3.12",
    "3.13": "3.14", "4.1": "4.2", "4.3": "4.4", "4.5": "4.6", "5.1": "5.2", "5.3": "5.4",
    "6.3": "6.4", "8.3": "8.4", "8.5": "8.6", "8.7": "8.8", "8.10": "8.9", "9.1": "9.2",
    "9.5": "9.4", "9.7": "9.6", "9.13": "9.14", "10.1": "10.2", "10.3": "10.4", "10.5": "10.6",
    "10.7": "10.8", "10.9": "10.10", "11.3": "11.2",
}
MIDLINE = sorted(set(FEATURE_POINTS) - set(PAIRS) - set(PAIRS.values()))
FREE = {"7.1", "11.5"}  # no vertex: the head pivot, and hair thickness over a bald crown
REGIONS = ("upper_lip", "lower_lip", "jaw", "l_upper_eyelid", "l_lower_eyelid",
           "r_upper_eyelid", "r_lower_eyelid")


@pytest.fixture(scope="module")
def face() -> FaceModel:
    return B.symmetric_head()


def fp(face, fid):
    return face.feature_point(fid)


def test_parts_roles_and_colours(face):
    roles = {p.name: p.role for p in face.parts.values()}
    assert set(roles.values()) <= set(ROLES)
    for role in ("skin", "left_eye", "right_eye", "upper_teeth", "lower_teeth", "tongue"):
        assert face.parts_with_role(role), role
    assert len(face.parts_with_role("left_eye")) == 3  # white, iris, pupil
    skin = face.parts["skin"]
    assert 8000 <= len(skin.vertices) <= 30000
    r, g, b, _ = skin.color
    assert r > g > b  # a skin tone, not grey
    assert max(face.parts["l_pupil"].color[:3]) < 0.1
    assert max(face.parts["mouth_cavity"].color[:3]) < 0.5


def test_all_84_feature_points_on_their_vertices(face):
    assert list(face.feature_points) == list(FEATURE_POINTS)
    for fid, p in face.feature_points.items():
        assert p.position.shape == (3,) and np.isfinite(p.position).all(), fid
        if fid in FREE:
            assert p.part is None
            continue
        assert p.part in face.parts and p.vertex is not None, fid
        np.testing.assert_array_equal(face.parts[p.part].vertices[p.vertex], p.position, err_msg=fid)
    role = {fid: face.parts[p.part].role for fid, p in face.feature_points.items() if p.part}
    assert role["3.5"] == "left_eye" and role["3.6"] == "right_eye"
    assert {role[f] for f in ("6.1", "6.2", "6.3", "6.4")} == {"tongue"}
    assert role["9.8"] == role["9.10"] == "upper_teeth"
    assert role["9.9"] == role["9.11"] == "lower_teeth"
    for fid in set(FEATURE_POINTS) - FREE - {"3.5", "3.6", "6.1", "6.2", "6.3", "6.4",
                                             "9.8", "9.9", "9.10", "9.11"}:
        assert role[fid] == "skin", fid
    # The pivot is inside the neck, below the eyes and behind the ears' front.
    pivot = fp(face, "7.1")
    assert S.head_sdf(pivot[None])[0] < -20
    assert pivot[1] < fp(face, "3.5")[1] and pivot[2] < fp(face, "10.7")[2]


def test_left_points_are_left_and_mirror_their_right_partners(face):
    for left, right in PAIRS.items():
        a, b = fp(face, left), fp(face, right)
        assert a[0] > 0, left
        np.testing.assert_array_equal(a * [-1, 1, 1], b, err_msg=f"{left}/{right}")
    for fid in MIDLINE:
        assert fp(face, fid)[0] == 0.0, fid


@pytest.mark.parametrize("part", ["skin", "mouth_cavity", "upper_teeth", "lower_teeth", "tongue",
                                  "l_eye_white", "l_iris", "l_pupil", "r_pupil"])
def test_mirror_mapping_is_exact(face, part):
    other, index = B.mirror_vertex_index(part)
    v = face.parts[part].vertices
    w = face.parts[other].vertices
    assert len(index) == len(v) and len(w) == len(v)
    assert np.max(np.abs(w[index] - v * [-1, 1, 1])) <= 1e-12
    back_name, back = B.mirror_vertex_index(other)
    assert back_name == part
    np.testing.assert_array_equal(back[index], np.arange(len(v)))


def test_mirror_mapping_unknown_part():
    with pytest.raises(KeyError, match="no part"):
        B.mirror_vertex_index("hat")


def test_proportions_and_fapu(face):
    ids = set(FEATURE_POINTS) - FREE
    pts = {f: fp(face, f) for f in ids}
    lo = min(pts.values(), key=lambda p: p[1])
    np.testing.assert_array_equal(lo, fp(face, "2.1"))  # bottom of the chin is lowest
    front = max(pts.values(), key=lambda p: p[2])
    np.testing.assert_array_equal(front, fp(face, "9.3"))  # nose tip is most forward
    crown, chin = fp(face, "11.4")[1], fp(face, "2.1")[1]
    height = crown - chin
    assert 210 <= height <= 250
    v = face.parts["skin"].vertices
    assert 150 <= np.ptp(v[:, 0]) <= 190  # ears included
    skull = 2 * v[v[:, 1] > 30, 0].max()  # above the ears
    assert 140 <= skull <= 165
    eye_line = fp(face, "3.5")[1]
    assert abs((eye_line - chin) / height - 0.5) < 0.06
    # Vertical order down the face.
    order = ["11.1", "4.3", "3.1", "3.5", "3.3", "9.3", "9.15", "8.1", "2.2", "2.3", "8.2",
             "2.10", "2.1"]
    ys = [fp(face, f)[1] for f in order]
    assert all(a > b for a, b in zip(ys, ys[1:])), list(zip(order, ys))
    u = face.fapu
    assert face.fapu == measure_fapu({f: p.position for f, p in face.feature_points.items()})
    es, irisd, ens, mns, mw = (1024 * x for x in (u.ES, u.IRISD, u.ENS, u.MNS, u.MW))
    assert 55 <= es <= 72 and 10 <= irisd <= 13 and 38 <= ens <= 58
    assert 12 <= mns <= 26 and 40 <= mw <= 58
    assert 1.1 <= es / mw <= 1.6 and 0.3 <= mns / ens <= 0.55 and 0.15 <= irisd / es <= 0.21


def _edges(faces):
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


def test_lips_are_distinct_rows_that_can_part(face):
    skin = face.parts["skin"]
    v = skin.vertices
    up = set(skin.regions["upper_lip"].tolist())
    lo = set(skin.regions["lower_lip"].tolist())
    assert up and lo and not up & lo
    i22, i23 = face.feature_points["2.2"].vertex, face.feature_points["2.3"].vertex
    assert i22 in up and i23 in lo and i22 != i23
    gap = v[i22, 1] - v[i23, 1]
    assert 0.2 <= gap <= 1.0  # lips in contact, as distinct vertices
    for a, b in (("2.6", "2.8"), ("2.7", "2.9")):
        pa, pb = fp(face, a), fp(face, b)
        assert pa[1] > pb[1] and abs(pa[0] - pb[0]) < 0.1  # the same column of the slit
    # No triangle joins an upper-lip vertex to a lower-lip vertex: the mouth is a real slit.
    e = _edges(skin.faces)
    in_up = np.isin(e, list(up))
    in_lo = np.isin(e, list(lo))
    assert not np.any(in_up[:, 0] & in_lo[:, 1] | in_lo[:, 0] & in_up[:, 1])
    # Inner corners are shared by both lips and sit at the slit's ends.
    for c in ("2.4", "2.5"):
        i = face.feature_points[c].vertex
        assert i not in up and i not in lo
        assert abs(fp(face, c)[1] - S.MOUTH_Y) < 1e-9
    assert fp(face, "8.1")[1] > fp(face, "2.2")[1] > fp(face, "2.3")[1] > fp(face, "8.2")[1]
    assert abs(fp(face, "8.3")[0]) >= abs(fp(face, "2.4")[0])


def test_regions(face):
    skin = face.parts["skin"]
    for name in REGIONS:
        r = skin.regions[name]
        assert r.dtype.kind == "i" and len(r) > 10, name
        assert len(np.unique(r)) == len(r) and r.min() >= 0 and r.max() < len(skin.vertices)
    sets = [set(skin.regions[n].tolist()) for n in REGIONS]
    for i in range(len(sets)):
        for j in range(i + 1, len(sets)):
            assert not sets[i] & sets[j], (REGIONS[i], REGIONS[j])
    fv = {f: p.vertex for f, p in face.feature_points.items()}
    assert {fv["2.2"], fv["2.6"], fv["2.7"], fv["8.1"], fv["8.5"]} <= sets[0]
    assert {fv["2.3"], fv["2.8"], fv["2.9"], fv["8.2"], fv["8.7"]} <= sets[1]
    assert {fv["2.1"], fv["2.10"], fv["2.11"]} <= sets[2]
    assert fv["3.1"] in sets[3] and fv["3.3"] in sets[4]
    assert fv["3.2"] in sets[5] and fv["3.4"] in sets[6]
    # Region sets mirror each other (left lids <-> right lids, lips and jaw onto themselves).
    _, mirror = B.mirror_vertex_index("skin")
    for a, b in (("upper_lip", "upper_lip"), ("jaw", "jaw"), ("l_upper_eyelid", "r_upper_eyelid"),
                 ("l_lower_eyelid", "r_lower_eyelid")):
        assert set(mirror[skin.regions[a]].tolist()) == set(skin.regions[b].tolist()), a
    cavity = face.parts["mouth_cavity"]
    assert len(cavity.regions["mouth_cavity"]) == len(cavity.vertices)


def test_eyelids_tangent_to_iris(face):
    iris = face.parts["l_iris"].vertices
    diameter = iris[:, 1].max() - iris[:, 1].min()
    assert fp(face, "3.1")[1] - fp(face, "3.3")[1] == pytest.approx(diameter, abs=1e-9)
    assert fp(face, "3.2")[1] - fp(face, "3.4")[1] == pytest.approx(diameter, abs=1e-9)
    assert face.fapu.IRISD * 1024 == pytest.approx(diameter, abs=1e-9)
    pupil = fp(face, "3.5")
    assert (fp(face, "3.1")[1] + fp(face, "3.3")[1]) / 2 == pytest.approx(pupil[1], abs=1e-9)
    # The lids lie over the eyeball (they can close over it), the pupil is the front-most point.
    c = B.LEFT_EYE_CENTER
    for f in ("3.1", "3.3"):
        assert np.linalg.norm(fp(face, f) - c) == pytest.approx(S.EYE_RADIUS + S.LID_THICKNESS)
    white = face.parts["l_eye_white"].vertices
    assert np.allclose(np.linalg.norm(white - c, axis=1), S.EYE_RADIUS)
    assert pupil[2] == max(face.parts[n].vertices[:, 2].max() for n in ("l_pupil", "l_iris", "l_eye_white"))
    # Eye corners: inner (3.11) nearer the nose than outer (3.7).
    assert 0 < fp(face, "3.11")[0] < pupil[0] < fp(face, "3.7")[0]


@pytest.mark.parametrize("name", ["skin", "upper_teeth", "lower_teeth", "tongue", "l_eye_white",
                                  "mouth_cavity"])
def test_mesh_quality_and_winding(face, name):
    part = face.parts[name]
    v, f = part.vertices, part.faces
    assert f.min() >= 0 and f.max() < len(v)
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    assert area.min() > 1e-5  # no degenerate triangles
    e = _edges(f)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert counts.max() == 1  # each directed edge once: consistent orientation
    und, ucounts = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    assert ucounts.max() <= 2  # manifold
    volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
    if name == "mouth_cavity":
        assert volume < 0  # seen from inside
    else:
        assert volume > 0  # outward
    if name == "skin":
        # Open only along the mouth and eye slits.
        open_v = np.unique(und[ucounts == 1])
        slits = set(part.regions["upper_lip"]) | set(part.regions["lower_lip"])
        for side in "lr":
            slits |= set(part.regions[f"{side}_upper_eyelid"]) | set(part.regions[f"{side}_lower_eyelid"])
        corners = {face.feature_points[c].vertex for c in ("2.4", "2.5", "3.7", "3.8", "3.11", "3.12")}
        assert set(open_v.tolist()) <= slits | corners
        # Outward at the nose tip and the back of the head.
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        for fid, axis, sign in (("9.3", 2, 1), ("11.6", 2, -1), ("11.4", 1, 1)):
            i = face.feature_points[fid].vertex
            around = n[np.any(f == i, axis=1)].sum(axis=0)
            assert sign * around[axis] > 0, fid


def test_inner_parts_are_inside_the_head(face):
    for name in ("upper_teeth", "lower_teeth", "tongue", "mouth_cavity"):
        assert np.all(S.head_sdf(face.parts[name].vertices) < 0.0), name
    # The teeth meet at neutral: the mouth is closed with the teeth touching (a hair apart).
    gap = fp(face, "9.10")[1] - fp(face, "9.11")[1]
    assert 0 < gap < 0.5
    # The cavity holds the teeth and tongue (they are behind its opening, inside its pouch).
    cav = face.parts["mouth_cavity"].vertices
    for name in ("upper_teeth", "lower_teeth", "tongue"):
        v = face.parts[name].vertices
        assert v[:, 2].min() > cav[:, 2].min() and v[:, 2].max() < cav[:, 2].max(), name


def test_deterministic_and_cached_copies():
    a = B.generate_head()
    b = B.generate_head()
    for name in a.parts:
        assert a.parts[name].vertices.tobytes() == b.parts[name].vertices.tobytes(), name
        assert a.parts[name].faces.tobytes() == b.parts[name].faces.tobytes(), name
    for fid in a.feature_points:
        assert a.feature_points[fid].position.tobytes() == b.feature_points[fid].position.tobytes()
    c = B.symmetric_head()
    c.parts["skin"].vertices[:] = 0.0  # callers may modify their copy ...
    d = B.symmetric_head()
    assert d.parts["skin"].vertices.tobytes() == a.parts["skin"].vertices.tobytes()  # ... safely


def test_skin_texture_paints_lips_and_brows(face):
    skin = face.parts["skin"]
    assert skin.texture is not None and skin.uv_faces.shape == skin.faces.shape
    assert skin.uv_faces.min() >= 0 and skin.uv_faces.max() < len(skin.uv)
    assert np.all((skin.uv >= 0) & (skin.uv <= 1))
    image = np.asarray(skin.texture.convert("RGB"), float) / 255
    h, w, _ = image.shape
    assert (w * 3) % 4 == 0  # rows need no unpack alignment

    def colour_at(fid):
        # The uv of the feature point's vertex, read through the faces that use it.
        i = face.feature_points[fid].vertex if isinstance(fid, str) else fid
        rows, cols = np.nonzero(skin.faces == i)
        u, v = skin.uv[skin.uv_faces[rows[0], cols[0]]]
        return image[int(round((1 - v) * h - 0.5)), int(round(u * w - 0.5))]

    forehead = colour_at("9.12")  # plain skin on the nose bridge
    for fid in ("2.2", "2.3"):
        lip = colour_at(fid)
        assert lip[0] - lip[1] > forehead[0] - forehead[1] + 0.1, fid  # redder than skin
    centre, _ = S.brow_line(30.0)
    front = skin.vertices[:, 2] > 60
    near = np.argmin(np.where(front, np.hypot(skin.vertices[:, 0] - 30.0, skin.vertices[:, 1] - centre), np.inf))
    brow = colour_at(int(near))
    assert brow.sum() < 0.8 * forehead.sum()  # darker than skin
    for fid in ("11.4", "11.6"):  # short hair on the crown and the back of the head
        assert colour_at(fid).sum() < 0.5 * forehead.sum(), fid
    assert fp(face, "11.1")[1] > fp(face, "4.3")[1] + 35  # a forehead below the hairline
    arrays = skin.render_arrays()
    assert len(arrays.vertex_index) >= len(skin.vertices) and arrays.faces.shape == skin.faces.shape


def test_mouth_slit_rows_pair_up_along_the_whole_contact_line():
    from fapplayer.heads.symmetric.skin import MOUTH_HALF_GAP, build_skin

    g = build_skin()
    v = g.vertices
    cols = np.sort(g.mouth_cols)
    up = np.array([g.index(g.mouth_row, c, upper=True) for c in cols])
    lo = np.array([g.index(g.mouth_row, c) for c in cols])
    gap = v[up, 1] - v[lo, 1]
    assert np.all(gap > 0) and np.all(gap <= 2 * MOUTH_HALF_GAP + 1e-9)
    mid = np.flatnonzero(cols == 0)[0]
    assert gap[mid] == pytest.approx(2 * MOUTH_HALF_GAP)
    # The slit closes toward the corners: the gap shrinks from the middle outward.
    x = v[lo, 0]
    left = np.argsort(x[x >= 0])
    assert np.all(np.diff(gap[x >= 0][left]) <= 1e-12)
    # Both rows lie on the lip contact line, in the groove between the lips.
    assert np.allclose((v[up, 1] + v[lo, 1]) / 2, S.MOUTH_Y)
    assert np.allclose(v[up, 2], v[lo, 2], atol=0.5)


def test_lips_have_inner_surfaces_behind_the_slit(face):
    from fapplayer.heads.symmetric.skin import build_skin

    g = build_skin()
    v = g.vertices
    for upper, region in ((True, "upper_lip"), (False, "lower_lip")):
        rows = [np.flatnonzero((g.curl == k) & (g.upper_copy == upper)) for k in (1, 2)]
        assert all(len(r) == len(g.mouth_cols) for r in rows)
        assert set(np.concatenate(rows).tolist()) <= set(face.parts["skin"].regions[region].tolist())
        mid = [r[g.col[r] == 0][0] for r in rows]
        slit = g.index(g.mouth_row, 0, upper=upper)
        assert v[slit, 2] > v[mid[0], 2] > v[mid[1], 2]  # curling back into the mouth
    # The upper lip tucks behind the lower lip's edge: seen from the front the slit is closed.
    top_inner = v[np.flatnonzero((g.curl == 1) & g.upper_copy & (g.col == 0))[0]]
    assert top_inner[1] < v[g.index(g.mouth_row, 0), 1]
