"""Writing outputs safely: a hidden partial name beside the target, renamed into place at the end.

This is the one place that writes files atomically; every stage that writes (streams, faces,
FDP files, the DFFD cache, pictures, videos) goes through `atomic_path`, and the one place that
decides, before any work, whether an output may be written at all (`check_outputs`). It
imports nothing of the project but its errors and stopping.py (no result moves into place after
a stop signal), so any stage may use it without breaking the one-way flow.
"""
from __future__ import annotations

import os
import re
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path


from .errors import FapplayerError, OutputError
from .stopping import add_cleanup, raise_if_stopped

_MIN_FREE = 4096  # bytes: less than a block free is a full disk

_FIELD = re.compile(r"%0?\d*d")


def is_pattern(path: str | os.PathLike) -> bool:
    """True for a numbered-file pattern such as frames/%05d.png."""
    return _FIELD.search(Path(path).name) is not None


def pattern_number(pattern: str, name: str) -> int | None:
    """k when `name` is exactly `pattern % k` (k >= 0), else None."""
    m = _FIELD.search(pattern)
    if m is None:
        return None
    found = re.fullmatch(re.escape(pattern[: m.start()]) + r"(\d+)" + re.escape(pattern[m.end():]), name)
    if found is None:
        return None
    k = int(found.group(1))
    return k if pattern % k == name else None


def _same_file(a: Path, b: Path) -> bool:
    """One file under two names: the same path, a symbolic link to it, or a hard link."""
    try:
        if os.path.samefile(a, b):
            return True
    except OSError:  # one of them does not exist (yet)
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def _covers(output: Path, other: Path) -> bool:
    """Whether writing `output` (a path or a %d pattern) writes the file `other`."""
    if is_pattern(output):
        return _same_file(output.parent, other.parent) and pattern_number(output.name, other.name) is not None
    return _same_file(output, other)


def check_outputs(outputs: Mapping[str, str | os.PathLike | None],
                  inputs: Mapping[str, str | os.PathLike | None] = {}) -> None:
    """Refuse, before any work, outputs that would overwrite an input or each other.

    `outputs` and `inputs` map what each file is to the user ("-o", "--audio", "STREAM") to its
    path (None: not given). An output may be a %d pattern, standing for every file it numbers.
    Same paths, symbolic links and hard links (os.path.samefile) all count as one file.
    """
    outs = [(what, Path(p)) for what, p in outputs.items() if p is not None]
    ins = [(what, Path(p)) for what, p in inputs.items() if p is not None]
    for what, out in outs:
        for role, given in ins:
            if _covers(out, given):
                raise OutputError(f"the output ({what}) is the input {role} {given}: writing it would destroy "
                                  "the input; choose another output name", out)
    for i, (what, out) in enumerate(outs):
        for other_what, other in outs[i + 1:]:
            if _covers(out, other) or _covers(other, out):
                raise OutputError(f"the outputs {what} and {other_what} are one file ({other}): "
                                  "choose different names", out)
    for _, out in outs:
        check_writable(out)


def check_writable(path: str | os.PathLike) -> None:
    """Refuse an output that cannot be written, before the work that would fill it.

    The target must not be a folder, nor a read-only or immutable file; its folder must exist
    or be creatable, must accept a new file (tried: permissions, read-only mounts and immutable
    folders all show), and its disk must not be full. Missing folders are not made here (a bad
    input found later would leave them behind) but by the writer, which removes them again if it
    fails. The dead runs' partial files in the folder are removed (`remove_stale_partials`).
    """
    out = Path(path)
    if not is_pattern(out) and out.is_dir():
        raise OutputError("is a folder: expected the name of a file to write", out)
    folder = out.parent
    existing = folder
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{existing} is a file, not a folder, so nothing can be written under it", out)
    try:
        probe = partial_path(existing / "probe")
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o600))
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"cannot write in the folder {existing}: {exc.strerror or exc}", out) from None
    if existing == folder:
        remove_stale_partials(folder)
    if not is_pattern(out) and out.exists() and not os.access(out, os.W_OK):
        raise OutputError("cannot replace the file: it is read-only or immutable", out)
    st = os.statvfs(existing)
    free = (st.f_bfree if os.geteuid() == 0 else st.f_bavail) * st.f_frsize
    if free < _MIN_FREE:
        raise OutputError(f"no space left on the device of {folder} ({free} bytes free)", out)


def write_failure(exc: BaseException, path: str | os.PathLike) -> FapplayerError:
    """The one-line error for a failure while writing `path` (a full disk, a vanished folder...)."""
    if isinstance(exc, FapplayerError):
        return exc
    if isinstance(exc, OSError):
        return OutputError(f"cannot write the file: {exc.strerror or exc}", path)
    return OutputError(f"writing failed: {type(exc).__name__}: {exc}".splitlines()[0], path)


# -- partial files --------------------------------------------------------------------------
# A partial name is `.STEM.partial-SPACE-PID-TOKEN.SUFFIX`: SPACE names the process's PID space
# (host, boot and PID namespace, hashed), TOKEN is random and ends in a check over SPACE, PID and
# the random part, so a user's `.notes.partial-2023-12` never passes for one of ours however it
# is shaped. While a partial is written, its writer holds an advisory lock (flock) on it. It is
# removed by another run only when provably dead: the lock is free, and either it was written
# in this PID space by a process that is gone, or nothing touched it for STALE_SECONDS (another
# host or container: its PID means nothing here, and a lock over NFS may be lost when a
# process closes a second descriptor of the file).
_PARTIAL = re.compile(r"\.(?P<stem>.*)\.partial-(?P<space>[0-9a-f]{8})-(?P<pid>[1-9][0-9]{0,9})-"
                      r"(?P<rand>[0-9a-f]{10})(?P<check>[0-9a-f]{6})(?P<rest>(?:\..*)?)", re.DOTALL)
#: A partial of another PID space (host, container) is removed only when untouched this long.
STALE_SECONDS = 24 * 3600.0
_space: list[str] = []
_live: dict[str, int] = {}  # this process's partials being written -> the descriptor holding their lock
_made_here: list[Path] = []  # folders this process made for its outputs (a hard stop removes the empty ones)


def pid_space() -> str:
    """8 hex digits naming this process's PID space: host name, boot and PID namespace (a PID means something only within it)."""
    if not _space:
        import hashlib
        import socket

        parts = [socket.gethostname()]
        for name in ("/proc/sys/kernel/random/boot_id",):
            try:
                with open(name, encoding="ascii") as fh:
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
    """What a partial file's name says: the target's stem, its writer's PID space and PID, the rest of the name."""

    stem: str
    space: str
    pid: int
    rest: str

    @property
    def ours_here(self) -> bool:
        """Written by this process."""
        return self.space == pid_space() and self.pid == os.getpid()


def parse_partial(name: str) -> PartialName | None:
    """What a partial name says, or None when the name is not one of ours (its check fails)."""
    m = _PARTIAL.fullmatch(name)
    if m is None or _check(m["space"], int(m["pid"]), m["rand"]) != m["check"]:
        return None
    return PartialName(m["stem"], m["space"], int(m["pid"]), m["rest"])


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
    """Whether another process holds the lock on `path` (None: cannot tell); when it is free we keep it while deciding."""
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


def _is_dead(entry: os.DirEntry, name: PartialName, now: float) -> bool:
    """Whether the partial `entry` is provably abandoned (see the scheme above)."""
    if name.ours_here or entry.path in _live:
        return False
    try:
        st = entry.stat(follow_symlinks=False)
    except OSError:
        return False
    import stat as st_mod

    folder = st_mod.S_ISDIR(st.st_mode)
    if not (folder or st_mod.S_ISREG(st.st_mode)):
        return False  # a link or a device with our kind of name: not something we made
    if _locked(entry.path, folder) is not False:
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
    import time

    try:
        entries = list(os.scandir(folder))
    except OSError:
        return []
    now = time.time()
    removed = []
    for entry in entries:
        name = parse_partial(entry.name)
        if name is not None and _is_dead(entry, name, now) and _remove(entry.path):
            removed.append(Path(entry.path))
    return removed


def remove_stale_partials_of(path: str | os.PathLike) -> list[Path]:
    """Remove the dead partials of one target (`partial_path`'s names for `path`, derived names included)."""
    import time

    p = Path(path)
    stem = _stem(p)
    try:
        entries = [e for e in os.scandir(p.parent) if e.name.startswith(f".{stem}.partial-")]
    except OSError:
        return []
    now = time.time()
    removed = []
    for entry in entries:
        name = parse_partial(entry.name)
        if name is not None and name.stem == stem and _is_dead(entry, name, now) and _remove(entry.path):
            removed.append(Path(entry.path))
    return removed


def _stem(p: Path) -> str:
    return p.stem


def partial_path(path: str | os.PathLike) -> Path:
    """A new hidden name beside `path` that keeps its suffix (ffmpeg and Pillow pick formats from it); not created.

    Use `claim_partial` for a partial that is written: it is created and locked at once.
    """
    import secrets

    p = Path(path)
    space, pid, rand = pid_space(), os.getpid(), secrets.token_hex(5)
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
        pass  # a file system without locks: the name and the age still tell
    _live[str(tmp)] = fd
    if exclusive:
        other = _older_writer(p, tmp)
        if other is not None:
            drop_partial(tmp)
            remove_made(made)
            raise OutputError(f"another run is writing this file now (its partial {other}): wait for it, or "
                              "choose another output", p)
    return tmp


def _older_writer(path: Path, mine: Path) -> str | None:
    """The name of a live partial of `path` claimed before `mine` by another process, if any."""
    stem = _stem(path)
    try:
        entries = [e for e in os.scandir(path.parent) if e.name.startswith(f".{stem}.partial-")]
        me = os.stat(mine)
    except OSError:
        return None
    key_mine = (me.st_ctime_ns, mine.name)
    for entry in entries:
        name = parse_partial(entry.name)
        if name is None or name.stem != stem or entry.path in _live or name.rest != path.suffix:
            continue
        if name.ours_here:
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if (st.st_ctime_ns, entry.name) < key_mine and _locked(entry.path, False) is not False:
            return entry.name
    return None


def _release(tmp: Path) -> None:
    fd = _live.pop(str(tmp), None)
    if fd is not None:
        os.close(fd)


def commit_partial(tmp: str | os.PathLike, path: str | os.PathLike, *, after_stop: bool = False) -> Path:
    """Move a claimed partial into place as `path` (not after a stop signal unless `after_stop`); its lock goes."""
    tmp, p = Path(tmp), Path(path)
    if not after_stop:
        raise_if_stopped()  # a stop that a library swallowed must not let a result into place
    os.replace(tmp, p)
    _release(tmp)
    return p


def drop_partial(tmp: str | os.PathLike) -> None:
    """Remove a claimed partial (file or folder) and release it."""
    tmp = Path(tmp)
    _remove(str(tmp)) if os.path.lexists(tmp) else None
    _release(tmp)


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


@contextmanager
def atomic_path(path: str | os.PathLike, *, after_stop: bool = False) -> Iterator[Path]:
    """Yield a partial name to write (created empty, locked); on success it is renamed to `path`, on any error removed.

    After a stop signal nothing is renamed into place (stopping.py), unless `after_stop`: a record
    of what was done, written on purpose while the run unwinds (a batch's report).
    The partial is created with the usual umask mode (a temporary file from `tempfile` would stay
    private, 0600); folders made for it go again when it fails.
    """
    p = Path(path)
    made = make_parents(p)
    tmp = claim_partial(p)
    try:
        yield tmp
        commit_partial(tmp, p, after_stop=after_stop)
        made = []
    except FapplayerError:
        raise
    except OSError as exc:  # a full disk, a folder gone meanwhile: one line naming the target
        raise write_failure(exc, p) from None
    finally:
        drop_partial(tmp)
        remove_made(made)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to `path` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str, *, after_stop: bool = False) -> Path:
    """Write `text` as UTF-8 with LF line ends to `path` atomically (`after_stop`: see `atomic_path`)."""
    with atomic_path(path, after_stop=after_stop) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
    return Path(path)
