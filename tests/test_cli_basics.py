"""The command line's contract: bad input is one line on stderr and exit 2, never a traceback."""
import subprocess
import sys


def run(*args):
    return subprocess.run([sys.executable, "-m", "fapplayer", *args], capture_output=True, text=True)


def test_every_command_has_help_runs_its_help_and_is_in_the_readme():
    """The parser's commands, each with a help line, `--help` that exits 0, and a line in the
    README's Use section: a command added without documentation fails here."""
    import re
    from pathlib import Path

    from fapplayer.cli.parser import COMMANDS

    listed = re.findall(r"^    (\w+) +(\S.*)$", run("--help").stdout, flags=re.M)
    assert [name for name, _ in listed] == list(COMMANDS) and all(COMMANDS.values())
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    shell = "\n".join(re.findall(r"```sh\n(.*?)```", readme, flags=re.S))  # the README's command examples
    documented = set(re.findall(r"^fapplayer (\w+)", shell, flags=re.M))
    assert documented == set(COMMANDS) - {"demo"}  # demo is `make demo`
    for command in COMMANDS:
        r = run(command, "--help")
        assert r.returncode == 0 and r.stdout.startswith(f"usage: fapplayer {command}"), command


def test_missing_file_is_one_line_error(tmp_path):
    r = run("info", str(tmp_path / "nope.fap"))
    assert r.returncode == 2
    assert r.stderr.startswith("error: ")
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_a_port_out_of_range_is_refused_before_any_work(tmp_path):
    for command in (["view", "--no-browser"], ["fit", "--interactive", "--front", "x.png", "-o", str(tmp_path / "me.glb")]):
        r = run(*command, "--port", "70000")
        assert r.returncode == 2 and "expected a port number 0-65535" in r.stderr and "Traceback" not in r.stderr


def test_demo_writes_the_video_and_the_readme_pictures(tmp_path):
    """What `make demo` runs: the demo video and the pictures the README shows."""
    import imageio.v3 as iio

    from fapplayer.stream.demo import demo_stream

    from fapplayer import speech

    r = run("demo", "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    # eSpeak NG speaks the say demos (English and Mandarin)
    said = {"say.mp4", "say_cmn.mp4", "say_frames.png", "say_life.png"} if speech.available() else set()
    assert {p.name for p in tmp_path.iterdir()} == {"demo.mp4", "expressions.png", "demo_frames.png", "anatomy.png",
                                                     "ict_neutral.png", "ict_three_quarter.png"} | said
    frames = sum(1 for _ in iio.imiter(tmp_path / "demo.mp4"))
    assert frames == demo_stream().n_frames
    sheet = iio.imread(tmp_path / "expressions.png")
    assert sheet.shape[0] > 300 and sheet.shape[1] > 600
    anatomy = iio.imread(tmp_path / "anatomy.png")
    assert anatomy.shape[1] > 2.5 * anatomy.shape[0]  # four poses in a row
    assert iio.imread(tmp_path / "ict_neutral.png").shape == (360, 480, 3)


def test_fdp_without_face_is_one_error_for_play_and_batch(tmp_path, capsys):
    from conftest import cli_error

    stream = tmp_path / "s.fap"
    stream.write_text("2.1\n1 1 25 1\n" + "0 " * 68 + "\n0\n")
    fdp = tmp_path / "head.fdp"
    fdp.write_text("")
    for argv in (["play", stream, "-o", tmp_path / "v.mp4", "--fdp", fdp],
                 ["batch", stream, "-o", tmp_path / "out", "--fdp", fdp]):
        assert "--fdp needs --face MESH" in cli_error(argv, capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["head.fdp", "s.fap"]


def test_help_and_info_load_neither_numba_nor_opengl(tmp_path):
    """`fapplayer --help`, a command's --help and `info` start without the renderer's stack: the
    parser and `info` import only what they use (numba alone took seconds to load)."""
    from fapplayer.stream import FapStream, write_fap

    import numpy as np

    stream = tmp_path / "s.fap"
    write_fap(FapStream.from_values(np.zeros((3, 68))), stream)
    heavy = ("numba", "OpenGL", "pyrender", "scipy", "trimesh", "PIL")
    for argv in (["--help"], ["play", "--help"], ["info", str(stream)], ["info", str(stream), "--json"]):
        code = ("import sys\nfrom fapplayer.cli import main\ntry:\n    main(" + repr(argv) + ")\n"
                "except SystemExit:\n    pass\n"
                f"print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r}))")
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert r.stdout.strip().splitlines()[-1] == "[]", (argv, r.stdout[-300:])
