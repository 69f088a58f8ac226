"""Height-field patches fitted from scan points around one predicted pose (pure numpy/scipy).

A pose on a point cloud or an open scan mesh is checked against collision geometry built
locally around it, not against a reconstruction of the whole room (whose convex pieces are
centimetres coarse): :func:`fit_height_patch` grids the scan points under and around the
object's footprint into a square height field of ``ScanPatchConfig.cell_m`` cells:

1. **Window.** Points in the patch's square, and no higher than the top of the object at its
   pose (plus ``clear_above_m``): a shelf above the object is not the ground under it. Points
   below ``depth_below_m`` under the object's lowest point are kept at that depth, the
   patch's floor (falling that far off an edge is as unstable as falling to the real floor).
2. **Cell heights.** Each grid sample is the height of the top surface seen in the ``cell_m``
   square around it: the median of the cell's points that lie within ``top_band_m`` below its
   ``percentile``-th height. The percentile trims stray points above the surface (a sensor's
   flying pixels), the band drops what lies under it (a fused scan mesh also holds a table's
   underside and the floor below), and the median averages the depth noise. A sample with fewer
   than ``min_points`` points is a hole.
3. **Holes.** A hole within ``fill_distance_m`` of a measured sample takes the height of the
   nearest one (occlusion shadows, missing depth); farther holes are the patch's floor (an
   unseen region is not assumed to carry anything).
4. **Smoothing.** Each sample becomes the mean of the samples within ``smooth_cells`` of it
   whose heights lie within ``smooth_step_m`` of its own (a sigma filter): a depth sensor's
   terraces (a Kinect quantises depth in steps of 2-4 mm at a metre or so, which a cup's base
   rocks on by 5-10 degrees) and its noise are averaged away, while steps higher than
   ``smooth_step_m`` (edges, objects) stay sharp.

The patch is returned as a :class:`HeightPatch` (heights at grid samples, world frame), which
:mod:`afford_sim.validation.hfield` turns into MuJoCo height fields and PyBullet triangle
meshes. Frames: world, z up (rotate a scan with :func:`afford_sim.geometry.gravity.rotation_to_z_up`
first). Units: metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from afford_sim._typing import Array, Points3
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh

__all__ = [
    "HeightPatch",
    "ScanPatchConfig",
    "fit_height_patch",
    "patch_mesh",
    "patch_pieces",
    "patch_samples",
]

_UPPER_FACET_NZ = 1e-9
"""Hull facets whose normal has a z component above this face up (numerical only)."""


@dataclass(frozen=True)
class ScanPatchConfig:
    """How a height-field patch is fitted around a pose (every field in SI units).

    Attributes
    ----------
    size_m : float
        Smallest side of the square patch, metres; a patch is always at least the object's
        horizontal diameter plus ``2 * margin_m``.
    margin_m : float
        Free border around the object's footprint, metres.
    cell_m : float
        Spacing of the grid samples, metres (1-2 cm: finer cells give a box more contacts than
        MuJoCo keeps per geom pair, see ``tile_cells``).
    tile_cells : int
        Cells per side of each MuJoCo height-field tile. MuJoCo keeps at most 50 contacts per
        geom pair and makes one per penetrating triangular prism (two per cell), so a tile of
        5 x 5 cells can never lose a contact; the patch is split into such tiles.
    percentile : float
        A cell's top: this percentile of its points' heights (0-100); higher points are strays.
    top_band_m : float
        The sample's height is the median of the cell's points within this below its top,
        metres (a few times a sensor's depth noise).
    min_points : int
        A cell with fewer scan points is a hole.
    fill_distance_m : float
        Holes at most this far from a measured sample take its height; farther ones drop to
        the patch's floor. Metres.
    depth_below_m : float
        The patch's floor lies this far below the object's lowest point at its pose; lower
        points are raised to it. Metres.
    clear_above_m : float
        Points higher than this above the object's top at its pose are ignored (they are
        above it, not under it). Metres.
    smooth_cells : int
        Half-width of the smoothing window, cells (0: no smoothing).
    smooth_step_m : float
        Only samples within this height of each other are averaged, metres.
    merge_tolerance_m : float
        PyBullet gets the patch as convex pieces (:func:`patch_pieces`): a block of cells is
        one piece when its samples lie within this below the block's upper convex hull.
        Metres.
    base_m : float
        Depth of the solid under the patch's floor, metres.
    noslip_iterations : int
        MuJoCo no-slip iterations of the patch models (instead of
        ``ValidationConfig.noslip_iterations``). The no-slip solver projects every constraint
        on every other (a dense square matrix), and a height field gives a resting object one
        contact per touching prism (72 for an 8 cm box on a flat patch of 1.5 cm cells): with
        it a check took 3.5 times longer, so until 2026-12-17 it was 0 and ``impratio`` alone
        held boxes and cups. Round and rolling objects still crept without it: the library's
        football, at rest after 0.24 s on a Kinect table, turned 8 deg in the 2 s hold, a nail
        rolled 12 deg, both still in PyBullet (``validation/scan_detections.py``); 5 holds them.
        Like everywhere, it runs only while the object makes at most
        ``ValidationConfig.noslip_max_contacts`` contacts (since 2026-12-18).
    impratio : float
        MuJoCo's ratio of frictional to normal constraint impedance in the patch models
        (dimensionless): 10 makes friction stiff enough that a box or a cup held on a noisy
        20 degree slope drifts 0.1 mm in the 2 s hold, against 1.1-1.4 mm with neither it nor
        the no-slip solver.
    """

    size_m: float = 0.4
    margin_m: float = 0.05
    cell_m: float = 0.02
    tile_cells: int = 5
    percentile: float = 90.0
    top_band_m: float = 0.015
    min_points: int = 3
    fill_distance_m: float = 0.03
    depth_below_m: float = 0.1
    clear_above_m: float = 0.0
    smooth_cells: int = 2
    smooth_step_m: float = 0.006
    merge_tolerance_m: float = 0.003
    base_m: float = 0.05
    noslip_iterations: int = 5
    impratio: float = 10.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                math.isfinite(value) and value >= 0
            ):
                raise ConfigError(
                    f"ScanPatchConfig.{f.name}: expected a finite number >= 0, found {value!r}; "
                    "use metres"
                )
        if self.cell_m <= 0 or self.tile_cells < 1 or self.percentile > 100:
            raise ConfigError(
                f"ScanPatchConfig: expected cell_m > 0, tile_cells >= 1 and percentile <= 100, "
                f"found {self.cell_m}, {self.tile_cells}, {self.percentile}; 0.015 m cells, "
                "5-cell tiles and the median (50) are good defaults"
            )


@dataclass(frozen=True)
class HeightPatch:
    """A square height field in the world frame.

    Attributes
    ----------
    origin_xy : (2,) float64
        World xy of grid sample ``[0, 0]``, metres; sample ``[r, c]`` lies at
        ``origin_xy + cell_m * (c, r)`` (rows along +y, columns along +x).
    cell_m : float
        Sample spacing, metres.
    heights : (n, n) float64
        World z of each sample, metres, in ``[floor_z, floor_z + span_m]``.
    measured : (n, n) bool
        Samples fitted from scan points (the others were holes, filled).
    floor_z : float
        World z of the patch's floor, metres.
    span_m : float
        Height range the patch can represent above its floor, metres.
    """

    origin_xy: Array
    cell_m: float
    heights: Array
    measured: np.ndarray
    floor_z: float
    span_m: float

    @property
    def n(self) -> int:
        """Samples per side."""
        return int(self.heights.shape[0])

    @property
    def centre_xy(self) -> Array:
        """World xy of the patch's centre, metres."""
        return self.origin_xy + 0.5 * self.cell_m * (self.n - 1)


def patch_samples(radius_m: float, config: ScanPatchConfig) -> int:
    """Return the samples per side of the patches of an object of horizontal radius ``radius_m``.

    The patch covers ``max(size_m, 2 * (radius_m + margin_m))`` and is a whole number of
    ``tile_cells``-cell tiles, so that all patches of one object share one MuJoCo model.
    """
    side = max(config.size_m, 2.0 * (radius_m + config.margin_m))
    tiles = max(1, math.ceil(side / (config.tile_cells * config.cell_m)))
    return tiles * config.tile_cells + 1


def fit_height_patch(
    points_world: Points3,
    centre_xy: Array,
    n_samples: int,
    z_low: float,
    z_top: float,
    span_m: float,
    config: ScanPatchConfig,
) -> HeightPatch:
    """Fit the height field of the scan around one pose (see the module docstring).

    Parameters
    ----------
    points_world : (m, 3) float64
        Scan points, world frame (z up), metres; non-finite rows are ignored.
    centre_xy : (2,) float64
        Centre of the patch (the object's footprint centre), world frame, metres.
    n_samples : int
        Samples per side (:func:`patch_samples`).
    z_low, z_top : float
        Lowest and highest point of the object at its pose, world z, metres.
    span_m : float
        Height range of the patch above its floor, metres; higher samples are clipped to it.
    config : ScanPatchConfig
        Fitting settings.

    Returns
    -------
    patch : HeightPatch
    """
    from scipy.ndimage import distance_transform_edt

    cell, n = config.cell_m, int(n_samples)
    origin = np.asarray(centre_xy, dtype=np.float64) - 0.5 * cell * (n - 1)
    floor_z = float(z_low) - config.depth_below_m
    lo = origin - 0.5 * cell
    hi = lo + n * cell
    p = points_world
    keep = ((p[:, 0] >= lo[0]) & (p[:, 0] < hi[0]) & (p[:, 1] >= lo[1]) & (p[:, 1] < hi[1])
            & (p[:, 2] <= z_top + config.clear_above_m))  # fmt: skip (NaN rows fail every test)
    p = p[keep]
    col = np.clip(((p[:, 0] - lo[0]) / cell).astype(np.intp), 0, n - 1)
    row = np.clip(((p[:, 1] - lo[1]) / cell).astype(np.intp), 0, n - 1)
    flat = row * n + col
    z = np.maximum(p[:, 2], floor_z)
    flat_heights = np.full(n * n, floor_z)
    counts = np.bincount(flat, minlength=n * n)
    flat_measured = counts >= max(1, config.min_points)
    if np.any(flat_measured):
        flat_heights[flat_measured] = _top_heights(flat, z, counts, flat_measured, config)
    heights = flat_heights.reshape(n, n)
    measured = flat_measured.reshape(n, n)
    if np.any(measured) and not np.all(measured):
        distance, (ri, ci) = distance_transform_edt(~measured, return_indices=True)
        near = distance * cell <= config.fill_distance_m
        heights = np.where(near, heights[ri, ci], floor_z)
    heights = _sigma_filter(heights, config.smooth_cells, config.smooth_step_m)
    heights = np.clip(heights, floor_z, floor_z + span_m)
    return HeightPatch(origin, cell, heights, measured, floor_z, float(span_m))


def _sigma_filter(heights: Array, radius: int, step_m: float) -> Array:
    """Mean of the samples within ``radius`` cells whose heights are within ``step_m``."""
    if radius <= 0:
        return heights
    n = heights.shape[0]
    padded = np.pad(heights, radius, mode="edge")
    total = np.zeros_like(heights)
    count = np.zeros_like(heights)
    for dr in range(2 * radius + 1):
        for dc in range(2 * radius + 1):
            other = padded[dr:dr + n, dc:dc + n]
            near = np.abs(other - heights) <= step_m
            total += np.where(near, other, 0.0)
            count += near
    return total / count


def _top_heights(
    cell: np.ndarray, z: Array, counts: np.ndarray, measured: np.ndarray, config: ScanPatchConfig
) -> Array:
    """Median of each measured cell's points within ``top_band_m`` below its percentile top."""
    order = np.lexsort((z, cell))
    zs, cs = z[order], cell[order]
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    cells = np.flatnonzero(measured)
    top_rank = np.floor(config.percentile / 100.0 * (counts[cells] - 1) + 0.5).astype(np.intp)
    top = starts[cells] + top_rank
    # sorted by (cell, z): one searchsorted on a monotone key finds each band's first point
    span = float(zs.max() - zs.min()) + 1.0
    key = cs * span + (zs - zs.min())
    lo = np.searchsorted(key, cells * span + (zs[top] - config.top_band_m - zs.min()))
    lo = np.clip(lo, starts[cells], top)
    return zs[(lo + top) // 2]


def patch_mesh(patch: HeightPatch) -> TriangleMesh:
    """Return the patch as a triangle mesh, split as MuJoCo splits its height-field cells.

    Each cell ``[r, c]..[r + 1, c + 1]`` becomes two triangles sharing the diagonal from
    sample ``[r, c]`` to ``[r + 1, c + 1]``, counter-clockwise seen from above.

    Returns
    -------
    mesh : TriangleMesh
        ``n * n`` vertices (world frame, metres) and ``2 (n - 1)^2`` faces.
    """
    n = patch.n
    c, r = np.meshgrid(np.arange(n), np.arange(n))
    vertices = np.c_[patch.origin_xy[0] + patch.cell_m * c.ravel(),
                     patch.origin_xy[1] + patch.cell_m * r.ravel(),
                     patch.heights.ravel()]  # fmt: skip
    a = (r[:-1, :-1] * n + c[:-1, :-1]).ravel()
    b, d = a + 1, a + n
    e = d + 1
    faces = np.concatenate([np.c_[a, b, e], np.c_[a, e, d]]).astype(np.int64)
    return TriangleMesh(vertices, faces)


def _upper_deviation(top: Array, floor_z: float) -> float:
    """Largest height of the upper convex hull of ``top`` (k, 3) above its own points, metres."""
    from scipy.spatial import ConvexHull, QhullError

    lo, hi = top[:, :2].min(axis=0), top[:, :2].max(axis=0)
    base = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    points = np.concatenate([top, np.c_[base, np.full(4, floor_z)]])
    try:
        eq = ConvexHull(points).equations
    except QhullError:
        return float("inf")
    up = eq[eq[:, 2] > _UPPER_FACET_NZ]
    z_top = -(top[:, :2] @ up[:, :2].T + up[:, 3]) / up[:, 2]  # (k, facets) heights
    return float(np.max(z_top.min(axis=1) - top[:, 2]))


def patch_pieces(
    patch: HeightPatch, config: ScanPatchConfig, within_m: float | None = None
) -> list[Points3]:
    """Split the patch into convex pieces that match it from above within a tolerance.

    PyBullet collides a static triangle mesh through a 4-point contact manifold that flips
    between triangles: a box on a scanned table never comes to rest (measured: 4-10 mm/s
    after 3 s on a patch of 0.3 mm roughness). Convex pieces rest. A quadtree splits the
    patch until each block's samples lie within ``merge_tolerance_m`` below the block's upper
    convex hull; a single cell that still does not is split into the two triangular prisms of
    MuJoCo's height-field cell (same diagonal), which match it exactly.

    Parameters
    ----------
    patch : HeightPatch
        The patch.
    config : ScanPatchConfig
        Supplies ``merge_tolerance_m`` and ``base_m``.
    within_m : float, optional
        Only the cells within this distance of the patch's centre along x and y (the reach of
        the object at rest: where it goes farther it has moved beyond every settle tolerance,
        and the verdict is the same without them); the whole patch by default. Metres.

    Returns
    -------
    pieces : list of (k, 3) float64
        Vertices of each convex piece (its top samples and its footprint at the base), world
        frame, metres.
    """
    n, cell = patch.n, patch.cell_m
    bottom = patch.floor_z - config.base_m
    c, r = np.meshgrid(np.arange(n), np.arange(n))
    grid = np.stack([patch.origin_xy[0] + cell * c, patch.origin_xy[1] + cell * r,
                     patch.heights], axis=-1)  # fmt: skip
    pieces: list[Points3] = []

    def with_base(top: Array) -> Points3:
        return np.concatenate([top, np.c_[top[:, :2], np.full(len(top), bottom)]])

    def split(r0: int, r1: int, c0: int, c1: int) -> None:
        top = grid[r0:r1 + 1, c0:c1 + 1].reshape(-1, 3)
        if _upper_deviation(top, bottom) <= config.merge_tolerance_m:
            pieces.append(with_base(top))
            return
        if r1 - r0 == 1 and c1 - c0 == 1:
            a, b, d, e = grid[r0, c0], grid[r0, c1], grid[r1, c0], grid[r1, c1]
            pieces.append(with_base(np.array([a, b, e])))
            pieces.append(with_base(np.array([a, e, d])))
            return
        rm, cm = (r0 + r1) // 2, (c0 + c1) // 2
        rows = [(r0, rm), (rm, r1)] if r1 - r0 > 1 else [(r0, r1)]
        cols = [(c0, cm), (cm, c1)] if c1 - c0 > 1 else [(c0, c1)]
        for ra, rb in rows:
            for ca, cb in cols:
                split(ra, rb, ca, cb)

    lo, hi = 0, n - 1
    if within_m is not None:
        k = int(np.ceil(within_m / cell))
        mid = (n - 1) // 2
        lo, hi = max(0, mid - k), min(n - 1, mid + k)
    split(lo, hi, lo, hi)
    return pieces
