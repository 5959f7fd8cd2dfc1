"""Hostile face files are refused with one clear error: deep nesting, DEF/USE cycles and bombs,
non-finite numbers (issue 16, groups 6-8)."""
from __future__ import annotations

import pytest

from fapplayer.errors import FaceFormatError
from fapplayer.face.io import load_face
from fapplayer.face.io.fdpjson import read_fdp_json
from fapplayer.fit import read_targets

TRIANGLE = "Shape { geometry IndexedFaceSet { coord Coordinate { point [0 0 0, 1 0 0, 0 1 0] } coordIndex [0 1 2 -1] } }"


def _wrl(tmp_path, body: str, name="x.wrl"):
    p = tmp_path / name
    p.write_text("#VRML V2.0 utf8\n" + body + "\n")
    return p


def test_vrml_nested_20000_deep(tmp_path):
    p = _wrl(tmp_path, "Transform { children [ " * 20000 + TRIANGLE + " ] }" * 20000)
    with pytest.raises(FaceFormatError, match="nested more than 100 deep") as e:
        load_face(p)
    assert e.value.line == 1 + 1 and str(p) in str(e.value)


def test_vrml_def_use_cycle(tmp_path):
    p = _wrl(tmp_path, "DEF A Transform { children [ USE A ] }")
    with pytest.raises(FaceFormatError, match="USE A inside the node A itself"):
        load_face(p)


@pytest.mark.parametrize("reader", [read_fdp_json, read_targets])
def test_json_nested_50000_deep(tmp_path, reader):
    p = tmp_path / "deep.json"
    p.write_text('{"feature_points": {"2.1": ' + "[" * 50000 + "]" * 50000 + "}}")
    with pytest.raises(FaceFormatError, match="nested too deeply"):
        reader(p)


def _bomb(levels: int) -> str:
    lines = ["DEF L0 Transform { children [ " + TRIANGLE + " ] }"]
    for k in range(1, levels + 1):
        lines.append(f"DEF L{k} Transform {{ children [ USE L{k - 1} USE L{k - 1} ] }}")
    return "\n".join(lines)


def test_vrml_def_use_bomb_is_measured_before_it_is_expanded(tmp_path):
    import time

    p = _wrl(tmp_path, _bomb(14))
    t0 = time.perf_counter()
    with pytest.raises(FaceFormatError, match="expands .* to 32,767 shapes and 98,301 vertices"):
        load_face(p)
    huge = _wrl(tmp_path, _bomb(90), "huge.wrl")
    with pytest.raises(FaceFormatError, match="about 10\\^27 shapes"):
        load_face(huge)
    chain = _wrl(tmp_path, "\n".join(["DEF L0 Transform { children [ " + TRIANGLE + " ] }"]
                                     + [f"DEF L{k} Transform {{ children [ USE L{k - 1} ] }}" for k in range(1, 3000)]),
                 "chain.wrl")
    with pytest.raises(FaceFormatError, match="more than 100 levels deep once DEF/USE is expanded"):
        load_face(chain)
    assert time.perf_counter() - t0 < 10
    small = _wrl(tmp_path, _bomb(3), "small.wrl")  # an ordinary instanced scene
    assert len(load_face(small).parts) == 15  # 1 + 2 + 4 + 8 placed triangles


@pytest.mark.parametrize("values", ["inf 0 0", "nan nan nan", "0 -inf 1e999"])
def test_obj_non_finite_vertex_names_file_line_and_value(tmp_path, values, recwarn):
    p = tmp_path / "f.obj"
    p.write_text(f"v 0 0 0\nv 1 0 0\nv {values}\nf 1 2 3\n")
    with pytest.raises(FaceFormatError) as e:
        load_face(p)
    assert e.value.path == str(p) and e.value.line == 3 and repr(values) in e.value.reason
    assert not [w for w in recwarn if "numpy" in str(w.filename) or issubclass(w.category, RuntimeWarning)]


def test_vrml_non_finite_coordinate_names_file_line_and_value(tmp_path):
    p = _wrl(tmp_path, "Shape { geometry IndexedFaceSet {\n coord Coordinate { point [0 0 0,\n 1 0 0,\n nan 1 0] }\n"
                       " coordIndex [0 1 2 -1] } }")
    with pytest.raises(FaceFormatError, match="Coordinate.point: expected finite numbers, found 'nan'") as e:
        load_face(p)
    assert e.value.line == 5
    t = _wrl(tmp_path, "Transform { translation 0 inf 0 children [ " + TRIANGLE + " ] }", "t.wrl")
    with pytest.raises(FaceFormatError, match="Transform.translation: expected finite numbers, found 'inf'"):
        load_face(t)
    n = _wrl(tmp_path, "Shape { geometry IndexedFaceSet { coord Coordinate { point [0 0 0, 1 0 0, 0 1 0] }"
                       " normal Normal { vector [nan nan nan] } coordIndex [0 1 2 -1] } }", "n.wrl")
    load_face(n)  # normals are read and ignored, so a degenerate one some exporters write is harmless


def test_ply_non_finite_vertex_and_transform_overflow(tmp_path):
    p = tmp_path / "f.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                 "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 nan 0\n3 0 1 2\n")
    with pytest.raises(FaceFormatError, match="vertex 2 is not finite"):
        load_face(p)
    big = _wrl(tmp_path, "Transform { scale 1e300 1e300 1e300 children [ Transform { scale 1e300 1 1 children [ "
               + TRIANGLE + " ] } ] }", "big.wrl")
    with pytest.raises(FaceFormatError, match="is not finite"):
        load_face(big)
