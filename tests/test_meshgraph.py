"""Mesh connectivity (fapplayer.meshgraph) on meshes small enough to count by hand."""
from __future__ import annotations

import numpy as np

from fapplayer.meshgraph import boundary_vertices, components, triangle_edges, weld_ids, welded_graph

# Two triangles sharing the edge 1-2 (a unit square split on its diagonal), and a third triangle
# apart whose corner 6 sits exactly on corner 3 of the square.
POINTS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [5, 5, 5], [6, 5, 5], [1, 1, 0]], float)
FACES = np.array([[0, 1, 2], [1, 3, 2], [4, 5, 6]])


def test_edges_welds_and_pieces():
    assert triangle_edges(FACES[:1]).tolist() == [[0, 1], [1, 2], [2, 0]]
    weld = weld_ids(POINTS)
    assert weld[3] == weld[6] and len(np.unique(weld)) == 6
    assert components(FACES, len(POINTS)).tolist() == [0, 0, 0, 0, 1, 1, 1]
    assert boundary_vertices(FACES).tolist() == [0, 1, 2, 3, 4, 5, 6]
    closed = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron has no border
    assert len(boundary_vertices(closed)) == 0


def test_the_welded_graph_joins_copies_and_weighs_edges_by_inverse_length():
    graph, weld = welded_graph(POINTS, triangle_edges(FACES))
    g = graph.toarray()
    np.testing.assert_array_equal(g, g.T)
    # The shared edge 1-2 is met twice (once per triangle): its weight sums, 2 / sqrt(2).
    assert g[weld[1], weld[2]] == 2.0 / np.sqrt(2.0)
    assert g[weld[0], weld[1]] == 1.0
    # The far triangle reaches the square through its corner welded onto vertex 3.
    from scipy.sparse.csgraph import connected_components

    assert connected_components(graph, directed=False)[0] == 1
