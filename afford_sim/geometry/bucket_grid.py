"""A two-level bucket grid over a scene cloud: the search structure of the compiled detector.

Points are sorted into cubic buckets of edge ``bucket_m``; each non-empty bucket keeps the tight
axis-aligned box of its own points (not the bucket's box), and buckets are grouped into
super-cells of ``super_factor`` buckets per axis, each with the tight box of its points and the
list of its non-empty buckets. A nearest-neighbour search walks buckets directly when its search
radius is small and super-cells (then their buckets) when it is large; every box is a lower
bound on the distance to the points inside it, so pruning by box distance is exact. Scanned
indoor scenes are mostly axis-aligned (kitchen5: 98.7 % of the area has a normal within 11° of
an axis), so the tight boxes of surface patches are thin and the pruning is sharp even far from
the surface, where a KD-tree's bounds are weak. Buckets (and their points) are stored in
Morton order of their cells, so that neighbours in space are neighbours in memory: on kitchen5
this alone made the compiled detector about 1.6 times faster than x-major storage.

The grid is pure numpy; the search itself lives in
:mod:`afford_sim.descriptors._multi_kernel`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points
from afford_sim._typing import Array, Points3
from afford_sim.errors import ConfigError

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

__all__ = ["BucketGrid", "build_bucket_grid"]

log = logging.getLogger(__name__)

_MAX_DENSE_BUCKETS = 1 << 26
"""Largest dense bucket table (64M int32 = 256 MB); a bigger scene gets larger buckets."""


@dataclass(frozen=True)
class BucketGrid:
    """Scene points sorted into a two-level grid of buckets.

    Attributes
    ----------
    origin : (3,) float64
        Lower corner of the grid (the points' per-axis minimum), world frame, metres.
    bucket_m : float
        Bucket edge, metres.
    dims : (3,) int64
        Buckets per axis.
    super_factor : int
        Buckets per super-cell edge.
    super_dims : (3,) int64
        Super-cells per axis.
    points : (m, 3) float64
        Scene points sorted by bucket, world frame, metres.
    order : (m,) int64
        Index in the input cloud of each sorted point.
    bucket_of : (dims.prod(),) int32
        Compact id of each bucket (x-major linear index), -1 where empty.
    bucket_start : (n_buckets + 1,) int64
        Points of compact bucket ``c`` are ``points[bucket_start[c]:bucket_start[c + 1]]``.
    bucket_lo, bucket_hi : (n_buckets, 3) float64
        Tight box of each bucket's points, metres.
    super_start : (super_dims.prod() + 1,) int64
        Super-cell ``s`` (x-major linear index) holds the buckets
        ``super_buckets[super_start[s] : super_start[s + 1]]``.
    super_buckets : (n_buckets,) int32
        Compact bucket ids grouped by super-cell.
    super_lo, super_hi : (super_dims.prod(), 3) float64
        Tight box of each super-cell's points (``+inf``/``-inf`` where empty), metres.
    """

    origin: Array
    bucket_m: float
    dims: NDArray[np.int64]
    super_factor: int
    super_dims: NDArray[np.int64]
    points: Points3
    order: NDArray[np.int64]
    bucket_of: NDArray[np.int32]
    bucket_start: NDArray[np.int64]
    bucket_lo: Points3
    bucket_hi: Points3
    super_start: NDArray[np.int64]
    super_buckets: NDArray[np.int32]
    super_lo: Points3
    super_hi: Points3

    @property
    def n_buckets(self) -> int:
        """Number of non-empty buckets."""
        return len(self.bucket_start) - 1

    @property
    def nbytes(self) -> int:
        """Memory held by the grid's arrays, bytes."""
        return sum(
            int(getattr(self, f).nbytes)
            for f in ("points", "order", "bucket_of", "bucket_start", "bucket_lo", "bucket_hi",
                      "super_start", "super_buckets", "super_lo", "super_hi")
        )  # fmt: skip


def _linear(ijk: NDArray[np.int64], dims: NDArray[np.int64]) -> NDArray[np.int64]:
    return np.asarray((ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2], dtype=np.int64)


def _spread_bits(v: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """Insert two zero bits between the low 21 bits of each value."""
    v = v & np.uint64(0x1FFFFF)
    for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                        (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):  # fmt: skip
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def _morton(ijk: NDArray[np.int64]) -> NDArray[np.uint64]:
    """Morton (Z-order) code of non-negative integer cells (21 bits per axis)."""
    u = ijk.astype(np.uint64)
    return np.asarray(
        _spread_bits(u[:, 0]) | (_spread_bits(u[:, 1]) << np.uint64(1))
        | (_spread_bits(u[:, 2]) << np.uint64(2))
    )  # fmt: skip


DENSE_BUCKET_M = 0.02
"""Bucket edge for dense clouds (a Kinect capture thinned at 2 mm), metres."""
SPARSE_BUCKET_M = 0.03
"""Bucket edge for the rest (a room scan at 5 mm, kitchen5's samples), metres."""
DENSE_NEIGHBOURS_1CM = 30
"""Median points within 1 cm of a cloud point from which a cloud counts as dense.

Measured by ``python validation/bench_bucket.py`` (exact scores either way; 150 test points,
85 affordances x 8 orientations; two runs in opposite orders of the edges, 2026-12-18): learn3
thinned at 2 mm (68 points within 1 cm, 122 per 3 cm bucket) detects at 53-60 test points/s
with 2 cm buckets against 36-47 with 3 cm; on the default kitchen's 1M-point scan (4 within
1 cm, 8 per 3 cm bucket) 2, 2.5 and 3 cm are within the run-to-run noise (78-110), so it keeps
the 3 cm measured best on kitchen5 earlier. Dense buckets of a hundred points and more are slow
to scan."""


def bucket_edge_for(points: Points3, tree: cKDTree) -> float:
    """Bucket edge for a cloud: :data:`DENSE_BUCKET_M` if it is dense, else :data:`SPARSE_BUCKET_M`.

    Parameters
    ----------
    points : (m, 3) float64
        Scene points, metres.
    tree : scipy.spatial.cKDTree
        A KD-tree of ``points`` (the scene index's).

    Returns
    -------
    bucket_m : float
        Metres. Dense: the median number of points within 1 cm of 500 evenly spaced points of
        the cloud is at least :data:`DENSE_NEIGHBOURS_1CM`.
    """
    pts = check_points(points, "points", min_count=1)
    sample = pts[:: max(1, len(pts) // 500)]
    counts = tree.query_ball_point(sample, 0.01, return_length=True)
    dense = float(np.median(counts)) >= DENSE_NEIGHBOURS_1CM
    return DENSE_BUCKET_M if dense else SPARSE_BUCKET_M


def build_bucket_grid(
    points: Points3, *, bucket_m: float = 0.03, super_factor: int = 4
) -> BucketGrid:
    """Sort a scene cloud into a two-level bucket grid.

    Parameters
    ----------
    points : (m, 3) float64
        Scene points, world frame, metres (at least one).
    bucket_m : float
        Bucket edge, metres (0.03: about a dozen samples of a 2M-sample kitchen5 surface per
        bucket; 0.02-0.04 measured equally fast). A scene whose dense bucket table would exceed
        64M entries gets larger buckets (logged).
    super_factor : int
        Buckets per super-cell edge (4: 12 cm super-cells; a power of two keeps a super-cell's
        buckets contiguous in the Morton order of the storage).

    Returns
    -------
    grid : BucketGrid
        The grid, with the points sorted by bucket.

    Raises
    ------
    ConfigError
        If ``bucket_m`` is not positive or ``super_factor`` is below 1.
    """
    pts = check_points(points, "points", min_count=1)
    if not bucket_m > 0:
        raise ConfigError(f"bucket_m: expected a positive edge in metres, found {bucket_m}")
    if super_factor < 1:
        raise ConfigError(f"super_factor: expected an integer >= 1, found {super_factor}")
    origin = pts.min(axis=0)
    extent = pts.max(axis=0) - origin
    size = float(bucket_m)
    while True:
        dims = np.floor(extent / size).astype(np.int64) + 1
        if int(dims.prod()) <= _MAX_DENSE_BUCKETS:
            break
        size *= 1.25
    if size != bucket_m:
        log.info("bucket grid: %.4f m buckets instead of %.4f m (large scene)", size, bucket_m)
    ijk = np.minimum(np.floor((pts - origin) / size).astype(np.int64), dims - 1)
    lin = _linear(ijk, dims)
    # buckets are stored in Morton order of their cells: neighbours in space stay near in memory
    order = np.argsort(_morton(ijk)).astype(np.int64)
    lin_sorted = lin[order]
    sorted_pts = np.ascontiguousarray(pts[order])
    first = np.flatnonzero(np.r_[True, lin_sorted[1:] != lin_sorted[:-1]])
    n_buckets = len(first)
    bucket_start = np.r_[first, len(pts)].astype(np.int64)
    bucket_lo = np.minimum.reduceat(sorted_pts, first, axis=0)
    bucket_hi = np.maximum.reduceat(sorted_pts, first, axis=0)
    bucket_of = np.full(int(dims.prod()), -1, dtype=np.int32)
    bucket_of[lin_sorted[first]] = np.arange(n_buckets, dtype=np.int32)

    super_dims = (dims + super_factor - 1) // super_factor
    s_lin = _linear(ijk[order[first]] // super_factor, super_dims)
    s_order = np.argsort(s_lin, kind="stable")
    n_super = int(super_dims.prod())
    counts = np.bincount(s_lin, minlength=n_super)
    super_start = np.r_[0, np.cumsum(counts)].astype(np.int64)
    super_lo = np.full((n_super, 3), np.inf)
    super_hi = np.full((n_super, 3), -np.inf)
    s_sorted = s_lin[s_order]
    s_first = np.flatnonzero(np.r_[True, s_sorted[1:] != s_sorted[:-1]])
    super_lo[s_sorted[s_first]] = np.minimum.reduceat(bucket_lo[s_order], s_first, axis=0)
    super_hi[s_sorted[s_first]] = np.maximum.reduceat(bucket_hi[s_order], s_first, axis=0)
    return BucketGrid(
        origin=origin, bucket_m=size, dims=dims, super_factor=int(super_factor),
        super_dims=super_dims.astype(np.int64), points=sorted_pts, order=order,
        bucket_of=bucket_of, bucket_start=bucket_start, bucket_lo=bucket_lo,
        bucket_hi=bucket_hi, super_start=super_start,
        super_buckets=s_order.astype(np.int32), super_lo=super_lo, super_hi=super_hi,
    )  # fmt: skip
