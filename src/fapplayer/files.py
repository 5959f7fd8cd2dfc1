"""Writing outputs safely: a hidden partial name beside the target, renamed into place at the end.

This is the one place that writes files atomically; every stage that writes (streams, faces,
FDP files, the DFFD cache, pictures, videos) goes through `atomic_path`, and the one place that
decides, before any work, whether an output may be written at all (`check_outputs`). It
imports nothing of the project but its errors, partials.py and stopping.py (no result moves into
place after a stop signal), so any stage may use it without breaking the one-way flow.
"""
from __future__ import annotations

import os
import re
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path

from .errors import FapplayerError, OutputError, write_failure
from .partials import (claim_partial, commit_partial, drop_partial, make_parents, partial_path, remove_made,
                       remove_stale_partials)
from .stopping import raise_if_stopped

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


def file_identity(path: str | os.PathLike) -> str:
    """One string for every name of one file: its device and inode when it exists (symbolic and
    hard links alike), else the path with its links resolved."""
    try:
        st = os.stat(path)
        return f"inode:{st.st_dev}:{st.st_ino}"
    except OSError:  # not there (yet), or not reachable
        return "path:" + os.path.realpath(path)


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """One file under two names: the same path, a symbolic link to it, or a hard link."""
    return file_identity(a) == file_identity(b) or os.path.realpath(a) == os.path.realpath(b)


def _covers(output: Path, other: Path) -> bool:
    """Whether writing `output` (a path or a %d pattern) writes the file `other`."""
    if is_pattern(output):
        return same_file(output.parent, other.parent) and pattern_number(output.name, other.name) is not None
    return same_file(output, other)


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


#: The files of the `one_commit` block under way in this thread (None: each file moves alone).
_GROUP: ContextVar[list | None] = ContextVar("fapplayer_one_commit", default=None)


@contextmanager
def one_commit() -> Iterator[None]:
    """Within the block, every `atomic_path` file moves into place at its end: after a stop or a
    failure inside the block, none does (a rename that fails half way leaves the ones before it).

    A set of files that only make sense together (a mesh, its textures and its FDP; a fitted head
    and the points it was fitted to) must not be left half new after a stop or a full disk: a new
    mesh beside the old FDP loads, and is wrong. The stop is asked once, before the first move;
    after it the rest follow. A block inside another is part of the outer one.
    """
    if _GROUP.get() is not None:
        yield
        return
    pending: list[tuple[Path, Path, list[Path]]] = []
    token = _GROUP.set(pending)
    try:
        yield
        raise_if_stopped()
        while pending:
            tmp, p, _ = pending[0]
            try:
                commit_partial(tmp, p, after_stop=True)
            except OSError as exc:
                raise write_failure(exc, p) from None
            pending.pop(0)
    finally:
        _GROUP.reset(token)
        for tmp, _, made in reversed(pending):  # what did not move: gone, with the folders made for it
            drop_partial(tmp)
            remove_made(made)


@contextmanager
def atomic_path(path: str | os.PathLike, *, after_stop: bool = False) -> Iterator[Path]:
    """Yield a partial name to write (created empty, locked); on success it is renamed to `path`, on any error removed.

    After a stop signal nothing is renamed into place (stopping.py), unless `after_stop`: a record
    of what was done, written on purpose while the run unwinds (a batch's report).
    Inside `one_commit`, the rename waits for the block's end, which asks for a stop once for
    all its files (so `after_stop` has no effect there: a record written while unwinding is not
    part of a set).
    The partial is created with the usual umask mode (a temporary file from `tempfile` would stay
    private, 0600); folders made for it go again when it fails.
    """
    p = Path(path)
    group = _GROUP.get()
    made = make_parents(p)
    tmp = None
    try:
        tmp = claim_partial(p)
        yield tmp
        if group is not None:
            group.append((tmp, p, made))  # one_commit moves it, or removes it
            tmp, made = None, []
        else:
            commit_partial(tmp, p, after_stop=after_stop)
            made = []
    except FapplayerError:
        raise
    except OSError as exc:  # a full disk, a folder gone meanwhile: one line naming the target
        raise write_failure(exc, p) from None
    finally:
        if tmp is not None:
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
