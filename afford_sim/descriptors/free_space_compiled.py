"""The free-space check on a scene-wide bucket grid: many placements, one compiled pass.

Counts exactly what :func:`afford_sim.descriptors.free_space.count_blocking_points` counts (the
scene points inside the blocked voxels of an object placed at a test point, at an orientation),
for many (test point, affordance, orientation) triples at once, without a crop per test point:

1. **Once per scene**: the scene's :class:`~afford_sim.geometry.bucket_grid.BucketGrid` (the
   compiled detector's, reused when given), whose buckets and super-cells keep the tight box of
   their points.
2. **Once per descriptor**: each affordance's blocked voxels as a dense occupancy array over
   their bounding box of cells (``lo``, ``dims``).
3. **Per triple**: only the super-cells, then buckets, whose tight box meets the object's box of
   blocked voxels placed at the test point (an oriented-box test in the anchor frame, padded by
   1e-9 m: it never drops a point that could count) are scanned; each of their points is
   moved into the anchor frame with the arithmetic of :func:`count_blocking_points`
   (``floor(((x - p) @ R) / voxel_m)``), looked up in the occupancy array, and the scan stops at
   ``min_points`` (the verdict is then known).

The counts equal :func:`count_blocking_points` up to ``min_points`` (the counts are capped
there), apart from a point lying within a rounding error (1e-16 relative) of a voxel face, which
BLAS's fused multiply-adds may put on the other side (as for the numpy shared path of
:func:`~afford_sim.descriptors.multi_acceptance.blocked_placements`). numba is optional:
:func:`count_blocked_compiled` raises :class:`~afford_sim.errors.DependencyNotInstalled` without
it.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array, Points3
from afford_sim.errors import DependencyNotInstalled
from afford_sim.geometry.bucket_grid import BucketGrid

__all__ = ["BlockedTables", "blocked_tables", "count_blocked_compiled", "numba_available"]


@dataclass(frozen=True)
class BlockedTables:
    """Every affordance's blocked voxels as dense occupancy arrays, concatenated.

    Attributes
    ----------
    voxel_m : (n_aff,) float64
        Voxel edge of each affordance, metres.
    lo : (n_aff, 3) int64
        Lowest blocked cell of each affordance (anchor frame).
    dims : (n_aff, 3) int64
        Cells per axis of each affordance's box; zeros where it has no blocked voxel.
    start : (n_aff + 1,) int64
        Affordance ``a``'s occupancy is ``occupied[start[a]:start[a + 1]]``, x-major.
    occupied : (start[-1],) uint8
        1 for a blocked cell.
    """

    voxel_m: Array
    lo: NDArray[np.int64]
    dims: NDArray[np.int64]
    start: NDArray[np.int64]
    occupied: NDArray[np.uint8]


def blocked_tables(blocked: list[NDArray[np.int64]], voxel_m: Array) -> BlockedTables:
    """Pack per-affordance blocked voxels into :class:`BlockedTables`.

    Parameters
    ----------
    blocked : list of (m_a, 3) int64
        Blocked voxel coordinates of each affordance
        (:func:`~afford_sim.descriptors.free_space.blocked_voxels`).
    voxel_m : (n_aff,) float64
        Voxel edge of each affordance, metres.

    Returns
    -------
    tables : BlockedTables
        The packed tables.
    """
    n = len(blocked)
    lo = np.zeros((n, 3), dtype=np.int64)
    dims = np.zeros((n, 3), dtype=np.int64)
    parts = []
    for a, cells in enumerate(blocked):
        if len(cells) == 0:
            parts.append(np.zeros(0, dtype=np.uint8))
            continue
        lo[a] = cells.min(axis=0)
        dims[a] = cells.max(axis=0) - lo[a] + 1
        occ = np.zeros(tuple(dims[a].tolist()), dtype=np.uint8)
        occ[tuple((cells - lo[a]).T)] = 1
        parts.append(occ.ravel())
    start = np.r_[0, np.cumsum([len(x) for x in parts])].astype(np.int64)
    occupied = np.concatenate(parts) if parts else np.zeros(0, dtype=np.uint8)
    return BlockedTables(
        voxel_m=np.asarray(voxel_m, dtype=np.float64).reshape(n), lo=lo, dims=dims,
        start=start, occupied=occupied,
    )  # fmt: skip


@functools.cache
def _kernel() -> Callable[..., Any]:
    try:
        module = importlib.import_module("afford_sim.descriptors._free_space_jit")
    except ImportError as err:
        raise DependencyNotInstalled(
            "the compiled free-space check needs numba, which is not installed; run "
            '`pip install "numba>=0.68"`, or the numpy path is used'
        ) from err
    return module.count_blocked_many


def numba_available() -> bool:
    """Whether the compiled free-space check can run (numba imports)."""
    try:
        _kernel()
    except DependencyNotInstalled:
        return False
    return True


def count_blocked_compiled(
    grid: BucketGrid,
    test_points: Points3,
    tables: BlockedTables,
    accepted: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]],
    rot: Array,
    min_points: int,
) -> NDArray[np.int64]:
    """Blocking points of many placed objects, capped at ``min_points``.

    Parameters
    ----------
    grid : BucketGrid
        Bucket grid of the scene cloud, world frame.
    test_points : (n, 3) float64
        Test points, world frame, metres.
    tables : BlockedTables
        Blocked voxels of every affordance.
    accepted : tuple of three (k,) int64
        (test point, affordance, orientation) of each placement.
    rot : (n_orientations, 3, 3) float64
        World rotation of each orientation's anchor frame.
    min_points : int
        Count at which a scan stops (at least 1).

    Returns
    -------
    count : (k,) int64
        Scene points in each placed object's blocked voxels, at most ``min_points``.
    """
    kernel = _kernel()
    ii, aa, oo = (np.ascontiguousarray(x, dtype=np.int64) for x in accepted)
    out = np.zeros(len(ii), dtype=np.int64)
    if len(ii) == 0:
        return out
    kernel(
        np.ascontiguousarray(test_points, dtype=np.float64), ii, aa, oo,
        np.ascontiguousarray(rot, dtype=np.float64), tables.voxel_m, tables.lo, tables.dims,
        tables.start, tables.occupied, int(max(1, min_points)),
        grid.origin, float(grid.bucket_m), int(grid.super_factor), grid.super_dims,
        grid.points, grid.bucket_start, grid.bucket_lo, grid.bucket_hi, grid.super_start,
        grid.super_buckets, grid.super_lo, grid.super_hi, out,
    )  # fmt: skip
    return out
