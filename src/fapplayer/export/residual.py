"""A stream's own morph targets, made from what the FAP basis misses, so that every frame of an
exported stream plays within RESIDUAL of the Animator whatever the rig does.

The FAP basis (linear.py) is linear in its weights and the rig is not: stops, lip bands, brows
that stop, corners sliding round the teeth, lids on the eyeball and following the gaze. The
per-frame least-squares fit projects each pose onto the basis; what the basis cannot span is
left over, and it is known exactly, per frame and vertex, in the rest frame
(`LinearRig.fit_and_miss`). Where a frame misses by more than the bound, the stream gets
targets of its own, made from the misses themselves:

1. **Shared targets**: the principal direction of the misses of the frames still over the
   bound (the top eigenvector of their Gram matrix), sparse, weighted in each of those frames
   by least squares; one at a time, kept while it makes the file smaller than keying the frames
   would. Streams hold and repeat poses, and a stop or a band misses alike over neighbouring
   frames, so a few of these carry most of the misses.
2. **Keyed targets**: what a frame still misses beyond KEY_FLOOR, as a target of weight 1 in
   that frame and 0 in the others; frames that miss identically (a held pose) share one.

Each frame keeps its misses beyond KEEP only (so memory grows with what the basis misses, not
with the stream), and every test is made against RESIDUAL less KEEP: a vertex's true miss after
the stream's targets is within KEEP of its kept one. A vertex is played at most as far from the
pose as its rest-frame miss (skinning blends rotations with weights summing to 1), and the rig's
skin weights are the file's (`linear.skin_influences`), so the bound is the played file's, up to
float32 rounding. Nothing here knows what the rig does: a rig made more faithful (or less
linear) costs more stream targets, never a frame over the bound.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .linear import FrameFit, LinearRig, Target

# Lengths are shares of the face's eye separation ES0 (rig.length), as in linear.py.
#: The bound: every frame of an exported stream within this of the Animator (1 mm on the built-in head).
RESIDUAL = 0.015
#: A frame's miss at a vertex below this is not kept: the slack the bound leaves for it.
KEEP = RESIDUAL / 8
#: A keyed target holds the vertices its frame still misses by more than this.
KEY_FLOOR = RESIDUAL / 2
#: A shared target leaves out the vertices it moves less than this at its largest weight.
DROP = KEEP
#: At most this many shared targets in one stream.
MAX_SHARED = 64
#: A shared target's direction is found from at most this many frames, evenly spread.
GRAM_FRAMES = 1024
#: Misses of at most this many entries (frames x columns) are made dense for their Gram matrix.
DENSE = 2 ** 24
#: What a target costs in the file: a vertex it moves (a uint16 index and three float32), and
#: per mesh it moves, its weight at every key (float32) and its accessors' JSON.
VERTEX_BYTES = 14
KEY_BYTES = 4
MESH_BYTES = 300


@dataclass(eq=False)
class StreamFit(Sequence):
    """A stream's frames fitted to a rig extended by the stream's own residual targets.

    A sequence of FrameFit (one a frame, weights over `rig`'s targets); `rig` is the face's
    rig with the stream's targets after its own (the face's rig itself when none was needed).
    `before` is each frame's farthest vertex miss with the FAP basis alone, `after` a bound on
    it with the stream's targets (face units).
    """

    rig: LinearRig
    frames: list[FrameFit]
    before: np.ndarray
    after: np.ndarray
    shared: int = 0  # shared residual targets
    keyed: int = 0  # keyed residual targets

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, k):
        return self.frames[k]

    @property
    def bound(self) -> float:
        """The face-units bound every frame is held to (RESIDUAL x the face's ES0)."""
        return RESIDUAL * self.rig.length


def close_stream(rig: LinearRig, fitted: Iterable[tuple[FrameFit, np.ndarray]]) -> StreamFit:
    """The StreamFit of a stream's (fit, miss) pairs (`LinearRig.fits_and_misses`): residual
    targets wherever a frame misses by more than the bound (module docstring)."""
    n = len(rig.rest)
    keep = KEEP * rig.length
    fits: list[FrameFit] = []
    before: list[float] = []
    data, columns, pointers = [], [], [0]
    for fit, miss in fitted:
        norm = np.sqrt(np.einsum("ij,ij->i", miss, miss))  # a third of linalg.norm's time, per frame
        before.append(float(norm.max()) if len(norm) else 0.0)
        kept = np.flatnonzero(norm > keep)
        data.append(miss[kept].ravel())
        columns.append((3 * kept[:, None] + np.arange(3)).ravel())
        pointers.append(pointers[-1] + 3 * len(kept))
        fits.append(fit)
    frames = len(fits)
    if frames == 0:
        return StreamFit(rig, fits, np.zeros(0), np.zeros(0))
    misses = sp.csr_matrix((np.concatenate(data) if data else np.zeros(0),
                            np.concatenate(columns) if columns else np.zeros(0, np.int64), pointers),
                           shape=(frames, 3 * n))
    before_a = np.array(before)
    closer = _Closer(rig, misses)
    closer.share()
    closer.key()
    after = before_a.copy()
    after[closer.touched] = closer.worst()[closer.touched] + keep
    if not closer.targets:
        return StreamFit(rig, fits, before_a, after)
    extended = rig.with_targets(sp.hstack(closer.columns, format="csc"), closer.targets)
    extra = closer.weights()
    out = [FrameFit(f.joints, np.concatenate([f.weights, extra[k]]), f.time) for k, f in enumerate(fits)]
    return StreamFit(extended, out, before_a, after, closer.n_shared, len(closer.targets) - closer.n_shared)


class _Closer:
    """The residual targets of one stream's kept misses (frames x 3n, CSR), built in place."""

    def __init__(self, rig: LinearRig, misses: sp.csr_matrix):
        self.rig = rig
        self.n = len(rig.rest)
        self.misses = misses
        self.frames = misses.shape[0]
        self.keys = self.frames + 1  # the animation's keys: one a frame and the last at the end
        self.limit = (RESIDUAL - KEEP) * rig.length
        self.floor = KEY_FLOOR * rig.length
        self.part_of = np.zeros(self.n, np.int64)
        for k, layout in enumerate(rig.parts):
            self.part_of[layout.start:layout.stop] = k
        self.columns: list[sp.csc_matrix] = []
        self.targets: list[Target] = []
        self.n_shared = 0
        self.shared_weights: list[np.ndarray] = []  # (frames,) per shared target
        self.keyed_frames: list[np.ndarray] = []  # the frames each keyed target is 1 in
        self.touched = np.zeros(self.frames, bool)

    # ---------------------------------------------------------------- measures
    def vertex_norms(self, m: sp.csr_matrix) -> sp.csr_matrix:
        """(rows, n) the length of each vertex's miss in rows `m` (rows, 3n)."""
        m.sum_duplicates()  # sorted columns: a vertex's three are side by side
        row = np.repeat(np.arange(m.shape[0]), np.diff(m.indptr))
        key = row * self.n + m.indices // 3
        if not len(key):
            return sp.csr_matrix((m.shape[0], self.n))
        start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        key = key[start]
        counts = np.bincount(key // self.n, minlength=m.shape[0])
        return sp.csr_matrix((np.sqrt(np.add.reduceat(m.data ** 2, start)), key % self.n,
                              np.r_[0, np.cumsum(counts)]), shape=(m.shape[0], self.n))

    def worst(self, m: sp.csr_matrix | None = None) -> np.ndarray:
        """Each row's farthest kept vertex miss."""
        norms = self.vertex_norms(self.misses if m is None else m)
        return norms.max(axis=1).toarray().ravel() if norms.shape[1] else np.zeros(norms.shape[0])

    def over(self) -> np.ndarray:
        """The frames whose kept misses exceed the bound less the slack."""
        return np.flatnonzero(self.worst() > self.limit)

    def target_cost(self, vertices: np.ndarray) -> int:
        """Bytes a target moving `vertices` adds to the file."""
        meshes = len(np.unique(self.part_of[vertices]))
        return VERTEX_BYTES * len(vertices) + meshes * (KEY_BYTES * self.keys + MESH_BYTES)

    def keyed(self, rows: sp.csr_matrix) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
        """What keying miss rows `rows` makes: for each row over the bound less the slack, (row,
        its vertices missed by more than the floor, their columns, the row's values there)."""
        rows.sort_indices()
        norms = self.vertex_norms(rows)
        worst = norms.max(axis=1).toarray().ravel() if norms.shape[1] else np.zeros(norms.shape[0])
        out = []
        for i in np.flatnonzero(worst > self.limit):
            lo, hi = norms.indptr[i], norms.indptr[i + 1]
            vertices = np.sort(norms.indices[lo:hi][norms.data[lo:hi] > self.floor])
            cols = (3 * vertices[:, None] + np.arange(3)).ravel()
            held = rows.indices[rows.indptr[i]:rows.indptr[i + 1]]
            kept = np.isin(held // 3, vertices)
            values = np.zeros(len(cols))
            values[np.searchsorted(cols, held[kept])] = rows.data[rows.indptr[i]:rows.indptr[i + 1]][kept]
            out.append((int(i), vertices, cols, values))
        return out

    def keyed_cost(self, rows: sp.csr_matrix) -> int:
        """Bytes the keyed targets of miss rows `rows` would add (rows that miss alike share one)."""
        cost, seen = 0, set()
        for _, vertices, cols, values in self.keyed(rows):
            key = cols.tobytes() + values.tobytes()
            if key not in seen:
                seen.add(key)
                cost += self.target_cost(vertices)
        return cost

    def spread(self, values: np.ndarray, cols: np.ndarray, rows: np.ndarray, height: int) -> sp.csr_matrix:
        """(height, 3n) CSR holding `values` (len(rows) x len(cols), row by row) at rows `rows`
        (increasing) and columns `cols` (increasing)."""
        counts = np.zeros(height, np.int64)
        counts[rows] = len(cols)
        return sp.csr_matrix((values, np.tile(cols, len(rows)), np.r_[0, np.cumsum(counts)]),
                             shape=(height, 3 * self.n))

    # ---------------------------------------------------------------- targets
    def principal(self, rows: sp.csr_matrix) -> np.ndarray | None:
        """The unit direction (3n,) that carries most of miss rows `rows` (least squares)."""
        if rows.shape[0] > GRAM_FRAMES:
            rows = rows[np.linspace(0, rows.shape[0] - 1, GRAM_FRAMES).round().astype(np.int64)]
        cols = np.unique(rows.indices)
        block = rows[:, cols]
        block = block.toarray() if block.shape[0] * block.shape[1] <= DENSE else block
        gram = block @ block.T
        gram = gram.toarray() if sp.issparse(gram) else gram
        if len(gram) > 64:
            from scipy.sparse.linalg import ArpackNoConvergence, eigsh

            try:
                v = eigsh(gram, k=1, which="LA")[1][:, 0]
            except ArpackNoConvergence:
                v = np.linalg.eigh(gram)[1][:, -1]
        else:
            v = np.linalg.eigh(gram)[1][:, -1]
        u = np.zeros(rows.shape[1])
        u[cols] = np.asarray(block.T @ v).ravel()
        length = float(np.linalg.norm(u))
        return u / length if length > 0 else None

    def share(self) -> None:
        """Add shared targets while each makes the file smaller than keying what it carries."""
        over = self.over()
        while len(over) and self.n_shared < MAX_SHARED:
            self.touched[over] = True
            rows = self.misses[over]
            u = self.principal(rows)
            if u is None:
                return
            a = np.asarray(rows @ u).ravel()
            u3 = u.reshape(-1, 3)
            vertices = np.flatnonzero(np.linalg.norm(u3, axis=1) * np.abs(a).max() > DROP * self.rig.length)
            if not len(vertices):
                return
            cols = (3 * vertices[:, None] + np.arange(3)).ravel()
            direction = u[cols]
            a = np.asarray(rows[:, cols] @ direction).ravel() / float(direction @ direction)
            product = np.outer(a, direction).ravel()
            left = (rows - self.spread(product, cols, np.arange(len(over)), len(over))).tocsr()
            if self.target_cost(vertices) + self.keyed_cost(left) >= self.keyed_cost(rows):
                return
            self.misses = (self.misses - self.spread(product, cols, over, self.frames)).tocsr()
            column = np.zeros(3 * self.n)
            column[cols] = direction
            weights = np.zeros(self.frames)
            weights[over] = a
            self.add(column, Target(0, 0.0, "residual", 0.0, f"shared {self.n_shared + 1}"), weights=weights)
            self.n_shared += 1
            over = over[self.worst(left) > self.limit]  # only the rows in `over` changed: they are `left` now

    def key(self) -> None:
        """A keyed target for every frame still over the bound (one for frames that miss alike)."""
        over = self.over()
        self.touched[over] = True
        found: dict[bytes, int] = {}
        keyed_rows, keyed_cols, keyed_values = [], [], []
        for i, _, cols, values in self.keyed(self.misses[over]):
            f = over[i]
            key = cols.tobytes() + values.tobytes()
            if key in found:
                k = found[key]
                self.keyed_frames[k] = np.append(self.keyed_frames[k], f)
            else:
                found[key] = len(self.keyed_frames)
                column = np.zeros(3 * self.n)
                column[cols] = values
                self.add(column, Target(0, 0.0, "residual", 0.0, f"frame {f}"), frames=np.array([f]))
            keyed_rows.append(np.full(len(cols), f))
            keyed_cols.append(cols)
            keyed_values.append(values)
        if keyed_rows:  # what those frames still miss: their kept misses but on the keyed vertices
            keyed = sp.csr_matrix((np.concatenate(keyed_values), (np.concatenate(keyed_rows), np.concatenate(keyed_cols))),
                                  shape=self.misses.shape)
            self.misses = (self.misses - keyed).tocsr()

    def add(self, column: np.ndarray, target: Target, *, weights: np.ndarray | None = None,
            frames: np.ndarray | None = None) -> None:
        """Append a residual target (dense column (3n,), stored sparse)."""
        self.columns.append(sp.csc_matrix(column.reshape(-1, 1)))
        self.targets.append(target)
        if weights is not None:
            self.shared_weights.append(weights)
        else:
            self.keyed_frames.append(frames)

    def weights(self) -> np.ndarray:
        """(frames, targets) the residual targets' weight in each frame."""
        w = np.zeros((self.frames, len(self.targets)))
        for k, shared in enumerate(self.shared_weights):
            w[:, k] = shared
        for k, frames in enumerate(self.keyed_frames):
            w[frames, self.n_shared + k] = 1.0
        return w
