"""Grid clustering of keypoints: the cell assignment and entry selection of Algorithm 1.

Spec: ``shared/docs/it-method.md`` §3. Keypoints are assigned to the nodes of a uniform grid of
cell size ``e`` (nearest node, i.e. per-axis rounding from the per-axis minimum); each non-empty
cell gets a centroid and keeps, per (affordance, orientation), the one member closest to it (or
every member, the iT-All variant). :func:`afford_sim.descriptors.agglomeration.agglomerate`
builds the multi-affordance descriptor from the result.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Points3

__all__ = ["grid_and_select", "grid_nodes"]


def grid_nodes(points: Points3, cell_m: float) -> NDArray[np.int64]:
    """Nearest grid node of each point (per-axis rounding from the per-axis minimum).

    Parameters
    ----------
    points : (k, 3) float64
        Points, metres (at least one).
    cell_m : float
        Grid cell size, metres.

    Returns
    -------
    nodes : (k, 3) int64
        Integer grid coordinates of each point's node.
    """
    lo = points.min(axis=0)
    span = np.floor((points.max(axis=0) - lo) / cell_m + 1e-9).astype(np.int64)
    nodes = np.rint((points - lo) / cell_m).astype(np.int64)
    return np.asarray(np.minimum(nodes, span), dtype=np.int64)


def _select_closest(
    x: Points3,
    centroid: Points3,
    cell_of: NDArray[np.int64],
    a_id: NDArray[np.int64],
    o_id: NDArray[np.int64],
) -> NDArray[np.int64]:
    """Rows of the one member per (cell, affordance, orientation) closest to its centroid."""
    dist = np.linalg.norm(x - centroid[cell_of], axis=1)
    order = np.lexsort((np.arange(len(x)), dist, o_id, a_id, cell_of))
    c, a, o = cell_of[order], a_id[order], o_id[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = (c[1:] != c[:-1]) | (a[1:] != a[:-1]) | (o[1:] != o[:-1])
    return np.asarray(order[first])


def grid_and_select(
    x: Points3,
    a_id: NDArray[np.int64],
    o_id: NDArray[np.int64],
    *,
    cell_m: float,
    centroid_rule: str,
    variant: str,
) -> tuple[Points3, NDArray[np.int64], NDArray[np.int64]]:
    """Grid keypoints, compute centroids and select the kept entries (Algorithm 1).

    Parameters
    ----------
    x : (k, 3) float64
        Keypoints, anchor frame, metres.
    a_id, o_id : (k,) int64
        Affordance and orientation of each keypoint.
    cell_m : float
        Grid cell size, metres.
    centroid_rule : {"all", "selected"}
        Centroid of a cell: mean of all members, or of the kept entries.
    variant : {"agglomerated", "all"}
        One entry per (affordance, orientation) per cell, or every member.

    Returns
    -------
    centroids : (c, 3) float64
        Cell centroids, metres.
    keep : (e,) int64
        Kept keypoint rows, sorted by (cell, affordance, orientation).
    counts : (c,) int64
        Kept entries per cell.
    """
    nodes = grid_nodes(x, cell_m)
    _, cell_of, cell_sizes = np.unique(nodes, axis=0, return_inverse=True, return_counts=True)
    cell_of = cell_of.ravel()
    n_cells = len(cell_sizes)
    centroid = np.zeros((n_cells, 3))
    np.add.at(centroid, cell_of, x)
    centroid /= cell_sizes[:, None]
    if variant == "all":
        keep = np.arange(len(x))
    else:
        keep = _select_closest(x, centroid, cell_of, a_id, o_id)
    keep = keep[np.lexsort((o_id[keep], a_id[keep], cell_of[keep]))]
    kept_cells = cell_of[keep]
    counts = np.bincount(kept_cells, minlength=n_cells).astype(np.int64)
    if centroid_rule == "selected":
        centroid = np.zeros((n_cells, 3))
        np.add.at(centroid, kept_cells, x[keep])
        centroid /= counts[:, None]
    return centroid, keep.astype(np.int64), counts
