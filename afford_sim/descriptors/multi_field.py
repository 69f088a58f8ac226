"""The approximate ``"field"`` path of multi-affordance detection: nearest points looked up.

The compiled path (:mod:`afford_sim.descriptors._multi_kernel`) searches exactly for the nearest
crop point of every placed cell centroid. This path replaces the search, for cells whose
provenance vectors are all long, by a lookup in a :class:`~afford_sim.geometry.nearest_field.
NearestField`: the nearest crop point among the nearest points of the 8 field nodes around the
centroid. What the score sees of a test vector ``t`` is its relative difference from each entry,
``Delta = |t - v| / |v|``, so the field's error (a few millimetres where it picks another point
than the exact search) matters in proportion to ``1 / |v|``: a cell goes to the level of the
largest step whose ``min_vector_m`` its shortest vector reaches, and cells with a shorter vector
are searched exactly, as the compiled path does (same bound, same seeds). A centroid outside the
field, or whose 8 candidates all lie outside the crop, is searched exactly too.

The fidelity rule of issue 16 (against the exact reference on the same test points: accepted
(test point, affordance, orientation) sets agree by >= 99.5 % Jaccard, the 99th percentile of
``|score difference|`` <= 0.01 and its maximum <= 0.05) is measured by
``validation/bench_multi.py`` and tested on a small scene; unlike the compiled path, scores may
be high or low.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array, Points3
from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.errors import DependencyNotInstalled
from afford_sim.geometry.bucket_grid import BucketGrid
from afford_sim.geometry.nearest_field import NearestField, build_nearest_field

__all__ = ["DEFAULT_FIELD_LEVELS", "cell_levels", "field_for", "score_field"]

DEFAULT_FIELD_LEVELS = ((0.05, 0.02),)
"""(shortest vector, field step) per level, metres: cells whose vectors are all >= 5 cm long
are looked up in a 2 cm field (measured in ``validation/RESULTS.md``)."""


@functools.cache
def _kernel() -> Callable[..., Any]:
    try:
        module = importlib.import_module("afford_sim.descriptors._multi_field_jit")
    except ImportError as err:
        raise DependencyNotInstalled(
            'method="field" needs numba, which is not installed; run '
            '`pip install "numba>=0.68"` or use method="fast"'
        ) from err
    return module.score_points_field


def cell_levels(
    desc: AgglomeratedDescriptor, vectors: Array, levels: tuple[tuple[float, float], ...]
) -> NDArray[np.int64]:
    """Field level of each cell (-1: searched exactly).

    Parameters
    ----------
    desc : AgglomeratedDescriptor
        Supplies each entry's cell.
    vectors : (e, 3) float64
        Each entry's (rotated) provenance vector, metres.
    levels : tuple of (float, float)
        (shortest vector, step) of each level, metres, by growing shortest vector.

    Returns
    -------
    level : (n_cells,) int64
        Index of the last level whose shortest vector the cell's shortest vector reaches.
    """
    shortest = np.full(len(desc.counts), np.inf)
    np.minimum.at(shortest, desc.entry_cells, np.linalg.norm(vectors, axis=1))
    level = np.full(len(desc.counts), -1, dtype=np.int64)
    for lev, (min_vector_m, _) in enumerate(levels):
        level[shortest >= min_vector_m] = lev
    return level


FIELD_MARGIN_M = 0.1
"""How far beyond the scene's box the field reaches, metres; centroids farther out are searched
exactly (a wider margin costs nodes in proportion to the box's volume)."""


def field_for(
    grid: BucketGrid, desc: AgglomeratedDescriptor, levels: tuple[tuple[float, float], ...]
) -> NearestField:
    """Build the field of a scene for a descriptor (margin :data:`FIELD_MARGIN_M`).

    Parameters
    ----------
    grid : BucketGrid
        The scene's bucket grid.
    desc : AgglomeratedDescriptor
        The descriptor (its crop radius caps the margin).
    levels : tuple of (float, float)
        (shortest vector, step) of each level, metres.

    Returns
    -------
    field : NearestField
        One level per entry of ``levels``.
    """
    margin = min(FIELD_MARGIN_M, desc.crop_radius_m)
    return build_nearest_field(grid, tuple(h for _, h in levels), margin_m=margin)


def score_field(
    grid: BucketGrid,
    field: NearestField,
    test_points: Points3,
    offsets: Array,
    bound_m: Array,
    level: NDArray[np.int64],
    cell_start: NDArray[np.int64],
    cell_count: NDArray[np.int64],
    entry_tables: tuple[Array, Array, Array, Array, NDArray[np.int64]],
    n_groups: int,
    radius_m: float,
) -> tuple[Array, NDArray[np.int64]]:
    """Unnormalised group sums of every test point, field lookups where a cell has a level.

    Parameters
    ----------
    grid : BucketGrid
        Scene grid, world frame.
    field : NearestField
        Nearest-point field of the same grid.
    test_points : (n, 3) float64
        Test points (crop centres), world frame, metres.
    offsets : (r, 3) float64
        Cell centroids relative to the anchor, in search order, metres.
    bound_m : (r,) float64
        Search bound of each cell, metres.
    level : (r,) int64
        Field level of each cell, -1 for an exact search.
    cell_start, cell_count : (r,) int64
        Entry rows of each cell.
    entry_tables : tuple of arrays
        As :func:`afford_sim.descriptors._multi_kernel.score_cells_compiled`.
    n_groups : int
        Number of (affordance, orientation) groups.
    radius_m : float
        Crop radius, metres.

    Returns
    -------
    sums : (n, n_groups) float64
        Sum of the terms of each group.
    n_exact : (n,) int64
        Exact searches of each test point.
    """
    from afford_sim.descriptors._multi_kernel import _grid_args

    kernel = _kernel()
    vrot, inv_mag2, amp, rate, group = entry_tables
    tests = np.ascontiguousarray(test_points, dtype=np.float64)
    out = np.zeros((len(tests), n_groups))
    n_exact = np.zeros(len(tests), dtype=np.int64)
    kernel(
        tests, np.ascontiguousarray(offsets), np.asarray(bound_m, float) ** 2,
        np.ascontiguousarray(level), cell_start, cell_count, vrot, inv_mag2, amp, rate, group,
        float(radius_m) ** 2, field.origin, field.step_m, field.dims, field.start,
        field.nearest, *_grid_args(grid), out, n_exact,
    )  # fmt: skip
    return out, n_exact
