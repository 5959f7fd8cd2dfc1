"""Unwritable outputs are one `error:` line, exit 2, found before any rendering (issue 16, group 5)."""
from __future__ import annotations

import errno
import os
import subprocess
from pathlib import Path

import pytest
from conftest import cli_error
from PIL import Image


STREAMS = Path(__file__).resolve().parents[1] / "streams"
STREAM = str(STREAMS / "expressions.fap")


@pytest.fixture
def no_rendering(monkeypatch):
    """Rendering anything fails the test: the checks come first."""
    import fapplayer.play.sheet
    import fapplayer.play.player

    class Refused:
        def __init__(self, *a, **k):
            raise AssertionError("rendering started before the output was checked")

    monkeypatch.setattr(fapplayer.play.player, "Renderer", Refused)
    monkeypatch.setattr(fapplayer.play.sheet, "Renderer", Refused)


def _images(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    Image.new("RGB", (16, 16), (10, 20, 30)).save(a)
    Image.new("RGB", (16, 16), (90, 20, 30)).save(b)
    return str(a), str(b)


def _targets(tmp_path):
    t = tmp_path / "t.json"
    t.write_text('{"2.1": [0, -60, 10], "9.3": [0, 0, 30], "3.5": [-30, 40, 0], "3.6": [30, 40, 0]}')
    return str(t)


COMMANDS = {
    "mp4": lambda tmp, out: ["play", STREAM, "-o", out + ".mp4", "--quiet"],
    "gif": lambda tmp, out: ["play", STREAM, "-o", out + ".gif", "--quiet"],
    "png": lambda tmp, out: ["play", STREAM, "-o", out + "/%05d.png", "--quiet"],
    "sheet": lambda tmp, out: ["sheet", "-o", out + ".png", "--quiet"],
    "diff": lambda tmp, out: ["compare", *_images(tmp), "--diff", out + ".png"],
    "fit": lambda tmp, out: ["fit", _targets(tmp), "-o", out + ".obj"],
}




@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_output_name_that_is_a_folder(tmp_path, capsys, no_rendering, command):
    argv = COMMANDS[command](tmp_path, str(tmp_path / "x"))
    target = Path(argv[argv.index("--diff" if command == "diff" else "-o") + 1])
    if command == "png":
        (tmp_path / "x").write_text("a file where the frames' folder should be")
        assert "is a file, not a folder" in cli_error(argv, capsys)
        return
    target.mkdir()
    assert "is a folder" in cli_error(argv, capsys)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_parent_that_is_a_file(tmp_path, capsys, no_rendering, command):
    (tmp_path / "f").write_text("a file")
    err = cli_error(COMMANDS[command](tmp_path, str(tmp_path / "f" / "sub" / "x")), capsys)
    assert "is a file, not a folder" in err


def test_demo_out_is_a_file(tmp_path, capsys, no_rendering):
    (tmp_path / "renders").write_text("a file")
    assert "is a file, not a folder" in cli_error(["demo", "--out", str(tmp_path / "renders"), "--quiet"], capsys)


def _chattr(flag: str, path: Path) -> None:
    proc = subprocess.run(["chattr", flag, str(path)], capture_output=True)
    if proc.returncode != 0:
        pytest.skip(f"chattr {flag} does not work here ({proc.stderr.decode().strip()})")


@pytest.mark.parametrize("command", ["gif", "sheet", "diff", "fit"])
def test_a_read_only_folder(tmp_path, capsys, no_rendering, command):
    folder = tmp_path / "ro"
    folder.mkdir()
    if os.geteuid() == 0:  # root writes anywhere its mode allows nothing: make the folder immutable
        _chattr("+i", folder)
    else:
        folder.chmod(0o555)
    try:
        assert "cannot write in the folder" in cli_error(COMMANDS[command](tmp_path, str(folder / "x")), capsys)
    finally:
        if os.geteuid() == 0:
            _chattr("-i", folder)
        folder.chmod(0o755)


def test_an_immutable_file(tmp_path, capsys, no_rendering):
    target = tmp_path / "x.gif"
    target.write_bytes(b"GIF89a the user's")
    _chattr("+i", target)
    try:
        assert "read-only or immutable" in cli_error(["play", STREAM, "-o", str(target), "--quiet"], capsys)
    finally:
        _chattr("-i", target)
    assert target.read_bytes() == b"GIF89a the user's"


@pytest.fixture
def full_disk(tmp_path):
    """A 64 KiB tmpfs filled up (root only; skipped elsewhere)."""
    mnt = tmp_path / "full"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                                           capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    try:
        with open(mnt / "filler", "wb") as fh:
            try:
                fh.write(b"\0" * (1 << 20))
            except OSError:
                pass
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)])


@pytest.mark.parametrize("command", ["gif", "sheet", "diff"])
def test_a_full_disk_is_found_first(full_disk, tmp_path, capsys, no_rendering, command):
    assert "no space left" in cli_error(COMMANDS[command](tmp_path, str(full_disk / "x")), capsys)


def _enospc(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_the_disk_filling_up_while_writing_is_one_line_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    a, b = _images(tmp_path)
    monkeypatch.setattr(Image.Image, "save", _enospc)
    before = sorted(os.listdir(tmp_path))
    assert "No space left on device" in cli_error(["compare", a, b, "--diff", str(tmp_path / "d.png")], capsys)
    assert sorted(os.listdir(tmp_path)) == before


def test_the_disk_filling_up_while_a_gif_is_finished(tmp_path, capsys, monkeypatch):
    from fapplayer.output.video import GifWriter

    monkeypatch.setattr(GifWriter, "_encode", lambda self, frame, repeat: None)
    monkeypatch.setattr(GifWriter, "_finish", lambda self: _enospc())
    out = tmp_path / "x.gif"
    err = cli_error(["play", STREAM, "-o", str(out), "--quiet", "--size", "160x120"], capsys)
    assert "No space left on device" in err and str(out) in err
    assert os.listdir(tmp_path) == []
