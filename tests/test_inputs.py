"""Every file a face loads is an input, and no output may be one of them (issue 28, group 1).

`say --face me.obj --wav me_texture.png` wrote the speech over the texture that me.mtl names,
exit 0; so did sheet -o and fit --fdp-out pointed at a texture or MTL, and at a VRML head's
ImageTexture. The readers record what they read (FaceModel.sources), and every command (and
`play` from Python) checks its outputs against all of it.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image

from fapplayer.cli import main

STREAMS = Path(__file__).resolve().parents[1] / "streams"

VRML = """#VRML V2.0 utf8
Shape {
  appearance Appearance { texture ImageTexture { url [ "head_texture.png" ] } }
  geometry IndexedFaceSet {
    coord Coordinate { point [ 0 0 0, 1 0 0, 0 1 0 ] }
    texCoord TextureCoordinate { point [ 0 0, 1 0, 0 1 ] }
    coordIndex [ 0, 1, 2, -1 ]
  }
}
"""


@pytest.fixture(scope="module")
def written_heads(tmp_path_factory):
    """The symmetric test head written as OBJ (+ MTL, texture PNG, JSON FDP) and as glTF (+ buffers): faces
    that play, so that a command that does not see their side files would write over them."""
    from fapplayer.face.io import write_face
    from fapplayer.heads.symmetric import symmetric_head

    folder = tmp_path_factory.mktemp("heads")
    face = symmetric_head()
    write_face(face, folder / "me.obj")
    write_face(face, folder / "g.gltf")
    return folder


@pytest.fixture
def obj_face(written_heads):
    return written_heads / "me.obj"


def own_targets(mesh: Path, folder: Path) -> Path:
    """A targets file that fits: three of the face's own feature points where they are."""
    from fapplayer.face.io import load_face

    face = load_face(mesh)
    targets = folder / "targets.json"
    targets.write_text(json.dumps({k: face.feature_point(k).tolist() for k in ("2.1", "9.3", "4.4")}))
    return targets


def refused(argv, capsys, *kept: Path) -> str:
    before = {p: p.read_bytes() for p in kept}
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, (code, err)
    for p, data in before.items():
        assert p.read_bytes() == data, f"{p} was written over"
    return err


def test_say_never_writes_over_the_faces_texture(obj_face, capsys, tmp_path):
    from fapplayer import speech

    if not speech.available():
        pytest.skip("eSpeak NG is not installed")
    texture, mtl = obj_face.with_name("me_0.png"), obj_face.with_name("me.mtl")
    err = refused(["say", "Hello", "--face", obj_face, "-o", tmp_path / "o.mp4", "--wav", texture, "--size", "64x48",
                   "--quiet"], capsys, texture)
    assert "texture me_0.png" in err
    refused(["say", "Hello", "--face", obj_face, "-o", tmp_path / "o.mp4", "--fap", mtl, "--size", "64x48", "--quiet"],
            capsys, mtl)
    assert list(tmp_path.iterdir()) == []


def test_sheet_and_fit_never_write_over_a_texture_or_an_mtl(obj_face, capsys, tmp_path):
    texture, mtl = obj_face.with_name("me_0.png"), obj_face.with_name("me.mtl")
    refused(["sheet", "--face", obj_face, "-o", texture, "--size", "40x48", "--quiet"], capsys, texture)
    targets = own_targets(obj_face, tmp_path)
    refused(["fit", targets, "--face", obj_face, "-o", tmp_path / "fitted.obj", "--fdp-out", mtl], capsys, mtl)
    refused(["fit", targets, "--face", obj_face, "-o", tmp_path / "fitted.glb", "--fdp-out", texture], capsys, texture)


def test_a_vrml_heads_image_texture_is_an_input(tmp_path, capsys):
    (tmp_path / "head.wrl").write_text(VRML)
    texture = tmp_path / "head_texture.png"
    Image.new("RGB", (8, 8), (10, 20, 30)).save(texture)
    refused(["sheet", "--face", tmp_path / "head.wrl", "-o", texture, "--quiet"], capsys, texture)
    from fapplayer.face.io import load_face

    assert ("texture head_texture.png", texture) in load_face(tmp_path / "head.wrl").sources


def test_a_gltfs_buffer_is_an_input(written_heads, tmp_path, capsys):
    mesh = written_heads / "g.gltf"
    buffers = [written_heads / b["uri"] for b in json.loads(mesh.read_text())["buffers"]]
    assert buffers and all(b.is_file() for b in buffers)
    targets = own_targets(mesh, tmp_path)
    refused(["fit", targets, "--face", mesh, "-o", tmp_path / "fitted.obj", "--fdp-out", buffers[0]], capsys, buffers[0])


def test_play_from_python_refuses_an_output_that_is_its_faces_file(obj_face, tmp_path):
    import shutil

    from fapplayer.errors import OutputError
    from fapplayer.face.io import load_face
    from fapplayer.play.player import play

    for name in ("me.obj", "me.fdp.json"):
        shutil.copy(obj_face.with_name(name), tmp_path / name)
    gif = tmp_path / "me_0.gif"
    Image.open(obj_face.with_name("me_0.png")).save(gif)
    (tmp_path / "me.mtl").write_text(obj_face.with_name("me.mtl").read_text().replace("me_0.png", "me_0.gif"))
    face = load_face(tmp_path / "me.obj")
    assert [p.name for _, p in face.sources] == ["me.obj", "me.fdp.json", "me.mtl", "me_0.gif"]
    before = gif.read_bytes()
    with pytest.raises(OutputError, match="is the input"):
        play(STREAMS / "expressions.fap", gif, face=face, size=(32, 24), progress=False)
    assert gif.read_bytes() == before


def test_fit_never_writes_over_another_fits_fdp_or_buffers(obj_face, tmp_path, capsys):
    """`fit -o me.glb` after `fit -o me.obj` wrote its me.fdp.json over the OBJ's (issue 28, group 9), and every
    .gltf shared trimesh's gltf_buffer_N.bin names: the second face written into a folder broke the first."""
    from fapplayer.face.io import load_face

    targets = own_targets(obj_face, tmp_path)
    out = tmp_path / "out"
    assert main(["fit", str(targets), "--face", str(obj_face), "-o", str(out / "me.obj")]) == 0
    fdp = out / "me.fdp.json"
    err = refused(["fit", targets, "--face", obj_face, "-o", out / "me.glb"], capsys, fdp)
    assert "me.obj" in err and not (out / "me.glb").exists()
    load_face(out / "me.obj")  # still loads with its own FDP
    assert main(["fit", str(targets), "--face", str(obj_face), "-o", str(out / "me.glb"), "--fdp-out",
                 str(out / "me.glb.fdp.json")]) == 0
    for name in ("a", "b"):
        assert main(["fit", str(targets), "--face", str(obj_face), "-o", str(out / f"{name}.gltf")]) == 0
    capsys.readouterr()
    a = load_face(out / "a.gltf")
    assert any(what.startswith("buffer") for what, _ in a.sources)
    assert all(p.name.startswith("a_") for what, p in a.sources if what.startswith("buffer"))
