"""Sheets: the labelled grid itself, the cells each sheet kind poses, argument parsing."""
from __future__ import annotations

import numpy as np
import pytest

from fapplayer.errors import FapplayerError
from fapplayer.options import parse_color, parse_size, parse_values
from fapplayer.play.sheet import expression_cells, make_sheet, sweep_cells, viseme_cells


def cell(rgb, size=(40, 30)) -> np.ndarray:
    img = np.empty((size[1], size[0], 3), np.uint8)
    img[:] = rgb
    return img


def test_grid_layout_and_labels():
    images = [cell((200, 0, 0)), cell((0, 200, 0)), cell((0, 0, 200)), cell((200, 200, 0)), cell((0, 200, 200))]
    sheet = make_sheet(images, ["a", "b", "c", "d", "e"], columns=3, background=(255, 255, 255))
    # 3 columns x 2 rows of 40x30 cells, each with a label strip below.
    assert sheet.shape[1] == 8 + 3 * (40 + 8)
    assert sheet.shape[0] > 8 + 2 * (30 + 8)
    assert tuple(sheet[8 + 15, 8 + 20]) == (200, 0, 0)  # first cell, top-left
    assert tuple(sheet[8 + 15, 8 + 48 + 20]) == (0, 200, 0)  # second cell to its right
    # The labels are ink under the cells: the strip below the first cell is not all paper.
    strip = sheet[8 + 30 : 8 + 30 + 16, 8 : 8 + 40]
    assert (strip.min(axis=2) < 128).sum() > 3
    # The sixth slot (no image) stays paper.
    row2 = sheet.shape[0] - 8 - 5
    assert (sheet[row2 - 20 : row2, 8 + 2 * 48 : 8 + 2 * 48 + 40] == 255).all()


def test_title_and_long_labels():
    images = [cell((100, 100, 100))] * 2
    plain = make_sheet(images, ["x", "y"])
    titled = make_sheet(images, ["a very long label that cannot fit under a small cell", "y"], title="Expressions")
    assert titled.shape[0] > plain.shape[0]  # room for the title
    assert titled.shape[1] == plain.shape[1]  # long labels are shortened, never widen the sheet


def test_sheet_errors():
    with pytest.raises(ValueError, match="at least one"):
        make_sheet([], [])
    with pytest.raises(ValueError, match="labels"):
        make_sheet([cell((0, 0, 0))], ["a", "b"])
    with pytest.raises(ValueError, match="same size"):
        make_sheet([cell((0, 0, 0)), cell((0, 0, 0), (20, 20))], ["a", "b"])


def test_expression_and_viseme_cells():
    ex = expression_cells()
    assert [c.label for c in ex][:2] == ["neutral", "joy"] and len(ex) == 7
    assert all(c.highlevel["expression_intensity1"] == 63 for c in ex)
    assert [c.highlevel["expression_select1"] for c in ex] == list(range(7))
    vis = viseme_cells()
    assert len(vis) == 15 and all(c.highlevel["viseme_blend"] == 63 for c in vis)
    assert vis[1].label.startswith("1 PP")
    assert all(not c.values.any() for c in ex + vis)


def test_sweep_cells():
    cells = sweep_cells(3, [0, 256, 512])
    assert [c.label for c in cells] == ["open_jaw = 0", "open_jaw = 256", "open_jaw = 512"]
    assert cells[2].values[2] == 512 and np.count_nonzero(cells[2].values) == 1
    with pytest.raises(FapplayerError, match="high level"):
        sweep_cells(2, [1])
    with pytest.raises(FapplayerError, match="1..68"):
        sweep_cells(99, [1])


def test_argument_parsing():
    assert parse_size("640x480") == (640, 480)
    for bad in ("640", "ax4", "1x1", "640x480x3"):
        with pytest.raises(FapplayerError, match="bad size"):
            parse_size(bad)
    assert parse_color("#ff8000") == (1.0, 128 / 255, 0.0)
    assert parse_color("255,0,0") == (1.0, 0.0, 0.0)
    assert parse_color("0.5,0.5,1.0") == (0.5, 0.5, 1.0)
    assert parse_color("White") == (1.0, 1.0, 1.0)
    for bad in ("#12", "300,0,0", "chartreuse-ish", "1,2"):
        with pytest.raises(FapplayerError, match="bad colour"):
            parse_color(bad)
    assert parse_values("0, 256,512") == [0, 256, 512]
    with pytest.raises(FapplayerError, match="bad --values"):
        parse_values("a,b")


@pytest.fixture(scope="module")
def song():
    from conftest import shared_path

    from fapplayer.face.io import load_face

    d = shared_path("faces", "song")
    return load_face(d / "song.WRL", d / "song.fdp")


def test_expression_sheet_of_a_real_face(tmp_path, song):
    from fapplayer.output.compare import load_rgb
    from fapplayer.play.sheet import render_cells, render_sheet

    cells = expression_cells()[:3]  # neutral, joy, sadness
    images, _ = render_cells(cells, face=song, size=(64, 80))
    assert [im.shape for im in images] == [(80, 64, 3)] * 3
    # Each expression changes the face, and differently.
    assert np.abs(images[1].astype(int) - images[0]).max() > 60
    assert np.abs(images[2].astype(int) - images[1]).max() > 60
    out, _ = render_sheet(cells, tmp_path / "s.png", title="test", face=song, size=(64, 80))
    sheet = load_rgb(out)
    assert sheet.shape[0] > 80 and sheet.shape[1] >= 3 * 64
    with pytest.raises(FapplayerError, match=".png"):
        render_sheet(cells, tmp_path / "s.jpg", face=song)


def test_stream_frames_sheet(song):
    from conftest import shared_path

    from fapplayer.play.sheet import render_cells, stream_cells

    picked = stream_cells(shared_path("streams", "xface_joy.fap"), 3)
    assert picked.picks.tolist() == [0, 54, 107]
    assert picked.labels[0].startswith("frame ") and picked.labels[0].endswith("s)")
    images, _ = render_cells(picked, face=song, size=(64, 80))
    assert len(images) == 3 and np.abs(images[1].astype(int) - images[0]).max() > 40
    with pytest.raises(FapplayerError, match="at least 1"):
        stream_cells(shared_path("streams", "xface_joy.fap"), 0)


def test_cli_sheet_sweep(tmp_path, capsys):
    from conftest import shared_path

    from fapplayer.cli import main

    d = shared_path("faces", "song")
    out = tmp_path / "sweep.png"
    args = ["sheet", "-o", str(out), "--fap", "3", "--values", "0,512", "--size", "64x80", "--quiet",
            "--face", str(d / "song.WRL"), "--fdp", str(d / "song.fdp")]
    assert main(args) == 0 and out.exists()
    assert main(args[:3] + ["--fap", "99"] + args[5:]) == 2
    assert "1..68" in capsys.readouterr().err
