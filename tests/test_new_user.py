"""What a new user tries first (issue 28): --version, negative --values, demo -o, fit without an
input, VREng's warnings, --fps with --interpolate."""
from __future__ import annotations

import numpy as np
import pytest

from fapplayer.cli import main
from conftest import shared_path


def test_version(capsys):
    import fapplayer

    with pytest.raises(SystemExit) as exit:
        main(["--version"])
    assert exit.value.code == 0 and capsys.readouterr().out == f"fapplayer {fapplayer.__version__}\n"


def test_negative_values_need_no_equals_sign():
    from fapplayer.cli.parser import build_parser, join_number_lists

    argv = join_number_lists(["sheet", "--fap", "3", "--values", "-100,0,100", "-o", "x.png"])
    args = build_parser("sheet").parse_args(argv)
    assert args.values == "-100,0,100" and args.output == "x.png"
    assert join_number_lists(["sheet", "--values", "-o", "x.png"])[1:3] == ["--values", "-o"]  # not numbers


def test_demo_takes_o_like_every_command():
    from fapplayer.cli.parser import build_parser

    assert build_parser("demo").parse_args(["demo", "-o", "there"]).out == "there"
    assert build_parser("demo").parse_args(["demo", "--out", "here"]).out == "here"


def test_fit_without_an_input_names_the_inputs(capsys, tmp_path):
    for argv in (["fit"], ["fit", "-o", str(tmp_path / "x.glb")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "TARGETS.json" in err and "--front" in err and "not both" not in err, err
    (tmp_path / "t.json").write_text("{}")
    assert main(["fit", str(tmp_path / "t.json")]) == 2
    assert "expected -o OUT" in capsys.readouterr().err


def test_warnings_of_one_kind_are_grouped():
    from fapplayer.play.player import grouped_warnings

    lines = [f"lip coupling: FAP {k} x is not sent; it takes the value of FAP {k + 47} y" for k in range(4, 14)]
    got = grouped_warnings(["version 2.0 (older)"] + lines + ["lip coupling: not about a FAP"])
    assert got == ["version 2.0 (older)", lines[0] + " (and likewise for FAPs 5, 6, 7, 8, 9, 10, 11, 12, 13)",
                   "lip coupling: not about a FAP"]
    assert grouped_warnings(lines[:2]) == lines[:2]


def test_a_vreng_stream_warns_in_a_few_lines(tmp_path, capsys):
    stream = shared_path("streams", "vreng_anger.fap")
    assert main(["play", str(stream), "-o", str(tmp_path / "v.gif"), "--size", "32x24", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: lip coupling") == 1 and err.count("\n") <= 3, err


def test_interpolate_runs_fap_values_linearly_between_frames():
    from fapplayer.stream import FapStream
    from fapplayer.stream.timing import frame_plan, interpolated

    values = np.zeros((3, 68))
    values[:, 2] = [0, 100, 200]  # open_jaw
    mask = np.zeros((3, 68), bool)
    mask[:, 2] = True
    mask[1, 18] = True  # close_t_l_eyelid sent once, in the middle
    values[1, 18] = 400
    stream = FapStream.from_values(values, mask=mask, fps=10, highlevel=None)
    out = interpolated(stream, 20)
    assert out.fps == 20 and out.n_frames == int(frame_plan(stream, 20)[1].sum()) == 6
    np.testing.assert_allclose(out.held_values()[:, 2], [0, 50, 100, 150, 200, 200])
    np.testing.assert_allclose(out.held_values()[:, 18], [0, 200, 400, 400, 400, 400])  # held after it was sent
    same = interpolated(stream, 10)  # at the stream's own rate: the stream's values
    np.testing.assert_allclose(same.held_values(), stream.held_values())


def test_play_interpolate_poses_every_output_frame(tmp_path):
    from fapplayer.play.player import play
    from fapplayer.stream import FapStream

    values = np.zeros((5, 68))
    values[:, 2] = np.linspace(0, 400, 5)
    mask = np.zeros((5, 68), bool)
    mask[:, 2] = True
    stream = FapStream.from_values(values, mask=mask, fps=5)
    held = play(stream, tmp_path / "h.gif", size=(32, 24), fps=20, progress=False)
    smooth = play(stream, tmp_path / "i.gif", size=(32, 24), fps=20, progress=False, interpolate=True)
    assert held.frames_written == smooth.frames_written == 20
    assert held.frames_rendered == 5 and smooth.frames_rendered == 20
