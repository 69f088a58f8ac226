"""Back-projection: known votes keep exactly the expected cells; the result is a descriptor."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.descriptors.tensor import InteractionTensor, KeypointSet
from afford_sim.errors import ConfigError
from afford_sim.geometry.rotations import yaw_matrices
from afford_sim.saliency.backprojection import (
    SALIENCY_THRESHOLD,
    NodeGrid,
    build_saliency_descriptor,
    count_votes,
    occupied_nodes,
    select_nodes,
)

GRID = NodeGrid(0.1, 1.0)


def _tensor(points: np.ndarray, name: str) -> InteractionTensor:
    vectors = np.tile([0.0, 0.0, -0.05], (len(points), 1)) * (1 + np.arange(len(points)))[:, None]
    ks = KeypointSet(points=points, vectors=vectors, weights=np.ones(len(points)),
                     field_index=np.arange(len(points)))  # fmt: skip
    return InteractionTensor(
        affordance="Place", object_name=name, field_points=points, field_vectors=vectors,
        keypoints={"weighted": ks, "uniform": ks}, T_anchor_object=np.eye(4),
        anchor_scene=np.zeros(3), query_diagonal_m=1.6,
    )  # fmt: skip


def test_grid_nodes_round_trip() -> None:
    pts = np.array([[0.0, 0.0, 0.0], [0.31, -0.49, 0.76], [5.0, -5.0, 0.0]])
    back = GRID.node_points(GRID.node_ids(pts))
    assert np.allclose(back[:2], [[0.0, 0.0, 0.0], [0.3, -0.5, 0.8]])
    assert np.allclose(back[2], [0.9, -1.0, 0.0])  # clamped to the grid (K = 20 nodes/axis)
    assert GRID.n_per_axis == 20


def test_known_votes_keep_exactly_the_expected_cells() -> None:
    field = np.array([[0.0, 0, 0], [0.3, 0, 0], [0.0, 0.3, 0], [0.7, 0.7, 0]])
    t = _tensor(field, "bowl")
    occ = occupied_nodes(t, GRID)
    assert len(occ) == 3  # (0.7, 0.7, 0) lies beyond half the diagonal (0.8 m)
    ids = {tuple(np.round(p, 6)): i for i, p in zip(occ, GRID.node_points(occ), strict=True)}
    # 4 examples of affordance 0; node (0.3,0,0) gets 3 votes, (0,0.3,0) 2, origin 1
    rot90 = yaw_matrices(8)[2]  # orientation 2 = 90 degrees
    salient = [
        np.array([[0.31, 0.0, 0.0], [0.29, 0.01, 0.0]]),  # two points, one distinct node
        np.array([[0.3, 0.0, 0.0], [0.0, 0.3, 0.0]]),
        (rot90 @ np.array([[0.3, 0.0, 0.0], [0.0, 0.3, 0.0]]).T).T,  # seen at 90 degrees
        np.array([[0.02, 0.0, 0.0]]),
    ]
    positive = np.ones((4, 1), dtype=bool)
    orient = np.array([[0], [0], [2], [0]])
    counts = count_votes(salient, positive, orient, [occ], GRID)
    votes = dict(zip(counts.node_ids[0].tolist(), counts.votes[0].tolist(), strict=True))
    assert votes[ids[(0.3, 0.0, 0.0)]] == 3
    assert votes[ids[(0.0, 0.3, 0.0)]] == 2
    assert votes[ids[(0.0, 0.0, 0.0)]] == 1
    kept = select_nodes(counts)
    assert sorted(kept[0].tolist()) == sorted([ids[(0.3, 0.0, 0.0)], ids[(0.0, 0.3, 0.0)]])


def test_descriptor_layout_weights_and_rotation() -> None:
    a = _tensor(np.array([[0.0, 0, 0], [0.3, 0, 0], [0.0, 0.3, 0]]), "bowl")
    b = _tensor(np.array([[0.3, 0.01, 0], [0.6, 0, 0]]), "mug")
    kept = [GRID.node_ids(np.array([[0.3, 0, 0], [0.0, 0.3, 0]])),
            GRID.node_ids(np.array([[0.3, 0, 0]]))]  # fmt: skip
    d = build_saliency_descriptor([a, b], kept, GRID)
    assert d.meta["kind"] == "saliency" and d.meta["detection_threshold"] == SALIENCY_THRESHOLD
    assert d.n_cells == 2 and d.counts[:2].tolist() == [1, 2]  # ascending node id
    assert len(d.counts) == 16 and len(d.weights) == 8 * 3
    # weights over the full field of each affordance: a's |v| = 0.05, 0.10, 0.15
    w0 = dict(zip(zip(d.affordance_ids[:3].tolist(), d.keypoint_ids[:3].tolist(), strict=True),
                  d.weights[:3].tolist(), strict=True))  # fmt: skip
    assert w0[(0, 1)] == pytest.approx(0.5) and w0[(0, 2)] == pytest.approx(0.0)
    assert w0[(1, 0)] == pytest.approx(1.0)
    # block o = R_z(theta_o) block 0; vectors unrotated
    r = yaw_matrices(8)[3]
    assert np.allclose(d.points[9:12], d.points[:3] @ r.T)
    assert np.allclose(d.centroids[6:8], d.centroids[:2] @ r.T)
    assert np.allclose(d.vectors[9:12], d.vectors[:3])
    assert d.starts.tolist() == np.concatenate([[0], np.cumsum(d.counts)[:-1]]).tolist()
    for j in range(2):  # centroid = mean of the cell's entries
        rows = slice(d.starts[j], d.starts[j] + d.counts[j])
        assert np.allclose(d.centroids[j], d.points[rows].mean(axis=0))


def test_errors() -> None:
    a = _tensor(np.array([[0.0, 0, 0]]), "bowl")
    with pytest.raises(ConfigError, match="no node"):
        build_saliency_descriptor([a], [np.zeros(0, np.int64)], GRID)
    with pytest.raises(ConfigError, match="orientation"):
        count_votes([np.zeros((1, 3))], np.ones((1, 1), bool), np.array([[9]]),
                    [occupied_nodes(a, GRID)], GRID)  # fmt: skip
    with pytest.raises(ConfigError):
        NodeGrid(0.0, 1.0)
