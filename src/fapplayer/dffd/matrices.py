"""DFFD matrices in the on-disk cache (.npz), keyed by a hash of every input, the code and a format version."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .. import cache

# Bump when the matrices for the same inputs would change in a way the code hash cannot see.
FORMAT_VERSION = 2


def matrix_key(*parts: object) -> str:
    """The cache key of a Deformer's matrices: its inputs, the DFFD code and FORMAT_VERSION."""
    return cache.hash_parts(f"fapplayer-dffd-v{FORMAT_VERSION}-{cache.code_hash(__package__)}", *parts)


def _path(key: str) -> Path:
    return cache.cache_dir() / "dffd" / f"{key[:40]}.npz"


def load_matrices(key: str, shapes: list[tuple[int, int]]) -> list[sp.csr_matrix] | None:
    """The matrices cached under key, when they are exactly `shapes` of finite float64; else None
    (absent, stale, unreadable or not what this key should hold: the caller rebuilds)."""
    try:
        with np.load(_path(key), allow_pickle=False) as f:
            if str(f["key"]) != key or int(f["version"]) != FORMAT_VERSION or int(f["count"]) != len(shapes):
                return None
            out = []
            for i, expected in enumerate(shapes):
                shape = tuple(int(s) for s in f[f"shape{i}"])
                data, indices, indptr = f[f"data{i}"], f[f"indices{i}"], f[f"indptr{i}"]
                if (shape != tuple(expected) or data.dtype != np.float64 or indices.dtype.kind != "i"
                        or indptr.dtype.kind != "i" or data.ndim != 1 or not np.isfinite(data).all()):
                    return None
                M = sp.csr_matrix((data, indices, indptr), shape=shape)
                M.check_format(full_check=True)
                out.append(M)
        return out
    except Exception:  # a truncated or foreign file is rebuilt, never trusted
        return None


def save_matrices(key: str, *matrices: sp.csr_matrix) -> None:
    """Store the matrices under key (atomically; a cache that cannot be written is said once)."""
    arrays: dict[str, np.ndarray] = {"key": np.array(key), "version": np.array(FORMAT_VERSION),
                                     "count": np.array(len(matrices))}
    for i, M in enumerate(matrices):
        arrays.update({f"shape{i}": np.array(M.shape), f"data{i}": M.data,
                       f"indices{i}": M.indices, f"indptr{i}": M.indptr})

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as out:
            np.savez(out, **arrays)

    cache.store(_path(key), write, "DFFD")
