"""The viewer's server without a browser: 127.0.0.1 only, its own files and what the user named,
a posted .fap read by read_fap, bad input one error line; the pages' module wiring."""
from __future__ import annotations

import http.client
import json
import re

import pytest

from conftest import PROJECT, shared_path


@pytest.fixture(scope="module")
def server(face_and_animator):
    from fapplayer.web.server import Viewer, ViewServer

    srv = ViewServer(Viewer(animator=face_and_animator[1], audio=shared_path("streams", "xface_sample.wav")))
    srv.start()
    yield srv
    srv.shutdown()
    srv.server_close()


def request(server, method: str, path: str, body: bytes | None = None, host: str | None = None,
            headers: dict | None = None):
    port = server.server_address[1]
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    conn.putrequest(method, path, skip_host=True)
    conn.putheader("Host", host or f"127.0.0.1:{port}")
    for k, v in (headers or {}).items():
        conn.putheader(k, v)
    if body is not None:
        conn.putheader("Content-Length", str(len(body)))
    conn.endheaders(body)
    response = conn.getresponse()
    data = response.read()
    conn.close()
    return response.status, data


def test_binds_127_0_0_1_on_a_free_port(server):
    assert server.server_address[0] == "127.0.0.1" and server.server_address[1] > 0
    assert server.url == f"http://127.0.0.1:{server.server_address[1]}/"


def test_serves_the_page_the_scene_the_audio_and_static_files(server):
    status, page = request(server, "GET", "/")
    assert status == 200 and b'type="importmap"' in page
    status, glb = request(server, "GET", "/scene.glb")
    assert status == 200 and glb[:4] == b"glTF"
    status, audio = request(server, "GET", "/audio")
    assert status == 200 and audio == shared_path("streams", "xface_sample.wav").read_bytes()
    status, js = request(server, "GET", "/static/three/build/three.module.js")
    assert status == 200 and b"three.core.js" in js


@pytest.mark.parametrize("path", ["/static/../server.py", "/static/%2e%2e/server.py", "/static/../../cli.py",
                                  "/etc/passwd", "/static/three/../../page.py", "/static//etc/passwd", "/../README.md",
                                  "/static/three/VERSION"])
def test_serves_nothing_else(server, path):
    status, _ = request(server, "GET", path)
    assert status == 404


def test_refuses_other_host_names(server):
    # A page elsewhere that points a DNS name at 127.0.0.1 cannot read the user's files through it.
    status, body = request(server, "GET", "/audio", host="attacker.example:80")
    assert status == 403 and body.startswith(b"error:")


def test_a_posted_stream_becomes_the_scene(server):
    from fapplayer.export.gltf import read_glb

    data = shared_path("streams", "vreng_anger.fap").read_bytes()
    status, glb = request(server, "POST", "/stream?name=vreng_anger.fap", data)
    assert status == 200
    stream = read_glb(glb).json["extras"]["fapplayer"]["stream"]
    assert stream["frames"] == 23 and stream["fps"] == 10 and stream["source"] == "vreng_anger.fap"
    assert request(server, "GET", "/scene.glb")[1] == glb


def test_a_bad_posted_stream_is_one_error_line(server):
    status, body = request(server, "POST", "/stream?name=../../x.fap", b"2.1 x 25 1\n1 1\n0 5\n")
    text = body.decode()
    assert status == 400 and re.match(r"error: x\.fap:\d+: ", text) and text.count("\n") == 1, text


def test_the_vendored_three_is_the_pinned_one():
    from fapplayer.web.page import static_dir

    pinned = json.loads((PROJECT / "package.json").read_text())["devDependencies"]["three"]
    assert (static_dir() / "three" / "VERSION").read_text().strip() == pinned
    assert "MIT License" in (static_dir() / "three" / "LICENSE").read_text()


def test_the_self_contained_page_rewrites_every_relative_import():
    from fapplayer.web.page import MODULES, bare_name, rewrite_imports, static_dir

    for path in MODULES:
        source = rewrite_imports((static_dir() / "three" / path).read_text(encoding="utf-8"), path)
        assert not re.search(r"""(?:from|import)\s*\(?\s*['"]\.{1,2}/""", source), path
    assert bare_name("build/three.module.js") == "three"
    with pytest.raises(ValueError, match="not vendored"):
        rewrite_imports("import { x } from './missing.js';", "build/three.module.js")


def test_a_page_that_leaves_mid_answer_is_no_error(server, capfd):
    import socket
    import time

    for _ in range(3):  # a reload or a closed tab while the scene is on its way
        sock = socket.create_connection(server.server_address, timeout=10)
        sock.sendall(f"GET /scene.glb HTTP/1.1\r\nHost: 127.0.0.1:{server.server_address[1]}\r\n\r\n".encode())
        sock.recv(16)
        sock.close()
    time.sleep(0.5)
    assert request(server, "GET", "/")[0] == 200  # still serving
    assert capfd.readouterr().err == ""


def test_refuses_posts_from_other_pages(server):
    # A page elsewhere may make the browser post to 127.0.0.1 (a simple request needs no preflight).
    data = shared_path("streams", "vreng_anger.fap").read_bytes()
    for headers in ({"Origin": "http://attacker.example"}, {"Sec-Fetch-Site": "cross-site"}):
        status, body = request(server, "POST", "/stream?name=x.fap", data, headers=headers)
        assert status == 403 and body.startswith(b"error:"), headers
    own = {"Origin": f"http://127.0.0.1:{server.server_address[1]}", "Sec-Fetch-Site": "same-origin"}
    assert request(server, "POST", "/stream?name=x.fap", data, headers=own)[0] == 200
