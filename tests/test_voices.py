"""`--voice` is one of eSpeak NG's listed voices, or a language it speaks, checked before the library
sees it (issue 28, group 5); the text is valid Unicode (group 7); say's three outputs are one
transaction (group 10)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import source_env
from fapplayer import speech

pytestmark = pytest.mark.skipif(not speech.available(), reason="eSpeak NG is not installed")


def say(tmp_path: Path, *args: str, stdin: bytes | None = None) -> subprocess.CompletedProcess:
    """`fapplayer say` in a process of its own (eSpeak NG prints to the process's stderr, and may crash it)."""
    scratch = tmp_path / "tmp"
    scratch.mkdir(exist_ok=True)
    return subprocess.run([sys.executable, "-m", "fapplayer", "say", *args], env=dict(source_env(), TMPDIR=str(scratch)),
                          input=stdin, capture_output=True, timeout=60)


DEEP = "../" * 12  # eSpeak NG takes a voice as a path under its voices folder, wherever that is


@pytest.mark.parametrize("voice", [DEEP + "etc/passwd", DEEP + "dev/zero", "/etc/passwd", "en-us+" + DEEP + "etc/passwd",
                                   "nonsense", "en\nus"])
def test_a_voice_eSpeak_does_not_list_is_one_error_line(tmp_path, voice):
    r = say(tmp_path, "Hello", "-o", str(tmp_path / "o.gif"), "--size", "32x24", "--voice", voice)
    err = r.stderr.decode("utf-8", "replace")
    assert r.returncode == 2 and err.startswith("error: ") and err.count("\n") == 1, (r.returncode, err)
    assert "no voice or language" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tmp"] and list((tmp_path / "tmp").iterdir()) == []


def test_listed_voices_languages_and_variants_pass():
    from fapplayer.speech.espeak import check_voice

    for voice in ("en-us", "EN-GB", "en", "de", "zh", "cmn", "en-us+f3", "gmw/en-US"):
        check_voice(voice)
    assert any(v.identifier == "gmw/en-US" for v in speech.espeak.voices())


def test_an_mbrola_voice_that_is_not_installed_is_one_line(tmp_path):
    import shutil

    from fapplayer.speech.espeak import MBROLA_VOICES

    if shutil.which("mbrola") and Path(MBROLA_VOICES, "en1").exists():
        pytest.skip("MBROLA's en1 voice is installed here")
    r = say(tmp_path, "Hello", "-o", str(tmp_path / "o.gif"), "--size", "32x24", "--voice", "mb-en1")
    err = r.stderr.decode()
    assert r.returncode == 2 and err.count("\n") == 1 and "MBROLA voice mb-en1 is not installed" in err, err


@pytest.mark.parametrize("data", [b"Hello \xff\xfe world", b"caf\xe9", "Hello \udcff".encode("utf-8", "surrogatepass")])
def test_text_that_is_not_utf8_is_one_error_line(tmp_path, data):
    r = say(tmp_path, "-", "-o", str(tmp_path / "o.gif"), "--size", "32x24", stdin=data)
    err = r.stderr.decode()
    assert r.returncode == 2 and err.startswith("error: <stdin>:1: expected UTF-8") and err.count("\n") == 1, err


def test_utf16_text_with_its_bom_and_bad_bytes_in_argv(tmp_path):
    r = say(tmp_path, "-", "-o", str(tmp_path / "o.gif"), "--size", "32x24", "--quiet", stdin="Hello".encode("utf-16"))
    assert r.returncode == 0, r.stderr.decode()
    r = subprocess.run([sys.executable, "-m", "fapplayer", "say", b"caf\xe9", "-o", str(tmp_path / "p.gif")],
                       env=source_env(), capture_output=True, timeout=120)
    err = r.stderr.decode()
    assert r.returncode == 2 and err.count("\n") == 1 and "not UTF-8" in err, err


def test_say_leaves_all_of_its_outputs_or_none(tmp_path, monkeypatch, capsys):
    """A say whose --fap could not be written kept its video and dropped its --wav."""
    from fapplayer.cli import main
    from fapplayer.errors import OutputError
    import fapplayer.play.player as player

    def failing_play(*args, **kwargs):
        raise OutputError("cannot write the file: No space left on device", args[1])

    monkeypatch.setattr(player, "play", failing_play)
    out = tmp_path / "out"
    code = main(["say", "Hello", "-o", str(out / "o.mp4"), "--wav", str(out / "o.wav"), "--fap", str(out / "o.fap"),
                 "--size", "32x24", "--quiet"])
    assert code == 2 and "No space left" in capsys.readouterr().err
    assert not out.exists()  # no wav, no fap, no folder made for them
