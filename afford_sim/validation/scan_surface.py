"""Pure numpy/scipy steps of point-cloud reconstruction: normal orientation and solidifying.

Used by :mod:`afford_sim.validation.reconstruction` (which re-exports both); kept apart so they
can be tested without open3d.
"""

from __future__ import annotations

import numpy as np

from afford_sim._typing import Points3
from afford_sim.geometry.mesh import TriangleMesh

__all__ = ["orient_normals", "solidify"]


def orient_normals(points: Points3, normals: Points3, k: int) -> Points3:
    """Flip normals to agree along a minimum spanning tree of the ``k``-neighbour graph.

    Parameters
    ----------
    points : (n, 3) float64
        Points, metres.
    normals : (n, 3) float64
        Unit normals of unknown sign.
    k : int
        Neighbours per point in the graph.

    Returns
    -------
    oriented : (n, 3) float64
        The normals, each possibly negated; in every connected part of the graph the highest
        point's normal has ``z >= 0``.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import (
        breadth_first_order,
        connected_components,
        minimum_spanning_tree,
    )
    from scipy.spatial import cKDTree

    n = len(points)
    k = min(k, n - 1)
    _, idx = cKDTree(points).query(points, k + 1)
    rows, cols = np.repeat(np.arange(n), k), idx[:, 1:].ravel()
    w = 1.0 - np.abs(np.einsum("ij,ij->i", normals[rows], normals[cols])) + 1e-6
    graph = coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
    tree = minimum_spanning_tree(graph.maximum(graph.T))
    tree = tree.maximum(tree.T)
    out = normals.copy()
    _, labels = connected_components(tree, directed=False)
    order_z = np.argsort(-points[:, 2], kind="stable")
    seen = np.zeros(labels.max() + 1, dtype=bool)
    for seed in order_z:
        if seen[labels[seed]]:
            continue
        seen[labels[seed]] = True
        if out[seed, 2] < 0:
            out[seed] *= -1.0
        order, pred = breadth_first_order(tree, int(seed), directed=False)
        for i in order[1:]:  # parents come before children in breadth-first order
            if out[i] @ out[pred[i]] < 0:
                out[i] *= -1.0
    return out


def solidify(mesh: TriangleMesh, vertex_normals: Points3, thickness_m: float) -> TriangleMesh:
    """Close an open surface into a shell of ``thickness_m`` behind it.

    Parameters
    ----------
    mesh : TriangleMesh
        Open surface, counter-clockwise seen from the side its normals point to.
    vertex_normals : (n, 3) float64
        Unit vertex normals, pointing out of the matter (towards the free space).
    thickness_m : float
        Offset of the inner face against the normals, metres.

    Returns
    -------
    solid : TriangleMesh
        The surface, its offset copy (reversed) and a band of quads along every boundary
        edge; closed where the surface is edge-manifold.
    """
    v, f = mesh.vertices, mesh.faces
    n = len(v)
    inner = v - thickness_m * vertex_normals
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    boundary = edges[counts[inverse.ravel()] == 1]  # directed as in their one face
    a, b = boundary[:, 0], boundary[:, 1]
    band = np.concatenate([np.c_[b, a, a + n], np.c_[b, a + n, b + n]])
    faces = np.concatenate([f, f[:, ::-1] + n, band]).astype(np.int64)
    return TriangleMesh(np.concatenate([v, inner]), faces)
