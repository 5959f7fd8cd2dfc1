"""Two-level DFFD as sparse matrices: vertices follow second-level controls (eq. 7), which follow
the first-level controls (eq. 6), so a frame is rest + M @ dq with M = W_vertex @ W_second.

A frame is applied in the factored order W_vertex @ (W_second @ dq): W_vertex has about a third of
the composed matrix's entries (each vertex has ~10 natural neighbours, each of which depends on
several feature points), and a frame's cost is the memory the product reads."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.sparse as sp
from numba import njit

from . import matrices
from .sibson import DffdError, OutsideHullError, sibson_coordinates
from .weights import weighted_coordinates


@dataclass(frozen=True)
class ControlGroup:
    """Which source controls may drive which targets (indices; see Deformer.build)."""

    targets: np.ndarray
    sources: np.ndarray

    def __post_init__(self) -> None:
        for name in ("targets", "sources"):
            a = np.asarray(getattr(self, name))
            if a.size == 0:
                a = a.astype(np.int64).reshape(0)
            if a.ndim != 1 or not np.issubdtype(a.dtype, np.integer):
                raise DffdError(f"ControlGroup.{name} must be a 1-D array of integers, "
                                f"found {a.dtype} with shape {a.shape}")
            object.__setattr__(self, name, a.astype(np.int64))


@dataclass(frozen=True)
class BlendBand:
    """Vertices near a region that take part of the region's own field (see Deformer.build).

    targets index rest (each once); shares (0..1, one per target) are how much of the field of
    `sources` (indices into the full second level) each target takes instead of its own row.
    """

    targets: np.ndarray
    shares: np.ndarray
    sources: np.ndarray

    def __post_init__(self) -> None:
        group = ControlGroup(self.targets, self.sources)  # the same index checks
        shares = np.asarray(self.shares, dtype=np.float64).reshape(-1)
        if shares.shape != group.targets.shape or not np.all((shares >= 0) & (shares <= 1)):
            raise DffdError(f"BlendBand.shares must be {len(group.targets)} numbers in 0..1, found {shares.shape}")
        if len(np.unique(group.targets)) != len(group.targets):
            raise DffdError("BlendBand.targets must not repeat a vertex")
        object.__setattr__(self, "targets", group.targets)
        object.__setattr__(self, "sources", group.sources)
        object.__setattr__(self, "shares", shares)


# Serial on purpose: a frame is ~1 ms of memory-bound work, and on 2 shared cores a parallel loop
# waits for a descheduled thread far more often than it gains.
@njit(cache=True, nogil=True)
def _affine_csr(indptr, indices, data, rest, dq, out):
    """out = rest + M @ dq for a CSR matrix M, row by row."""
    for i in range(rest.shape[0]):
        s0, s1, s2 = rest[i, 0], rest[i, 1], rest[i, 2]
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            w = data[p]
            s0 += w * dq[j, 0]
            s1 += w * dq[j, 1]
            s2 += w * dq[j, 2]
        out[i, 0], out[i, 1], out[i, 2] = s0, s1, s2


def _points(a, what: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.size == 0:
        arr = arr.reshape(0, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise DffdError(f"{what} must be an (n, 3) array, found shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise DffdError(f"{what} must be finite")
    return np.ascontiguousarray(arr)


def _weights(v, count: int, what: str) -> np.ndarray:
    if v is None:
        return np.ones(count)
    arr = np.asarray(v, dtype=np.float64)
    if arr.shape != (count,):
        raise DffdError(f"{what} must have shape ({count},), found {arr.shape}")
    return arr


def _group_sources(groups: Sequence[ControlGroup] | None, n_targets: int, n_sources: int,
                   what: str) -> dict[tuple[int, ...], np.ndarray]:
    """Targets by their (sorted, unique) source set; targets in no group take every source."""
    owner = np.full(n_targets, -1, np.int64)
    sets: list[tuple[int, ...]] = []
    for g, group in enumerate(groups or ()):
        if not isinstance(group, ControlGroup):
            raise DffdError(f"{what}[{g}] must be a ControlGroup, found {type(group).__name__}")
        for name, arr, limit in (("targets", group.targets, n_targets),
                                 ("sources", group.sources, n_sources)):
            bad = arr[(arr < 0) | (arr >= limit)]
            if len(bad):
                raise DffdError(f"{what}[{g}].{name} has index {bad[0]}, expected 0..{limit - 1}")
        taken = group.targets[owner[group.targets] >= 0]
        if len(taken):
            raise DffdError(f"{what}: target {taken[0]} is in group {owner[taken[0]]} and "
                            f"in group {g}")
        owner[group.targets] = g
        sets.append(tuple(np.unique(group.sources).tolist()))
    everything = tuple(range(n_sources))
    by_set: dict[tuple[int, ...], list[np.ndarray]] = {}
    free = np.flatnonzero(owner < 0)
    if len(free):
        by_set.setdefault(everything, []).append(free)
    for g, s in enumerate(sets):
        mine = np.flatnonzero(owner == g)
        if len(mine):
            by_set.setdefault(s, []).append(mine)
    return {s: np.sort(np.concatenate(t)) for s, t in by_set.items()}


def _blend(W: sp.csr_matrix, rest: np.ndarray, level2: np.ndarray, fixed: np.ndarray, weights: np.ndarray,
           bands: Sequence[BlendBand]) -> sp.csr_matrix:
    """W with each band's rows moved towards the field of its sources by their shares.

    Where bands overlap, a vertex's shares are scaled to sum to at most 1, so it never takes
    more than the whole of the regions' fields.
    """
    for b, band in enumerate(bands):
        if not isinstance(band, BlendBand):
            raise DffdError(f"blend_bands[{b}] must be a BlendBand, found {type(band).__name__}")
        if len(band.targets) and band.targets.max() >= len(rest) or len(band.sources) and band.sources.max() >= len(level2):
            raise DffdError(f"blend_bands[{b}] has an index beyond rest ({len(rest)}) or the second level ({len(level2)})")
    total = np.zeros(len(rest))
    for band in bands:
        total[band.targets] += band.shares
    norm = np.maximum(total, 1.0)
    correction = sp.csr_matrix(W.shape)
    for b, band in enumerate(bands):
        n = len(band.targets)
        if not n:
            continue
        own = _level(rest[band.targets], level2, fixed, weights, [ControlGroup(np.arange(n), band.sources)],
                     f"blend_bands[{b}]")
        delta = sp.diags(band.shares / norm[band.targets]) @ (own - W[band.targets])
        scatter = sp.csr_matrix((np.ones(n), (band.targets, np.arange(n))), shape=(len(rest), n))
        correction = correction + scatter @ delta
    correction = sp.csr_matrix(correction)
    correction.eliminate_zeros()
    return (W + correction).tocsr()


def _level(targets: np.ndarray, sources: np.ndarray, fixed: np.ndarray, weights: np.ndarray,
           groups, what: str) -> sp.csr_matrix:
    """(len(targets), len(sources)) weighted Sibson matrix; the fixed controls' columns dropped."""
    rows = [np.zeros(0, np.int64)]
    cols, vals = [np.zeros(0, np.int64)], [np.zeros(0)]
    for source_set, target_rows in _group_sources(groups, len(targets), len(sources),
                                                   what).items():
        chosen = np.array(source_set, dtype=np.int64)
        controls = np.vstack([sources[chosen], fixed])
        try:
            U = sibson_coordinates(controls, targets[target_rows])
        except OutsideHullError as exc:
            raise OutsideHullError(f"{what}: {exc.reason} (controls: {len(chosen)} sources and "
                                   f"{len(fixed)} fixed)") from None
        W = weighted_coordinates(U, np.concatenate([weights[chosen], np.ones(len(fixed))]))
        W = W.tocoo()
        moving = W.col < len(chosen)  # fixed controls never move: their columns drop out
        rows.append(target_rows[W.row[moving]])
        cols.append(chosen[W.col[moving]])
        vals.append(W.data[moving])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(len(targets), len(sources)))


class Deformer:
    """rest + matrix @ dq: mesh points moved by two-level DFFD from first-level displacements."""

    def __init__(self, rest: np.ndarray, vertex_matrix: sp.csr_matrix,
                 second_matrix: sp.csr_matrix):
        self.rest = rest
        self.vertex_matrix = vertex_matrix    # (n, k + s): vertices from second-level controls
        self.second_matrix = second_matrix    # (k + s, k): second level from first level
        self._matrix: sp.csr_matrix | None = None
        self._second_dq = np.zeros((second_matrix.shape[0], 3))
        self._zeros = np.zeros((second_matrix.shape[0], 3))

    @property
    def matrix(self) -> sp.csr_matrix:
        """(n, k) composed matrix: dp = matrix @ dq."""
        if self._matrix is None:
            M = sp.csr_matrix(self.vertex_matrix @ self.second_matrix)
            M.sum_duplicates()
            M.sort_indices()
            self._matrix = M
        return self._matrix

    @classmethod
    def build(cls, rest: np.ndarray, first_level: np.ndarray, second_level: np.ndarray,
              fixed: np.ndarray, *, second_groups: Sequence[ControlGroup] | None = None,
              vertex_groups: Sequence[ControlGroup] | None = None,
              blend_bands: Sequence[BlendBand] | None = None,
              first_weights: np.ndarray | None = None,
              second_weights: np.ndarray | None = None, cache: bool = True) -> "Deformer":
        """Both levels' matrices, loaded from the cache when the same inputs were built before.

        second_groups: targets index second_level, sources index first_level. vertex_groups:
        targets index rest, sources index the full second level (first_level 0..k-1, then
        second_level k..k+s-1). A target in no group is driven by all sources; a target in two
        groups is an error. blend_bands (BlendBand) soften a group's edge: the vertices just
        outside take part of the group's field, fading with distance, so that isolation ends
        without a crease. first_weights (k,) and second_weights (k+s,) are the per-control
        weights of eq. 4 (default 1); fixed controls have weight 1 and never move.
        """
        rest = _points(rest, "rest").copy()  # deform() reads it every frame: keep our own
        first = _points(first_level, "first_level")
        second = _points(second_level, "second_level")
        fixed = _points(fixed, "fixed")
        k, s = len(first), len(second)
        v1 = _weights(first_weights, k, "first_weights")
        v2 = _weights(second_weights, k + s, "second_weights")
        key = None
        if cache:
            parts: list[object] = [rest, first, second, fixed, v1, v2]
            for name, groups in (("second", second_groups), ("vertex", vertex_groups), ("blend", blend_bands)):
                parts.append(f"{name}:{len(groups or ())}")
                for g in groups or ():
                    parts += [np.asarray(g.targets, np.int64), np.asarray(g.sources, np.int64)]
                    if isinstance(g, BlendBand):
                        parts.append(g.shares)
            key = matrices.matrix_key(*parts)
            cached = matrices.load_matrices(key, [(len(rest), k + s), (k + s, k)])
            if cached is not None:
                return cls(rest, *cached)
        level2 = np.vstack([first, second])
        W_second = sp.csr_matrix(sp.vstack([
            sp.identity(k, format="csr"),
            _level(second, first, fixed, v1, second_groups, "second_groups")]))
        W_vertex = _level(rest, level2, fixed, v2, vertex_groups, "vertex_groups")
        if blend_bands:
            W_vertex = _blend(W_vertex, rest, level2, fixed, v2, blend_bands)
        for W in (W_second, W_vertex):
            W.sum_duplicates()
            W.sort_indices()
        if key is not None:
            matrices.save_matrices(key, W_vertex, W_second)
        return cls(rest, W_vertex, W_second)

    def deform(self, dq: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """rest + matrix @ dq as an (n, 3) array, written into out when given."""
        dq = np.ascontiguousarray(dq, dtype=np.float64)
        k = self.second_matrix.shape[1]  # not self.matrix: composing it is build-time work
        if dq.shape != (k, 3):
            raise DffdError(f"dq must have shape ({k}, 3), found {dq.shape}")
        if out is None:
            out = np.empty_like(self.rest)
        elif out.shape != self.rest.shape or out.dtype != np.float64:
            raise DffdError(f"out must be a float64 array of shape {self.rest.shape}, "
                            f"found {out.dtype} {out.shape}")
        Ws, Wv = self.second_matrix, self.vertex_matrix
        _affine_csr(Ws.indptr, Ws.indices, Ws.data, self._zeros, dq, self._second_dq)
        _affine_csr(Wv.indptr, Wv.indices, Wv.data, self.rest, self._second_dq, out)
        return out
