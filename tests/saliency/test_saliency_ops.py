"""Farthest-point sampling and ball query against independent brute-force answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

torch = pytest.importorskip("torch")

from afford_sim.saliency.ops import ball_query, farthest_point_sample, gather_points  # noqa: E402


def _brute_fps(points: np.ndarray, k: int, start: int) -> list[int]:
    chosen = [start]
    for _ in range(k - 1):
        d = np.array([min(np.sum((p - points[c]) ** 2) for c in chosen) for p in points])
        chosen.append(int(np.argmax(d)))
    return chosen


def test_fps_matches_brute_force(rng: np.random.Generator) -> None:
    pts = rng.uniform(-1, 1, size=(3, 40, 3))
    idx = farthest_point_sample(torch.from_numpy(pts), 10)
    assert idx.shape == (3, 10)
    for b in range(3):
        assert idx[b].tolist() == _brute_fps(pts[b], 10, 0)


def test_fps_picks_the_farthest_point() -> None:
    pts = np.array([[[0.0, 0, 0], [0.1, 0, 0], [5.0, 0, 0], [0.2, 0.1, 0], [-1.0, 0, 0]]])
    idx = farthest_point_sample(torch.from_numpy(pts), 3)
    assert idx[0].tolist() == [0, 2, 4]


def test_fps_seeded_start_is_reproducible(rng: np.random.Generator) -> None:
    pts = torch.from_numpy(rng.normal(size=(4, 50, 3)))
    a = farthest_point_sample(pts, 8, torch.Generator().manual_seed(3))
    b = farthest_point_sample(pts, 8, torch.Generator().manual_seed(3))
    assert torch.equal(a, b)
    for i in range(4):
        assert a[i].tolist() == _brute_fps(pts[i].numpy(), 8, int(a[i, 0]))


def test_fps_rejects_bad_count() -> None:
    with pytest.raises(ValueError, match="n_centres"):
        farthest_point_sample(torch.zeros(1, 4, 3), 5)


@pytest.mark.parametrize("k", [4, 16, 64])
def test_ball_query_matches_kdtree(rng: np.random.Generator, k: int) -> None:
    pts = rng.uniform(-1, 1, size=(2, 200, 3))
    centres_idx = rng.integers(0, 200, size=(2, 25))
    centres = np.take_along_axis(pts, centres_idx[..., None], axis=1)
    r = 0.35
    idx = ball_query(torch.from_numpy(pts), torch.from_numpy(centres), r, k).numpy()
    assert idx.shape == (2, 25, k)
    for b in range(2):
        tree = cKDTree(pts[b])
        for j in range(25):
            expected = sorted(tree.query_ball_point(centres[b, j], r))
            got = idx[b, j]
            first = expected[:k]
            assert got[: len(first)].tolist() == first
            assert np.all(got[len(first):] == first[0])  # PointNet++ padding rule


def test_ball_query_empty_ball_falls_back_to_nearest() -> None:
    pts = torch.tensor([[[0.0, 0, 0], [1.0, 0, 0]]])
    idx = ball_query(pts, torch.tensor([[[0.9, 0.0, 0.0]]]), 0.01, 3)
    assert idx.tolist() == [[[1, 1, 1]]]


def test_gather_points_shape() -> None:
    pts = torch.arange(24.0).reshape(2, 4, 3)
    out = gather_points(pts, torch.tensor([[[0, 1]], [[3, 3]]]))
    assert out.shape == (2, 1, 2, 3)
    assert torch.equal(out[1, 0, 0], pts[1, 3])
