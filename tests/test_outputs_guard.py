"""No command writes over its own input (issue 16, group 1): refused before any work, exit 2."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from PIL import Image

from fapplayer.cli import main
from fapplayer.errors import OutputError

STREAMS = Path(__file__).resolve().parents[1] / "streams"


def _refused(argv, capsys, *kept: Path) -> str:
    before = {p: p.read_bytes() for p in kept}
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    for p, data in before.items():
        assert p.read_bytes() == data, f"{p} was changed"
    return err


def test_a_stream_with_a_video_name_is_not_played_over_itself(tmp_path, capsys):
    s = tmp_path / "s.mp4"
    shutil.copy(STREAMS / "expressions.fap", s)
    err = _refused(["play", s, "-o", s, "--quiet", "--size", "160x120"], capsys, s)
    assert "input STREAM" in err


def test_audio_and_output_one_file(tmp_path, capsys):
    a = tmp_path / "a.mp4"
    a.write_bytes(b"not really audio, but the user's file")
    _refused(["play", STREAMS / "expressions.fap", "--audio", a, "-o", a, "--quiet"], capsys, a)


def test_compare_diff_over_an_input(tmp_path, capsys):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    Image.new("RGB", (16, 16), (10, 20, 30)).save(a)
    Image.new("RGB", (16, 16), (40, 20, 30)).save(b)
    _refused(["compare", a, b, "--diff", a], capsys, a, b)


def test_fit_outputs_over_its_inputs(tmp_path, capsys):
    t = tmp_path / "t.json"
    t.write_text('{"2.1": [0, 0, 0]}')
    _refused(["fit", t, "-o", tmp_path / "out.glb", "--fdp-out", t], capsys, t)
    f = tmp_path / "f.obj"
    f.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    _refused(["fit", t, "--face", f, "-o", f], capsys, f, t)
    # the side files count: the OBJ's material library, and the FDP found beside --face
    mtl = tmp_path / "g.mtl"
    mtl.write_text("newmtl m\n")
    _refused(["fit", t, "--face", f, "--fdp", mtl, "-o", tmp_path / "g.obj"], capsys, mtl)
    beside = tmp_path / "f.fdp.json"
    beside.write_text("{}")
    _refused(["fit", t, "--face", f, "-o", tmp_path / "f.glb"], capsys, beside)


def test_links_count_as_the_same_file(tmp_path, capsys):
    s = tmp_path / "s.fap"
    shutil.copy(STREAMS / "expressions.fap", s)
    hard, soft = tmp_path / "hard.mp4", tmp_path / "soft.mp4"
    os.link(s, hard)
    soft.symlink_to(s)
    for out in (hard, soft):
        _refused(["play", s, "-o", out, "--quiet"], capsys, s)


def test_a_png_pattern_covers_every_file_it_numbers(tmp_path, capsys):
    frames = tmp_path / "frames"
    frames.mkdir()
    a, b = frames / "00003.png", tmp_path / "b.png"
    Image.new("RGB", (16, 16)).save(a)
    Image.new("RGB", (16, 16)).save(b)
    _refused(["compare", a, b, "--diff", frames / "%05d.png"], capsys, a)
    from fapplayer.files import check_outputs

    with pytest.raises(OutputError, match="is the input"):
        check_outputs({"-o": frames / "%05d.png"}, {"--audio": a})
    check_outputs({"-o": frames / "%04d.png"}, {"--audio": a})  # 00003 is not what %04d writes


def test_two_outputs_that_are_one_file(tmp_path):
    from fapplayer.files import check_outputs

    with pytest.raises(OutputError, match="are one file"):
        check_outputs({"-o": tmp_path / "x.obj", "--fdp-out": tmp_path / "sub" / ".." / "x.obj"})


def test_pattern_number():
    from fapplayer.files import pattern_number

    assert pattern_number("%05d.png", "00012.png") == 12
    assert pattern_number("%05d.png", "123456.png") == 123456
    assert pattern_number("%05d.png", "12.png") is None
    assert pattern_number("f%d.png", "f7.png") == 7 and pattern_number("f%d.png", "f07.png") is None
    assert pattern_number("plain.png", "plain.png") is None
