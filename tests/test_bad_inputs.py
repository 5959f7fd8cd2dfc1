"""Bad inputs that crashed: each is one clear error now (issue 16, groups 11-13, 15, 16)."""
from __future__ import annotations

import struct
import wave
from pathlib import Path

import numpy as np
import pytest
from conftest import cli_error

from fapplayer.cli import main
from fapplayer.errors import FapplayerError

STREAM = str(Path(__file__).resolve().parents[1] / "streams" / "expressions.fap")




def _silent_wav(path) -> None:
    """A tenth of a second of silence, 8 kHz mono."""
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(8000)
        w.writeframes(b"\0\0" * 800)


def test_a_wav_with_sample_rate_0(tmp_path, capsys):
    a = tmp_path / "a.wav"
    _silent_wav(a)
    data = bytearray(a.read_bytes())
    data[24:28] = struct.pack("<I", 0)  # the fmt chunk's sample rate
    a.write_bytes(bytes(data))
    err = cli_error(["play", STREAM, "--audio", a, "-o", tmp_path / "x.mp4", "--quiet"], capsys)
    assert "sample rate of 0 Hz" in err and str(a) in err


def _png_header_only(path, width, height):
    """A PNG that declares width x height (its pixels are never reached: readers stop at the size)."""
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 16))
                     + chunk(b"IEND", b""))


@pytest.mark.parametrize("side", [6, 3])
def test_compare_small_images_that_differ(tmp_path, capsys, side):
    from PIL import Image

    a, b = tmp_path / "a.png", tmp_path / "b.png"
    Image.new("RGB", (side, side), (0, 0, 0)).save(a)
    Image.new("RGB", (side, side), (0, 0, 0)).save(b)
    im = Image.open(b).copy()
    im.putpixel((0, 0), (200, 0, 0))
    im.save(b)
    assert main(["compare", str(a), str(b)]) == 1
    assert "BEYOND tolerance" in capsys.readouterr().out


def test_compare_1x1_images_is_a_clear_error(tmp_path, capsys):
    from PIL import Image

    a, b = tmp_path / "a.png", tmp_path / "b.png"
    Image.new("RGB", (1, 1), (0, 0, 0)).save(a)
    Image.new("RGB", (1, 1), (9, 0, 0)).save(b)
    assert "too small to compare" in cli_error(["compare", a, b], capsys)


@pytest.mark.parametrize("side", [30000, 9000])
def test_compare_a_huge_png_is_refused_before_decoding(tmp_path, capsys, side):
    a = tmp_path / "a.png"
    _png_header_only(a, side, side)
    err = cli_error(["compare", a, a], capsys)
    assert "image too large" in err and str(a) in err


@pytest.mark.parametrize("spec", ["psnr=nan", "ssim=nan", "patch=inf", "ssim=2", "psnr=-inf"])
def test_compare_tolerance_must_be_a_real_bound(tmp_path, capsys, spec):
    from PIL import Image

    a = tmp_path / "a.png"
    Image.new("RGB", (8, 8)).save(a)
    assert "bad tolerance value" in cli_error(["compare", a, a, "--tolerance", spec], capsys)


@pytest.mark.parametrize("point, shown", [("[1e300, 1e300, 1e300]", "1e+300"), ("[" + "9" * 400 + ", 0, 0]", "999..."),
                                          ("[true, false, true]", "True"), ("[1, 2]", "[1, 2]"),
                                          ('[1, "2", 3]', "'2'")])
def test_fit_targets_must_be_real_coordinates(tmp_path, capsys, point, shown):
    t = tmp_path / "t.json"
    t.write_text('{"2.1": ' + point + ', "9.3": [0, 0, 30], "3.5": [-30, 40, 0], "3.6": [30, 40, 0]}')
    err = cli_error(["fit", t, "-o", tmp_path / "out.glb"], capsys)
    assert f"{t}: 2.1: expected [x, y, z] (numbers within ±1e+09), found" in err and shown in err
    assert len(err) < 300
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.json"]


def test_an_fdp_vertex_number_of_400_digits(tmp_path):
    from fapplayer.face.io.fdpjson import read_fdp_json

    p = tmp_path / "f.fdp.json"
    p.write_text('{"feature_points": {"2.1": {"part": "skin", "vertex": ' + "9" * 400 + "}}}")
    spec = read_fdp_json(p)  # a whole number; attaching it to a mesh says it is out of range
    assert spec.entries[0].vertex == int("9" * 400)
    p.write_text('{"feature_points": {"2.1": [true, 0, 0]}}')
    with pytest.raises(FapplayerError, match=r"2.1: expected \[x, y, z\]"):
        read_fdp_json(p)


@pytest.mark.parametrize("args, message", [
    (["--columns", "-2"], "--columns must be at least 1"),
    (["--columns", "0"], "--columns must be at least 1"),
    (["--fap", "3", "--values", "nan,inf"], "bad --values"),
    (["--fap", "3", "--values", "1e300"], "bad --values"),
    (["--fap", "3", "--values", ",".join(["1"] * 401)], "at most 400 pictures"),
    (["--size", "8192x8192", "--columns", "3"], "beyond 16384 a side"),
])
def test_sheet_layouts_are_bounded_before_rendering(tmp_path, capsys, monkeypatch, args, message):
    import fapplayer.play.sheet as sheet

    def refuse(*a, **k):
        raise AssertionError("rendered before the layout was checked")

    monkeypatch.setattr(sheet, "render_cells", refuse)
    assert message in cli_error(["sheet", "-o", tmp_path / "s.png", "--quiet", *args], capsys)


def test_sheet_columns_beyond_the_cells_are_the_cells(tmp_path):
    from fapplayer.play.sheet import make_sheet

    images = [np.zeros((20, 16, 3), np.uint8)] * 3
    assert make_sheet(images, ["a", "b", "c"], columns=1_000_000).shape == make_sheet(images, ["a", "b", "c"],
                                                                                        columns=3).shape


@pytest.mark.parametrize("suffix, data, message", [
    (".off", bytes(range(256)) * 8, "not an OFF file: expected 'OFF' first, found binary data"),
    (".stl", bytes(range(256)) * 8, "not an STL file"),
    (".ply", b"\x00\xff" * 100, "not a PLY file"),
    (".glb", b"\x00\xff" * 100, "not a GLB file"),
])
def test_random_bytes_as_a_mesh_say_so(tmp_path, suffix, data, message):
    from fapplayer.face.io import load_face

    p = tmp_path / ("r" + suffix)
    p.write_bytes(data)
    with pytest.raises(FapplayerError, match=message):
        load_face(p)


@pytest.mark.parametrize("text", ["v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",  # a flat triangle
                                  "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n"])
def test_a_mesh_with_no_faces_says_so(tmp_path, text):
    from fapplayer.face.io import load_face

    p = tmp_path / ("m.off" if text.startswith("OFF") else "m.obj")
    p.write_text(text)
    with pytest.raises(FapplayerError, match="no (faces|triangle meshes)"):
        load_face(p)
    w = tmp_path / "m.wrl"
    w.write_text("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coord Coordinate { point [0 0 0, 1 0 0, 0 1 0] }"
                 " coordIndex [0 1 -1] } }\n")
    with pytest.raises(FapplayerError, match="no faces with any area"):
        load_face(w)


def test_a_bad_kd_line_names_the_mtl(tmp_path):
    from fapplayer.face.io import load_face

    (tmp_path / "k.mtl").write_text("newmtl m\nKd 0.5 x 0.5\n")
    (tmp_path / "k.obj").write_text("mtllib k.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n")
    with pytest.raises(FapplayerError, match="expected numbers after 'Kd', found '0.5 x 0.5'") as e:
        load_face(tmp_path / "k.obj")
    assert e.value.path == str(tmp_path / "k.mtl") and e.value.line == 2


def test_a_failed_audio_mux_blames_the_output(tmp_path, capsys, monkeypatch):
    import subprocess as sp

    import fapplayer.output.video as video

    a = tmp_path / "a.wav"
    _silent_wav(a)
    real_run = sp.run

    def full_disk(cmd, *args, **kwargs):
        if "aac" in cmd:
            return sp.CompletedProcess(cmd, 1, "", "Error writing trailer: No space left on device\n")
        return real_run(cmd, *args, **kwargs)

    monkeypatch.setattr(video.subprocess, "run", full_disk)
    s = tmp_path / "s.fap"
    s.write_text("\n".join(Path(STREAM).read_text().splitlines()[:7]) + "\n")  # 3 frames
    out = tmp_path / "x.mp4"
    err = cli_error(["play", s, "--audio", a, "-o", out, "--quiet", "--size", "160x120"], capsys)
    assert err.startswith(f"error: {out}: ffmpeg could not add the sound track {a}: ") and "No space left" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.wav", "s.fap"]
