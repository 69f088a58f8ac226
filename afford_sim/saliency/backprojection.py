"""Back-projection of salient points into the iTs: the saliency descriptor (it-method.md §5.4).

Pure numpy. A grid of nodes ``-R + e k`` (``k = 0..K-1``, ``K = len(arange(-R, R, e))``) covers
the crop ball of radius ``R`` about the anchor; a point's node is per-axis rounding, clamped.

1. Each affordance ``a`` occupies the nodes ``G_a`` of its field points (IBS points, anchor
   frame) within half its query diagonal.
2. :func:`count_votes`: for every example and every positive label ``a`` with orientation
   ``o``, the example's salient points rotated by ``R_z(-theta_o)`` go to their nearest node of
   ``G_a``, and each distinct node gets one vote.
3. :func:`select_nodes`: node ``g`` is kept for ``a`` when votes / (examples labelled ``a``) is
   at least 0.5. The votes and this rule use the examples they are given: the command passes
   the training split, never the held-out split that precision/recall (and any evaluation)
   use, unlike the authors, who voted on their test split (bug 14).
4. :func:`build_saliency_descriptor`: every kept (node, affordance) becomes one entry, the
   field point of ``a`` (unclipped field) nearest to the node with its provenance vector and
   weight ``1 - (|v| - m_a) / (M_a - m_a)`` over ``a``'s full field; a cell's centroid is the
   mean of its entries; the cells are replicated for the 8 orientations as agglomeration's
   block layout (§6), so the result is an :class:`AgglomeratedDescriptor` that detection,
   the ``.npz`` writer and ``export-legacy`` take as they are.

Detection threshold for this kind: 0.5 (the paper's, against 0.7 for plain agglomeration),
stored as ``meta["detection_threshold"]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from afford_sim._typing import Points3
from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import ConfigError
from afford_sim.geometry.rotations import yaw_matrices

__all__ = [
    "SALIENCY_THRESHOLD",
    "NodeGrid",
    "VoteCounts",
    "build_saliency_descriptor",
    "count_votes",
    "occupied_nodes",
    "select_nodes",
]

SALIENCY_THRESHOLD = 0.5
"""Detection threshold of the saliency descriptor (the paper's Mechanical-Turk choice)."""
VOTE_FRACTION = 0.5
"""A node is kept when at least this fraction of an affordance's examples voted for it."""


@dataclass(frozen=True)
class NodeGrid:
    """The back-projection grid.

    Attributes
    ----------
    cell_m : float
        Node spacing ``e``, metres.
    half_extent_m : float
        ``R``: the grid spans ``[-R, R)`` on each axis, metres (the crop radius).
    """

    cell_m: float
    half_extent_m: float

    def __post_init__(self) -> None:
        if not (self.cell_m > 0 and self.half_extent_m > self.cell_m):
            raise ConfigError(f"grid: expected 0 < cell_m < half_extent_m, found "
                              f"{self.cell_m}, {self.half_extent_m}")

    @property
    def n_per_axis(self) -> int:
        """Nodes per axis, ``K``."""
        return len(np.arange(-self.half_extent_m, self.half_extent_m, self.cell_m))

    def node_ids(self, points: Points3) -> NDArray[np.int64]:
        """(n,) int64 linear id ``(ix K + iy) K + iz`` of each point's nearest node."""
        k = self.n_per_axis
        ijk = np.clip(np.rint((points + self.half_extent_m) / self.cell_m), 0, k - 1)
        ijk = ijk.astype(np.int64)
        return np.asarray((ijk[:, 0] * k + ijk[:, 1]) * k + ijk[:, 2], dtype=np.int64)

    def node_points(self, ids: NDArray[np.int64]) -> Points3:
        """(n, 3) float64 coordinates of nodes ``ids``, anchor frame, metres."""
        k = self.n_per_axis
        ijk = np.stack([ids // (k * k), (ids // k) % k, ids % k], axis=1)
        return np.asarray(ijk * self.cell_m - self.half_extent_m, dtype=np.float64)


@dataclass(frozen=True)
class VoteCounts:
    """Votes of every affordance's occupied nodes.

    Attributes
    ----------
    node_ids : list of (g_a,) int64
        Occupied nodes ``G_a`` of each affordance, ascending.
    votes : list of (g_a,) int64
        Votes of each of those nodes.
    n_examples : (n_aff,) int64
        Examples labelled with each affordance (the denominator of the 0.5 rule).
    """

    node_ids: list[NDArray[np.int64]]
    votes: list[NDArray[np.int64]]
    n_examples: NDArray[np.int64]


def occupied_nodes(tensor: InteractionTensor, grid: NodeGrid) -> NDArray[np.int64]:
    """Nodes of ``tensor``'s field points within its crop radius (ascending ids)."""
    pts = tensor.field_points
    near = np.linalg.norm(pts, axis=1) <= tensor.crop_radius_m
    return np.unique(grid.node_ids(pts[near]))


def count_votes(
    salient: Sequence[NDArray[np.floating[Any]]],
    positive: NDArray[np.bool_],
    orientations: NDArray[np.integer[Any]],
    occupied: Sequence[NDArray[np.int64]],
    grid: NodeGrid,
    n_orientations: int = 8,
) -> VoteCounts:
    """Count the votes of salient points for the occupied nodes of each affordance (step 3).

    Parameters
    ----------
    salient : sequence of (m_i, 3) float64
        Salient points of each example, test-point frame, metres.
    positive : (n, n_aff) bool
        Labels of each example (background column excluded).
    orientations : (n, n_aff) int
        Orientation of each positive label.
    occupied : sequence of (g_a,) int64
        ``G_a`` of each affordance (:func:`occupied_nodes`).
    grid : NodeGrid
        The grid.
    n_orientations : int
        Yaw orientations (8).

    Returns
    -------
    votes : VoteCounts
    """
    n_aff = len(occupied)
    if positive.shape != (len(salient), n_aff) or orientations.shape != positive.shape:
        raise ConfigError(f"positive/orientations: expected shape ({len(salient)}, {n_aff}), "
                          f"found {positive.shape} and {orientations.shape}")
    rot = yaw_matrices(n_orientations)
    trees = [cKDTree(grid.node_points(g)) if len(g) else None for g in occupied]
    votes = [np.zeros(len(g), dtype=np.int64) for g in occupied]
    for i, pts in enumerate(salient):
        if len(pts) == 0:
            continue
        for a in np.flatnonzero(positive[i]):
            tree = trees[a]
            if tree is None:
                continue
            o = int(orientations[i, a])
            if not 0 <= o < n_orientations:
                raise ConfigError(f"example {i}, affordance {a}: orientation {o} is not in "
                                  f"0..{n_orientations - 1}")
            local = np.asarray(pts, dtype=np.float64) @ rot[o]  # R_z(-theta_o) p, row form
            _, nearest = tree.query(local)
            votes[a][np.unique(nearest)] += 1
    n_examples = positive.sum(axis=0).astype(np.int64)
    return VoteCounts(list(occupied), votes, n_examples)


def select_nodes(counts: VoteCounts, fraction: float = VOTE_FRACTION) -> list[NDArray[np.int64]]:
    """Kept node ids of each affordance: ``votes / n_examples >= fraction`` (step 4)."""
    out = []
    for ids, v, n in zip(counts.node_ids, counts.votes, counts.n_examples, strict=True):
        out.append(ids[v >= fraction * n] if n > 0 else ids[:0])
    return out


def build_saliency_descriptor(
    tensors: Sequence[InteractionTensor],
    kept: Sequence[NDArray[np.int64]],
    grid: NodeGrid,
    meta: dict[str, Any] | None = None,
) -> AgglomeratedDescriptor:
    """Build the saliency descriptor from the kept nodes (steps 5-6).

    Parameters
    ----------
    tensors : sequence of InteractionTensor
        The single iTs, one per affordance id, z-up.
    kept : sequence of (k_a,) int64
        Kept node ids of each affordance (:func:`select_nodes`).
    grid : NodeGrid
        The grid the ids refer to.
    meta : dict, optional
        Extra provenance stored in the descriptor's ``meta``.

    Returns
    -------
    descriptor : AgglomeratedDescriptor
        Block layout, ``meta["kind"] = "saliency"``, ``meta["detection_threshold"] = 0.5``.
    """
    if len(tensors) != len(kept):
        raise ConfigError(f"kept: expected one node array per iT ({len(tensors)}), found "
                          f"{len(kept)}")
    n_o = tensors[0].n_orientations
    node, aff, pts, vec, wts, kid = [], [], [], [], [], []
    for a, (t, ids) in enumerate(zip(tensors, kept, strict=True)):
        if len(ids) == 0:
            continue
        mags = np.linalg.norm(t.field_vectors, axis=1)
        lo, hi = float(mags.min()), float(mags.max())
        _, nearest = cKDTree(t.field_points).query(grid.node_points(ids))
        m = mags[nearest]
        node.append(ids)
        aff.append(np.full(len(ids), a, dtype=np.int64))
        pts.append(t.field_points[nearest])
        vec.append(t.field_vectors[nearest])
        wts.append(1.0 - (m - lo) / (hi - lo) if hi > lo else np.ones(len(ids)))
        kid.append(nearest.astype(np.int64))
    if not node:
        raise ConfigError("kept: no node was kept for any affordance; train on more examples or "
                          "lower the vote fraction")
    node_all, aff_all = np.concatenate(node), np.concatenate(aff)
    order = np.lexsort((aff_all, node_all))
    node_all, aff_all = node_all[order], aff_all[order]
    p0 = np.concatenate(pts)[order]
    v0, w0, k0 = np.concatenate(vec)[order], np.concatenate(wts)[order], np.concatenate(kid)[order]
    cells, cell_of, counts0 = np.unique(node_all, return_inverse=True, return_counts=True)
    centroid0 = np.zeros((len(cells), 3))
    np.add.at(centroid0, cell_of.ravel(), p0)
    centroid0 /= counts0[:, None]
    rot = yaw_matrices(n_o)
    n_e = len(p0)
    counts = np.tile(counts0.astype(np.int64), n_o)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    n_in = sum(len(t.field_points) for t in tensors)
    info: dict[str, Any] = {
        "kind": "saliency", "detection_threshold": SALIENCY_THRESHOLD,
        "cell_m": grid.cell_m, "grid_half_extent_m": grid.half_extent_m,
        "centroid": "selected", "variant": "saliency", "sampler": "field", "layout": "blocks",
        "n_affordances": len(tensors), "n_cells": len(counts), "n_entries": int(n_e * n_o),
        "n_field_points_in": int(n_in), "reduction": float(n_in * n_o) / float(len(counts)),
        "kept_nodes_per_affordance": [len(k) for k in kept],
        "anchor_normals": [[float(x) for x in t.anchor_normal] for t in tensors],
        "crop_radii_m": [float(t.crop_radius_m) for t in tensors],
        **(meta or {}),
    }  # fmt: skip
    return AgglomeratedDescriptor(
        names=[(t.affordance, t.object_name) for t in tensors],
        centroids=np.concatenate([centroid0 @ r.T for r in rot]),
        counts=counts, starts=starts,
        points=np.concatenate([p0 @ r.T for r in rot]),
        vectors=np.tile(v0, (n_o, 1)), weights=np.tile(w0, n_o),
        affordance_ids=np.tile(aff_all, n_o),
        orientations=np.repeat(np.arange(n_o, dtype=np.int64), n_e),
        keypoint_ids=np.tile(k0, n_o),
        T_anchor_object=np.stack([t.T_anchor_object for t in tensors]),
        query_diagonal_m=np.array([t.query_diagonal_m for t in tensors]),
        blocked_voxels=[t.blocked_voxels for t in tensors],
        voxel_m=np.array([t.voxel_m for t in tensors]),
        n_orientations=n_o, meta=info,
    )  # fmt: skip

