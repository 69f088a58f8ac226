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

__all__ = ["DEFAULT_FIELD_LEVELS", "cell_levels", "field_for", "field_margin", "score_field"]

DEFAULT_FIELD_LEVELS = ((0.05, 0.01), (0.1, 0.02))
"""(shortest vector, field step) per level, metres: cells whose vectors are all >= 5 cm long
are looked up in a 1 cm field, >= 10 cm in a 2 cm one (``validation/bench_field.py`` measures
the fidelity rule; finer steps for 1.5-5 cm vectors broke its accepted-set agreement on the
library at 0.7, ``validation/RESULTS.md``)."""


@functools.cache
def _kernel() -> tuple[Callable[..., Any], Callable[..., Any]]:
    try:
        module = importlib.import_module("afford_sim.descriptors._multi_field_jit")
    except ImportError as err:
        raise DependencyNotInstalled(
            'method="field" needs numba, which is not installed; run '
            '`pip install "numba>=0.68"` or use method="fast"'
        ) from err
    return module.mark_blocks, module.score_points_field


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


def field_margin(
    descs: list[AgglomeratedDescriptor], levels: tuple[tuple[float, float], ...]
) -> float:
    """How far beyond the scene's box a descriptor's queries can land, metres.

    A query is a test point plus a yaw-rotated cell centroid; test points drawn from the scene
    lie in its box, so every query of such a point lies within the longest centroid (plus one
    step, for the far nodes around it) of the box.
    """
    reach = max((float(np.linalg.norm(d.centroids, axis=1).max(initial=0.0)) for d in descs),
                default=0.0)  # fmt: skip
    return reach + max((h for _, h in levels), default=0.0)


def field_for(
    grid: BucketGrid,
    descs: AgglomeratedDescriptor | list[AgglomeratedDescriptor],
    levels: tuple[tuple[float, float], ...],
) -> NearestField:
    """Return an empty lazy field of a scene for one or more descriptors (:func:`field_margin`).

    Parameters
    ----------
    grid : BucketGrid
        The scene's bucket grid.
    descs : AgglomeratedDescriptor or list of them
        The descriptors whose queries it will answer (their cell centroids set the margin).
    levels : tuple of (float, float)
        (shortest vector, step) of each level, metres.

    Returns
    -------
    field : NearestField
        One level per entry of ``levels``; :func:`score_field` fills what it needs.
    """
    descs = [descs] if isinstance(descs, AgglomeratedDescriptor) else list(descs)
    return build_nearest_field(grid, tuple(h for _, h in levels),
                               margin_m=field_margin(descs, levels))  # fmt: skip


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
    norm: Array,
    radius_m: float,
    *,
    threshold: float | None = None,
    allowed: NDArray[np.bool_] | None = None,
) -> tuple[Array, NDArray[np.bool_], NDArray[np.int64]]:
    """Unnormalised group sums of every test point, field lookups where a cell has a level.

    Parameters
    ----------
    grid : BucketGrid
        Scene grid, world frame.
    field : NearestField
        Lazy nearest-point field of the same grid; blocks the queries need are reserved and
        nodes filled in place.
    test_points : (n, 3) float64
        Test points (crop centres), world frame, metres.
    offsets : (r, 3) float64
        Cell centroids relative to the anchor, in search order, metres.
    bound_m : (r,) float64
        Search bound of each cell, metres.
    level : (r,) int64
        Field level of each cell, -1 for an exact search (all -1: the compiled path's terms).
    cell_start, cell_count : (r,) int64
        Entry rows of each cell.
    entry_tables : tuple of arrays
        As :func:`afford_sim.descriptors._multi_kernel.score_cells_compiled`.
    norm : (n_groups,) float64
        Each group's normaliser (the score is ``sum / norm``).
    radius_m : float
        Crop radius, metres.
    threshold : float, optional
        Prune groups that cannot reach it (:mod:`afford_sim.descriptors._multi_kernel`, item
        5, which holds for any terms at most their amplitudes, looked up or searched); ``None``
        scores every group in full.
    allowed : (n, n_groups) bool, optional
        Groups each test point may accept at all; the others are not scored (their sums stay
        0; :func:`~afford_sim.descriptors._multi_kernel.start_alive`). All by default.

    Returns
    -------
    sums : (n, n_groups) float64
        Sum of the terms of each group (a lower bound below ``threshold`` where dropped).
    alive : (n, n_groups) bool
        Groups scored to the end (with ``threshold``: those that can reach it).
    n_exact : (n,) int64
        Exact searches of each test point.
    """
    from afford_sim.descriptors._multi_kernel import _grid_args, pruning_start, start_alive

    mark_blocks, kernel = _kernel()
    vrot, inv_mag2, amp, rate, group = entry_tables
    tests = np.ascontiguousarray(test_points, dtype=np.float64).reshape(-1, 3)
    offsets = np.ascontiguousarray(offsets, dtype=np.float64)
    level = np.ascontiguousarray(level, dtype=np.int64)
    n_groups = len(norm)
    need, total, alive0 = pruning_start(group, amp, norm, threshold)
    alive0 = start_alive(alive0, len(tests), allowed)
    if field.n_levels and (level >= 0).any():
        mark = np.zeros(len(field.block_of), dtype=np.bool_)
        mark_blocks(tests, offsets, level, field.origin, field.step_m, field.dims,
                    field.block_dims, field.block_start, mark)  # fmt: skip
        field.reserve(mark)
    out = np.zeros((len(tests), n_groups))
    alive_out = np.zeros((len(tests), n_groups), dtype=np.bool_)
    n_exact = np.zeros(len(tests), dtype=np.int64)
    nodes = field.nodes if len(field.nodes) else np.full(1, -1, dtype=np.int32)
    kernel(
        tests, offsets, np.asarray(bound_m, float) ** 2, level, cell_start, cell_count, vrot,
        inv_mag2, amp, rate, group, float(radius_m) ** 2, need, total, alive0, field.origin,
        field.step_m, field.dims, field.block_dims, field.block_start, field.block_of, nodes,
        *_grid_args(grid), out, alive_out, n_exact,
    )  # fmt: skip
    return out, alive_out, n_exact
