"""Acceptance in multi-affordance detection: which scored placements become detections.

Per (test point, affordance) the highest-scoring orientation with score ``>= threshold`` that
passes the checks (our additions, not the authors'): the normal check (where the test points'
surface normals are known, the surface must face within ``arccos(normal_min_cos)`` of the
affordance's training anchor normal turned to the orientation, so a bowl is not placed on the
underside of a board) and the free-space check of :mod:`afford_sim.descriptors.free_space`,
shared per test point (:func:`blocked_placements`).
This is the rule of single detection (:mod:`afford_sim.descriptors.detection`): a rejected best
orientation does not hide a valid second one. The authors' best mode has no checks and takes
the best orientation (``it-method.md`` §2.4 step 7).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array, Points3
from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.descriptors.detection import NORMAL_MIN_COS
from afford_sim.descriptors.free_space import blocked_reach_m
from afford_sim.descriptors.free_space_compiled import (
    BlockedTables,
    blocked_tables,
    count_blocked_compiled,
    numba_available,
)
from afford_sim.geometry.bucket_grid import BucketGrid, build_bucket_grid
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.rotations import yaw_matrices

__all__ = ["Triples", "accept_placements", "blocked_placements", "normal_allowed"]

Triples = tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]
"""(test point, affordance, orientation) indices, three equal-length ``(k,) int64`` arrays."""


def blocked_placements(
    scene: SceneIndex,
    pts: Points3,
    desc: AgglomeratedDescriptor,
    accepted: Triples,
    rot: Array,
    min_points: int,
    *,
    grid: BucketGrid | None = None,
    tables: BlockedTables | None = None,
    compiled: bool | None = None,
) -> NDArray[np.bool_]:
    """Run the free-space check on (test point, affordance, orientation) triples.

    With numba (``compiled``, by default when it is installed) the triples are counted in one
    pass over the scene's bucket grid (:mod:`afford_sim.descriptors.free_space_compiled`), each
    scan stopping at ``min_points``. Otherwise, with numpy, it counts, as
    :func:`afford_sim.descriptors.free_space.count_blocking_points`, the scene points inside
    each placed object's blocked voxels, with the work shared per test point: one crop of the
    largest reach among its detections, sorted by distance (any point inside a blocked voxel is
    within that affordance's reach, so each detection looks only at the points within its own
    reach), rotated and voxelised once per orientation, and only the points inside each
    affordance's box of blocked voxels are looked up, in a dense occupancy array of that box.

    Parameters
    ----------
    scene : SceneIndex
        Scene cloud, world frame (z up).
    pts : (n, 3) float64
        Test points, world frame, metres.
    desc : AgglomeratedDescriptor
        Supplies each affordance's ``blocked_voxels`` and ``voxel_m``.
    accepted : Triples
        (test point, affordance, orientation) indices to check.
    rot : (n_orientations, 3, 3) float64
        World rotation of each orientation's anchor frame.
    min_points : int
        Blocking points that reject a placement.
    grid : BucketGrid, optional
        Compiled path: the bucket grid of ``scene.points`` (built when not given).
    tables : BlockedTables, optional
        Compiled path: :func:`blocked_tables` of the descriptor (built when not given).
    compiled : bool, optional
        Use the compiled pass; ``None``: when numba is installed.

    Returns
    -------
    rejected : (k,) bool
        Whether each triple has at least ``min_points`` blocking points.
    """
    ii, aa, oo = accepted
    if compiled is None:
        compiled = numba_available()
    if compiled:
        grid = build_bucket_grid(scene.points) if grid is None else grid
        tables = blocked_tables(desc.blocked_voxels, desc.voxel_m) if tables is None else tables
        order = np.lexsort((oo, aa, ii))  # placements of one test point together
        counts = np.zeros(len(ii), dtype=np.int64)
        counts[order] = count_blocked_compiled(
            grid, pts, tables, (ii[order], aa[order], oo[order]), rot, min_points
        )
        return counts >= min_points
    rejected = np.zeros(len(ii), dtype=bool)
    boxes: dict[int, tuple[NDArray[np.bool_], NDArray[np.int64], NDArray[np.int64], float]] = {}
    for a in np.unique(aa).tolist():
        cells = desc.blocked_voxels[a]
        if len(cells):
            reach = blocked_reach_m(cells, float(desc.voxel_m[a]))
            lo, hi = cells.min(axis=0), cells.max(axis=0)
            occupied = np.zeros(tuple((hi - lo + 1).tolist()), dtype=bool)
            occupied[tuple((cells - lo).T)] = True
            boxes[a] = (occupied, lo, hi, reach)
    for i in np.unique(ii).tolist():
        rows = [k for k in np.flatnonzero(ii == i).tolist() if int(aa[k]) in boxes]
        if not rows:
            continue
        reach = max(boxes[int(aa[k])][3] for k in rows)
        rel = scene.points[scene.crop_indices(pts[i], reach)] - pts[i]
        dist = np.linalg.norm(rel, axis=1)
        by_dist = np.argsort(dist, kind="stable")
        rel, dist = rel[by_dist], dist[by_dist]
        # per (orientation, voxel edge): the nearest points that any of its detections needs
        need: dict[tuple[int, float], int] = {}
        ends = {}
        for k in rows:
            a, key = int(aa[k]), (int(oo[k]), float(desc.voxel_m[int(aa[k])]))
            ends[k] = int(np.searchsorted(dist, boxes[a][3], side="right"))
            need[key] = max(need.get(key, 0), ends[k])
        cells_of = {
            (o, vm): np.floor((rel[:n] @ rot[o]) / vm).astype(np.int64)
            for (o, vm), n in need.items()
        }
        for k in rows:
            a = int(aa[k])
            occupied, lo, hi, _ = boxes[a]
            cells = cells_of[(int(oo[k]), float(desc.voxel_m[a]))][: ends[k]]
            inside = cells[np.all((cells >= lo) & (cells <= hi), axis=1)] - lo
            hits = int(occupied[inside[:, 0], inside[:, 1], inside[:, 2]].sum())
            rejected[k] = hits >= min_points
    return rejected


def _dot3(a: Array, b: Array) -> Array:
    """Row-wise dot products of (..., 3) arrays, written out: the same bits at any batch shape."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _anchors(desc: AgglomeratedDescriptor, rot: Array) -> Array:
    """(n_affordances, n_orientations, 3): each anchor normal turned to each orientation."""
    return np.einsum("oij,aj->aoi", rot, desc.anchor_normals)


def normal_allowed(desc: AgglomeratedDescriptor, normals: Points3,
                   normal_min_cos: float = NORMAL_MIN_COS) -> NDArray[np.bool_]:  # fmt: skip
    """Return the triples the normal check of :func:`accept_placements` lets through.

    Parameters
    ----------
    desc : AgglomeratedDescriptor
        The descriptor.
    normals : (n, 3) float64
        Outward unit surface normals at the test points, world frame; rows of zeros mean
        "unknown" (every triple of such a point passes).
    normal_min_cos : float
        Smallest cosine between the normal and the turned anchor normal.

    Returns
    -------
    allowed : (n, n_affordances, n_orientations) bool
        Whether the check passes (a triple that fails it is never accepted, whatever it
        scores, so the pruned paths need not score it).
    """
    n = np.asarray(normals, dtype=np.float64)
    anchor = _anchors(desc, yaw_matrices(desc.n_orientations))[None]
    allowed = np.zeros((len(n), desc.n_affordances, desc.n_orientations), dtype=np.bool_)
    for start in range(0, len(n), 1024):  # (1024, a, o) float64 temporaries: 5.6 MB at 85 x 8
        rows = n[start : start + 1024]
        known = _dot3(rows, rows) > 0
        facing = _dot3(rows[:, None, None, :], anchor) >= normal_min_cos
        allowed[start : start + 1024] = ~known[:, None, None] | facing
    return allowed


def accept_placements(
    scene: SceneIndex,
    pts: Points3,
    desc: AgglomeratedDescriptor,
    scores: Array,
    threshold: float,
    *,
    free_space_min_points: int | None,
    normals: Points3 | None = None,
    normal_min_cos: float = NORMAL_MIN_COS,
    grid: BucketGrid | None = None,
    compiled: bool | None = None,
) -> tuple[Triples, dict[str, int]]:
    """Choose the accepted (test point, affordance, orientation) triples; count rejections.

    For every (test point, affordance) the highest-scoring orientation ``>= threshold`` that
    passes the normal and free-space checks, as single detection does: a rejected best
    orientation does not hide a valid second one. Orientations are checked in rounds of
    descending score, each round sharing the free-space work of :func:`blocked_placements` over
    all pairs still open.
    Rejections are counted per (test point, affordance, orientation) checked, as in single
    detection.

    Parameters
    ----------
    scene : SceneIndex
        Scene cloud, world frame (z up).
    pts : (n, 3) float64
        Test points, world frame, metres.
    desc : AgglomeratedDescriptor
        The descriptor that was scored.
    scores : (n, n_affordances, n_orientations) float64
        Scores from :func:`~afford_sim.descriptors.multi_detection.score_multi`.
    threshold : float
        Smallest accepted score (inclusive).
    free_space_min_points : int or None
        Blocking points that reject a placement; ``None`` skips the free-space check.
    normals : (n, 3) float64, optional
        Outward unit surface normals at the test points, world frame; rows of zeros mean
        "unknown". ``None`` skips the normal check.
    normal_min_cos : float
        Smallest cosine between a test point's normal and the affordance's anchor normal turned
        to the orientation.
    grid : BucketGrid, optional
        The bucket grid of ``scene.points`` for the compiled free-space check (built once here
        when not given and needed).
    compiled : bool, optional
        Compiled free-space check (:func:`blocked_placements`); ``None``: when numba is
        installed.

    Returns
    -------
    accepted : Triples
        At most one orientation per (test point, affordance).
    rejected : dict
        ``"rejected_free_space"`` and ``"rejected_normal"``: checks each test rejected.
    """
    rot = yaw_matrices(desc.n_orientations)
    order = np.argsort(-scores, axis=2, kind="stable")
    ii, aa = np.nonzero(scores.max(axis=2) >= threshold)
    counts = {"rejected_free_space": 0, "rejected_normal": 0}
    if normals is not None:  # (n_aff, n_o, 3) each anchor normal at each orientation
        anchor = _anchors(desc, rot)
    kept: list[tuple[NDArray[np.int64], ...]] = []
    compiled = numba_available() if compiled is None else compiled
    tables = None
    for rank in range(desc.n_orientations):
        oo = order[ii, aa, rank]
        above = scores[ii, aa, oo] >= threshold
        ii, aa, oo = ii[above], aa[above], oo[above]
        if len(ii) == 0:
            break
        ok = np.ones(len(ii), dtype=bool)
        if normals is not None:
            n = normals[ii]
            known = _dot3(n, n) > 0
            facing = _dot3(n, anchor[aa, oo]) >= normal_min_cos
            ok = ~known | facing
            counts["rejected_normal"] += int((~ok).sum())
        if free_space_min_points is not None and ok.any():
            sel = np.flatnonzero(ok)
            if compiled and grid is None:
                grid = build_bucket_grid(scene.points)  # once per scene, shared by the rounds
            if compiled and tables is None:
                tables = blocked_tables(desc.blocked_voxels, desc.voxel_m)
            blocked = blocked_placements(
                scene, pts, desc, (ii[sel], aa[sel], oo[sel]), rot, free_space_min_points,
                grid=grid, tables=tables, compiled=compiled,
            )  # fmt: skip
            counts["rejected_free_space"] += int(blocked.sum())
            ok[sel[blocked]] = False
        kept.append((ii[ok], aa[ok], oo[ok]))
        ii, aa = ii[~ok], aa[~ok]
    if not kept:
        empty = np.zeros(0, dtype=np.int64)
        return (empty, empty, empty), counts
    out = tuple(np.concatenate([k[j] for k in kept]).astype(np.int64) for j in range(3))
    return (out[0], out[1], out[2]), counts
