"""Mutated face files (VRML, OBJ, JSON FDP) either load or raise FaceFormatError: never another
exception, never a numpy warning, never a long run (issue 16). In the style of test_stream_fuzz."""
from __future__ import annotations

import random
import time
import warnings

import numpy as np
import pytest
from conftest import SHARED
from test_stream_fuzz import mutate_bytes, mutate_tokens

from fapplayer.errors import FaceFormatError, FapplayerError
from fapplayer.face.io import load_face
from fapplayer.face.io.fdpjson import read_fdp_json
from fapplayer.face.io.obj import read_obj
from fapplayer.face.io.vrml import read_vrml

# A small scene with every construct the reader takes: transforms, DEF/USE, materials,
# texture coordinates with their own index, normals, polygons, scene furniture.
OWN_VRML = b"""#VRML V2.0 utf8
# a test scene
WorldInfo { title "fuzz" info [ "a", "b" ] }
Viewpoint { position 0 0 10 description "front" }
DEF Head Transform {
  translation 0 1.5 0  rotation 0 1 0 0.3  scale 1 1.2 1  center 0 0.1 0  scaleOrientation 1 0 0 0.1
  children [
    DEF Skin Shape {
      appearance Appearance { material Material { diffuseColor 0.8 0.6 0.5 transparency 0.1 shininess 0.2 } }
      geometry DEF SkinFaces IndexedFaceSet {
        coord DEF SkinCoords Coordinate { point [ 0 0 0, 1 0 0, 1 1 0, 0 1 0, 0.5 0.5 1, 0.5 0.5 -1 ] }
        coordIndex [ 0 1 2 3 -1, 0 1 4 -1, 1 2 4 -1, 2 3 4 -1, 3 0 4 -1, 0 1 5 -1 ]
        texCoord TextureCoordinate { point [ 0 0, 1 0, 1 1, 0 1, 0.5 0.5, 0.5 0.2 ] }
        texCoordIndex [ 0 1 2 3 -1, 0 1 4 -1, 1 2 4 -1, 2 3 4 -1, 3 0 4 -1, 0 1 5 -1 ]
        normal Normal { vector [ 0 0 1, 0 0 1 ] } normalPerVertex FALSE
        ccw TRUE solid FALSE creaseAngle 0.5
      }
    }
    Transform { translation 2 0 0 children [ USE Skin ] }
    Group { children [
      Shape { geometry IndexedFaceSet { coord Coordinate { point [ 0 0 0, 0 1 0, 1 0 0 ] } coordIndex [ 0, 1, 2, -1 ] ccw FALSE } }
    ] }
  ]
}
"""
JSON_TOKENS = ["[", "]", "{", "}", ",", ":", "true", "null", "1e999", "NaN", "Infinity", "-", '"2.1"', '"part"',
               "0", "-1", "1.5", "9" * 40, '"vertex"', '""', "[[[[", "]]]]"]


def _small_face():
    import trimesh

    from fapplayer.face import FaceModel, FacePart, FeaturePoint
    from fapplayer.mpeg4.fapu import Fapu

    ball = trimesh.creation.icosphere(subdivisions=1)
    skin = FacePart("skin", "skin", np.asarray(ball.vertices) * [70.0, 95.0, 80.0], ball.faces,
                    uv=np.asarray(ball.vertices)[:, :2] * 0.5 + 0.5)
    eye = FacePart("eye_left", "left_eye", np.asarray(ball.vertices) * 10 + [30, 40, 60], ball.faces)
    points = {fp: FeaturePoint(fp, skin.vertices[v].copy(), "skin", v) for fp, v in (("2.1", 0), ("9.3", 5), ("3.5", 7))}
    points["11.4"] = FeaturePoint("11.4", np.array([0.0, 120.0, 0.0]))
    return FaceModel("fuzz", {"skin": skin, "eye_left": eye}, points, Fapu(1, 1, 1, 1, 1), "file")


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    from fapplayer.face.io import write_face

    folder = tmp_path_factory.mktemp("fuzz-originals")
    mesh, fdp = write_face(_small_face(), folder / "face.obj")
    out = {"vrml": [OWN_VRML], "obj": [mesh.read_bytes()], "json": [fdp.read_bytes()], "mesh": mesh}
    song = SHARED / "faces" / "song" / "song.WRL"
    if song.is_file():  # the real head: its first shapes (a whole mutated copy would be slow to read)
        text = song.read_bytes()
        out["vrml"].append(text[: text.find(b"Shape", 60_000)])
    return out


def _mutate(rng, data: bytes, kind: str) -> bytes:
    if kind == "bytes":
        return mutate_bytes(rng, data)
    if kind == "json tokens":
        text = data.decode("latin-1")
        for _ in range(rng.randint(1, 3)):
            i = rng.randrange(len(text) + 1)
            text = text[:i] + rng.choice(JSON_TOKENS) + text[i + rng.choice([0, 0, 1, 3]):]
        return text.encode("latin-1")
    return mutate_tokens(rng, data)


def _check(read, path, data: bytes, allowed=FaceFormatError) -> bool:
    path.write_bytes(data)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy warning would be a bug of ours too
        try:
            read(path)
            ok = True
        except allowed as e:
            assert e.reason and "\n" not in e.user_message()
            ok = False
    assert time.perf_counter() - t0 < 5, f"{path.name} took {time.perf_counter() - t0:.1f} s"
    return ok


CASES = {
    "vrml": (read_vrml, "x.wrl", ["bytes", "tokens"], 250),
    "obj": (read_obj, "x.obj", ["bytes", "tokens"], 250),
    "json": (read_fdp_json, "x.fdp.json", ["bytes", "json tokens"], 400),
}


@pytest.mark.parametrize("fmt", sorted(CASES))
def test_fuzzed_face_files_read_or_raise_face_format_error(tmp_path, originals, fmt):
    read, name, kinds, n = CASES[fmt]
    rng = random.Random(20261217)
    loaded = refused = 0
    t0 = time.perf_counter()
    for _ in range(n):
        kind = rng.choice(kinds)
        if _check(read, tmp_path / name, _mutate(rng, rng.choice(originals[fmt]), kind)):
            loaded += 1
        else:
            refused += 1
    assert loaded and refused, (loaded, refused)  # the mutations reach both outcomes
    assert time.perf_counter() - t0 < 120


def test_fuzzed_fdp_files_attach_or_raise_our_error(tmp_path, originals):
    """A mutated FDP attached to its mesh: any failure is one of ours (a vertex out of range...)."""
    rng = random.Random(5)
    mesh = originals["mesh"]
    for _ in range(150):
        data = _mutate(rng, originals["json"][0], rng.choice(["bytes", "json tokens"]))
        _check(lambda p: load_face(mesh, p), tmp_path / "x.fdp.json", data, allowed=FapplayerError)
