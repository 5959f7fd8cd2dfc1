"""SIGTERM and SIGHUP stop a run as cleanly as Ctrl-C, also when a library swallows the exception;
a dead run's partial files are removed by the next (issue 16, group 2)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import dead_runs_partial

PROJECT = Path(__file__).resolve().parents[1]


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _long_stream(path: Path, frames: int = 20000) -> None:
    import numpy as np

    from fapplayer.stream import FapStream, write_fap

    values = np.zeros((frames, 68))
    values[:, 2] = 300 + 300 * np.sin(np.arange(frames) / 5)  # open_jaw moving: every frame is drawn
    mask = np.zeros((frames, 68), bool)
    mask[:, 2] = True
    write_fap(FapStream.from_values(values, mask=mask), path)


def _partials(folder: Path) -> list[Path]:
    return [p for p in folder.iterdir() if ".partial-" in p.name and not p.name.startswith(".probe.")]


@pytest.mark.parametrize("signum, output", [(signal.SIGTERM, "out.mp4"), (signal.SIGHUP, "frames/%05d.png")])
def test_a_signal_during_play_leaves_nothing_and_no_ffmpeg(tmp_path, signum, output):
    import fapplayer

    src = Path(fapplayer.__file__).resolve().parents[1]  # the source under test
    env = dict(os.environ, PYTHONPATH=str(src) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    target = tmp_path / "out" / output
    folder = target.parent
    stream = tmp_path / "long.fap"  # long enough to be still playing when the signal comes
    _long_stream(stream)
    # -X faulthandler: should the run hang while unwinding, SIGABRT below makes it print every
    # thread's stack, and the failure says where it hung.
    proc = subprocess.Popen([sys.executable, "-X", "faulthandler", "-m", "fapplayer", "play", str(stream), "-o", str(target),
                             "--size", "160x120", "--quiet"], env=env, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        # Wait for frames in progress: a partial file with frames in it, or a frame folder with
        # some PNGs. (Signals in the set-up, while the face and GL start, are the swallowing tests
        # below: there the timing decides which library the exception lands in.)
        while time.monotonic() < deadline and proc.poll() is None:
            found = _partials(folder) if folder.is_dir() else []
            if any((p.is_file() and p.stat().st_size > 2048) or (p.is_dir() and len(list(p.iterdir())) > 3)
                   for p in found):
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read()
        helpers = _children(proc.pid)
        proc.send_signal(signum)
        try:
            _, err = proc.communicate(timeout=180)  # a loaded machine (load 10 on 2 cores) is slow to unwind
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGABRT)
            _, err = proc.communicate(timeout=60)
            pytest.fail(f"the run did not stop within 180 s of {signal.Signals(signum).name}; its threads:\n{err}")
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signum, err
    assert err.strip() == f"error: stopped by {signal.Signals(signum).name}"
    assert not (tmp_path / "out").exists()  # nothing left, the folders made for the output neither
    for pid in helpers:  # ffmpeg is gone too
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split(")")[1][:3]


def test_the_next_run_removes_partials_of_dead_processes_only(tmp_path):
    from fapplayer.files import check_outputs
    from fapplayer.partials import claim_partial, drop_partial

    stale_file = dead_runs_partial(tmp_path / "out.mp4")
    stale_frames = dead_runs_partial(tmp_path / "frames", folder=True)
    (stale_frames / "00000.png").write_bytes(b"half a frame")
    live = claim_partial(tmp_path / "other.mp4")  # this process's: still being written
    unrelated = tmp_path / ".notes.partial-list.txt"
    unrelated.write_text("not ours")
    check_outputs({"-o": tmp_path / "new.mp4"})
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([live.name, unrelated.name]) and not stale_file.exists()
    drop_partial(live)


@pytest.mark.parametrize("broken", [False, True])
def test_a_stop_that_a_library_swallows_still_stops_play_and_leaves_nothing(tmp_path, monkeypatch, capsys, broken):
    """trimesh wraps its optional imports in `except BaseException`: a SIGTERM that landed there, while
    pyrender imported it, was lost, and the run went on to write its video. A stop that left a
    module half-imported made a later error (`broken`), which is reported as the stop, not as bad input."""
    import fapplayer.play.player as player
    from fapplayer.cli import main
    from fapplayer.errors import BackendError

    real = player.Renderer

    def renderer_that_swallows(*args, **kwargs):
        try:
            signal.raise_signal(signal.SIGTERM)  # handled in this thread, inside the try
        except BaseException:  # noqa: BLE001 - what such a library does
            pass
        if broken:
            raise BackendError("rendering frame 0 failed: AttributeError: module 'networkx' has no attribute "
                               "'bidirectional_shortest_path'")
        return real(*args, **kwargs)

    monkeypatch.setattr(player, "Renderer", renderer_that_swallows)
    stream = tmp_path / "s.fap"
    _long_stream(stream, frames=40)
    out = tmp_path / "out" / "o.mp4"
    out.parent.mkdir()
    code = main(["play", str(stream), "-o", str(out), "--size", "64x48", "--quiet"])
    assert code == 128 + signal.SIGTERM
    assert capsys.readouterr().err.strip() == "error: stopped by SIGTERM"
    assert list(out.parent.iterdir()) == []


def test_nothing_moves_into_place_after_a_stop_and_the_stop_is_forgotten_after_the_run(tmp_path):
    from fapplayer.files import write_text
    from fapplayer.stopping import Stopped, watch

    with watch():
        try:
            signal.raise_signal(signal.SIGINT)
        except Stopped as exc:  # swallowed, as a library might
            assert exc.signum == signal.SIGINT
        with pytest.raises(Stopped):
            write_text(tmp_path / "a.txt", "x")
    assert list(tmp_path.iterdir()) == []
    write_text(tmp_path / "b.txt", "x")  # outside the run, no stop is remembered
    assert [p.name for p in tmp_path.iterdir()] == ["b.txt"]


def test_a_signal_the_run_was_started_ignoring_stays_ignored():
    from fapplayer.stopping import watch

    before = signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup
    try:
        with watch():
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) not in (signal.SIG_IGN, signal.SIG_DFL)
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, before)
