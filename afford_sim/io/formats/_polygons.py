"""Fan triangulation of polygon lists read from PLY and OBJ faces."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["fan_triangulate"]


def fan_triangulate(counts: NDArray[np.int64], indices: NDArray[np.int64]) -> NDArray[np.int64]:
    """Split polygons into triangle fans, keeping file order.

    A polygon ``(v0, v1, ..., vk-1)`` becomes the triangles ``(v0, vi, vi+1)`` for
    ``i = 1 .. k-2``. Polygons with fewer than 3 vertices yield no triangle.

    Parameters
    ----------
    counts : (p,) int64
        Number of vertices of each polygon.
    indices : (sum(counts),) int64
        Vertex indices of all polygons, concatenated.

    Returns
    -------
    faces : (m, 3) int64
        Triangles, ``m = sum(max(counts - 2, 0))``, in polygon order and fan order within a
        polygon.
    """
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    n_tri = np.maximum(counts - 2, 0)
    total = int(n_tri.sum())
    if total == 0:
        return np.zeros((0, 3), dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    polygon = np.repeat(np.arange(len(counts)), n_tri)
    # position of each triangle inside its fan: 0 .. n_tri-1
    first_tri = np.concatenate([[0], np.cumsum(n_tri)[:-1]])
    fan = np.arange(total) - np.repeat(first_tri, n_tri)
    base = starts[polygon]
    return np.stack(
        [indices[base], indices[base + fan + 1], indices[base + fan + 2]], axis=1
    ).astype(np.int64)
