"""Mesh connectivity, the one answer: a triangle mesh's edges, its welded vertices, the graph of
its edges and its pieces, and the vertices on its border.

A leaf (numpy and scipy only). Vertices are rows of a (n, 3) array; triangles are rows of a
(m, 3) array of vertex indices. "Welded" means that vertices at exactly one position are one
node: a head made of parts (a skin, a socket stitched on at the lid margins with its own copy
of the border, seams split by material) is one surface only once its copies are merged.
"""
from __future__ import annotations

import numpy as np


def triangle_edges(faces: np.ndarray) -> np.ndarray:
    """(3m, 2) the three edges of every triangle, (a, b), (b, c), (c, a) blocks in that order
    (an edge shared by two triangles appears twice, once each way on a consistent mesh)."""
    f = np.asarray(faces)
    return np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])


def weld_ids(points: np.ndarray) -> np.ndarray:
    """(n,) one id per distinct position: vertices at exactly one position share their id
    (ids number the distinct positions in lexicographic order, 0 .. count - 1)."""
    _, weld = np.unique(np.asarray(points), axis=0, return_inverse=True)
    return weld.reshape(-1)


def welded_graph(points: np.ndarray, edges: np.ndarray, *, lengths: bool = False):
    """(graph, weld): the symmetric sparse graph (CSR) of `edges` over weld ids, each edge weighted
    1 / its length, an edge met more than once summing its weights (a harmonic fill's weights), or
    with `lengths` by its length once (distances along the mesh); weld[i] is vertex i's id.
    Edges of zero length and edges between copies of one position are left out."""
    from scipy.sparse import coo_matrix

    points = np.asarray(points)
    weld = weld_ids(points)
    e = np.asarray(edges).reshape(-1, 2)
    length = np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1)
    a, b = weld[e[:, 0]], weld[e[:, 1]]
    keep = (a != b) & (length > 0)
    a, b, w = a[keep], b[keep], 1.0 / length[keep]
    n = int(weld.max()) + 1 if len(weld) else 0
    g = coo_matrix((np.concatenate([w, w]), (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(n, n)).tocsr()
    g.data[:] = np.maximum(g.data, 0.0)
    g.sum_duplicates()
    if lengths:
        position = np.zeros((n, 3))
        position[weld] = points
        rows = np.repeat(np.arange(n), np.diff(g.indptr))
        g.data = np.linalg.norm(position[rows] - position[g.indices], axis=1)
    return g, weld


def graph_components(graph) -> np.ndarray:
    """(n,) the connected piece each node of an undirected sparse graph (n, n) belongs to, numbered from 0."""
    from scipy.sparse.csgraph import connected_components

    return connected_components(graph, directed=False)[1]


def components(faces: np.ndarray, n: int) -> np.ndarray:
    """(n,) the connected piece of the mesh each of its n vertices belongs to (a vertex in no
    triangle is a piece of its own)."""
    from scipy.sparse import coo_matrix

    f = np.asarray(faces)
    # Two edges a triangle suffice to connect its three corners.
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]]])
    return graph_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)))


def boundary_vertices(faces: np.ndarray) -> np.ndarray:
    """Vertices on a mesh border (an edge used by one triangle only), sorted."""
    edges = np.sort(triangle_edges(faces), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    return np.unique(unique[count == 1])


def edge_graph(points: np.ndarray, faces: np.ndarray):
    """The symmetric sparse graph (CSR) of a mesh's triangle edges, for distances along the mesh.

    Each edge is weighted by its length once for every triangle that has it, so an inner edge
    (two triangles) weighs twice its length and a border edge once: distances through the
    inside of a mesh count each step double. The ICT rig's reaches along the skin were measured
    in these units.
    """
    from scipy.sparse import coo_matrix

    points, faces = np.asarray(points), np.asarray(faces)
    e = triangle_edges(faces)
    w = np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1) + 1e-12
    n = len(points)
    g = coo_matrix((np.concatenate([w, w]), (np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]]))),
                   shape=(n, n)).tocsr()
    g.sum_duplicates()
    return g


def geodesic(graph, sources: np.ndarray, limit: float = np.inf) -> np.ndarray:
    """Distance along `graph` (edge_graph) from the nearest of `sources` (inf beyond `limit`)."""
    from scipy.sparse.csgraph import dijkstra

    return dijkstra(graph, indices=np.asarray(sources, int), min_only=True, limit=limit)
