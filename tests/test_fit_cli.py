"""`fapplayer fit`, and that load_face reads back exactly what fit writes."""
from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image
from test_fit import synthetic_head
from test_fit_photos import landmarks  # the same synthetic person

from fapplayer.cli import main
from fapplayer.face.io import load_face, write_face
from fapplayer.fit import fit_face


@pytest.fixture(scope="module")
def saved_head(tmp_path_factory):
    head = synthetic_head()
    head.parts["skin"].regions["upper_lip"] = np.array([1, 2, 3])
    folder = tmp_path_factory.mktemp("head")
    mesh, fdp = write_face(head, folder / "head.obj")
    return head, mesh, fdp


def _targets(head):
    return {k: (fp.position * [1.1, 1.0, 0.95] + [1, 2, 3]).tolist() for k, fp in head.feature_points.items()}


@pytest.mark.parametrize("suffix", [".glb", ".obj"])
def test_fit_writes_a_face_load_face_reads_back(tmp_path, saved_head, suffix, capsys):
    head, mesh, fdp = saved_head
    targets = _targets(head)
    (tmp_path / "t.json").write_text(json.dumps(targets))
    out = tmp_path / f"fitted{suffix}"
    assert main(["fit", str(tmp_path / "t.json"), "-o", str(out), "--face", str(mesh), "--fdp", str(fdp)]) == 0
    assert "fapplayer play" in capsys.readouterr().out
    face = load_face(out)  # finds fitted.fdp.json beside it
    assert set(face.feature_points) == set(targets)
    tolerance = 1e-9 if suffix == ".obj" else 1e-6  # glTF stores positions as float32
    expected = fit_face(load_face(mesh, fdp), targets)  # what the fit makes, read back as it was written
    for k, goal in targets.items():
        assert np.linalg.norm(face.feature_point(k) - goal) <= 0.01 * np.linalg.norm(goal), k
        assert np.linalg.norm(face.feature_point(k) - expected.feature_point(k)) <= tolerance * np.linalg.norm(goal), k
    assert {k: p.role for k, p in face.parts.items()} == {k: p.role for k, p in head.parts.items()}
    skin = face.parts["skin"]
    lip = skin.vertices[skin.regions["upper_lip"]]
    assert len(lip) >= 3
    assert not [w for w in face.warnings if "FAPU" in w]  # the FAPU written agree with the points


def test_fit_from_photos_textures_the_head(tmp_path, saved_head):
    head, mesh, fdp = saved_head
    _, front, side = landmarks(head)
    (tmp_path / "front.json").write_text(json.dumps({k: v.tolist() for k, v in front.items()}))
    (tmp_path / "side.json").write_text(json.dumps({"landmarks": {k: v.tolist() for k, v in side.items()}}))
    Image.new("RGB", (640, 480), (200, 150, 120)).save(tmp_path / "front.png")
    Image.new("RGB", (600, 400), (180, 140, 110)).save(tmp_path / "side.jpg")
    out = tmp_path / "me.glb"
    code = main(["fit", "-o", str(out), "--face", str(mesh), "--fdp", str(fdp),
                 "--front", str(tmp_path / "front.png"), "--front-landmarks", str(tmp_path / "front.json"),
                 "--side", str(tmp_path / "side.jpg"), "--side-landmarks", str(tmp_path / "side.json")])
    assert code == 0
    face = load_face(out)
    skin = face.parts["skin"]
    assert skin.texture is not None and skin.uv is not None
    colours = np.asarray(skin.texture, float).reshape(-1, 3)
    assert np.abs(colours.mean(axis=0) - [190, 145, 115]).max() < 15  # photo colours, not the flat grey


def test_fit_the_built_in_head(tmp_path):
    from fapplayer.heads import default_face

    generic = default_face()
    targets = {k: (fp.position * [1.05, 1.0, 1.0]).tolist() for k, fp in generic.feature_points.items()
               if k in ("2.1", "3.5", "3.6", "8.3", "8.4", "9.3", "10.1", "10.2", "11.1")}
    (tmp_path / "t.json").write_text(json.dumps({"feature_points": targets}))
    out = tmp_path / "me.glb"
    assert main(["fit", str(tmp_path / "t.json"), "-o", str(out), "--fdp-out", str(tmp_path / "me.json")]) == 0
    face = load_face(out, tmp_path / "me.json")
    assert len(face.feature_points) == len(generic.feature_points)
    for k, goal in targets.items():  # glTF stores positions as float32
        assert np.linalg.norm(face.feature_point(k) - goal) <= 1e-6 * np.linalg.norm(goal), k
    assert face.parts["skin"].regions.keys() == generic.parts["skin"].regions.keys()


@pytest.mark.parametrize("extra, message", [
    ([], "TARGETS.json (measured feature points) or --front PHOTO"),
    (["--side", "a.png"], "--side needs --front"),
    (["--front", "a.png"], "photo not found"),
    (["nope.json"], "nope.json: no such file"),
])
def test_fit_errors_are_one_line(tmp_path, capsys, extra, message):
    assert main(["fit", "-o", str(tmp_path / "x.glb"), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_targets_all_at_one_point_are_one_error_naming_the_file(tmp_path, capsys):
    from conftest import cli_error

    from fapplayer.heads import default_face

    # Nothing to align to (no size, no orientation): once an SVD that did not converge, exit 3.
    targets = tmp_path / "t.json"
    targets.write_text(json.dumps({k: [1.0, 2.0, 3.0] for k in default_face().feature_points}))
    err = cli_error(["fit", targets, "-o", tmp_path / "x.obj"], capsys)
    assert f"{targets}: expected targets spread over a face, found all 84 at one point (1, 2, 3)" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.json"]


def _litert():
    try:
        import ai_edge_litert  # noqa: F401
    except ImportError:
        pytest.skip("the photos extra (ai-edge-litert) is not installed: pip install 'fapplayer[photos]'")


def _astronaut(tmp_path, two=False):
    from skimage import data

    image = data.astronaut()
    if two:  # two faces side by side, each big enough for the detector
        face = image[10:250, 130:370]
        image = np.concatenate([face, face], axis=1)
    path = tmp_path / ("two.png" if two else "astronaut.png")
    Image.fromarray(image).save(path)
    return path


def test_fit_finds_the_points_on_a_front_photo_and_writes_them(tmp_path, capsys):
    _litert()
    photo = _astronaut(tmp_path)
    out = tmp_path / "me.glb"
    assert main(["fit", "--front", str(photo), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "front photo: 45 points found" in printed and "from the identity prior" in printed
    found = json.loads((tmp_path / "me.front.json").read_text())
    assert set(found["landmarks"]) >= {"3.5", "3.6", "9.3", "8.3", "8.4"} and found["score"] > 0.5
    face = load_face(out)
    assert face.parts["skin"].texture is not None
    # given back as an override, the same points give the same head, and the file is not rewritten
    again = tmp_path / "again.glb"
    assert main(["fit", "--front", str(photo), "--front-landmarks", str(tmp_path / "me.front.json"),
                 "-o", str(again)]) == 0
    assert not (tmp_path / "again.front.json").exists()
    np.testing.assert_allclose(load_face(again).feature_point("9.3"), face.feature_point("9.3"), atol=1e-3)


@pytest.mark.parametrize("what, message", [("blank", "found no face"), ("two", "expected one face, found 2")])
def test_a_photo_without_one_face_is_one_error_line(tmp_path, capsys, what, message):
    _litert()
    if what == "blank":
        photo = tmp_path / "blank.png"
        Image.new("RGB", (320, 240), (90, 120, 160)).save(photo)
    else:
        photo = _astronaut(tmp_path, two=True)
    assert main(["fit", "--front", str(photo), "-o", str(tmp_path / "x.glb")]) == 2
    err = capsys.readouterr().err
    assert message in err and str(photo) in err and err.count("\n") == 1
    assert not (tmp_path / "x.glb").exists() and not (tmp_path / "x.front.json").exists()


def test_a_turned_face_is_refused(tmp_path, capsys):
    _litert()
    from skimage import data

    photo = tmp_path / "camera.png"
    Image.fromarray(data.camera()).convert("RGB").save(photo)  # the detector finds a face turned about 48 degrees
    assert main(["fit", "--front", str(photo), "-o", str(tmp_path / "x.glb")]) == 2
    err = capsys.readouterr().err
    assert "turned about" in err and err.count("\n") == 1


def test_without_the_extra_fit_says_what_to_install(tmp_path, capsys, monkeypatch):
    import builtins

    from fapplayer.fit import landmarks

    real_import = builtins.__import__

    def no_litert(name, *args, **kwargs):
        if name.startswith("ai_edge_litert"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_litert)
    landmarks.default_landmarker.cache_clear()
    photo = tmp_path / "p.png"
    Image.new("RGB", (64, 64)).save(photo)
    assert main(["fit", "--front", str(photo), "-o", str(tmp_path / "x.glb")]) == 2
    err = capsys.readouterr().err
    assert "pip install 'fapplayer[photos]'" in err and err.count("\n") == 1
    landmarks.default_landmarker.cache_clear()
