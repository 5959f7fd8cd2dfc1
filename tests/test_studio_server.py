"""The personalisation page's server without a browser: 127.0.0.1 and its own files only, posts
from its own page only, bad points one error line; a fit's preview agrees with the fit it shows
(vertices, photo pixels, influence, drag maps); `fit --interactive` refuses to save over an
input and serves until Ctrl-C."""
from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_fit import synthetic_head
from test_web_server import request

from conftest import source_env


def person(p: np.ndarray) -> np.ndarray:
    """Someone a little wider and longer-faced than the synthetic head, in its frame."""
    return np.asarray(p, float) * [1.05, 1.08, 1.0]


def front_px(p: np.ndarray) -> np.ndarray:
    """Orthographic front photo: the face's left to the right, up up."""
    return np.array([320 + 2.0 * p[0], 240 - 2.0 * p[1]])


def side_px(p: np.ndarray) -> np.ndarray:
    """Orthographic side photo at another scale, the face looking to the photo's left."""
    return np.array([300 - 1.6 * p[2], 200 - 1.6 * p[1]])


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    from fapplayer.fit.personalise import FitOutputs
    from fapplayer.web.studio import Studio, StudioServer

    face = synthetic_head()
    folder = tmp_path_factory.mktemp("studio")
    real = {k: person(fp.position) for k, fp in face.feature_points.items()}
    from fapplayer.fit.personalise import find_points, given_points

    images, points = {}, {}
    for view, pixels, size in (("front", front_px, (640, 480)), ("side", side_px, (600, 400))):
        images[view] = Image.new("RGB", size, (200, 180, 160))
        points[view] = {k: pixels(p) for k, p in real.items() if view == "front" or abs(p[0]) < 30}
    photos = find_points(images["front"], images["side"], front_given=given_points(points["front"]),
                         side_given=given_points(points["side"]))
    session = Studio(face, photos, {"front": folder / "front.png", "side": folder / "side.png"},
                     FitOutputs.beside(folder / "me.glb", None, ["front", "side"]))
    server = StudioServer(session)
    server.start()
    yield session, server
    server.shutdown()
    server.server_close()


def test_serves_the_page_the_session_the_photos_and_the_head(studio):
    session, server = studio
    status, page = request(server, "GET", "/")
    assert status == 200 and b"static/studio.js" in page and b'type="importmap"' in page
    status, data = request(server, "GET", "/session.json")
    info = json.loads(data)
    assert status == 200 and set(info["photos"]) == {"front", "side"}
    assert info["photos"]["front"]["width"] == 640
    assert info["points"]["front"].keys() == session.photos["front"].points.points.keys()
    assert info["outputs"]["points"]["side"].endswith("me.side.json") and info["outputs"]["fdp"].endswith("me.fdp.json")
    assert request(server, "GET", "/photo/front.jpg")[1][:3] == b"\xff\xd8\xff"
    mask = Image.open(io.BytesIO(request(server, "GET", "/mask/side.png")[1]))
    assert mask.size == (600, 400) and mask.mode == "L"
    from fapplayer.web.preview import unpack

    header, arrays = unpack(request(server, "GET", "/topology.bin")[1])
    assert [p["name"] for p in header["parts"]] == ["skin", "eye_left", "eye_right"] and header["parts"][0]["photo"]
    np.testing.assert_array_equal(arrays["skin.faces"], session.face.parts["skin"].faces)


def test_the_mask_shown_is_the_weight_the_texture_gives(studio):
    """The page previews the blend Save writes: the same feathering of the photo's mask."""
    from dataclasses import replace

    from fapplayer.fit.texture import photo_weight

    photo = studio[0].photos["side"]
    mask = np.zeros((400, 600), bool)
    mask[60:340, 150:450] = True  # a face region far smaller than the photo
    shown = Image.open(io.BytesIO(replace(photo, mask=mask).mask_png()))
    weight = photo_weight(mask)
    assert 0 < weight[200, 160] < 1  # feathered inside its edge
    np.testing.assert_allclose(np.asarray(shown) / 255.0, weight, atol=0.5 / 255)


@pytest.mark.parametrize("path", ["/photo/../studio.py", "/photo/top.jpg", "/mask/front.jpg", "/texture/skin.png",
                                  "/texture/../../x.png", "/saved.glb", "/static/../studio.py", "/me.glb",
                                  "/front.png"])
def test_serves_nothing_else(studio, path):
    # the photos are served re-encoded by view, never by name; the saved mesh only once saved
    assert request(studio[1], "GET", path)[0] == 404


def test_refuses_other_hosts_and_posts_from_other_pages(studio):
    server = studio[1]
    assert request(server, "GET", "/session.json", host="attacker.example")[0] == 403
    points = json.dumps(studio[0].start_points()).encode()
    for headers in ({"Origin": "http://attacker.example"}, {"Origin": "null"}, {"Sec-Fetch-Site": "cross-site"},
                    {"Origin": f"http://127.0.0.1:{server.server_address[1] + 1}"}):
        status, body = request(server, "POST", "/save", points, headers=headers)
        assert status == 403 and body.startswith(b"error:"), headers
    assert not studio[0].outputs.mesh.exists()


@pytest.mark.parametrize("body, message", [
    (b"{", "expected the points as JSON"),
    (b"[]", "expected the points as a JSON object, found list"),
    (b'{"front": {"3.5": [1, "x"]}}', "front photo, point 3.5: expected [u, v] in pixels"),
    (b'{"front": {"3.5": [1, NaN]}}', "front photo, point 3.5: expected [u, v] in pixels"),
    (b'{"front": {"3.5": [1, 1000000000000000000000000000000]}}', "front photo, point 3.5: expected [u, v]"),
    (b"[" * 100000 + b"]" * 100000, "expected the points as plain JSON"),
    (b'{"front": {"13.5": [1, 2]}}', "expected an MPEG-4 feature point"),
    (b'{"front": {}, "back": {}}', "found back"),
    (b'{"front": {"3.5": [1, 2]}, "side": {}}', "fitting needs at least 3"),
])
def test_bad_points_are_one_error_line(studio, body, message):
    status, data = request(studio[1], "POST", "/fit", body)
    text = data.decode()
    assert status == 400 and text.startswith("error: ") and message in text and text.count("\n") == 1, text
    assert not studio[0].outputs.mesh.exists()


def test_a_fits_preview_is_the_fit(studio):
    from fapplayer.web.preview import unpack

    session, server = studio
    points = session.start_points()
    points["front"]["9.3"][0] += 4.0
    status, data = request(server, "POST", "/fit", json.dumps(points).encode())
    assert status == 200
    header, arrays = unpack(data)
    fitted = session.fit(points)[0]
    vertices = session.topology.stacked(fitted.face)
    np.testing.assert_allclose(arrays["positions"], vertices, atol=1e-4)
    np.testing.assert_allclose(arrays["front_pixels"], fitted.pair.front(vertices), atol=1e-3)
    np.testing.assert_allclose(arrays["side_pixels"], fitted.pair.side(vertices), atol=1e-3)
    assert header["points"]["front"]["9.3"] == points["front"]["9.3"]
    assert set(header["controls"]) == set(fitted.measured)
    # a control's influence is 1 on its own vertex (and each vertex's weights are at most 1 in all)
    start, rows, weights = arrays["influence_start"], arrays["influence_rows"], arrays["influence_weights"]
    nose = header["controls"]["9.3"]
    column = slice(start[nose["column"]], start[nose["column"] + 1])
    vertex = int(arrays["feature_point_vertex"][header["feature_point_ids"].index("9.3")])
    assert weights[column][rows[column] == vertex] == pytest.approx([1.0], abs=1e-5)
    total = np.bincount(rows, weights, minlength=len(vertices))
    assert total.max() <= 1 + 1e-5 and total.min() >= -1e-5
    # a drag on the front photo moves the point's image there by the drag, and not across the side photo
    j, drag = {v: np.array(m) for v, m in nose["jacobian"].items()}, {v: np.array(m) for v, m in nose["drag"].items()}
    np.testing.assert_allclose(j["front"] @ drag["front"], np.eye(2), atol=1e-6)
    np.testing.assert_allclose(j["side"][0] @ drag["front"], [0, 0], atol=1e-6)
    np.testing.assert_allclose(j["side"] @ drag["side"], np.eye(2), atol=1e-6)
    np.testing.assert_allclose(j["front"][0] @ drag["side"], [0, 0], atol=1e-6)


def test_save_writes_every_output_and_says_what_moved(studio):
    session, server = studio
    points = session.start_points()
    points["front"]["2.1"][1] += 3.0
    del points["side"]["2.1"]
    status, data = request(server, "POST", "/save", json.dumps(points).encode())
    assert status == 200, data
    result = json.loads(data)
    outputs = session.outputs
    assert result["written"] == [str(outputs.mesh), str(outputs.files()["--fdp-out"]), str(outputs.points["front"]),
                                 str(outputs.points["side"])]
    assert result["moved"] == {"front": ["2.1"], "side": []}
    saved = json.loads(outputs.points["side"].read_text())
    assert "2.1" not in saved["landmarks"] and saved["landmarks"].keys() == points["side"].keys()
    assert json.loads(outputs.points["front"].read_text())["confidence"]["2.1"] == "moved"
    assert request(server, "GET", "/saved.glb")[1] == outputs.mesh.read_bytes()
    assert not session.unsaved()
    request(server, "POST", "/fit", json.dumps(session.start_points()).encode())
    assert session.unsaved()


def _landmark_files(tmp_path):
    head = synthetic_head()
    real = {k: person(fp.position) for k, fp in head.feature_points.items()}
    Image.new("RGB", (640, 480), (200, 180, 160)).save(tmp_path / "front.png")
    (tmp_path / "me.front.json").write_text(json.dumps({k: front_px(p).tolist() for k, p in real.items()}))
    return head


def test_interactive_refuses_an_output_that_is_an_input(tmp_path, capsys):
    from conftest import cli_error

    _landmark_files(tmp_path)
    before = (tmp_path / "me.front.json").read_text()
    err = cli_error(["fit", "--interactive", "--front", tmp_path / "front.png", "--front-landmarks",
                     tmp_path / "me.front.json", "-o", tmp_path / "me.glb", "--no-browser"], capsys)
    assert "is the input --front-landmarks" in err
    assert (tmp_path / "me.front.json").read_text() == before and not (tmp_path / "me.glb").exists()
    err = cli_error(["fit", "--interactive", tmp_path / "me.front.json", "-o", tmp_path / "x.glb"], capsys)
    assert "--interactive adjusts points on photos" in err and "not TARGETS.json" in err


@contextmanager
def interactive_fit(tmp_path: Path):
    """`fapplayer fit --interactive` serving a saved head and given points from `tmp_path`:
    (the process, its page's URL, the first line it printed); killed if a test left it running."""
    from fapplayer.face.io import write_face

    write_face(_landmark_files(tmp_path), tmp_path / "head.glb")
    os.rename(tmp_path / "me.front.json", tmp_path / "given.json")
    proc = subprocess.Popen([sys.executable, "-m", "fapplayer", "fit", "--interactive", "--no-browser",
                             "--face", "head.glb", "--front", "front.png", "--front-landmarks", "given.json",
                             "-o", "me.glb"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=source_env(), cwd=tmp_path)
    try:
        first = proc.stdout.readline()
        url = next(word for word in proc.stdout.readline().split() if word.startswith("http://"))
        yield proc, url, first
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_interactive_serves_until_ctrl_c(tmp_path):
    import urllib.request

    with interactive_fit(tmp_path) as (proc, url, first):
        assert first.startswith("front photo: ") and url.startswith("http://127.0.0.1:"), (first, url)
        with urllib.request.urlopen(url + "session.json", timeout=60) as response:
            assert json.load(response)["outputs"]["points"] == {"front": "me.front.json"}
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and err.strip().endswith("stopped"), err
    assert sorted(os.listdir(tmp_path)) == ["front.png", "given.json", "head.fdp.json", "head.glb"]


def test_ctrl_c_during_a_save_leaves_whole_files_only(tmp_path):
    import socket
    import time

    from fapplayer.face.io import load_face

    with interactive_fit(tmp_path) as (proc, url, _):
        port = int(url.rstrip("/").rsplit(":", 1)[1])
        body = json.dumps({"front": json.loads((tmp_path / "given.json").read_text())}).encode()
        sock = socket.create_connection(("127.0.0.1", port), timeout=60)
        sock.sendall(f"POST /save HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Length: {len(body)}\r\n\r\n".encode()
                     + body)
        time.sleep(0.5)  # the save under way: fitting, texturing or writing
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        answer = sock.makefile("rb").read().decode(errors="replace")  # to the end: the process has ended
        sock.close()
    assert proc.returncode == 0 and "Traceback" not in err and err.strip().endswith("stopped"), err
    names = sorted(os.listdir(tmp_path))
    assert not [n for n in names if ".partial-" in n], names
    # Either the save ended before the stop (all its files whole), or the stop met it and it
    # unwound, answering so, before the process ended: nothing of it is left, not even a partial.
    if answer.startswith("HTTP/1.1 200"):
        assert load_face(tmp_path / "me.glb", tmp_path / "me.fdp.json").feature_points and "me.front.json" in names
    else:
        # (its body may not get out: the process ends once the save has unwound)
        assert answer.startswith("HTTP/1.1 503 "), answer
        assert not [n for n in names if n.startswith("me.")], names


def test_personal_save_writes_the_head_and_its_points_and_refuses_an_fdp_named_like_them(tmp_path):
    from fapplayer.errors import OutputError
    from fapplayer.fit.personalise import find_points, given_points, personalise

    face = synthetic_head()
    real = {k: person(fp.position) for k, fp in face.feature_points.items()}
    front = {k: front_px(p) for k, p in real.items()}
    photos = find_points(Image.new("RGB", (640, 480), (200, 180, 160)), front_given=given_points(front))
    result = personalise(photos, face=face, dffd=False, texture=False)
    with pytest.raises(OutputError, match="me.front.json"):
        result.save(tmp_path / "me.glb", tmp_path / "me.front.json")  # the FDP would vanish under the points
    assert list(tmp_path.iterdir()) == []
    written = result.save(tmp_path / "me.glb")
    assert sorted(p.name for p in written) == ["me.fdp.json", "me.front.json", "me.glb"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["me.fdp.json", "me.front.json", "me.glb"]
    # Points given from a file are an input: a save beside them does not write over them.
    from fapplayer.fit.personalise import read_points

    given = tmp_path / "me.front.json"
    before = given.read_bytes()
    again = personalise(find_points(photos.front_image, front_given=read_points(given)), face=face, dffd=False,
                        texture=False)
    with pytest.raises(OutputError, match="given points"):
        again.save(tmp_path / "me.glb")
    assert given.read_bytes() == before
