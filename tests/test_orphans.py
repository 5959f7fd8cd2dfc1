"""No process outlives its parent, whatever killed it, and the next run removes what they left
(issue 28, group 3): a batch parent SIGKILLed mid-render used to leave its worker (hung in
FrameWriter.abort after its parent-death SIGTERM), the worker's ffmpeg and multiprocessing's
resource tracker alive for ever, and the partial video on disk."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import source_env
from test_batch import write_streams


def descendants(pid: int) -> list[int]:
    """Every process below `pid` (children, theirs, ...)."""
    parents = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parents[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    found, frontier = [], [pid]
    while frontier:
        here = frontier.pop()
        kids = [p for p, pp in parents.items() if pp == here]
        found += kids
        frontier += kids
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def partials(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if ".partial-" in p.name]


def batch(tmp_path: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "fapplayer", "batch", str(tmp_path / "in"), "-o", str(tmp_path / "out"),
                             "--size", "160x120", "--jobs", "1", "--quiet"], env=source_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)


def kill_and_check(proc: subprocess.Popen, children: list[int]) -> None:
    """SIGKILL `proc`; every one of `children` must be gone within 5 s."""
    try:
        proc.kill()
        proc.wait()
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and any(alive(p) for p in children):
            time.sleep(0.05)
        left = [(p, Path(f"/proc/{p}/cmdline").read_bytes().replace(b"\0", b" ")[:80]) for p in children if alive(p)]
        assert not left, f"alive 5 s after their parent was killed: {left}"
    finally:
        for p in children:
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_a_worker_whose_parent_dies_while_it_starts_ends(tmp_path):
    """Killed as the worker starts (before it could ask to die with its parent): it used to live on and render."""
    write_streams(tmp_path / "in", 1, 3000)
    proc = batch(tmp_path)
    deadline = time.monotonic() + 120
    workers: list[int] = []
    while time.monotonic() < deadline and not workers and proc.poll() is None:
        workers = [p for p in descendants(proc.pid) if b"spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes()]
        time.sleep(0.01)
    assert workers, proc.stderr.read() if proc.poll() is not None else "no worker started"
    kill_and_check(proc, descendants(proc.pid))


def test_a_sigkilled_batch_leaves_no_process_and_the_next_run_cleans_up(tmp_path):
    write_streams(tmp_path / "in", 2, 3000)
    out = tmp_path / "out"
    proc = batch(tmp_path)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        # rendering: the worker's ffmpeg is writing its partial video
        if out.is_dir() and any(p.suffix == ".mp4" for p in partials(out)):
            time.sleep(1.0)
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read()
    children = descendants(proc.pid)
    assert len(children) >= 3, children  # the worker, its ffmpeg, the resource tracker
    kill_and_check(proc, children)
    small = tmp_path / "small"
    write_streams(small, 1, 3)
    (small / "s0.fap").rename(small / "tiny.fap")
    r = subprocess.run([sys.executable, "-m", "fapplayer", "batch", str(small / "tiny.fap"), "-o", str(out),
                        "--size", "64x48", "--quiet"], env=source_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert partials(out) == []
