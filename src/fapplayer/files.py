"""Writing outputs safely: a hidden partial name beside the target, renamed into place at the end.

This is the one place that writes files atomically; every stage that writes (streams, faces,
FDP files, the DFFD cache, pictures, videos) goes through `atomic_path`, and the one place that
decides, before any work, whether an output may be written at all (`check_outputs`). It
imports nothing of the project but its errors and stopping.py (no result moves into place after
a stop signal), so any stage may use it without breaking the one-way flow.
"""
from __future__ import annotations

import itertools
import os
import re
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path


from .errors import FapplayerError, OutputError
from .stopping import raise_if_stopped

_MIN_FREE = 4096  # bytes: less than a block free is a full disk

_serial = itertools.count()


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
    or be creatable (it is created), must accept a new file (tried: permissions, read-only
    mounts and immutable folders all show), and its disk must not be full.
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
        folder.mkdir(parents=True, exist_ok=True)
        probe = partial_path(out.with_name("probe"))
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"cannot write in the folder {folder}: {exc.strerror or exc}", out) from None
    remove_stale_partials(folder)
    if not is_pattern(out) and out.exists() and not os.access(out, os.W_OK):
        raise OutputError("cannot replace the file: it is read-only or immutable", out)
    st = os.statvfs(folder)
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


_PARTIAL = re.compile(r"\..*\.partial-(\d+)-\d+(?:\..*)?")


def _partial_writer(name: str) -> int | None:
    """The id of the process that wrote a partial file (`partial_path`, or a name derived from one), else None."""
    m = _PARTIAL.fullmatch(name)
    return int(m.group(1)) if m else None


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_partials(folder: str | os.PathLike) -> list[Path]:
    """Remove the partial files and frame folders that dead processes left in `folder`.

    A run stopped by SIGKILL (or a power cut) cannot clean up after itself; its partial names
    carry its process id (`partial_path`), so the next run into the folder can tell them from a
    live run's. Returns what was removed.
    """
    import shutil

    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        writer = _partial_writer(entry.name)
        if writer is None or _alive(writer):
            continue
        try:
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path)
            else:
                os.unlink(entry.path)
            removed.append(Path(entry.path))
        except OSError:
            pass  # not ours to remove after all (permissions): leave it
    return removed


def partial_path(path: str | os.PathLike) -> Path:
    """A hidden name beside `path` that keeps its suffix (ffmpeg and Pillow pick formats from it).

    The name carries the process id (so that a later run can tell a dead process's leftovers)
    and a serial number (so that two writers in one process never share it).
    """
    p = Path(path)
    return p.with_name(f"{_partial_prefix(p)}{os.getpid()}-{next(_serial)}{p.suffix}")


def _partial_prefix(p: Path) -> str:
    return f".{p.stem}.partial-"


def partials_of(path: str | os.PathLike, pid: int | None = None) -> list[Path]:
    """The partial files beside `path` written by process `pid` (None: by any), names derived from them included.

    For cleaning up after a writer that was killed: it never reached its own clean-up.
    """
    p = Path(path)
    prefix = _partial_prefix(p)
    try:
        names = [q.name for q in p.parent.iterdir() if q.name.startswith(prefix)]
    except OSError:
        return []
    found = []
    for name in names:
        writer = _partial_writer(name)
        if writer is not None and (pid is None or writer == pid):
            found.append(p.parent / name)
    return sorted(found)


@contextmanager
def atomic_path(path: str | os.PathLike, *, after_stop: bool = False) -> Iterator[Path]:
    """Yield a partial name to write; on success it is renamed to `path`, on any error removed.

    After a stop signal nothing is renamed into place (stopping.py), unless `after_stop`: a record
    of what was done, written on purpose while the run unwinds (a batch's report).
    The file is created by whoever writes it, so it gets the usual umask mode (a temporary file
    from `tempfile` would stay private, 0600).
    """
    p = Path(path)
    tmp = partial_path(p)
    try:
        yield tmp
        if not after_stop:
            raise_if_stopped()  # a stop that a library swallowed must not let a result into place
        os.replace(tmp, p)
    except FapplayerError:
        raise
    except OSError as exc:  # a full disk, a folder gone meanwhile: one line naming the target
        raise write_failure(exc, p) from None
    finally:
        tmp.unlink(missing_ok=True)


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
