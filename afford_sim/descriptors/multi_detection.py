"""Multi-affordance detection: every (affordance, orientation) scored in one pass per test point.

Spec: ``shared/docs/it-method.md`` §4. The descriptor's cell centroids are placed with the anchor
on the test point; each centroid's nearest crop point gives one test vector, compared with every
entry of the cell (score formulas of :mod:`afford_sim.descriptors.scoring`); contributions are
summed per (affordance, orientation) and divided by that group's weight sum, giving an
``n_affordances x 8`` score matrix per test point. The crop radius is half the largest query
diagonal. Accepted: per (test point, affordance) the highest-scoring orientation with score
``>= threshold`` (0.7 for plain agglomeration, the paper's human-study threshold) that passes
our two checks (:mod:`afford_sim.descriptors.multi_acceptance`), as in single detection: the
free-space check of :mod:`afford_sim.descriptors.free_space` (``free_space=False`` turns it off)
and, where test-point normals are given, the normal check (``normal_check=False``). A rejected
best orientation does not hide a valid second one. The authors' best mode has no checks and
takes the best orientation (§2.4).

Three nearest-neighbour paths: ``"reference"`` (crop + KD-tree per test point, like the
original), ``"fast"`` (the same search batched in a thread pool; equal scores) and
``"compiled"`` (a numba kernel over a bucket grid of the whole scene, searching each cell only
within the distance where its entries can still score; scores are exact for every cell searched
and low by less than ``exp(-bound_sigmas^2 / 2)`` otherwise; the argument is in
:mod:`afford_sim.descriptors._multi_kernel`). ``"compiled"`` needs numba. With ``prune`` it
also drops, per test point, every (affordance, orientation) that provably cannot reach the
threshold (our addition, not the authors'; the same accepted set, 1.1-3x faster:
``validation/bench_prune.py``).
"""

from __future__ import annotations

import functools
import threading
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points, check_shape
from afford_sim._typing import Array, Points3
from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.descriptors.detection import (
    METHODS,
    NORMAL_MIN_COS,
    Detection,
    DetectionResult,
    map_placed_batches,
)
from afford_sim.descriptors.free_space import FREE_SPACE_MIN_POINTS
from afford_sim.descriptors.multi_acceptance import accept_placements, normal_allowed
from afford_sim.descriptors.multi_field import DEFAULT_FIELD_LEVELS
from afford_sim.descriptors.scoring import _MIN_MAGNITUDE_M, SCORE_KINDS, entry_terms
from afford_sim.errors import ConfigError, ShapeError
from afford_sim.geometry.bucket_grid import BucketGrid, bucket_edge_for, build_bucket_grid
from afford_sim.geometry.nearest_field import NearestField
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.rotations import yaw_matrices

__all__ = [
    "MULTI_METHODS",
    "MultiDetectionConfig",
    "detect_affordances",
    "kernel_tables",
    "pruning_order",
    "score_multi",
]

MULTI_METHODS = (*METHODS, "compiled", "field")
"""Nearest-neighbour paths of multi-affordance detection (``"compiled"`` and ``"field"`` need
numba; ``"field"`` is approximate, :mod:`afford_sim.descriptors.multi_field`). The GPU path
(torch) lives above the core, in :mod:`afford_sim.gpu`, and hands its scores to
:func:`detect_affordances`."""


@dataclass(frozen=True)
class MultiDetectionConfig:
    """Parameters of multi-affordance detection.

    Attributes
    ----------
    threshold : float
        Acceptance threshold (0.7: the paper's threshold for plain agglomeration).
    alpha : float
        Base tolerance of the code's score (0.4).
    score : {"code", "paper"}
        Score formula.
    method : {"fast", "reference", "compiled", "field"}
        Nearest-neighbour path: ``"fast"`` and ``"reference"`` give the same scores;
        ``"compiled"`` (numba) gives them within ``exp(-bound_sigmas^2 / 2)``, never higher;
        ``"field"`` (numba) looks nearest points up for cells with long vectors
        (approximate, :mod:`afford_sim.descriptors.multi_field`).
    batch_size : int
        Test points per task of the fast path's thread pool, and per progress report of the
        compiled path (times 16).
    bound_sigmas : float
        Compiled path: a cell is searched only within ``max (1 + bound_sigmas sigma) |v|`` over
        its entries; beyond it every term is below ``exp(-bound_sigmas^2 / 2)`` and is dropped.
    bucket_m : float or None
        Compiled and field paths: bucket edge of the scene grid, metres; ``None`` (default)
        picks it from the cloud's density (:func:`~afford_sim.geometry.bucket_grid.\
bucket_edge_for`: 2 cm for a 2 mm capture, 3 cm for a room scan). The scores do not depend
        on it, only the speed.
    field_levels : tuple of (float, float)
        Field path: (shortest vector, field step) of each level, metres, by growing shortest
        vector; a cell whose vectors are all at least that long is looked up in that level.
    prune : bool
        Compiled and field paths: stop scoring an (affordance, orientation) group at a test
        point once it provably cannot reach ``threshold``, and search a cell only while one of
        its groups can (:mod:`afford_sim.descriptors._multi_kernel`, item 5). The accepted
        set and every score at or above the threshold are the unpruned path's (of the same
        method; up to the order of a sum, ~1e-16); the other scores are lower bounds, below
        the threshold. For callers that use only what is accepted (the CLI's detect and
        demo); evaluations that rank every score, the saliency labeller and the gym env keep
        it off (default).
    free_space : bool
        Apply the free-space check to accepted placements.
    free_space_min_points : int
        Scene points inside the object's surface voxels that reject a placement
        (:data:`~afford_sim.descriptors.free_space.FREE_SPACE_MIN_POINTS`, 5).
    normal_check : bool
        With test-point normals given, require the surface to face like each affordance's
        training anchor (our addition, as in single detection).
    normal_min_cos : float
        Smallest cosine between a test point's normal and the rotated anchor normal
        (:data:`~afford_sim.descriptors.detection.NORMAL_MIN_COS`, 0.5: within 60 degrees).
    """

    threshold: float = 0.7
    alpha: float = 0.4
    score: str = "code"
    method: str = "fast"
    batch_size: int = 4
    bound_sigmas: float = 4.0
    bucket_m: float | None = None
    field_levels: tuple[tuple[float, float], ...] = DEFAULT_FIELD_LEVELS
    prune: bool = False
    free_space: bool = True
    free_space_min_points: int = FREE_SPACE_MIN_POINTS
    normal_check: bool = True
    normal_min_cos: float = NORMAL_MIN_COS

    def __post_init__(self) -> None:
        if self.score not in SCORE_KINDS:
            raise ConfigError(f"score: expected one of {SCORE_KINDS}, found {self.score!r}")
        if self.method not in MULTI_METHODS:
            raise ConfigError(f"method: expected one of {MULTI_METHODS}, found {self.method!r}")
        if not self.bound_sigmas >= 3.0:
            raise ConfigError(
                f"bound_sigmas: expected a value >= 3 (error bound exp(-k^2/2) <= 0.011), "
                f"found {self.bound_sigmas}"
            )
        if self.bucket_m is not None and not self.bucket_m > 0:
            raise ConfigError(
                f"bucket_m: expected a positive edge in metres or None (by the cloud's "
                f"density), found {self.bucket_m}"
            )
        if not 0.0 <= self.threshold <= 1.0:
            raise ConfigError(f"threshold: expected a value in [0, 1], found {self.threshold}")
        if self.prune and self.method not in ("compiled", "field"):
            raise ConfigError(
                f'prune: needs method="compiled" or "field" (the numba kernels), found method='
                f"{self.method!r}; use one of those or prune=False"
            )


def scene_grid(scene: SceneIndex, config: MultiDetectionConfig) -> BucketGrid:
    """Return the compiled path's bucket grid of ``scene`` (``config.bucket_m``, or by density)."""
    bucket = config.bucket_m
    if bucket is None:
        bucket = bucket_edge_for(scene.points, scene.tree)
    return build_bucket_grid(scene.points, bucket_m=bucket)


def _entry_tables(
    desc: AgglomeratedDescriptor, kind: str
) -> tuple[Array, Array, NDArray[np.int64], Array]:
    """Rotated entry vectors, weights, group index and per-group normaliser."""
    rot = yaw_matrices(desc.n_orientations)
    v_rot = np.einsum("eij,ej->ei", rot[desc.orientations], desc.vectors)
    group = desc.affordance_ids * desc.n_orientations + desc.orientations
    n_groups = desc.n_affordances * desc.n_orientations
    if kind == "code":
        norm = np.bincount(group, weights=desc.weights, minlength=n_groups)
    else:
        inv = np.where(desc.weights > 0, 1.0 / np.where(desc.weights > 0, desc.weights, 1), 0)
        norm = np.bincount(group, weights=inv, minlength=n_groups)
    return v_rot, desc.weights, group.astype(np.int64), norm.astype(np.float64)


def score_multi(
    scene: SceneIndex,
    test_points: Points3,
    desc: AgglomeratedDescriptor,
    config: MultiDetectionConfig | None = None,
    *,
    progress: Callable[[int], None] | None = None,
    grid: BucketGrid | None = None,
    field: NearestField | None = None,
    allowed: NDArray[np.bool_] | None = None,
) -> Array:
    """Score every affordance and orientation at every test point.

    Parameters
    ----------
    scene : SceneIndex
        Scene cloud for nearest-neighbour searches, world frame (z up).
    test_points : (n, 3) float64
        Test points, world frame, metres.
    desc : AgglomeratedDescriptor
        Multi-affordance descriptor.
    config : MultiDetectionConfig, optional
        Detection parameters.
    progress : callable, optional
        Called with the number of test points finished since the last call.
    grid : BucketGrid, optional
        Compiled path: the scene's bucket grid (:func:`build_bucket_grid` of ``scene.points``
        with ``config.bucket_m``); built here when not given.
    field : NearestField, optional
        Field path: :func:`~afford_sim.descriptors.multi_field.field_for` of ``grid`` with
        ``config.field_levels``; built here when not given.
    allowed : (n, n_affordances, n_orientations) bool, optional
        With ``config.prune``: the triples each test point may accept at all (those whose
        normal check passes, :func:`normal_allowed`); the others are not scored and score 0.

    Returns
    -------
    scores : (n, n_affordances, n_orientations) float64
        Normalised scores in [0, 1]; with ``config.prune``, exact at and above
        ``config.threshold`` where allowed, and lower bounds below it or where not allowed.

    Raises
    ------
    DependencyNotInstalled
        If ``config.method == "compiled"`` and numba is not installed.
    ConfigError
        ``allowed`` without ``config.prune``.
    ShapeError
        ``allowed`` of another shape than the scores.
    """
    config = MultiDetectionConfig() if config is None else config
    pts = check_points(test_points, "test_points")
    groups: NDArray[np.bool_] | None = None
    if allowed is not None:
        if not config.prune:
            raise ConfigError(
                "allowed: skips scoring, which only the pruned paths do; pass "
                'MultiDetectionConfig(prune=True, method="compiled") or leave allowed out'
            )
        shape = (len(pts), desc.n_affordances, desc.n_orientations)
        mask = np.asarray(allowed)
        if mask.shape != shape or mask.dtype != np.bool_:
            raise ShapeError(
                f"allowed: expected a bool array of shape {shape} (test points, affordances, "
                f"orientations), found {mask.dtype} {mask.shape}"
            )
        groups = mask.reshape(len(pts), -1)
    if config.method in ("compiled", "field"):
        return _score_compiled(scene, pts, desc, config, progress, grid, field, groups)
    v_rot, weights, group, norm = _entry_tables(desc, config.score)
    cells = desc.entry_cells
    n_groups = len(norm)
    safe_norm = np.where(norm > 0, norm, 1.0)
    radius = desc.crop_radius_m
    scores = np.zeros((len(pts), desc.n_affordances, desc.n_orientations))

    def handle(start: int, placed: Array, nearest: Array, valid: NDArray[np.bool_]) -> None:
        t = (nearest - placed)[:, cells]
        terms = entry_terms(t, v_rot, weights, alpha=config.alpha, kind=config.score)
        terms = np.where(valid[:, cells], terms, 0.0)
        for b in range(len(placed)):
            s = np.bincount(group, weights=terms[b], minlength=n_groups) / safe_norm
            scores[start + b] = np.where(norm > 0, s, 0.0).reshape(
                desc.n_affordances, desc.n_orientations
            )

    map_placed_batches(
        scene, pts, desc.centroids, radius, handle,
        method=config.method, batch_size=config.batch_size, progress=progress,
    )  # fmt: skip
    return scores


def _morton_order(offsets: Array) -> NDArray[np.int64]:
    """Order of rows along a Morton (Z-order) curve of 1,024 steps per axis."""
    lo = offsets.min(axis=0)
    span = float(np.max(offsets.max(axis=0) - lo)) or 1.0
    q = np.minimum((offsets - lo) / span * 1024.0, 1023.0).astype(np.uint64)
    code = np.zeros(len(offsets), dtype=np.uint64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return np.argsort(code, kind="stable").astype(np.int64)


PRUNE_BANDS = (0.05, 0.2, 0.5)
"""Pruned path: cells are visited in bands of their total amplitude, the heaviest 5 % first,
then up to 20 %, 50 % and the rest, each band in Morton order. On the default kitchen's scan
(128 test points, 85 affordances x 8 orientations at 0.7) the kernel searched 6,557 cells per
test point, against 11,169 in plain Morton order and 34,740 unpruned (ad hoc;
``validation/bench_prune.py`` gives the speeds)."""


def pruning_order(desc: AgglomeratedDescriptor, amp: Array) -> NDArray[np.int64]:
    """Order in which the pruned kernel visits the cells (:data:`PRUNE_BANDS`).

    Parameters
    ----------
    desc : AgglomeratedDescriptor
        Multi-affordance descriptor.
    amp : (n_entries,) float64
        Each entry's amplitude (:func:`kernel_tables`), the most its term can add.

    Returns
    -------
    order : (n_cells,) int64
        Cell indices, heaviest band first, Morton order inside each band.
    """
    morton = _morton_order(desc.centroids)
    heft = np.bincount(desc.entry_cells, weights=amp, minlength=len(desc.counts))[morton]
    band = np.zeros(len(heft), dtype=np.int64)
    for q in PRUNE_BANDS:
        band += heft < np.quantile(heft, 1.0 - q)
    return morton[np.argsort(band, kind="stable")]


def kernel_tables(
    desc: AgglomeratedDescriptor, config: MultiDetectionConfig
) -> tuple[tuple[Array, Array, Array, Array, NDArray[np.int64]], Array, Array]:
    """Return the entry tables, per-cell search bounds and group normalisers of the kernels.

    Returns
    -------
    tables : tuple of arrays
        Per entry: rotated vectors ``(e, 3)`` (metres), ``1 / |v|^2`` (1/m^2), amplitude, rate
        and group index (``amp * exp(-|t - v|^2 / |v|^2 * rate)`` is the term).
    bound_m : (n_cells,) float64
        Search bound of each cell, metres (:mod:`afford_sim.descriptors._multi_kernel`, item 3).
    norm : (n_groups,) float64
        Each (affordance, orientation) group's normaliser.
    """
    v_rot, weights, group, norm = _entry_tables(desc, config.score)
    mag = np.maximum(np.linalg.norm(v_rot, axis=1), _MIN_MAGNITUDE_M)
    positive = weights > 0
    if config.score == "code":
        sigma = config.alpha * (1.0 + weights)
        amp = weights.astype(np.float64)
        active = np.ones(len(weights), dtype=bool)
    else:
        sigma = np.where(positive, weights, 1.0)
        amp = np.where(positive, 1.0 / sigma, 0.0)
        active = positive
    rate = 1.0 / (2.0 * sigma**2)
    reach = np.where(active, (1.0 + config.bound_sigmas * sigma) * mag, 0.0)
    bound = np.zeros(len(desc.counts))
    np.maximum.at(bound, desc.entry_cells, reach)
    tables = (np.ascontiguousarray(v_rot), 1.0 / mag**2, amp, rate, group)
    return tables, bound, norm


@dataclass(frozen=True)
class _KernelPlan:
    """What the compiled kernels read of one descriptor under one config, cells in visit order."""

    tables: tuple[Array, Array, Array, Array, NDArray[np.int64]]
    norm: Array
    order: NDArray[np.int64]
    offsets: Array
    bound_m: Array
    starts: NDArray[np.int64]
    counts: NDArray[np.int64]
    seed_cubes: tuple[NDArray[np.int64], int]


_PLANS: dict[int, tuple[weakref.ref[AgglomeratedDescriptor], tuple[object, ...], _KernelPlan]]
_PLANS = {}
_PLANS_LOCK = threading.RLock()  # re-entrant: a dropped descriptor's callback may run inside
_MAX_PLANS = 8
"""Descriptors whose kernel plans are kept (each about 13 MB for the 85-affordance library)."""


def _kernel_plan(desc: AgglomeratedDescriptor, config: MultiDetectionConfig) -> _KernelPlan:
    """Return the kernel tables of ``desc`` in visit order, built once per descriptor and config.

    A descriptor is immutable (frozen, its arrays never written), so its plan is kept while it
    lives (keyed by identity, checked through a weak reference) and shared by every later call:
    a gym env or a robot asking many small queries pays for the tables once (38 ms for the
    library). The cache holds at most :data:`_MAX_PLANS` descriptors; threads may share it.
    """
    from afford_sim.descriptors._multi_kernel import seed_cells

    key = (config.score, config.alpha, config.bound_sigmas, config.prune)
    with _PLANS_LOCK:
        hit = _PLANS.get(id(desc))
    if hit is not None and hit[0]() is desc and hit[1] == key:
        return hit[2]
    tables, bound, norm = kernel_tables(desc, config)
    order = pruning_order(desc, tables[2]) if config.prune else _morton_order(desc.centroids)
    offsets = np.ascontiguousarray(desc.centroids[order])
    plan = _KernelPlan(tables, norm, order, offsets, np.ascontiguousarray(bound[order]),
                       np.ascontiguousarray(desc.starts[order]),
                       np.ascontiguousarray(desc.counts[order]), seed_cells(offsets))  # fmt: skip
    with _PLANS_LOCK:
        while len(_PLANS) >= _MAX_PLANS:
            _PLANS.pop(next(iter(_PLANS)), None)
        _PLANS[id(desc)] = (weakref.ref(desc, functools.partial(_forget_plan, id(desc))), key,
                            plan)  # fmt: skip
    return plan


def _forget_plan(key: int, ref: weakref.ref[AgglomeratedDescriptor]) -> None:
    """Drop the plan of a descriptor that is gone (its weak reference's callback)."""
    with _PLANS_LOCK:
        entry = _PLANS.get(key)
        if entry is not None and entry[0] is ref:
            del _PLANS[key]


def _score_compiled(
    scene: SceneIndex,
    pts: Points3,
    desc: AgglomeratedDescriptor,
    config: MultiDetectionConfig,
    progress: Callable[[int], None] | None,
    grid: BucketGrid | None,
    field: NearestField | None = None,
    allowed: NDArray[np.bool_] | None = None,
) -> Array:
    """Score by the compiled kernel, or the field kernel for ``method="field"``.

    ``allowed`` (``(n, n_groups)`` bool, pruned paths only): groups each test point may accept;
    the others are not scored (score 0).

    See :mod:`afford_sim.descriptors._multi_kernel` and :mod:`afford_sim.descriptors.multi_field`.
    """
    from afford_sim.descriptors import multi_field
    from afford_sim.descriptors._multi_kernel import (
        load_kernels,
        score_cells_compiled,
        score_cells_pruned,
    )

    load_kernels()  # fail early, before building anything, when numba is missing
    grid = scene_grid(scene, config) if grid is None else grid
    plan = _kernel_plan(desc, config)
    tables, norm, order = plan.tables, plan.norm, plan.order
    if config.method == "field":
        if field is None:
            field = multi_field.field_for(grid, desc, config.field_levels)
        level = multi_field.cell_levels(desc, tables[0], config.field_levels)[order]
        if len(field.step_m) != len(config.field_levels) or not np.allclose(
            field.step_m, [h for _, h in config.field_levels]
        ):
            raise ConfigError(
                f"field: its steps {field.step_m.tolist()} are not config.field_levels' "
                f"{[h for _, h in config.field_levels]}; build it with field_for(grid, desc, "
                "config.field_levels)"
            )
    n_groups = len(norm)
    safe_norm = np.where(norm > 0, norm, 1.0)
    scores = np.zeros((len(pts), n_groups))
    step = max(1, config.batch_size) * 16
    for start in range(0, len(pts), step):
        if config.method == "field":
            assert field is not None
            sums, _, _ = multi_field.score_field(
                grid, field, pts[start : start + step], plan.offsets, plan.bound_m,
                level, plan.starts, plan.counts, tables, norm,
                desc.crop_radius_m, threshold=config.threshold if config.prune else None,
                allowed=None if allowed is None else allowed[start : start + step],
            )  # fmt: skip
        elif config.prune:
            sums, _, _ = score_cells_pruned(
                grid, pts[start : start + step], plan.offsets, plan.bound_m, plan.starts,
                plan.counts, tables, norm, config.threshold, desc.crop_radius_m,
                None if allowed is None else allowed[start : start + step],
                seed_cubes=plan.seed_cubes,
            )  # fmt: skip
        else:
            sums, _ = score_cells_compiled(
                grid, pts[start : start + step], plan.offsets, plan.bound_m, plan.starts,
                plan.counts, tables, n_groups, desc.crop_radius_m,
            )  # fmt: skip
        scores[start : start + step] = np.where(norm > 0, sums / safe_norm, 0.0)
        if progress is not None:
            progress(len(sums))
    return scores.reshape(len(pts), desc.n_affordances, desc.n_orientations)


def detect_affordances(
    scene: SceneIndex,
    test_points: Points3,
    desc: AgglomeratedDescriptor,
    config: MultiDetectionConfig | None = None,
    *,
    test_normals: Points3 | None = None,
    progress: Callable[[int], None] | None = None,
    grid: BucketGrid | None = None,
    field: NearestField | None = None,
    scores: Array | None = None,
) -> DetectionResult:
    """Detect every affordance of a multi-affordance descriptor at the given test points.

    Parameters
    ----------
    scene : SceneIndex
        Scene cloud for nearest-neighbour searches, world frame (z up).
    test_points : (n, 3) float64
        Test points, world frame, metres.
    desc : AgglomeratedDescriptor
        Multi-affordance descriptor.
    config : MultiDetectionConfig, optional
        Detection parameters.
    test_normals : (n, 3) float64, optional
        Outward unit normals of the scene surface at the test points, world frame (a mesh's
        vertex normals, a scan's camera-facing normals); rows of zeros mean "unknown". When
        given (and ``config.normal_check``), a placement is accepted only where the surface
        faces like the affordance's training anchor: a bowl is not placed on the underside of a
        board. ``stats["normal_check"]`` is 1.0 when the check ran, else 0.0. With
        ``config.prune`` the check also runs before scoring: the triples it rejects are not
        scored (score 0; ``stats["n_skipped_normal"]`` counts them) and so are not counted in
        ``stats["n_rejected_normal"]``, which counts the triples rejected after scoring at or
        above the threshold. The detections are those of the check after scoring alone.
    progress : callable, optional
        Called with the number of test points finished since the last call.
    grid : BucketGrid, optional
        Compiled path: the scene's bucket grid (built when not given).
    field : NearestField, optional
        Field path: the lazy nearest-point field of ``grid`` (built when not given; share one
        between descriptors of the same scene to reuse the nodes it has filled).
    scores : (n, n_affordances, n_orientations) float64, optional
        Scores computed elsewhere (the GPU path of :mod:`afford_sim.gpu`); the checks and the
        detections then follow from them, and ``config.method`` only picks the free-space
        check's grid.

    Returns
    -------
    result : DetectionResult
        ``scores`` is ``(n, n_affordances, n_orientations)``; detections are one per accepted
        (test point, affordance), at its highest-scoring orientation that passes the checks,
        sorted by descending score.
    """
    config = MultiDetectionConfig() if config is None else config
    pts = check_points(test_points, "test_points")
    t0 = time.perf_counter()
    if grid is None and config.method in ("compiled", "field"):
        grid = scene_grid(scene, config)  # shared with free space
    normals = None
    if test_normals is not None and config.normal_check:
        normals = check_shape(test_normals, (len(pts), 3), "test_normals")
    allowed = None
    if scores is None:
        if normals is not None and config.prune:  # what the normal check rejects: not scored
            allowed = normal_allowed(desc, normals, config.normal_min_cos)
        scores = score_multi(scene, pts, desc, config, progress=progress, grid=grid,
                             field=field, allowed=allowed)  # fmt: skip
    else:
        scores = check_shape(scores, (len(pts), desc.n_affordances, desc.n_orientations),
                             "scores")  # fmt: skip
    elapsed = time.perf_counter() - t0
    t1 = time.perf_counter()
    (ii, aa, oo), rejected = accept_placements(
        scene, pts, desc, scores, config.threshold,
        free_space_min_points=config.free_space_min_points if config.free_space else None,
        normals=normals, normal_min_cos=config.normal_min_cos, grid=grid,
    )  # fmt: skip
    free_space_s = time.perf_counter() - t1
    detections = []
    poses = desc.object_poses(aa, pts[ii], oo)  # 11k poses: 0.03 s, against 0.36 s one by one
    for k, (i, a, o) in enumerate(zip(ii.tolist(), aa.tolist(), oo.tolist(), strict=True)):
        affordance, obj = desc.names[a]
        detections.append(
            Detection(
                affordance=affordance,
                object_name=obj,
                point=pts[i].copy(),
                orientation=o,
                yaw_rad=float(o * 2.0 * np.pi / desc.n_orientations),
                score=float(scores[i, a, o]),
                T_world_object=poses[k],
            )
        )
    detections.sort(key=lambda d: -d.score)
    stats = {
        "n_test_points": float(len(pts)),
        "n_detections": float(len(detections)),
        "n_rejected_free_space": float(rejected["rejected_free_space"]),
        "n_rejected_normal": float(rejected["rejected_normal"]),
        "n_skipped_normal": float(0 if allowed is None else (~allowed).sum()),
        "normal_check": float(normals is not None),
        "score_time_s": elapsed,
        "free_space_time_s": free_space_s,
        "test_points_per_s": len(pts) / elapsed if elapsed > 0 else float("inf"),
    }
    return DetectionResult(test_points=pts, scores=scores, detections=detections, stats=stats)
