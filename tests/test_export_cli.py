"""`fapplayer export` and `fapplayer view` on the command line: what they write, one error line
for bad input (exit 2), nothing written over an input or left half-written, the viewer stopped
by Ctrl-C."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import urllib.request

import pytest

from conftest import PROJECT, cli_error, shared_path
from fapplayer.cli import main


def test_export_writes_the_glb_and_its_audio(tmp_path, capsys):
    from fapplayer.export.gltf import read_glb

    out = tmp_path / "anim.glb"
    assert main(["export", str(shared_path("streams", "xface_test.fap")), "-o", str(out),
                 "--audio", str(shared_path("streams", "xface_sample.wav"))]) == 0
    err = capsys.readouterr().err
    assert "wrote" in err and "43 frames" in err and "anim.wav" in err
    extras = read_glb(out.read_bytes()).json["extras"]["fapplayer"]
    assert extras["stream"]["frames"] == 43 and extras["audio"]["uri"] == "anim.wav"
    residual = sum(t["kind"] == "residual" for t in extras["targets"])  # the line says how many are the stream's
    assert f"{len(extras['targets'])} morph targets" in err
    assert (f"({residual} of them the stream's residual targets)" in err) == (residual > 0)
    assert (tmp_path / "anim.wav").read_bytes() == shared_path("streams", "xface_sample.wav").read_bytes()


def test_export_with_the_audio_already_beside_it_written_as_dot_slash(tmp_path, capsys, monkeypatch):
    import shutil

    from fapplayer.export.gltf import read_glb

    shutil.copyfile(shared_path("streams", "xface_sample.wav"), tmp_path / "a.wav")
    monkeypatch.chdir(tmp_path)  # `--audio ./a.wav` is the file beside out.glb, not a copy to write over it
    assert main(["export", str(shared_path("streams", "xface_test.fap")), "-o", "out.glb", "--audio", "./a.wav",
                 "--quiet"]) == 0, capsys.readouterr().err
    assert read_glb((tmp_path / "out.glb").read_bytes()).json["extras"]["fapplayer"]["audio"]["uri"] == "a.wav"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.wav", "out.glb"]


def test_export_face_only(tmp_path, capsys):
    from fapplayer.export.gltf import read_glb

    out = tmp_path / "head.glb"
    assert main(["export", "--face-only", "-o", str(out), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert "animations" not in read_glb(out.read_bytes()).json


@pytest.mark.parametrize("argv, says", [
    (["export", "-o", "x.glb"], "STREAM"),
    (["export", "--face-only", "S", "-o", "x.glb"], "not both"),
    (["export", "--face-only", "--blender", "-o", "x.glb"], "need a STREAM"),
    (["export", "S", "-o", "x.gltf"], "expected a .glb"),
    (["export", "S", "-o", "x.glb", "--fdp", "f.fdp"], "--fdp needs --face"),
])
def test_export_usage_errors(argv, says, tmp_path, capsys):
    stream = shared_path("streams", "xface_test.fap")
    argv = [str(stream) if a == "S" else str(tmp_path / a) if a.startswith("x.") else a for a in argv]
    assert says in cli_error(argv, capsys)
    assert os.listdir(tmp_path) == []


def test_export_never_writes_over_its_input(tmp_path, capsys):
    stream = tmp_path / "s.glb"  # a stream whose name ends like the output
    stream.write_bytes(shared_path("streams", "xface_test.fap").read_bytes())
    before = stream.read_bytes()
    assert "would destroy the input" in cli_error(["export", stream, "-o", stream], capsys)
    assert stream.read_bytes() == before


def test_export_of_a_bad_stream_is_one_line_and_leaves_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.fap"
    bad.write_text("2.1 bad 25 2\n1 1\n0 5\n")
    message = cli_error(["export", bad, "-o", tmp_path / "out" / "a.glb"], capsys)
    assert message.startswith(f"error: {bad}:")
    left = os.listdir(tmp_path / "out") if (tmp_path / "out").exists() else []
    assert left == []  # no output, no partial file


def test_view_html_writes_one_file(tmp_path, capsys):
    out = tmp_path / "v.html"
    assert main(["view", str(shared_path("streams", "vreng_anger.fap")), "--html", str(out)]) == 0
    html = out.read_text()
    assert 'type="importmap"' in html and "data:text/javascript;base64," in html and '"sceneData":"' in html
    assert "/static/" not in html  # nothing to fetch from a server


def test_view_bad_stream_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.fap"
    bad.write_text("not a stream")
    cli_error(["view", bad, "--html", tmp_path / "v.html"], capsys)
    cli_error(["view", bad, "--no-browser"], capsys)  # before any server starts
    assert not (tmp_path / "v.html").exists()


def test_view_serves_until_ctrl_c(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(PROJECT / "src")}
    proc = subprocess.Popen([sys.executable, "-m", "fapplayer", "view", "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    try:
        line = proc.stdout.readline()
        url = line.split()[2]
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url + "scene.glb", timeout=60) as response:
            assert response.read(4) == b"glTF"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0 and err.strip().endswith("stopped")
    assert os.listdir(tmp_path) == []


def test_a_signal_during_export_leaves_nothing(tmp_path):
    import time

    import numpy as np

    from fapplayer.stream import FapStream, write_fap

    stream = tmp_path / "long.fap"  # four minutes at 25 fps: still fitting frames when the signal comes
    v = np.zeros((6000, 68))
    v[:, 2] = 300 + 300 * np.sin(np.arange(6000) / 7.0)
    write_fap(FapStream.from_values(v, fps=25.0), stream)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(PROJECT / "src")}
    proc = subprocess.Popen([sys.executable, "-m", "fapplayer", "export", str(stream), "-o", str(out / "a.glb"),
                             "--audio", str(shared_path("streams", "xface_sample.wav"))],
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        # The export says nothing until it is done, so the signal comes after a fixed 6 s: past
        # the start-up, and a fifth of the 33 s this export takes on two cores.
        time.sleep(6)
        assert proc.poll() is None, "the export ended before the signal"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signal.SIGTERM and err.strip() == "error: stopped by SIGTERM", err
    # neither the .glb nor the audio's copy nor a partial file, nor the folder made for them
    assert not out.exists()
