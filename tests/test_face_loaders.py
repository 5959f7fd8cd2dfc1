"""Mesh formats behind load_face: OBJ (own reader), PLY/OFF/GLB (trimesh), with FDP vertex numbers intact."""
from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from fapplayer.errors import FaceFormatError
from fapplayer.face import FaceModel, FacePart
from fapplayer.face.io import load_face, read_mesh, write_face
from fapplayer.face.roles import guess_role
from fapplayer.mpeg4 import Fapu

OBJ = """# two objects, a quad and a triangle, textured, with a seam
mtllib m.mtl
o head
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.5 0.5
usemtl skin
f 1/5 2/2 3/3 4/4
o teeth_upper
v 0 0 1
v 1 0 1
v 0 1 1
f -3 -2 -1
"""
MTL = "newmtl skin\nKd 0.9 0.7 0.6\nmap_Kd -s 1 1 1 skin.png\n"


@pytest.fixture
def obj(tmp_path):
    (tmp_path / "m.obj").write_text(OBJ)
    (tmp_path / "m.mtl").write_text(MTL)
    Image.new("RGB", (8, 4), (10, 20, 30)).save(tmp_path / "skin.png")
    return tmp_path / "m.obj"


def test_obj_keeps_vertex_numbers_and_per_corner_uvs(obj):
    mesh = read_mesh(obj)
    head, teeth = mesh.parts["head"], mesh.parts["teeth_upper"]
    np.testing.assert_array_equal(head.vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    np.testing.assert_array_equal(head.faces, [[0, 1, 2], [0, 2, 3]])  # fan
    np.testing.assert_array_equal(head.uv[head.uv_faces[:, 0]], [[0.5, 0.5], [0.5, 0.5]])
    assert head.texture.size == (8, 4) and head.color[:3] == (0.9, 0.7, 0.6)
    np.testing.assert_array_equal(teeth.faces, [[0, 1, 2]])  # negative indices, counted in its own block
    assert teeth.uv is None


def test_obj_with_json_fdp(obj, tmp_path):
    fdp = tmp_path / "m.fdp.json"  # found beside the mesh
    fdp.write_text(json.dumps({"feature_points": {"2.1": {"part": "head", "vertex": 3}, "2.2": {"part": "teeth_upper", "vertex": 2}}}))
    face = load_face(obj)
    np.testing.assert_array_equal(face.feature_point("2.1"), [0, 1, 0])
    np.testing.assert_array_equal(face.feature_point("2.2"), [0, 1, 1])
    assert face.parts["teeth_upper"].role == "upper_teeth"
    assert any("FAPU" in w and "estimated" in w for w in face.warnings)


@pytest.mark.parametrize("text, message, line", [
    ("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "face vertex index 3 is out of range", 3),
    ("v 0 0\n", "expected numbers after 'v'", 1),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2 3\n", "some corners", 5),
    ("v 0 0 0\n", "no faces", None),
])
def test_obj_errors(tmp_path, text, message, line):
    path = tmp_path / "bad.obj"
    path.write_text(text)
    with pytest.raises(FaceFormatError, match=message) as info:
        read_mesh(path)
    assert info.value.path == str(path) and info.value.line == line


def _two_part_face():
    quad = FacePart("head", "skin", [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 5, 5]], [[0, 1, 2], [0, 2, 3]],
                    uv=[[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], uv_faces=[[4, 1, 2], [0, 2, 3]],
                    texture=Image.new("RGB", (4, 4), (200, 10, 10)), color=(0.9, 0.7, 0.6, 1.0),
                    regions={"jaw": np.array([0, 1])})
    eye = FacePart("eyeball_left", "left_eye", [[0, 0, 1], [1, 0, 1], [0, 1, 1]], [[0, 1, 2]], color=(0, 0, 1, 1))
    from fapplayer.face import FeaturePoint
    points = {"2.1": FeaturePoint("2.1", np.array([0.0, 0, 0]), "head", 0, [("eyeball_left", 1)]),
              "3.5": FeaturePoint("3.5", np.array([0.0, 1, 1]), "eyeball_left", 2),
              "7.1": FeaturePoint("7.1", np.array([0.5, -1, -1]))}
    return FaceModel("two", {"head": quad, "eyeball_left": eye}, points, Fapu(1, 1, 1, 1, 1), "file")


def test_an_fdp_is_not_written_over_one_another_mesh_still_needs(tmp_path):
    """A JSON FDP names its mesh; replacing it for another mesh would leave that one unloadable."""
    import os

    from fapplayer.errors import OutputError

    face = _two_part_face()
    write_face(face, tmp_path / "a.glb", tmp_path / "shared.fdp.json")
    with pytest.raises(OutputError, match="holds the feature points of a.glb"):
        write_face(face, tmp_path / "b.glb", tmp_path / "shared.fdp.json")
    write_face(face, tmp_path / "a.glb", tmp_path / "shared.fdp.json")  # its own mesh again: fine
    os.link(tmp_path / "a.glb", tmp_path / "same.glb")  # the same file under another name too
    write_face(face, tmp_path / "same.glb", tmp_path / "shared.fdp.json")
    load_face(tmp_path / "a.glb", tmp_path / "shared.fdp.json")


def test_every_file_of_a_face_is_an_input_even_two_of_one_name(tmp_path):
    """Two textures called me_0.png in two folders are two inputs: no output may be either."""
    from fapplayer.errors import OutputError
    from fapplayer.files import check_outputs

    face = _two_part_face()
    face.sources = [("mesh", tmp_path / "me.obj"), ("texture me_0.png", tmp_path / "me_0.png"),
                    ("texture me_0.png", tmp_path / "sub" / "me_0.png")]
    assert sorted(map(str, face.input_files().values())) == sorted(str(p) for _, p in face.sources)
    for path in (tmp_path / "me_0.png", tmp_path / "sub" / "me_0.png"):
        with pytest.raises(OutputError, match="texture me_0.png"):
            check_outputs({"-o": path}, face.input_files())


def test_an_export_does_not_write_over_the_face_it_was_loaded_from(tmp_path):
    from fapplayer.errors import OutputError
    from fapplayer.export.animation import export_face

    mesh, fdp = write_face(_two_part_face(), tmp_path / "me.glb")
    before = mesh.read_bytes()
    with pytest.raises(OutputError, match="the face's mesh"):
        export_face(mesh, face=load_face(mesh, fdp))
    assert mesh.read_bytes() == before


def test_glb_round_trip_splits_seams_and_renumbers(tmp_path):
    face = _two_part_face()
    mesh, fdp = write_face(face, tmp_path / "two.glb")
    again = load_face(mesh, fdp)
    head = again.parts["head"]
    assert len(head.vertices) == 6  # vertex 0 split across the seam (2 uvs), unused vertex 4 kept
    fp = again.feature_points["2.1"]
    np.testing.assert_array_equal(head.vertices[fp.vertex], [0, 0, 0])
    assert fp.followers and np.allclose(again.parts["eyeball_left"].vertices[fp.followers[0][1]], [1, 0, 1])
    np.testing.assert_allclose(again.feature_point("7.1"), [0.5, -1, -1])
    assert np.allclose(head.vertices[head.regions["jaw"]][:, 1], 0) and len(head.regions["jaw"]) == 3
    assert head.texture.getpixel((0, 0)) == (200, 10, 10)
    assert again.parts["eyeball_left"].color[:3] == (0, 0, 1) and again.parts["eyeball_left"].role == "left_eye"
    assert again.fapu == face.fapu


@pytest.mark.parametrize("suffix", [".ply", ".off"])
def test_trimesh_formats_keep_vertex_order(tmp_path, suffix):
    import trimesh

    rng = np.random.default_rng(3)
    vertices = rng.normal(size=(30, 3))
    faces = trimesh.convex.convex_hull(vertices).faces
    path = tmp_path / f"head{suffix}"
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    (tmp_path / "head.fdp.json").write_text(json.dumps({"feature_points": {"9.3": {"part": "head", "vertex": 17}}}))
    face = load_face(path)
    (part,) = face.parts.values()
    np.testing.assert_allclose(part.vertices, vertices, atol=1e-6)
    np.testing.assert_allclose(face.feature_point("9.3"), vertices[17], atol=1e-6)


def test_unknown_format_and_broken_file(tmp_path):
    (tmp_path / "x.fbx").write_text("?")
    with pytest.raises(FaceFormatError, match="unknown face model format '.fbx'"):
        load_face(tmp_path / "x.fbx")
    (tmp_path / "x.glb").write_bytes(b"glTF garbage")
    with pytest.raises(FaceFormatError, match="cannot read the mesh") as info:
        load_face(tmp_path / "x.glb")
    assert info.value.path == str(tmp_path / "x.glb")


@pytest.mark.parametrize("name, role", [
    ("song_eyeball_left", "left_eye"), ("EyeBall.R", "right_eye"), ("l_iris", "left_eye"), ("teethUpper", "upper_teeth"),
    ("song_teeth_lower", "lower_teeth"), ("Tongue", "tongue"), ("song_eyeblow_upper", "skin"), ("eyelashes", "lash"),
    ("song_hair3", "other"), ("song_head", "skin"), ("song_throat", "skin"), ("eye", "other"),
])
def test_role_guesses(name, role):
    assert guess_role(name) == role


def test_vertex_normals_point_out_of_a_closed_mesh():
    import trimesh

    from fapplayer.face import FacePart

    sphere = trimesh.creation.icosphere(subdivisions=2)
    part = FacePart("ball", "other", sphere.vertices, sphere.faces)
    normals = part.vertex_normals()
    radial = part.vertices / np.linalg.norm(part.vertices, axis=1, keepdims=True)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert (np.einsum("ij,ij->i", normals, radial) > 0.99).all()


def test_a_bad_mtl_line_is_blamed_on_the_mtl(tmp_path):
    """A bad Kd names the MTL file, its line and the Kd, not the OBJ's mtllib line."""
    (tmp_path / "m.mtl").write_text("newmtl skin\nKd 0.8 zero 0.7\n")
    (tmp_path / "f.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl skin\nf 1 2 3\n")
    with pytest.raises(FaceFormatError) as info:
        read_mesh(tmp_path / "f.obj")
    assert info.value.path == str(tmp_path / "m.mtl") and info.value.line == 2 and "'Kd'" in info.value.reason


def test_obj_keeps_the_file_vertex_numbering_where_trimesh_renumbers(tmp_path):
    """Data made for a topology (ICT's landmarks and modes) index the file's v lines. Our parts
    keep them: the concatenated parts are the v lines in file order, an unused vertex included.
    trimesh, by default, drops the unused vertex and renumbers every later one; only with
    maintain_order does it keep the file's numbering, which must then equal ours."""
    import trimesh

    rng = np.random.default_rng(3)
    v = rng.normal(size=(8, 3)).round(4)
    lines = ["o a"] + [f"v {x} {y} {z}" for x, y, z in v[:5]] + ["f 4 3 2", "f 3 1 2"]  # v 5 is unused
    lines += ["o b"] + [f"v {x} {y} {z}" for x, y, z in v[5:]] + ["f 8 7 6"]
    path = tmp_path / "two.obj"
    path.write_text("\n".join(lines) + "\n")
    mesh = read_mesh(path)
    np.testing.assert_array_equal(np.concatenate([p.vertices for p in mesh.parts.values()]), v)
    np.testing.assert_array_equal(mesh.parts["b"].faces, [[2, 1, 0]])
    renumbered = np.concatenate([g.vertices for g in trimesh.load_scene(path, process=False).geometry.values()])
    assert len(renumbered) == 7 and np.array_equal(renumbered[5], v[6])  # file vertex 7 became 6
    kept = np.concatenate([g.vertices for g in trimesh.load_scene(path, process=False, maintain_order=True).geometry.values()])
    np.testing.assert_array_equal(kept, v)


def test_unknown_mesh_suffixes_name_every_known_one(tmp_path):
    (tmp_path / "f.xyz").write_text("")
    with pytest.raises(FaceFormatError, match=r"unknown face model format '\.xyz'.*\.wrl\.gz.*\.obj.*\.glb"):
        read_mesh(tmp_path / "f.xyz")
    face = FaceModel("tri", {"s": FacePart("s", "skin", np.eye(3), np.array([[0, 1, 2]]))}, {}, fapu=None)
    with pytest.raises(FaceFormatError, match=r"cannot write faces as '\.stl' \(expected \.obj, \.glb, \.gltf\)"):
        write_face(face, tmp_path / "f.stl")
