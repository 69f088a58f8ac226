"""A nearest-point field: the nearest scene point of every node of regular grids over a scene.

The approximate (``"field"``) path of multi-affordance detection looks the nearest scene point of
a query up instead of searching for it: among the nearest points of the 8 nodes around the
query it takes the one nearest to the query. Several grids (levels) of growing step are kept;
the detector sends a query to the level whose step suits the relative tolerance of the vectors
it is compared with (:mod:`afford_sim.descriptors.multi_field`). Node values index the points of
the scene's :class:`~afford_sim.geometry.bucket_grid.BucketGrid` (its sorted order), so the
field and the exact search share one point array.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from afford_sim._typing import Array
from afford_sim.errors import ConfigError
from afford_sim.geometry.bucket_grid import BucketGrid

__all__ = ["NearestField", "build_nearest_field"]

_MAX_NODES = 1 << 27
"""Largest field, all levels together (128M int32 = 512 MB)."""


@dataclass(frozen=True)
class NearestField:
    """Nearest scene point of the nodes of one or more regular grids.

    Attributes
    ----------
    origin : (n_levels, 3) float64
        Node (0, 0, 0) of each level, world frame, metres.
    step_m : (n_levels,) float64
        Node spacing of each level, metres.
    dims : (n_levels, 3) int64
        Nodes per axis of each level.
    start : (n_levels + 1,) int64
        Level ``l``'s nodes are ``nearest[start[l]:start[l + 1]]``, x-major.
    nearest : (start[-1],) int32
        Index into ``grid.points`` of each node's nearest scene point.
    """

    origin: Array
    step_m: Array
    dims: NDArray[np.int64]
    start: NDArray[np.int64]
    nearest: NDArray[np.int32]

    @property
    def nbytes(self) -> int:
        """Memory held by the node table, bytes."""
        return int(self.nearest.nbytes)


def build_nearest_field(
    grid: BucketGrid, steps_m: tuple[float, ...], margin_m: float
) -> NearestField:
    """Nearest scene point of every node of grids of the given steps over the scene's box.

    Parameters
    ----------
    grid : BucketGrid
        The scene's bucket grid (its sorted points are searched).
    steps_m : tuple of float
        Node spacing of each level, metres (positive).
    margin_m : float
        How far beyond the scene's box the nodes reach, metres.

    Returns
    -------
    field : NearestField
        The field; a query outside a level's nodes is the caller's to search exactly.

    Raises
    ------
    ConfigError
        If a step is not positive or the field would exceed 128M nodes.
    """
    if any(not h > 0 for h in steps_m):
        raise ConfigError(f"field steps: expected positive metres, found {steps_m}")
    pts = grid.points
    lo = pts.min(axis=0) - margin_m
    hi = pts.max(axis=0) + margin_m
    dims = np.array([np.floor((hi - lo) / h).astype(np.int64) + 2 for h in steps_m])
    total = int(dims.prod(axis=1).sum()) if len(steps_m) else 0
    if total > _MAX_NODES:
        raise ConfigError(
            f"field of {total:,} nodes exceeds {_MAX_NODES:,}; use larger field steps or a "
            "smaller scene"
        )
    tree = cKDTree(pts)
    parts = []
    for h, d in zip(steps_m, dims, strict=True):
        axes = [lo[k] + h * np.arange(d[k]) for k in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        _, idx = tree.query(nodes, workers=-1)
        parts.append(idx.astype(np.int32))
    start = np.r_[0, np.cumsum([len(x) for x in parts])].astype(np.int64)
    return NearestField(
        origin=np.tile(lo, (len(steps_m), 1)), step_m=np.asarray(steps_m, dtype=np.float64),
        dims=dims.reshape(-1, 3).astype(np.int64), start=start,
        nearest=np.concatenate(parts) if parts else np.zeros(0, dtype=np.int32),
    )  # fmt: skip
