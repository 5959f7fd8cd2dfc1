"""The on-disk cache: its folder, its keys and its one warning.

Cached results (the DFFD matrices, the built ICT head) are keyed by a hash of every input and of
the source of every module that computed them (`code_hash`, through `modules.dependencies`), so
a changed algorithm never reads an old result, even when nobody remembered to bump a version.
A cache that cannot be written is said once a run (`CacheWarning`), and the run goes on.
"""
from __future__ import annotations

import hashlib
import os
import warnings
from collections.abc import Callable
from functools import cache
from pathlib import Path

from . import modules
from .files import atomic_path
from .partials import remove_stale_partials

_write_failed: list[str] = []  # set once a write failed: the run carries on without the cache


class CacheWarning(UserWarning):
    """The cache could not be written; what it would hold is computed again next time."""


def cache_dir() -> Path:
    """FAPPLAYER_CACHE_DIR, else $XDG_CACHE_HOME/fapplayer, else ~/.cache/fapplayer."""
    explicit = os.environ.get("FAPPLAYER_CACHE_DIR")
    if explicit:
        return Path(explicit)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "fapplayer"


@cache
def code_hash(*roots: str) -> str:
    """SHA-256 of the source of `roots` (dotted module names) and of every package module they import."""
    h = hashlib.sha256()
    for name in modules.dependencies(*roots):
        h.update(name.encode() + b"\0" + modules.source_bytes(name) + b"\0")
    return h.hexdigest()


def hash_parts(namespace: str, *parts: object) -> str:
    """SHA-256 over a namespace and each part (numpy arrays by dtype, shape and bytes, others by repr)."""
    h = hashlib.sha256(namespace.encode())
    for part in parts:
        if part is None:
            h.update(b"|none")
        elif hasattr(part, "dtype") and hasattr(part, "tobytes"):
            import numpy as np

            a = np.ascontiguousarray(part)
            h.update(f"|{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        elif isinstance(part, bytes):
            h.update(b"|bytes:" + part)
        else:
            h.update(f"|{type(part).__name__}:{part!r}".encode())
    return h.hexdigest()


def new_run() -> None:
    """Forget that a write failed: the next write tries again (and warns again if it fails)."""
    _write_failed.clear()


def store(path: Path, write: Callable[[Path], None], what: str) -> bool:
    """Write a cache file atomically through `write(partial_path)`; False (said once a run) when it cannot be."""
    if _write_failed:
        return False
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_partials(path.parent)  # what a killed run left
        with atomic_path(path) as tmp:
            write(tmp)
        return True
    except (OSError, ValueError) as exc:  # ValueError: zipfile on a file that is not seekable (/dev/null)
        _write_failed.append(str(path))
        reason = getattr(exc, "reason", None) or getattr(exc, "strerror", None) or str(exc)
        warnings.warn(f"the {what} cache cannot be written ({path.parent}: {reason}); going on without it",
                      CacheWarning, stacklevel=3)
        return False
