"""Partial files: a run removes only what is provably ours and provably dead (issue 28, group 2).

A partial's name carries its writer's PID space (host, boot, PID namespace) and a checked
random token, and its writer holds a lock on it while alive (partials.py). A user's file shaped
like one, or a live run's partial in another container or on another host, is never removed.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fapplayer.cli import main

from conftest import dead_runs_partial, source_env

STREAMS = Path(__file__).resolve().parents[1] / "streams"

#: A writer of a partial in another PID space: the name says a PID that is dead here, the space
#: is not ours; it holds its partial (and its lock) until told to stop.
FOREIGN_WRITER = r"""
import os, sys
from pathlib import Path
from fapplayer import partials
dead = int(sys.argv[2])
partials.pid_space = lambda: "0badf00d"  # another host or container
real_getpid = os.getpid
os.getpid = lambda: dead                 # its PID, meaningless here
tmp = partials.claim_partial(Path(sys.argv[1]))
os.getpid = real_getpid
with open(tmp, "ab") as fh:
    fh.write(b"a live video being written")
print(tmp, flush=True)
sys.stdin.read()                         # alive until the test closes its stdin
"""


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _play_into(folder: Path, capsys) -> None:
    assert main(["play", str(STREAMS / "expressions.fap"), "-o", str(folder / "new.gif"), "--size", "32x24",
                 "--quiet", "--fps", "2"]) == 0, capsys.readouterr().err


def test_files_shaped_like_partials_are_the_users_and_stay(tmp_path, capsys):
    user = [".notes.partial-2023-12", ".thesis.partial-1999-2.docx", ".cache.partial-2024-1",
            ".out.partial-1-0.mp4", ".out.partial-0badf00d-99999999-0123456789abcdef012345.mp4"]  # a partial's shape, a wrong check
    for name in user:
        (tmp_path / name).write_text("the user's own")
    _play_into(tmp_path, capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(user + ["new.gif"])


def test_a_live_partial_of_another_pid_space_stays(tmp_path, capsys):
    """A run in another container or on another host: its PID is not alive here, yet it is."""
    writer = subprocess.Popen([sys.executable, "-c", FOREIGN_WRITER, str(tmp_path / "out.mp4"), str(_dead_pid())],
                              env=source_env(), stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        live = Path(writer.stdout.readline().strip())
        assert live.is_file()
        _play_into(tmp_path, capsys)
        assert live.is_file(), "a live run's partial was removed"
    finally:
        writer.stdin.close()
        writer.wait()


def test_a_dead_partial_of_another_pid_space_waits_until_stale(tmp_path, capsys, monkeypatch):
    from fapplayer import partials

    writer = subprocess.Popen([sys.executable, "-c", FOREIGN_WRITER, str(tmp_path / "out.mp4"), str(_dead_pid())],
                              env=source_env(), stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    foreign = Path(writer.stdout.readline().strip())
    writer.stdin.close()
    writer.wait()  # dead now, its lock released: but another host's run may have lost its lock (NFS)
    assert partials.remove_stale_partials(tmp_path) == [] and foreign.exists()
    old = time.time() - partials.STALE_SECONDS - 60
    os.utime(foreign, (old, old))
    assert partials.remove_stale_partials(tmp_path) == [foreign]


def test_dead_partials_of_this_pid_space_go_with_the_next_run(tmp_path, capsys):
    stale = [dead_runs_partial(tmp_path / "out.mp4"), dead_runs_partial(tmp_path / "frames", folder=True)]
    assert all(p.exists() for p in stale)
    _play_into(tmp_path, capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new.gif"]


def test_a_partial_is_locked_while_written_and_named_for_its_writer(tmp_path):
    import fcntl

    from fapplayer import partials

    tmp = partials.claim_partial(tmp_path / "x.mp4")
    name = partials.parse_partial(tmp.name)
    assert name is not None and name.pid == os.getpid() and name.space == partials.pid_space() and tmp.suffix == ".mp4"
    fd = os.open(tmp, os.O_RDONLY)
    try:
        with pytest.raises(BlockingIOError):
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)
    partials.drop_partial(tmp)
    assert list(tmp_path.iterdir()) == [] and partials.own_partials() == []


def test_one_writer_a_file(tmp_path):
    """Two runs writing one output at once (two batches whose folders nest): the later one is refused."""
    from fapplayer import partials
    from fapplayer.errors import OutputError

    writer = subprocess.Popen([sys.executable, "-c", FOREIGN_WRITER, str(tmp_path / "out.mp4"), str(_dead_pid())],
                              env=source_env(), stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        writer.stdout.readline()
        with pytest.raises(OutputError, match="another run is writing this file now"):
            partials.claim_partial(tmp_path / "out.mp4", exclusive=True)
        mine = partials.claim_partial(tmp_path / "other.mp4", exclusive=True)
        partials.drop_partial(mine)
    finally:
        writer.stdin.close()
        writer.wait()
    partials.drop_partial(partials.claim_partial(tmp_path / "out.mp4", exclusive=True))  # free once it is gone


def test_without_locks_the_name_and_the_age_decide(tmp_path, monkeypatch):
    """A file system without flock: a dead run's partial still goes, and it blocks no writer."""
    import fcntl

    from fapplayer import partials

    stale = dead_runs_partial(tmp_path / "out.mp4")

    def no_locks(fd, operation):
        raise OSError(95, "Operation not supported")

    monkeypatch.setattr(fcntl, "flock", no_locks)
    partials.drop_partial(partials.claim_partial(tmp_path / "out.mp4", exclusive=True))  # the dead one is no writer
    assert partials.remove_stale_partials(tmp_path) == [stale] and list(tmp_path.iterdir()) == []


def test_claims_are_ordered_by_the_time_their_names_carry(tmp_path):
    """Which of two live writers came first is what their names say, not their files' times
    (which every write moves on): a writer whose file is older but whose name says it claimed
    later does not hold off this claim."""
    from fapplayer import partials

    later = FOREIGN_WRITER.replace("tmp = partials.claim_partial(", "import time\n"
                                   "now = time.time_ns\n"
                                   "time.time_ns = lambda: now() + 3600 * 10 ** 9  # its name: claimed in an hour\n"
                                   "tmp = partials.claim_partial(", 1)
    writer = subprocess.Popen([sys.executable, "-c", later, str(tmp_path / "out.mp4"), str(_dead_pid())],
                              env=source_env(), stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        foreign = Path(writer.stdout.readline().strip())
        assert partials.parse_partial(foreign.name).claimed > time.time() * 1000 + 3000_000
        time.sleep(0.05)  # its file is older than this claim's
        partials.drop_partial(partials.claim_partial(tmp_path / "out.mp4", exclusive=True))
    finally:
        writer.stdin.close()
        writer.wait()


def test_a_dropped_claim_takes_the_folders_it_made_with_it(tmp_path):
    """Whoever gives up on a partial (say's speech beside a video refused later), the folders its
    claim made go too, where nothing else was put in them."""
    from fapplayer import partials

    tmp = partials.claim_partial(tmp_path / "new" / "deeper" / "out.wav")
    assert tmp.parent == tmp_path / "new" / "deeper"
    partials.drop_partial(tmp)
    assert list(tmp_path.iterdir()) == []
    kept = partials.claim_partial(tmp_path / "new" / "out.wav")
    (tmp_path / "new" / "mine.txt").write_text("the user's")
    partials.drop_partial(kept)
    assert sorted(p.name for p in (tmp_path / "new").iterdir()) == ["mine.txt"]
