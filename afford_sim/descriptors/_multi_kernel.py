"""Compiled (numba) kernel of multi-affordance detection: crop nearest neighbours and scores, fused.

Used by :func:`afford_sim.descriptors.multi_detection.score_multi` with ``method="compiled"``.
numba is optional: :func:`load_kernels` raises :class:`~afford_sim.errors.DependencyNotInstalled`
without it, and nothing here imports numba at module import time.

What the kernel computes, and why each shortcut is exact or has a bounded error:

1. **Nearest crop point, exactly.** For a placed centroid ``y`` of test point ``p`` the search
   runs over a :class:`~afford_sim.geometry.bucket_grid.BucketGrid` of the whole scene, keeping
   only points with ``|x - p|^2 <= r^2`` (the crop rule of
   :meth:`~afford_sim.geometry.neighbours.SceneIndex.crop_indices`, same arithmetic), so no crop
   or per-crop tree is built. Buckets and super-cells are skipped when the distance from ``y`` to
   the tight box of their points is not below the best squared distance so far: a box distance
   is a lower bound, so the result is the exact crop nearest neighbour (ties between equidistant
   points aside, as for the KD-tree). When the search ball (radius ``sqrt(best)`` about ``y``)
   lies inside the crop ball, no point closer than the best can be outside the crop, and the
   per-point crop test is skipped for that query; the box distance is computed branch-free.
   The two together made the kernel about 1.2 times faster (same scores; an ad-hoc A/B on
   kitchen5, figures in ``validation/RESULTS.md``).
2. **Seeded upper bound.** Queries are visited in Morton order of the centroids, and the search
   starts with the previous query's nearest point as its candidate: a real crop point, so its
   distance is a valid upper bound (exactness unchanged), and a tight one because consecutive
   centroids are millimetres apart. The pruned kernel (item 5) visits the cells in bands and
   skips those whose groups are all dropped, so consecutive searches can be far apart; there
   the search starts from the nearer of that point and the answer of the last search in the
   same 2 cm cube of centroid offsets (:data:`SEED_CELL_M`; a real crop point as well, so
   still exact). That cut the points scanned per search by 13 % on learn3 (307 -> 267; a
   perfect seed, the answer itself, would give 162) and made the pruned kernel 1.1-1.3 times
   faster on learn3 and kitchen5 (ad hoc, interleaved; ``validation/bench_prune.py`` gives
   the speeds).
3. **Bounded search (the only approximation).** Each cell is searched within
   ``B_c = max_e (1 + k sigma_e) |v_e|`` over its entries (``k`` = ``bound_sigmas``,
   ``sigma_e = alpha (1 + w_e)`` for the code's score, ``w_e`` for the paper's). If no crop point
   lies closer than ``B_c`` then ``|t| >= B_c`` and
   ``Delta_e >= (|t| - |v_e|) / |v_e| >= k sigma_e`` for every entry, so each dropped term is
   below ``exp(-k^2 / 2)`` times that entry's share of the group's normaliser (``w_e`` of
   ``sum w`` for the code's score, ``1 / w_e`` of ``sum 1 / w`` for the paper's): every score is
   low by less than ``exp(-k^2 / 2)`` (k = 4: 3.4e-4), never high. Cells with a crop point
   inside their bound are scored exactly.
4. **Fused scoring.** The test vector ``t = x - y`` is compared with the cell's entries at once
   and the terms are summed per (affordance, orientation); the formulas are those of
   :func:`afford_sim.descriptors.scoring.entry_terms` rewritten as
   ``amp * exp(-u)``, ``u = |t - v|^2 / |v|^2 * rate`` (equal up to rounding, ~1e-16); a term with
   ``u >= 40`` is below ``4.3e-18 amp`` and is skipped, which moves no score by more than that.
5. **Pruning below the threshold (optional, exact for what is accepted).**
   :func:`score_cells_pruned` keeps, per test point and group, the sum so far ``S`` and the
   amplitudes ``R`` of the group's entries not yet visited. Every term is ``amp * exp(-u)`` with
   ``u >= 0``, so the group's final sum is at most ``S + R``; once ``S + R`` is below
   ``threshold * norm`` (less a margin of ``1e-9 * norm`` for rounding) the group cannot be
   accepted, and it is dropped. A cell is searched only while one of its groups is alive; the
   test point ends when none is. A group that survives has every one of its terms computed as
   in item 4 (the same nearest points, ties aside, and the same terms), so its score equals the
   unpruned kernel's up to the order of the sum (about 1e-16), and the accepted set is the
   same. The score of a dropped group is its sum so far: a lower bound, below the threshold.
   Cells are visited heaviest first (bands of the cells' total amplitude, Morton order inside
   each band, :func:`afford_sim.descriptors.multi_detection.pruning_order`): a heavy cell
   lowers the bound of many groups at once. Where most groups are accepted (Place at 0.5 on a
   table top keeps 50-68 % of them) little is dropped, and the bands' looser seeds can cost up
   to about 15 % against the unpruned kernel (0.83-1.45x of its speed in
   ``validation/bench_prune.py``'s rounds on the captures); a switch to Morton order
   after the heaviest band for such test points was tried and dropped (it lost more on the
   selective descriptors than it gained).
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array
from afford_sim.errors import DependencyNotInstalled, ShapeError
from afford_sim.geometry.bucket_grid import BucketGrid

__all__ = [
    "load_kernels",
    "nearest_in_crops_compiled",
    "pruning_start",
    "score_cells_compiled",
    "score_cells_pruned",
    "seed_cells",
    "start_alive",
]

SEED_CELL_M = 0.02
"""Edge of the cubes of centroid offsets that share a search seed in the pruned kernel, metres
(item 2). Counted on learn3 with an instrumented copy of the kernel (ad hoc, not kept; 150
test points, the library at 0.7, points scanned per search): 1 cm 292, 2 cm 267, 4 cm 268,
against 307 with the previous search's answer alone."""

NUMBA_REQUIREMENT = "numba>=0.68"
"""Tested with numba 0.68.1 and numpy 2.4."""


def _grid_args(grid: BucketGrid) -> tuple[Any, ...]:
    return (
        grid.origin, float(grid.bucket_m), grid.dims, int(grid.super_factor), grid.super_dims,
        grid.points, grid.bucket_of, grid.bucket_start, grid.bucket_lo, grid.bucket_hi,
        grid.super_start, grid.super_buckets, grid.super_lo, grid.super_hi,
    )  # fmt: skip


@functools.cache
def load_kernels() -> dict[str, Callable[..., Any]]:
    """Import numba and compile the kernels (once per process, on first use).

    Returns
    -------
    kernels : dict
        ``"nearest_many"``, ``"score_points"`` and ``"score_points_pruned"``.

    Raises
    ------
    DependencyNotInstalled
        If numba cannot be imported.
    """
    try:
        _multi_jit = importlib.import_module("afford_sim.descriptors._multi_jit")
    except ImportError as err:
        raise DependencyNotInstalled(
            f'method="compiled" needs numba, which is not installed; run '
            f'`pip install "{NUMBA_REQUIREMENT}"` or use method="fast"'
        ) from err
    return {
        "nearest_many": _multi_jit.nearest_many,
        "score_points": _multi_jit.score_points,
        "score_points_pruned": _multi_jit.score_points_pruned,
    }


def nearest_in_crops_compiled(
    grid: BucketGrid,
    queries: Array,
    centres: Array,
    radius_m: float,
    bound_m: Array | None = None,
) -> tuple[NDArray[np.int64], Array]:
    """Exact nearest crop point of each query, searched within a bound (no seeds).

    Parameters
    ----------
    grid : BucketGrid
        Scene grid, world frame.
    queries : (q, 3) float64
        Query points, metres.
    centres : (q, 3) float64
        Crop centre (test point) of each query, metres.
    radius_m : float
        Crop radius, metres (inclusive, as :meth:`SceneIndex.crop_indices`).
    bound_m : (q,) float64, optional
        Search bound of each query, metres; ``None`` means unbounded.

    Returns
    -------
    index : (q,) int64
        Index into the grid's input cloud of each nearest crop point, -1 where none lies
        strictly closer than the bound (or the crop is empty).
    distance2 : (q,) float64
        Squared distance to it, square metres (the squared bound where none).
    """
    kernels = load_kernels()
    q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
    c = np.ascontiguousarray(centres, dtype=np.float64).reshape(-1, 3)
    bound2 = np.full(len(q), np.inf) if bound_m is None else np.asarray(bound_m, float) ** 2
    out_k = np.full(len(q), -1, dtype=np.int64)
    out_d2 = np.zeros(len(q))
    kernels["nearest_many"](q, c, float(radius_m) ** 2, bound2, *_grid_args(grid), out_k, out_d2)
    index = np.where(out_k >= 0, grid.order[np.maximum(out_k, 0)], -1)
    return index.astype(np.int64), out_d2


def score_cells_compiled(
    grid: BucketGrid,
    test_points: Array,
    offsets: Array,
    bound_m: Array,
    cell_start: NDArray[np.int64],
    cell_count: NDArray[np.int64],
    entry_tables: tuple[Array, Array, Array, Array, NDArray[np.int64]],
    n_groups: int,
    radius_m: float,
) -> tuple[Array, NDArray[np.int64]]:
    """Unnormalised group sums of every test point (the fused kernel).

    Parameters
    ----------
    grid : BucketGrid
        Scene grid, world frame.
    test_points : (n, 3) float64
        Test points (crop centres), world frame, metres.
    offsets : (r, 3) float64
        Cell centroids relative to the anchor, in search order (Morton), metres.
    bound_m : (r,) float64
        Search bound of each cell, metres.
    cell_start, cell_count : (r,) int64
        Entry rows of each cell, in the same order.
    entry_tables : tuple of arrays
        Per entry: rotated vectors ``(e, 3)`` (metres), ``1 / |v|^2`` (1/m^2), amplitude,
        rate (``amp * exp(-|t - v|^2 / |v|^2 * rate)`` is the term) and group index.
    n_groups : int
        Number of (affordance, orientation) groups.
    radius_m : float
        Crop radius, metres.

    Returns
    -------
    sums : (n, n_groups) float64
        Sum of the terms of each group.
    n_found : (n,) int64
        Cells of each test point with a crop point inside their bound.
    """
    kernels = load_kernels()
    vrot, inv_mag2, amp, rate, group = entry_tables
    tests = np.ascontiguousarray(test_points, dtype=np.float64)
    out = np.zeros((len(tests), n_groups))
    n_found = np.zeros(len(tests), dtype=np.int64)
    kernels["score_points"](
        tests, np.ascontiguousarray(offsets), np.asarray(bound_m, float) ** 2, cell_start,
        cell_count, vrot, inv_mag2, amp, rate, group, float(radius_m) ** 2, *_grid_args(grid),
        out, n_found,
    )  # fmt: skip
    return out, n_found


def pruning_start(
    group: NDArray[np.int64], amp: Array, norm: Array, threshold: float | None
) -> tuple[Array, Array, NDArray[np.bool_]]:
    """Return what the pruned kernels start from (item 5) for each group.

    Per group: the sum to reach, the amplitudes still to visit, and whether it can be accepted
    at all.

    Parameters
    ----------
    group, amp : (e,) int64, float64
        Each entry's group and amplitude.
    norm : (n_groups,) float64
        Each group's normaliser.
    threshold : float or None
        Acceptance threshold of the normalised score; ``None``: no pruning (every group kept).

    Returns
    -------
    need, total : (n_groups,) float64
        ``threshold * norm`` less a rounding margin of ``1e-9 * norm`` (never drop a reachable
        group; ``-inf`` without a threshold), and the sum of each group's amplitudes.
    alive0 : (n_groups,) bool
        Groups whose amplitudes can reach ``need``; an empty group (norm 0) scores 0, so it
        can be accepted only at threshold 0.
    """
    n_groups = len(norm)
    total = np.bincount(group, weights=amp, minlength=n_groups).astype(np.float64)
    if threshold is None:
        return np.full(n_groups, -np.inf), total, np.ones(n_groups, dtype=np.bool_)
    need = float(threshold) * norm - 1e-9 * norm
    return need, total, np.where(norm > 0, total >= need, threshold <= 0.0)


def start_alive(alive0: NDArray[np.bool_], n: int,
                allowed: NDArray[np.bool_] | None) -> NDArray[np.bool_]:  # fmt: skip
    """Return the ``(n, n_groups)`` groups alive at each test point's start.

    ``alive0`` of :func:`pruning_start`, and where ``allowed`` is given only its groups.
    """
    if allowed is None:
        return np.ascontiguousarray(np.broadcast_to(alive0, (n, len(alive0))))
    allowed = np.asarray(allowed, dtype=np.bool_)
    if allowed.shape != (n, len(alive0)):
        raise ShapeError(
            f"allowed: expected shape ({n}, {len(alive0)}) (test points, groups), found "
            f"{allowed.shape}"
        )
    return np.ascontiguousarray(alive0[None, :] & allowed)


def seed_cells(offsets: Array, edge_m: float = SEED_CELL_M) -> tuple[NDArray[np.int64], int]:
    """Return the seed cube of each cell centroid offset (item 2) and the number of cubes.

    Parameters
    ----------
    offsets : (r, 3) float64
        Cell centroids relative to the anchor, metres.
    edge_m : float
        Cube edge, metres.

    Returns
    -------
    cube : (r,) int64
        Compact index of each offset's cube, in [0, n_cubes).
    n_cubes : int
        Number of distinct cubes (0 for no offsets).
    """
    o = np.asarray(offsets, dtype=np.float64).reshape(-1, 3)
    if len(o) == 0:
        return np.zeros(0, dtype=np.int64), 0
    q = np.floor((o - o.min(axis=0)) / float(edge_m)).astype(np.int64)
    span = q.max(axis=0) + 1
    linear = (q[:, 0] * span[1] + q[:, 1]) * span[2] + q[:, 2]
    _, cube = np.unique(linear, return_inverse=True)
    cube = cube.reshape(-1).astype(np.int64)
    return cube, int(cube.max()) + 1


def score_cells_pruned(
    grid: BucketGrid,
    test_points: Array,
    offsets: Array,
    bound_m: Array,
    cell_start: NDArray[np.int64],
    cell_count: NDArray[np.int64],
    entry_tables: tuple[Array, Array, Array, Array, NDArray[np.int64]],
    norm: Array,
    threshold: float,
    radius_m: float,
    allowed: NDArray[np.bool_] | None = None,
    *,
    seed_cubes: tuple[NDArray[np.int64], int] | None = None,
) -> tuple[Array, NDArray[np.bool_], NDArray[np.int64]]:
    """:func:`score_cells_compiled` for groups that can still reach ``threshold`` (item 5).

    Parameters are those of :func:`score_cells_compiled` (cells in the order to visit), plus:

    norm : (n_groups,) float64
        Each group's normaliser (the score is ``sum / norm``).
    threshold : float
        Acceptance threshold of the normalised score, in [0, 1].
    allowed : (n, n_groups) bool, optional
        Groups each test point may accept at all (e.g. those whose anchor normal its surface
        faces); the others are not scored (their sums stay 0). All by default.
    seed_cubes : tuple of ((r,) int64, int), optional
        :func:`seed_cells` of ``offsets`` (computed here when not given).

    Returns
    -------
    sums : (n, n_groups) float64
        Sum of the terms of each group: complete where ``alive``, else the sum when it was
        dropped (a lower bound; its score is below ``threshold``, or the group not allowed).
    alive : (n, n_groups) bool
        Groups that could reach the threshold (every one with a score at or above it is).
    n_found : (n,) int64
        Cells of each test point searched with a crop point inside their bound.
    """
    kernels = load_kernels()
    vrot, inv_mag2, amp, rate, group = entry_tables
    tests = np.ascontiguousarray(test_points, dtype=np.float64)
    n_groups = len(norm)
    need, total, alive0 = pruning_start(group, amp, norm, threshold)
    alive0 = start_alive(alive0, len(tests), allowed)
    out = np.zeros((len(tests), n_groups))
    alive = np.zeros((len(tests), n_groups), dtype=np.bool_)
    n_found = np.zeros(len(tests), dtype=np.int64)
    cube, n_cubes = seed_cells(offsets) if seed_cubes is None else seed_cubes
    if len(cube) != len(offsets):
        raise ShapeError(
            f"seed_cubes: expected one cube per cell ({len(offsets)}), found {len(cube)}; "
            "pass seed_cells(offsets) of these offsets"
        )
    kernels["score_points_pruned"](
        tests, np.ascontiguousarray(offsets), np.asarray(bound_m, float) ** 2, cell_start,
        cell_count, vrot, inv_mag2, amp, rate, group, float(radius_m) ** 2, need, total, alive0,
        cube, n_cubes, *_grid_args(grid), out, alive, n_found,
    )  # fmt: skip
    return out, alive, n_found
