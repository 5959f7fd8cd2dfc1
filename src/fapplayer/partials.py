"""What a run writes before it is done: partial files, and the folders made for them.

A partial name is `.STEM.partial-SPACE-PID-TOKEN.SUFFIX` beside its target; while it is written
its writer holds an advisory lock on it; another run removes one only when it is provably ours
and provably dead (below). `files.atomic_path` writes through these names; a hard stop removes
this process's own (stopping.add_cleanup).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from .errors import OutputError, write_failure
from .stopping import add_cleanup, raise_if_stopped

# -- partial files --------------------------------------------------------------------------
# A partial name is `.STEM.partial-SPACE-PID-TOKEN.SUFFIX`: SPACE names the process's PID space
# (host, boot and PID namespace, hashed), TOKEN is random and ends in a check over SPACE, PID and
# the random part, so a user's `.notes.partial-2023-12` never passes for one of ours however it
# is shaped; the token starts with the claim's time (milliseconds, hex), which orders claims of
# one target (a file's times change as it is written). While a partial is written, its writer
# holds an advisory lock (flock) on it. It is removed by another run only when provably dead:
# the lock is free (or, on a file system without locks, cannot be asked), and either it was
# written in this PID space by a process that is gone, or nothing touched it for STALE_SECONDS
# (another host or container: its PID means nothing here, and a lock over NFS may be lost when
# a process closes a second descriptor of the file).
_PARTIAL = re.compile(r"\.(?P<stem>.*)\.partial-(?P<space>[0-9a-f]{8})-(?P<pid>[1-9][0-9]{0,9})-"
                      r"(?P<rand>(?P<claimed>[0-9a-f]{11})[0-9a-f]{5})(?P<check>[0-9a-f]{6})(?P<rest>(?:\..*)?)",
                      re.DOTALL)
#: A partial of another PID space (host, container) is removed only when untouched this long.
STALE_SECONDS = 24 * 3600.0
_space: list[str] = []
_live: dict[str, int] = {}  # this process's partials being written -> the descriptor holding their lock
_claim_made: dict[str, list[Path]] = {}  # a partial -> the folders its claim made (gone again when it is dropped)
_made_here: list[Path] = []  # folders this process made for its outputs (a hard stop removes the empty ones)


def pid_space() -> str:
    """8 hex digits naming this process's PID space: host name, boot and PID namespace (a PID means something only within it)."""
    if not _space:
        import hashlib
        import socket

        parts = [socket.gethostname()]
        try:
            with open("/proc/sys/kernel/random/boot_id", encoding="ascii") as fh:
                parts.append(fh.read().strip())
        except OSError:
            parts.append("")
        try:
            parts.append(str(os.stat("/proc/self/ns/pid").st_ino))
        except OSError:
            parts.append("")
        _space.append(hashlib.sha256("\0".join(parts).encode()).hexdigest()[:8])
    return _space[0]


def _check(space: str, pid: int, rand: str) -> str:
    import hashlib

    return hashlib.sha256(f"fapplayer partial {space} {pid} {rand}".encode()).hexdigest()[:6]


@dataclass(frozen=True)
class PartialName:
    """What a partial file's name says: the target's stem, its writer's PID space and PID, the rest
    of the name, and when it was claimed (milliseconds since the epoch)."""

    stem: str
    space: str
    pid: int
    rest: str
    claimed: int = 0

    @property
    def ours_here(self) -> bool:
        """Written by this process."""
        return self.space == pid_space() and self.pid == os.getpid()


def parse_partial(name: str) -> PartialName | None:
    """What a partial name says, or None when the name is not one of ours (its check fails)."""
    m = _PARTIAL.fullmatch(name)
    if m is None or _check(m["space"], int(m["pid"]), m["rand"]) != m["check"]:
        return None
    return PartialName(m["stem"], m["space"], int(m["pid"]), m["rest"], int(m["claimed"], 16))


def _alive(pid: int) -> bool:
    """Whether process `pid` of this PID space is alive (a zombie is not)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def _locked(path: str, folder: bool) -> bool | None:
    """Whether another process holds the lock on `path` (None: cannot tell); a free lock is
    released again at once (what follows is decided on the partial's name and age)."""
    import fcntl

    try:
        fd = os.open(path, (os.O_RDONLY | os.O_DIRECTORY if folder else os.O_RDONLY) | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return True
    except OSError:  # a file system without locks: nothing can be told
        os.close(fd)
        return None
    os.close(fd)  # released: removal below is decided on the name and the age
    return False


def _writer_alive(path: str, name: PartialName, st: os.stat_result, now: float) -> bool:
    """Whether a live run may still be writing the partial at `path` (see the scheme above)."""
    import stat as st_mod

    locked = _locked(path, st_mod.S_ISDIR(st.st_mode))
    if locked is not None:
        return locked
    # No lock to ask (a file system without them, another user's unreadable file): the name and the age tell.
    if name.space == pid_space():
        return _alive(name.pid)
    return now - st.st_mtime <= STALE_SECONDS


def _is_dead(entry: os.DirEntry, name: PartialName, now: float) -> bool:
    """Whether the partial `entry` is provably abandoned (see the scheme above)."""
    if name.ours_here or entry.path in _live:
        return False
    try:
        st = entry.stat(follow_symlinks=False)
    except OSError:
        return False
    import stat as st_mod

    if not (st_mod.S_ISDIR(st.st_mode) or st_mod.S_ISREG(st.st_mode)):
        return False  # a link or a device with our kind of name: not something we made
    if _writer_alive(entry.path, name, st, now):
        return False
    if name.space == pid_space() and not _alive(name.pid):
        return True
    return now - st.st_mtime > STALE_SECONDS


def _remove(path: str) -> bool:
    import shutil

    try:
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path)
        else:
            os.unlink(path)
        return True
    except OSError:
        return False  # not ours to remove after all (permissions): leave it


def remove_stale_partials(folder: str | os.PathLike) -> list[Path]:
    """Remove the partial files and frame folders that dead runs left in `folder`; what was removed.

    A run stopped by SIGKILL (or a power cut) cannot clean up after itself. Only names that pass
    `parse_partial` and are provably dead (`_is_dead`) go: a user's file never matches, and a
    live run's partial (its lock held), in another container or on another host too, stays.
    """
    return _remove_dead(folder, "")


def _remove_dead(folder: str | os.PathLike, stem: str) -> list[Path]:
    """Remove the dead partials in `folder` (of the target `stem` only, when it is not empty)."""
    import time

    prefix = f".{stem}.partial-" if stem else ""
    try:
        entries = [e for e in os.scandir(folder) if e.name.startswith(prefix)]
    except OSError:
        return []
    now = time.time()
    removed = []
    for entry in entries:
        name = parse_partial(entry.name)
        if name is not None and (not stem or name.stem == stem) and _is_dead(entry, name, now) and _remove(entry.path):
            removed.append(Path(entry.path))
    return removed


def remove_stale_partials_of(path: str | os.PathLike) -> list[Path]:
    """Remove the dead partials of one target (`partial_path`'s names for `path`, derived names included)."""
    p = Path(path)
    return _remove_dead(p.parent, _stem(p))


def _stem(p: Path) -> str:
    return p.stem


def partial_path(path: str | os.PathLike) -> Path:
    """A new hidden name beside `path` that keeps its suffix (ffmpeg and Pillow pick formats from it); not created.

    Use `claim_partial` for a partial that is written: it is created and locked at once.
    """
    import secrets
    import time

    p = Path(path)
    space, pid = pid_space(), os.getpid()
    rand = f"{time.time_ns() // 1_000_000 % 16 ** 11:011x}{secrets.token_hex(3)[:5]}"
    return p.with_name(f".{_stem(p)}.partial-{space}-{pid}-{rand}{_check(space, pid, rand)}{p.suffix}")


def claim_partial(path: str | os.PathLike, *, folder: bool = False, exclusive: bool = False) -> Path:
    """Create (a file, or a folder) and lock a partial name for `path`; it stays this process's until
    `commit_partial` or `drop_partial`.

    `exclusive`: refuse when another live run is writing `path` now (one writer a file: two
    batches whose folders nest, two plays of one output). The oldest claim wins: each newcomer
    sees the older live partial and backs off, so that exactly one of them writes.
    """
    import fcntl

    p = Path(path)
    made = make_parents(p)
    for _ in range(8):
        tmp = partial_path(p)
        try:
            if folder:
                os.mkdir(tmp)
                fd = os.open(tmp, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
            else:
                fd = os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            remove_made(made)
            raise write_failure(exc, p) from None
        break
    else:  # pragma: no cover - eight random names taken
        raise OutputError("cannot find a free partial name", p)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        pass  # a file system without locks: the name and the age still tell (_writer_alive)
    _live[str(tmp)] = fd
    _claim_made[str(tmp)] = made
    if exclusive:
        other = _older_writer(p, tmp)
        if other is not None:
            drop_partial(tmp)
            raise OutputError(f"another run is writing this file now (its partial {other}): wait for it, or "
                              "choose another output", p)
    return tmp


def _older_writer(path: Path, mine: Path) -> str | None:
    """The name of a live partial of `path` claimed before `mine` by another process, if any.

    Claims are ordered by the time their names carry, then by name: every run sees one order, so
    exactly one of any set of runs claiming at once writes."""
    import time

    stem = _stem(path)
    try:
        entries = [e for e in os.scandir(path.parent) if e.name.startswith(f".{stem}.partial-")]
    except OSError:
        return None
    key_mine = (parse_partial(mine.name).claimed, mine.name)
    now = time.time()
    for entry in entries:
        name = parse_partial(entry.name)
        if name is None or name.stem != stem or entry.path in _live or name.rest != path.suffix:
            continue
        if name.ours_here or (name.claimed, entry.name) >= key_mine:
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if _writer_alive(entry.path, name, st, now):
            return entry.name
    return None


def _release(tmp: Path) -> list[Path]:
    """Close the partial's lock; the folders its claim made."""
    fd = _live.pop(str(tmp), None)
    if fd is not None:
        os.close(fd)
    return _claim_made.pop(str(tmp), [])


def commit_partial(tmp: str | os.PathLike, path: str | os.PathLike, *, after_stop: bool = False) -> Path:
    """Move a claimed partial into place as `path` (not after a stop signal unless `after_stop`); its lock goes."""
    tmp, p = Path(tmp), Path(path)
    if not after_stop:
        raise_if_stopped()  # a stop that a library swallowed must not let a result into place
    os.replace(tmp, p)
    _release(tmp)
    return p


def drop_partial(tmp: str | os.PathLike) -> None:
    """Remove a claimed partial (file or folder) and release it, and the folders its claim made
    where they are left empty (whichever caller gives up on it, nothing it made stays)."""
    tmp = Path(tmp)
    if os.path.lexists(tmp):
        _remove(str(tmp))
    remove_made(_release(tmp))


def own_partials() -> list[Path]:
    """This process's partials being written."""
    return [Path(p) for p in _live]


def remove_own_partials() -> None:
    """Remove every partial this process is writing, and the folders it made that are left empty:
    for a hard stop (stopping.hard_stop), which skips the unwinding."""
    for p in list(_live):
        _remove(p)
        _release(Path(p))
    remove_made(list(_made_here))


add_cleanup(remove_own_partials)


def make_parents(path: str | os.PathLike) -> list[Path]:
    """Create the missing folders above `path`; the ones made, outermost first (`remove_made` undoes it)."""
    folder = Path(path).parent
    missing = []
    while not os.path.lexists(folder) and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    made = []
    for f in reversed(missing):
        try:
            os.mkdir(f)
        except FileExistsError:
            continue
        except OSError as exc:
            remove_made(made)
            raise write_failure(exc, path) from None
        made.append(f)
        _made_here.append(f)
    return made


def remove_made(made: list[Path]) -> None:
    """Remove folders `make_parents` made, innermost first, where they are still empty."""
    for f in reversed(made):
        try:
            os.rmdir(f)
        except FileNotFoundError:
            pass
        except OSError:
            continue  # something was put in it since: keep it (and so its parents)
        if f in _made_here:
            _made_here.remove(f)
