"""A production head as users bring it: ICT's OBJ as shipped (parts by material, stitched
sockets, quads, lashes, shells), with an FDP made from its own vertex numbers."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import shared_path


@pytest.fixture(scope="module")
def obj():
    return shared_path("faces", "ict", "generic_neutral_mesh.obj")


@pytest.fixture(scope="module")
def loaded(obj):
    from fapplayer.face.io import load_face
    return load_face(obj)


def fdp_for(obj_face, tmp_path):
    """A JSON FDP putting the packaged head's feature points on the loaded OBJ's parts.

    The OBJ has no groups, so each material's part numbers the file's vertices it uses in file
    order: ICT number n is vertex searchsorted(used, n) of its part.
    """
    from fapplayer.heads import default_face
    from fapplayer.heads.ict.mesh import ict_number
    from fapplayer.face.io.obj import read_obj

    mesh = read_obj(obj_face)
    mesh_v = np.concatenate([p.vertices for p in mesh.parts.values()])
    names = [n for n, p in mesh.parts.items() for _ in range(len(p.vertices))]
    index = np.concatenate([np.arange(len(p.vertices)) for p in mesh.parts.values()])
    from scipy.spatial import cKDTree
    tree = cKDTree(mesh_v)
    head = default_face()
    points = {}
    for fid, fp in head.feature_points.items():
        if fp.part is None:
            points[fid] = fp.position.tolist()
            continue
        d, k = tree.query(head.parts[fp.part].vertices[fp.vertex])
        assert d < 1e-6, (fid, ict_number(fp.part, fp.vertex))  # the same vertex (the package is float32)
        points[fid] = {"part": names[k], "vertex": int(index[k])}
    path = tmp_path / "ict.fdp.json"
    path.write_text(json.dumps({"format": "fapplayer-fdp", "version": 1, "feature_points": points}))
    return path


def test_parts_by_material_and_roles_from_their_names(loaded):
    roles = {n: p.role for n, p in loaded.parts.items()}
    assert roles == {
        "M_Face": "skin", "M_BackHead": "skin", "M_GumsTongue": "teeth", "M_Teeth": "teeth",
        "M_ScleraLeft": "left_eye", "M_IrisLeft": "left_eye", "M_ScleraRight": "right_eye",
        "M_IrisRight": "right_eye", "M_LacrimalFluid": "hidden", "M_EyeBlend": "hidden",
        "M_EyeOcclusion": "hidden", "M_EyeLashes": "lash"}
    # Stitched: the back of the head and the sockets use face vertices; each part keeps a copy.
    from scipy.spatial import cKDTree
    d, _ = cKDTree(loaded.parts["M_Face"].vertices).query(loaded.parts["M_BackHead"].vertices)
    assert (d == 0).sum() == 362  # the neck seam, the lips' slit and the lids' borders


def test_a_loaded_production_head_animates_without_hand_surgery(obj, tmp_path):
    from fapplayer.animate import Animator
    from fapplayer.face.io import load_face

    face = load_face(obj, fdp_for(obj, tmp_path))
    anim = Animator(face)
    # Lid controls were built (no warning about lid margins), the face moves every FAP it has.
    assert not [w for w in anim.warnings if "lid margin" in w], anim.warnings
    assert any("~" in c for c in anim.rig.control_ids if c.startswith("3.1"))
    v = np.zeros(68)
    v[2] = 600.0  # open the jaw
    v[18] = 1024.0  # close the left upper lid
    pose = anim.pose(v)
    drop = 600.0 * face.fapu.MNS
    # Teeth: the lower row rides with the jaw, the upper row stays, neither stretches.
    teeth = face.parts["M_Teeth"]
    moved = pose.parts["M_Teeth"] - teeth.vertices
    from fapplayer.heads.ict.mesh import ICT_PIECES
    n_upper = ICT_PIECES["upper_teeth"][1] - ICT_PIECES["upper_teeth"][0]  # the part numbers ICT's in order
    upper = np.arange(len(teeth.vertices)) < n_upper
    lower = ~upper
    r, t = anim.jaw_transform(v)  # the mandible turns about its hinge, the chin dropping by 600 MNS
    np.testing.assert_allclose(pose.parts["M_Teeth"][lower], teeth.vertices[lower] @ r.T + t, atol=1e-9)
    chin = pose.feature_point("2.1") - face.feature_point("2.1")
    assert chin[1] == pytest.approx(-drop, rel=1e-9)
    np.testing.assert_array_equal(moved[upper], 0.0)
    # The seam between the face and the back of the head stays closed (welded copies).
    from scipy.spatial import cKDTree
    d, k = cKDTree(face.parts["M_Face"].vertices).query(face.parts["M_BackHead"].vertices)
    seam = d == 0
    np.testing.assert_array_equal(pose.parts["M_BackHead"][seam], pose.parts["M_Face"][k[seam]])
    # The lashes came down with the lid; the shells are not drawn.
    lash = pose.parts["M_EyeLashes"] - face.parts["M_EyeLashes"].vertices
    left_upper = (face.parts["M_EyeLashes"].vertices[:, 0] > 0) & (
        face.parts["M_EyeLashes"].vertices[:, 1] > face.feature_point("3.5")[1])
    assert np.median(lash[left_upper, 1]) < -0.3 * 1024 * face.fapu.IRISD


def test_roles_overridden_in_the_fdp(obj, tmp_path):
    from fapplayer.animate import Animator
    from fapplayer.face.io import load_face

    fdp = json.loads(fdp_for(obj, tmp_path).read_text())
    fdp["roles"] = {"M_Teeth": "teeth", "M_GumsTongue": "lower_teeth"}
    path = tmp_path / "roles.fdp.json"
    path.write_text(json.dumps(fdp))
    face = load_face(obj, path)
    assert face.parts["M_GumsTongue"].role == "lower_teeth"
    anim = Animator(face)
    v = np.zeros(68)
    v[2] = 500.0
    r, t = anim.jaw_transform(v)
    np.testing.assert_allclose(anim.pose(v).parts["M_GumsTongue"], face.parts["M_GumsTongue"].vertices @ r.T + t,
                               atol=1e-9)  # all of it with the jaw


def test_lids_without_a_mesh_border_get_their_controls_at_the_visible_margin():
    from fapplayer.animate import Animator
    from fapplayer.face import FacePart
    from fapplayer.heads import default_face

    # The ICT head with its eye sockets merged into the skin (no border at the lids) and no
    # margin regions of its own: the rig must find the margins itself.
    head = default_face()
    skin = head.parts["skin"]
    vertices, faces = [skin.vertices], [skin.faces]
    from fapplayer.heads.ict.mesh import ict_number
    count = len(skin.vertices)
    for name in ("l_eye_socket", "r_eye_socket"):
        sock = head.parts.pop(name)
        numbers = ict_number(name, np.arange(len(sock.vertices)))
        index = np.where(numbers < len(skin.vertices), numbers, 0)
        own = numbers >= len(skin.vertices)
        index[own] = count + np.arange(own.sum())
        count += own.sum()
        vertices.append(sock.vertices[own])
        faces.append(index[sock.faces])
    regions = {k: v for k, v in skin.regions.items() if "margin" not in k}
    head.parts["skin"] = FacePart("skin", "skin", np.concatenate(vertices), np.concatenate(faces), uv=None,
                                  regions=regions)
    anim = Animator(head)
    assert not [w for w in anim.warnings if "lid margin" in w]
    margin = anim.rig.margins["l_upper_eyelid"]
    # Found at the visible margin: 3.1 (the packaged head's visible margin point) is on it.
    assert anim.rig.control_vertex["3.1"] in set(margin.tolist())


def test_lids_the_rig_cannot_find_give_one_warning():
    from fapplayer.animate import Animator
    from fapplayer.heads import default_face

    head = default_face()
    skin = head.parts["skin"]
    # Lid regions of two vertices only: no margin can be found from them, nor a border.
    for name in list(skin.regions):
        if "eyelid" in name or "margin" in name:
            skin.regions[name] = skin.regions[name][:1] if "eyelid" in name else skin.regions.pop(name)[:0]
    for sock in ("l_eye_socket", "r_eye_socket"):
        head.parts[sock].regions = {}
    anim = Animator(head)
    assert len([w for w in anim.warnings if "no lid margin" in w]) == 1
