"""The VRML97 subset reader: geometry, transforms, textures, and clear errors for the rest."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from fapplayer.errors import FaceFormatError
from fapplayer.face.io import load_face
from fapplayer.face.io.vrml import read_vrml

QUAD = """#VRML V2.0 utf8
# a comment
DEF outer Transform {
  translation 1 2 3
  rotation 0 0 1 1.5707963267948966
  scale 2 2 2
  children [
    DEF inner Transform { translation 10 0 0 children [
      Shape {
        appearance Appearance {
          material Material { diffuseColor 1 0 0 transparency 0.25 }
          texture ImageTexture { url [ "missing.png" "tex.png" ] }
        }
        geometry DEF quad-FACES IndexedFaceSet {
          ccw TRUE solid FALSE
          coord DEF quad-COORD Coordinate { point [ 0 0 0, 1 0 0, 1 1 0, 0 1 0 ] }
          texCoord TextureCoordinate { point [ 0 0, 1 0, 1 1, 0 1, 0.5 0.5 ] }
          coordIndex [ 0, 1, 2, 3, -1 ]
          texCoordIndex [ 4, 1, 2, 3, -1 ]
        }
      }
    ] }
  ]
}
"""


def _write(tmp_path, text, name="m.wrl"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture
def quad(tmp_path):
    Image.new("RGB", (4, 2), (0, 255, 0)).save(tmp_path / "tex.png")
    return read_vrml(_write(tmp_path, QUAD))


def test_polygon_fan_and_per_corner_uvs(quad):
    part = quad.parts["inner"]
    np.testing.assert_array_equal(part.faces, [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(part.uv_faces, [[4, 1, 2], [4, 2, 3]])
    arrays = part.render_arrays()  # vertex 0 carries uv 4, the others their own
    assert len(arrays.vertex_index) == 4
    assert part.texture.size == (4, 2) and part.color == (1.0, 0.0, 0.0, 0.75)


def test_nested_transforms_are_applied(quad):
    v = quad.parts["inner"].vertices
    # inner moves x by 10, outer scales by 2, turns 90 degrees about z, then translates (1, 2, 3)
    np.testing.assert_allclose(v[0], [1 + 0, 2 + 20, 3], atol=1e-12)
    np.testing.assert_allclose(v[1], [1 + 0, 2 + 22, 3], atol=1e-12)
    np.testing.assert_allclose(v[3], [1 - 2, 2 + 20, 3], atol=1e-12)


def test_aliases_name_the_geometry(quad):
    assert quad.part_name("quad-FACES") == "inner" and quad.part_name("quad-COORD") == "inner"


def test_use_shares_nodes_and_ccw_false_flips(tmp_path):
    text = """#VRML V2.0 utf8
Shape { geometry DEF a IndexedFaceSet { coord DEF c Coordinate { point [0 0 0 1 0 0 0 1 0] } coordIndex [0 1 2] } }
DEF second Shape { geometry IndexedFaceSet { ccw FALSE coord USE c coordIndex [0 1 2 -1] } }
Viewpoint { position 0 0 10 description "skipped [ with brackets ]" }
"""
    mesh = read_vrml(_write(tmp_path, text))
    assert list(mesh.parts) == ["a", "second"]
    np.testing.assert_array_equal(mesh.parts["a"].faces, [[0, 1, 2]])
    np.testing.assert_array_equal(mesh.parts["second"].faces, [[2, 1, 0]])
    assert mesh.parts["second"].uv is None


def test_missing_texture_falls_back_to_colour_with_a_warning(tmp_path):
    face = load_face(_write(tmp_path, QUAD))
    part = face.parts["inner"]
    assert part.texture is None and part.color[:3] == (1.0, 0.0, 0.0)
    assert any("not found" in w and "missing.png" in w for w in face.warnings)


def test_unreadable_texture_is_an_error(tmp_path):
    (tmp_path / "missing.png").write_bytes(b"not an image at all")
    with pytest.raises(FaceFormatError, match="missing.png.*cannot be read"):
        read_vrml(_write(tmp_path, QUAD))


@pytest.mark.parametrize("body, line, message", [
    ("Shape { geometry Sphere { radius 1 } }", 2, "node type Sphere is not supported"),
    ("Shape { geometry IndexedFaceSet { colorIndex [0] } }", 2, "field 'colorIndex' of IndexedFaceSet is not supported"),
    ("Shape { geometry IndexedFaceSet { coord Coordinate { point [0 0 0, 1 x 0] } } }", 2, "expected numbers, found 'x'"),
    ("Shape { geometry IndexedFaceSet { coord Coordinate { point [0 0 0 1 0] } } }", 2, "multiple of 3"),
    ("Shape {\n geometry IndexedFaceSet { coord Coordinate { point [0 0 0 1 0 0 0 1 0] }\n coordIndex [0 1 5] } }", 4,
     "coordIndex 5 is out of range"),
    ("Shape { geometry IndexedFaceSet { coord USE nothing } }", 2, "USE nothing: no node was DEFined"),
    ("Shape { geometry IndexedFaceSet { coord Coordinate { point [0 0 0 1 0 0 0 1 0] } coordIndex [0 1 2 -1]\n"
     " texCoord TextureCoordinate { point [0 0] } texCoordIndex [0 0 0 0 -1] } }", 3, "same polygons"),
    ("Shape { appearance Material { } }", 2, "Material is not supported as appearance"),
    ("PROTO Foo [ ] { }", 2, "PROTO is not supported"),
    ("Shape { geometry IndexedFaceSet { ccw maybe } }", 2, "expected TRUE or FALSE, found 'maybe'"),
    ("Transform { children [ Shape { } ", 2, "found the end of the file"),
])
def test_errors_name_file_line_and_what(tmp_path, body, line, message):
    path = _write(tmp_path, "#VRML V2.0 utf8\n" + body + "\n")
    with pytest.raises(FaceFormatError, match=message) as info:
        read_vrml(path)
    assert info.value.path == str(path)
    if "end of the file" not in message:
        assert info.value.line == line


def test_not_vrml97(tmp_path):
    with pytest.raises(FaceFormatError, match="VRML97 header") as info:
        read_vrml(_write(tmp_path, "#VRML V1.0 ascii\nSeparator { }\n"))
    assert info.value.line == 1


def test_texcoord_without_index_and_degenerate_polygons(tmp_path):
    text = """#VRML V2.0 utf8
Group { children [
  DEF tri Shape { geometry IndexedFaceSet {
    coord Coordinate { point [0 0 0, 1 0 0, 0 1 0, 1 1 0] }
    texCoord TextureCoordinate { point [0 0, 1 0, 0 1, 1 1] }
    coordIndex [0 1 2 -1 1 3 -1 1 3 2] } }
] }
"""
    mesh = read_vrml(_write(tmp_path, text))
    part = mesh.parts["tri"]
    np.testing.assert_array_equal(part.faces, [[0, 1, 2], [1, 3, 2]])  # the 2-corner polygon is dropped
    np.testing.assert_array_equal(part.uv_faces, part.faces)  # texCoord indexed by coordIndex
    assert len(mesh.warnings) == 1 and "fewer than 3 corners" in mesh.warnings[0]


def test_a_face_without_fdp_loads_but_cannot_animate(tmp_path):
    face = load_face(_write(tmp_path, QUAD.replace('"missing.png" ', "")))
    assert face.feature_points == {}
    assert any("no FDP file" in w for w in face.warnings)
    assert any("estimated" in w for w in face.warnings) and face.fapu.ES > 0


def test_animating_a_face_without_feature_points_is_a_clear_error(tmp_path):
    from fapplayer.animate import Animator
    from fapplayer.errors import MissingFeaturePointsError

    face = load_face(_write(tmp_path, QUAD.replace('"missing.png" ', "")))
    with pytest.raises(MissingFeaturePointsError, match="no MPEG-4 feature points.*--fdp"):
        Animator(face)


@pytest.mark.parametrize("name", ["m.wrz", "m.wrl.gz", "m.wrl"])
def test_gzipped_vrml_reads_like_the_plain_file_and_finds_its_fdp(tmp_path, name):
    import gzip
    import json

    plain = read_vrml(_write(tmp_path, QUAD.replace('"missing.png" ', "")))
    packed = tmp_path / "z" / name
    packed.parent.mkdir()
    packed.write_bytes(gzip.compress(QUAD.replace('"missing.png" ', "").encode()))
    (packed.parent / "m.fdp.json").write_text(json.dumps({"feature_points": {"2.1": {"part": "quad-FACES", "vertex": 0}}}))
    mesh = read_vrml(packed)
    assert list(mesh.parts) == list(plain.parts)
    np.testing.assert_array_equal(mesh.parts["inner"].vertices, plain.parts["inner"].vertices)
    face = load_face(packed)  # through the suffix table, the FDP beside it found by the right stem
    assert "2.1" in face.feature_points


def test_a_broken_gzip_is_a_format_error(tmp_path):
    path = tmp_path / "m.wrz"
    path.write_bytes(b"\x1f\x8b\x08\x00garbage")
    with pytest.raises(FaceFormatError, match="cannot unpack the gzipped VRML"):
        read_vrml(path)
