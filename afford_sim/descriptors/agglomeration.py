"""Agglomeration of many interaction tensors into one grid-clustered descriptor (Algorithm 1).

Spec: ``shared/docs/it-method.md`` §3 and §6. The keypoints of every affordance (anchor frame,
orientation 0, weight-driven sampler by default, as ``agglo_clean.m``) are assigned to the nodes
of a uniform grid of cell size ``e`` (nearest node, i.e. per-axis rounding). Each non-empty cell
gets a centroid and keeps, per affordance, the one member closest to the centroid; every kept
entry stores its keypoint, provenance vector, weight, affordance id and keypoint id. The cells
are then replicated for the 8 orientations by rotating centroids and keypoints about the anchor
(vectors stay unrotated and are rotated when scoring), which is the block layout of the
published multi-affordance descriptor (§6): block ``o`` is ``R_z(theta_o)`` times block 0.

Centroid rules: ``"all"`` (default, the authors' code): the mean of every keypoint in the cell;
``"selected"`` (the paper's Algorithm 1): after selection, the mean of the kept entries. The
``"all"`` descriptor variant (the paper's iT-All) keeps every member of a cell as an entry.

Two grid layouts (``AgglomerationConfig.layout``):

- ``"blocks"`` (default): we grid the orientation-0 keypoints and replicate the cells for the 8
  orientations by rotation. The descriptor is then exactly rotation-equivariant and its layout
  is that of the published one (§6, every entry of a block-``o`` cell has orientation ``o``);
  within a block, "one per (affordance, orientation)" (code) and "one per affordance" (paper)
  coincide. This differs from ``agglo_clean.m``, which grids all 8 rotated copies together.
- ``"joint"``: as ``agglo_clean.m`` (§3 steps 1-4): all 8 rotated copies of every keypoint go
  into one grid, and each cell keeps one member per (affordance, orientation) present, closest
  to the centroid; one test vector per cell then serves entries of several orientations. On
  the committed 85-entry library this halves the cells at 1 cm (44,884 instead of 88,816), so
  detection makes half the nearest-neighbour queries (the compiled path measured 1.2-1.6x
  faster: each query scores twice the entries, and fewer cells are less coherent; see
  ``validation/RESULTS.md``). The legacy format cannot hold it (its
  consistency rules require the block layout): :func:`afford_sim.io.legacy.descriptor.write_legacy`
  refuses it.

Deviations, on purpose:

- No descriptor is skipped for a small keypoint bounding box (``agglo_clean.m`` skips < 0.1 m,
  which would drop small objects and shifts its affordance ids, §10.11).
- Entry weights are the keypoints' own weights (normalised over each affordance's filtered
  field), not re-normalised over the 512 samples, so that an agglomeration with one affordance
  and cells small enough to hold one keypoint each scores exactly like the single-affordance
  detector.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array, Points3, Poses
from afford_sim.descriptors.grid_clustering import grid_and_select
from afford_sim.descriptors.provenance import estimate_anchor_normal
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import ConfigError
from afford_sim.geometry.rotations import yaw_matrices

__all__ = [
    "CENTROID_RULES",
    "LAYOUTS",
    "VARIANTS",
    "AgglomeratedDescriptor",
    "AgglomerationConfig",
    "agglomerate",
    "select_affordances",
]

CENTROID_RULES = ("all", "selected")
"""Centroid of a cell: mean of all members (code) or of the kept entries (paper)."""
VARIANTS = ("agglomerated", "all")
"""Entries kept per cell: one per affordance, or every member (iT-All)."""
LAYOUTS = ("blocks", "joint")
"""Grid layouts: orientation 0 gridded and replicated, or all orientations in one grid."""


@dataclass(frozen=True)
class AgglomerationConfig:
    """Parameters of agglomeration.

    Attributes
    ----------
    cell_m : float
        Grid cell size ``e``, metres (the code uses 0.01, the paper's best is 0.005).
    centroid : {"all", "selected"}
        Centroid rule (default ``"all"``, the authors' code).
    variant : {"agglomerated", "all"}
        One entry per affordance per cell, or every member (iT-All).
    sampler : {"weighted", "uniform"}
        Keypoint set of each iT to agglomerate (the code uses the weight-driven one).
    layout : {"blocks", "joint"}
        ``"blocks"`` (default): orientation 0 gridded and replicated by rotation, the published
        layout; ``"joint"``: all orientations in one grid, as ``agglo_clean.m`` (about half the
        cells, so half the nearest-neighbour queries at test time; not exportable to the
        legacy format).
    """

    cell_m: float = 0.01
    centroid: str = "all"
    variant: str = "agglomerated"
    sampler: str = "weighted"
    layout: str = "blocks"

    def __post_init__(self) -> None:
        if not self.cell_m > 0:
            raise ConfigError(f"cell_m: expected a positive size in metres, found {self.cell_m}")
        if self.centroid not in CENTROID_RULES:
            raise ConfigError(
                f"centroid: expected one of {CENTROID_RULES}, found {self.centroid!r}"
            )
        if self.variant not in VARIANTS:
            raise ConfigError(f"variant: expected one of {VARIANTS}, found {self.variant!r}")
        if self.layout not in LAYOUTS:
            raise ConfigError(f"layout: expected one of {LAYOUTS}, found {self.layout!r}")


@dataclass(frozen=True)
class AgglomeratedDescriptor:
    """A multi-affordance descriptor: cells and their entries.

    The entries of cell row ``j`` are rows ``[starts[j], starts[j] + counts[j])`` of the entry
    arrays. Block layout (``meta["layout"] == "blocks"``, the default and the published one):
    rows are orientation-major, cell row ``o * C + j`` is cell ``j`` of block ``o`` and entry
    block ``o`` is ``[o E, (o + 1) E)``. Joint layout: one grid over all orientations, a cell's
    entries may have several orientations. The shapes below are those of the block layout; in
    the joint layout ``8 C`` and ``8 E`` are simply the numbers of cells and entries.

    Attributes
    ----------
    names : list of (str, str)
        ``(affordance, object)`` of each affordance id ``a`` (0-based).
    centroids : (8 C, 3) float64
        Cell centroids, anchor frame, rotated with their block, metres.
    counts : (8 C,) int64
        Entries per cell.
    starts : (8 C,) int64
        First entry row of each cell (exclusive prefix sum of ``counts``).
    points : (8 E, 3) float64
        Each entry's keypoint, rotated with its block, metres.
    vectors : (8 E, 3) float64
        Provenance vectors, unrotated, metres.
    weights : (8 E,) float64
        Entry weights in [0, 1].
    affordance_ids : (8 E,) int64
        0-based affordance id of each entry.
    orientations : (8 E,) int64
        Orientation ``o`` of each entry.
    keypoint_ids : (8 E,) int64
        Index of the entry's keypoint in its iT's keypoint set.
    T_anchor_object : (n_aff, 4, 4) float64
        Each affordance's object pose at orientation 0.
    query_diagonal_m : (n_aff,) float64
        Each affordance's query bounding-box diagonal, metres.
    blocked_voxels : list of (m, 3) int64
        Each affordance's free-space voxels.
    voxel_m : (n_aff,) float64
        Their voxel edges, metres.
    n_orientations : int
        Orientation blocks.
    meta : dict
        Parameters and statistics (cell size, rules, keypoint reduction, anchor normals).
    """

    names: list[tuple[str, str]]
    centroids: Points3
    counts: NDArray[np.int64]
    starts: NDArray[np.int64]
    points: Points3
    vectors: Points3
    weights: Array
    affordance_ids: NDArray[np.int64]
    orientations: NDArray[np.int64]
    keypoint_ids: NDArray[np.int64]
    T_anchor_object: Poses
    query_diagonal_m: Array
    blocked_voxels: list[NDArray[np.int64]] = field(default_factory=list)
    voxel_m: Array = field(default_factory=lambda: np.zeros(0))
    n_orientations: int = 8
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_affordances(self) -> int:
        """Number of affordances."""
        return len(self.names)

    @property
    def layout(self) -> str:
        """Grid layout, ``"blocks"`` or ``"joint"`` (see :class:`AgglomerationConfig`)."""
        return str(self.meta.get("layout", "blocks"))

    @property
    def n_cells(self) -> int:
        """Cells per orientation block, ``C`` (block layout); all cells (joint layout)."""
        if self.layout == "joint":
            return len(self.counts)
        return len(self.counts) // self.n_orientations

    @property
    def anchor_normals(self) -> Array:
        """(n_aff, 3) float64 unit scene normal at each training anchor, orientation 0.

        The iTs' :attr:`InteractionTensor.anchor_normal`, kept by :func:`agglomerate` in
        ``meta["anchor_normals"]``; without it (older files, the legacy format) estimated alike
        from the orientation-0 entries nearest the anchor, so every descriptor has one.
        """
        stored = np.asarray(self.meta.get("anchor_normals", ()), dtype=np.float64)
        if stored.shape == (self.n_affordances, 3) and np.all(np.isfinite(stored)):
            return stored
        out = np.zeros((self.n_affordances, 3))
        for a in range(self.n_affordances):
            rows = (self.affordance_ids == a) & (self.orientations == 0)
            out[a] = estimate_anchor_normal(self.points[rows], self.vectors[rows])
        return out

    @property
    def crop_radii_m(self) -> Array:
        """(n_aff,) float64 each affordance's crop radius, metres.

        The iTs' :attr:`InteractionTensor.crop_radius_m`, kept by :func:`agglomerate` in
        ``meta["crop_radii_m"]``; without it (older files, the legacy format) half the query
        diagonals, the authors' rule.
        """
        stored = np.asarray(self.meta.get("crop_radii_m", ()), dtype=np.float64)
        if stored.shape == (self.n_affordances,) and np.all(np.isfinite(stored) & (stored > 0)):
            return stored
        return 0.5 * np.asarray(self.query_diagonal_m, dtype=np.float64)

    @property
    def crop_radius_m(self) -> float:
        """Test crop radius: the largest affordance's (half the largest query diagonal), metres."""
        return float(self.crop_radii_m.max())

    @property
    def entry_cells(self) -> NDArray[np.int64]:
        """(8 E,) int64 cell row of every entry."""
        return np.repeat(np.arange(len(self.counts)), self.counts)

    def group_weight_sums(self) -> Array:
        """(n_aff, n_orientations) float64 sum of entry weights of each (affordance, o)."""
        out = np.zeros((self.n_affordances, self.n_orientations))
        np.add.at(out, (self.affordance_ids, self.orientations), self.weights)
        return out

    def entry_counts(self) -> NDArray[np.int64]:
        """(n_orientations, n_aff) int64 entries per (orientation, affordance) (``point_count``)."""
        out = np.zeros((self.n_orientations, self.n_affordances), dtype=np.int64)
        np.add.at(out, (self.orientations, self.affordance_ids), 1)
        return out

    def object_pose(self, affordance_id: int, point: Array, orientation: int) -> Array:
        """``T_world_object`` of affordance ``affordance_id`` with its anchor on ``point``."""
        T = np.eye(4)
        T[:3, :3] = yaw_matrices(self.n_orientations)[orientation]
        T[:3, 3] = point
        return np.asarray(T @ self.T_anchor_object[affordance_id])

    def object_poses(
        self, affordance_ids: NDArray[np.int64], points: Points3, orientations: NDArray[np.int64]
    ) -> Array:
        """:meth:`object_pose` of many placements at once.

        Parameters
        ----------
        affordance_ids : (k,) int64
            Affordance row of each placement.
        points : (k, 3) float64
            Anchor point of each, world frame, metres.
        orientations : (k,) int64
            Orientation index of each.

        Returns
        -------
        T_world_object : (k, 4, 4) float64
            The matrices of ``object_pose``, bit for bit (tested): the yaws are built once,
            which was most of the cost of one call each, but each product is the same 4 x 4
            ``matmul`` (a stacked ``matmul`` is not guaranteed to round alike).
        """
        aa = np.asarray(affordance_ids, dtype=np.int64).reshape(-1)
        oo = np.asarray(orientations, dtype=np.int64).reshape(-1)
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        yaws = yaw_matrices(self.n_orientations)
        out = np.zeros((len(aa), 4, 4))
        T = np.eye(4)
        for k, (a, o) in enumerate(zip(aa.tolist(), oo.tolist(), strict=True)):
            T[:3, :3] = yaws[o]
            T[:3, 3] = pts[k]
            out[k] = T @ self.T_anchor_object[a]
        return out


def _check_tensors(tensors: Sequence[InteractionTensor]) -> int:
    """Return the tensors' shared orientation count; raise on a mismatch or a rotated frame."""
    if not tensors:
        raise ConfigError("tensors: expected at least one interaction tensor, found none")
    n_o = tensors[0].n_orientations
    for t in tensors:
        if t.n_orientations != n_o:
            raise ConfigError(
                f"{t.affordance}-{t.object_name}: has {t.n_orientations} orientations, others "
                f"{n_o}; retrain with the same n_orientations"
            )
        if not np.allclose(t.R_world_descriptor, np.eye(3)):
            raise ConfigError(
                f"{t.affordance}-{t.object_name}: descriptor frame is rotated; agglomerate "
                "z-up descriptors (before InteractionTensor.transformed)"
            )
    return n_o


_Keypoints = tuple[Points3, Points3, Array, NDArray[np.int64], NDArray[np.int64]]
"""Keypoints, vectors, weights, affordance ids and keypoint ids of every tensor, stacked."""


def _stack_keypoints(tensors: Sequence[InteractionTensor], sampler: str) -> _Keypoints:
    """Stack the ``sampler`` keypoint sets of all tensors, in tensor order (orientation 0)."""
    pts, vec, wts, aff, kid = [], [], [], [], []
    for a, t in enumerate(tensors):
        ks = t.keypoints[sampler]
        pts.append(ks.points)
        vec.append(ks.vectors)
        wts.append(ks.weights)
        aff.append(np.full(len(ks.weights), a, dtype=np.int64))
        kid.append(np.arange(len(ks.weights), dtype=np.int64))
    return (np.concatenate(pts), np.concatenate(vec), np.concatenate(wts),
            np.concatenate(aff), np.concatenate(kid))  # fmt: skip


def _rotated_copies(keypoints: _Keypoints, rot: Array) -> tuple[_Keypoints, NDArray[np.int64]]:
    """All ``n_o`` rotated copies of every keypoint (``agglo_clean.m``) and their orientations."""
    x, v, w, a_id, k_id = keypoints
    n_o = len(rot)
    copies = (np.concatenate([x @ r.T for r in rot]), np.tile(v, (n_o, 1)), np.tile(w, n_o),
              np.tile(a_id, n_o), np.tile(k_id, n_o))  # fmt: skip
    return copies, np.repeat(np.arange(n_o, dtype=np.int64), len(x))


def _joint_cells(
    centroid: Points3,
    counts: NDArray[np.int64],
    kept: _Keypoints,
    orientations: NDArray[np.int64],
) -> dict[str, Any]:
    """Cell and entry arrays of the joint layout: the kept entries as they are."""
    x, v, w, a_id, k_id = kept
    return {"counts": counts, "centroids": centroid, "points": x, "orientations": orientations,
            "vectors": v, "weights": w, "affordance_ids": a_id, "keypoint_ids": k_id}  # fmt: skip


def _replicated_blocks(
    centroid: Points3,
    counts0: NDArray[np.int64],
    kept: _Keypoints,
    rot: Array,
) -> dict[str, Any]:
    """Cell and entry arrays of the block layout: block ``o`` is ``R_z(theta_o)`` times block 0."""
    x, v, w, a_id, k_id = kept
    n_o = len(rot)
    return {
        "counts": np.tile(counts0, n_o),
        "centroids": np.concatenate([centroid @ r.T for r in rot]),
        "points": np.concatenate([x @ r.T for r in rot]),
        "orientations": np.repeat(np.arange(n_o, dtype=np.int64), len(x)),
        "vectors": np.tile(v, (n_o, 1)),
        "weights": np.tile(w, n_o),
        "affordance_ids": np.tile(a_id, n_o),
        "keypoint_ids": np.tile(k_id, n_o),
    }


def agglomerate(
    tensors: Sequence[InteractionTensor], config: AgglomerationConfig | None = None
) -> AgglomeratedDescriptor:
    """Agglomerate interaction tensors into one multi-affordance descriptor.

    Parameters
    ----------
    tensors : sequence of InteractionTensor
        Trained single-affordance descriptors (z-up, ``R_world_descriptor`` identity).
    config : AgglomerationConfig, optional
        Cell size, centroid rule, variant and keypoint sampler.

    Returns
    -------
    descriptor : AgglomeratedDescriptor
        Cells and entries for every orientation.

    Raises
    ------
    ConfigError
        No tensors, or tensors with different orientation counts or a non-identity frame.
    """
    config = AgglomerationConfig() if config is None else config
    n_o = _check_tensors(tensors)
    keypoints = _stack_keypoints(tensors, config.sampler)
    rot = yaw_matrices(n_o)
    n_keypoints = len(keypoints[0])
    if config.layout == "joint":
        keypoints, o_id = _rotated_copies(keypoints, rot)
    else:
        o_id = np.zeros(n_keypoints, dtype=np.int64)
    x, v, w, a_id, k_id = keypoints
    centroid, keep, counts0 = grid_and_select(
        x, a_id, o_id, cell_m=config.cell_m, centroid_rule=config.centroid, variant=config.variant
    )
    kept: _Keypoints = (x[keep], v[keep], w[keep], a_id[keep], k_id[keep])
    if config.layout == "joint":
        arrays = _joint_cells(centroid, counts0, kept, o_id[keep])
    else:
        arrays = _replicated_blocks(centroid, counts0, kept, rot)
    counts = arrays["counts"]
    meta = {
        "cell_m": config.cell_m,
        "centroid": config.centroid,
        "variant": config.variant,
        "sampler": config.sampler,
        "layout": config.layout,
        "n_affordances": len(tensors),
        "n_keypoints_in": n_keypoints * n_o,
        "anchor_normals": [[float(x) for x in t.anchor_normal] for t in tensors],
        "crop_radii_m": [float(t.crop_radius_m) for t in tensors],
        "n_cells": len(counts),
        "n_entries": len(arrays["weights"]),
        "reduction": (n_keypoints * n_o) / float(len(counts)),
    }
    return AgglomeratedDescriptor(
        names=[(t.affordance, t.object_name) for t in tensors],
        starts=np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64),
        T_anchor_object=np.stack([t.T_anchor_object for t in tensors]),
        query_diagonal_m=np.array([t.query_diagonal_m for t in tensors]),
        blocked_voxels=[t.blocked_voxels for t in tensors],
        voxel_m=np.array([t.voxel_m for t in tensors]),
        n_orientations=n_o,
        meta=meta,
        **arrays,
    )


#: Meta keys that hold one value per affordance (in id order); :func:`select_affordances`
#: subsets these and leaves every other key as it is, whatever its length.
PER_AFFORDANCE_META = ("anchor_normals", "crop_radii_m", "kept_nodes_per_affordance",
                       "vote_examples_per_affordance")  # fmt: skip


def select_affordances(
    descriptor: AgglomeratedDescriptor, names: Sequence[tuple[str, str]]
) -> AgglomeratedDescriptor:
    """Keep only some affordances of a multi-affordance descriptor, in the order given.

    Entries of the other affordances are dropped, then the cells left without entries (in the
    block layout a cell is kept in every block if it has entries in one: the blocks hold the
    same cells, rotated). Scores of the kept affordances are unchanged: each affordance's
    score reads only its own entries.

    Parameters
    ----------
    descriptor : AgglomeratedDescriptor
        Any layout (an agglomeration or a saliency descriptor).
    names : sequence of (str, str)
        ``(affordance, object)`` pairs of ``descriptor.names``, distinct; new id ``k`` is
        ``names[k]``.

    Returns
    -------
    descriptor : AgglomeratedDescriptor
        The same meta, with its per-affordance lists (:data:`PER_AFFORDANCE_META`) subset alike
        and ``n_cells`` /
        ``n_entries`` / ``n_affordances`` updated.

    Raises
    ------
    ConfigError
        A name the descriptor does not have, a repeated name, or none at all.
    """
    wanted = [tuple(n) for n in names]
    have = {tuple(n): a for a, n in enumerate(descriptor.names)}
    unknown = [f"{a}-{o}" for a, o in wanted if (a, o) not in have]
    if not wanted or unknown or len(set(wanted)) != len(wanted):
        raise ConfigError(
            f"names: expected distinct affordances of the descriptor, found "
            f"{'none' if not wanted else ', '.join(unknown) or 'repeats'}; it has "
            f"{', '.join(f'{a}-{o}' for a, o in descriptor.names[:6])}..."
        )
    old_ids = np.array([have[n] for n in wanted], dtype=np.int64)
    remap = np.full(descriptor.n_affordances, -1, dtype=np.int64)
    remap[old_ids] = np.arange(len(old_ids))
    keep_entry = remap[descriptor.affordance_ids] >= 0
    cells = descriptor.entry_cells
    kept_per_cell = np.bincount(cells[keep_entry], minlength=len(descriptor.counts))
    if descriptor.layout == "joint":
        keep_cell = kept_per_cell > 0
    else:
        n_o = descriptor.n_orientations
        per_block = kept_per_cell.reshape(n_o, -1)
        keep_cell = np.tile(per_block.max(axis=0) > 0, n_o)
    keep_entry &= keep_cell[cells]
    counts = np.bincount(cells[keep_entry], minlength=len(descriptor.counts))[keep_cell]
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    meta = dict(descriptor.meta)
    for key in PER_AFFORDANCE_META:
        value = descriptor.meta.get(key)
        if isinstance(value, list | tuple | np.ndarray) and len(value) == descriptor.n_affordances:
            meta[key] = [value[a] for a in old_ids]
    meta.update(n_affordances=len(old_ids), n_entries=int(keep_entry.sum()),
                n_cells=int(keep_cell.sum()) if descriptor.layout == "joint"
                else int(keep_cell.sum()) // descriptor.n_orientations)  # fmt: skip
    blocked = [descriptor.blocked_voxels[a] for a in old_ids] if descriptor.blocked_voxels else []
    voxel = np.asarray(descriptor.voxel_m)
    voxel = voxel[old_ids] if len(voxel) else voxel
    return AgglomeratedDescriptor(
        names=[descriptor.names[a] for a in old_ids],
        centroids=descriptor.centroids[keep_cell], counts=counts.astype(np.int64), starts=starts,
        points=descriptor.points[keep_entry], vectors=descriptor.vectors[keep_entry],
        weights=descriptor.weights[keep_entry],
        affordance_ids=remap[descriptor.affordance_ids[keep_entry]],
        orientations=descriptor.orientations[keep_entry],
        keypoint_ids=descriptor.keypoint_ids[keep_entry],
        T_anchor_object=descriptor.T_anchor_object[old_ids],
        query_diagonal_m=np.asarray(descriptor.query_diagonal_m)[old_ids],
        blocked_voxels=blocked, voxel_m=voxel, n_orientations=descriptor.n_orientations,
        meta=meta,
    )  # fmt: skip
