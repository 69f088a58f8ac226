"""A nearest-point field: the nearest scene point of the nodes of regular grids, filled lazily.

The approximate (``"field"``) path of multi-affordance detection looks the nearest scene point of
a query up instead of searching for it: among the nearest points of the 8 nodes around the
query it takes the one nearest to the query. Several grids (levels) of growing step are kept;
the detector sends a query to the level whose step suits the relative tolerance of the vectors
it is compared with (:mod:`afford_sim.descriptors.multi_field`). Node values index the points of
the scene's :class:`~afford_sim.geometry.bucket_grid.BucketGrid` (its sorted order), so the
field and the exact search share one point array.

The field is block-sparse and lazy. Each level is cut into blocks of 4 x 4 x 4 nodes; a block
gets memory only when a query will land in it (:meth:`NearestField.reserve`, before each
kernel call), and a node's nearest point is searched (exactly, by the bucket grid) the first
time a query needs it, then kept for every later query of any test point. A dense field over
a room at 1 cm would be hundreds of millions of nodes, and filling it would cost more than
the detection it serves (``validation/RESULTS.md``: 103 s for 3.5M nodes with a KD-tree);
the queries of 150 test points fill 0.1-0.7M nodes on a table-top capture and 0.7-2.4M on a
room (``validation/bench_field.py`` prints them).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array
from afford_sim.errors import ConfigError
from afford_sim.geometry.bucket_grid import BucketGrid

__all__ = ["BLOCK_SHIFT", "UNKNOWN", "NearestField", "build_nearest_field"]

BLOCK_SHIFT = 2
"""Blocks are ``2**BLOCK_SHIFT`` nodes per axis (4: 64 nodes, 256 bytes)."""

UNKNOWN = -2
"""Node value before its nearest point is searched."""

_MAX_BLOCK_SLOTS = 1 << 25
"""Largest block table, all levels together (32M int32 = 128 MiB; the default kitchen's box
with the library's margin needs 2.7M at 1 cm and 2 cm)."""


class NearestField:
    """Nearest scene point of the nodes of one or more regular grids (block-sparse, lazy).

    Attributes
    ----------
    origin : (n_levels, 3) float64
        Node (0, 0, 0) of each level, world frame, metres.
    step_m : (n_levels,) float64
        Node spacing of each level, metres.
    dims : (n_levels, 3) int64
        Nodes per axis of each level.
    block_dims : (n_levels, 3) int64
        Blocks per axis of each level (``ceil(dims / 4)``).
    block_start : (n_levels + 1,) int64
        Level ``l``'s block slots are ``block_of[block_start[l]:block_start[l + 1]]``, x-major.
    block_of : (block_start[-1],) int32
        Index of each block's memory in ``nodes`` (in units of 64 nodes), -1 if none.
    nodes : (64 n_blocks,) int32
        Index into ``grid.points`` of each node's nearest scene point, :data:`UNKNOWN` until
        a query has needed it (the kernel writes it).
    """

    def __init__(self, origin: Array, step_m: Array, dims: NDArray[np.int64]) -> None:
        self.origin = np.ascontiguousarray(origin, dtype=np.float64).reshape(-1, 3)
        self.step_m = np.ascontiguousarray(step_m, dtype=np.float64).reshape(-1)
        self.dims = np.ascontiguousarray(dims, dtype=np.int64).reshape(-1, 3)
        side = 1 << BLOCK_SHIFT
        self.block_dims = -(-self.dims // side)
        sizes = self.block_dims.prod(axis=1)
        self.block_start = np.r_[0, np.cumsum(sizes)].astype(np.int64)
        if int(self.block_start[-1]) > _MAX_BLOCK_SLOTS:
            raise ConfigError(
                f"field of {int(self.block_start[-1]):,} blocks exceeds {_MAX_BLOCK_SLOTS:,} "
                f"(a {_MAX_BLOCK_SLOTS * 4 >> 20} MiB table): use larger field steps "
                "(MultiDetectionConfig.field_levels), crop the scene, or method=\"compiled\""
            )
        self.block_of = np.full(int(self.block_start[-1]), -1, dtype=np.int32)
        self.nodes = np.zeros(0, dtype=np.int32)

    @property
    def n_levels(self) -> int:
        """Number of levels."""
        return len(self.step_m)

    @property
    def n_blocks(self) -> int:
        """Blocks with memory."""
        return len(self.nodes) >> (3 * BLOCK_SHIFT)

    @property
    def n_known(self) -> int:
        """Nodes whose nearest point has been searched."""
        return int(np.count_nonzero(self.nodes != UNKNOWN))

    @property
    def nbytes(self) -> int:
        """Memory held by the block and node tables, bytes."""
        return int(self.nodes.nbytes + self.block_of.nbytes)

    def reserve(self, mark: NDArray[np.bool_]) -> int:
        """Give memory to the marked blocks that have none (their nodes :data:`UNKNOWN`).

        Parameters
        ----------
        mark : (block_start[-1],) bool
            Blocks queries will land in.

        Returns
        -------
        added : int
            Blocks given memory by this call.
        """
        new = np.flatnonzero(mark & (self.block_of < 0))
        if len(new):
            first = self.n_blocks
            self.block_of[new] = np.arange(first, first + len(new), dtype=np.int32)
            fresh = np.full(len(new) << (3 * BLOCK_SHIFT), UNKNOWN, dtype=np.int32)
            self.nodes = np.concatenate([self.nodes, fresh])
        return len(new)


def build_nearest_field(
    grid: BucketGrid, steps_m: tuple[float, ...], margin_m: float
) -> NearestField:
    """Return an empty field over the scene's box (plus a margin), one level per step.

    Parameters
    ----------
    grid : BucketGrid
        The scene's bucket grid (its sorted points are what nodes index).
    steps_m : tuple of float
        Node spacing of each level, metres (positive).
    margin_m : float
        How far beyond the scene's box the nodes reach, metres; the field path searches a
        query outside exactly.

    Returns
    -------
    field : NearestField
        No block has memory yet; :func:`afford_sim.descriptors.multi_field.score_field`
        reserves and fills what its queries need.

    Raises
    ------
    ConfigError
        If a step is not positive, the margin is negative, or the block table would exceed
        32M slots (128 MiB).
    """
    if any(not h > 0 for h in steps_m):
        raise ConfigError(f"field steps: expected positive metres, found {steps_m}")
    if not margin_m >= 0:
        raise ConfigError(f"margin_m: expected metres >= 0, found {margin_m}")
    pts = grid.points
    lo = pts.min(axis=0) - margin_m
    hi = pts.max(axis=0) + margin_m
    dims = np.array([np.floor((hi - lo) / h).astype(np.int64) + 2 for h in steps_m])
    return NearestField(np.tile(lo, (len(steps_m), 1)), np.asarray(steps_m, dtype=np.float64),
                        dims.reshape(-1, 3))  # fmt: skip
