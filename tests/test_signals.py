"""SIGTERM and SIGHUP stop a run as cleanly as Ctrl-C; a dead run's partial files are removed by the next (issue 16, group 2)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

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
        # some PNGs. (A signal in the set-up before, while the face and GL start, was once seen to
        # hang the unwinding for minutes: see the stop note; the frame loop is what is tested.)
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
    assert list(folder.iterdir()) == [], list(folder.iterdir())
    for pid in helpers:  # ffmpeg is gone too
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split(")")[1][:3]


def test_the_next_run_removes_partials_of_dead_processes_only(tmp_path):
    from fapplayer.output.files import check_outputs, partial_path

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale_file = tmp_path / f".out.partial-{dead.pid}-0.mp4"
    stale_mux = tmp_path / f".out.partial-{dead.pid}-1.mux.mp4"
    stale_frames = tmp_path / f".frames.partial-{dead.pid}-2"
    for p in (stale_file, stale_mux):
        p.write_bytes(b"half a video")
    stale_frames.mkdir()
    (stale_frames / "00000.png").write_bytes(b"half a frame")
    live = partial_path(tmp_path / "other.mp4")  # this process's: still being written
    live.write_bytes(b"in progress")
    unrelated = tmp_path / ".notes.partial-list.txt"
    unrelated.write_text("not ours")
    check_outputs({"-o": tmp_path / "new.mp4"})
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([live.name, unrelated.name])
