"""Nearest neighbours restricted to a crop: fast path, reference path and brute force agree."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.geometry.neighbours import SceneIndex, squared_distances


def brute_force(
    points: np.ndarray, queries: np.ndarray, centre: np.ndarray, radius: float
) -> tuple[np.ndarray, bool]:
    """Nearest crop point of each query by exhaustive search (numpy only)."""
    crop = points[np.linalg.norm(points - centre, axis=1) <= radius]
    if len(crop) == 0:
        return np.zeros_like(queries), False
    d = np.linalg.norm(queries[:, None, :] - crop[None, :, :], axis=2)
    return crop[d.argmin(axis=1)], True


@pytest.fixture
def cloud(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, size=(3000, 3))


def test_squared_distances_hand_value() -> None:
    a = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(squared_distances(a, np.array([1.0, 0.0, -1.0])), [20.0, 2.0])
    assert squared_distances(np.zeros((2, 5, 3)), np.ones(3)).shape == (2, 5)


def test_crop_indices_are_the_sorted_points_inside(
    cloud: np.ndarray, rng: np.random.Generator
) -> None:
    index = SceneIndex(cloud)
    assert len(index) == len(cloud)
    for radius in (0.05, 0.3, 0.8):
        centre = rng.uniform(-0.5, 0.5, size=3)
        got = index.crop_indices(centre, radius)
        want = np.flatnonzero(np.linalg.norm(cloud - centre, axis=1) <= radius)
        np.testing.assert_array_equal(got, want)
    assert len(index.crop_indices(np.array([9.0, 9.0, 9.0]), 0.5)) == 0


def test_crop_includes_points_exactly_on_the_sphere() -> None:
    index = SceneIndex(np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.25], [0.0, 0.6, 0.0]]))
    np.testing.assert_array_equal(index.crop_indices(np.zeros(3), 0.5), [0, 1])


@pytest.mark.parametrize("radius", [0.03, 0.1, 0.25, 0.6])
def test_fast_equals_reference_equals_brute_force(
    cloud: np.ndarray, rng: np.random.Generator, radius: float
) -> None:
    index = SceneIndex(cloud)
    # Test points: scene points, free points, and one far away whose crop is empty.
    centres = np.concatenate(
        [cloud[rng.choice(len(cloud), 6, replace=False)], rng.uniform(-1, 1, (3, 3)), [[5.0, 5, 5]]]
    )
    queries = centres[:, None, :] + rng.normal(scale=radius, size=(len(centres), 40, 3))
    nearest, valid = index.nearest_in_crops(queries, centres, radius)
    assert nearest.shape == queries.shape and valid.shape == queries.shape[:2]
    for i, centre in enumerate(centres):
        ref_near, ref_valid = index.nearest_in_crop_reference(queries[i], centre, radius)
        np.testing.assert_array_equal(nearest[i], ref_near)
        np.testing.assert_array_equal(valid[i], ref_valid)
        bf_near, bf_ok = brute_force(cloud, queries[i], centre, radius)
        assert bool(ref_valid.all()) == bf_ok and bool(ref_valid.any()) == bf_ok
        np.testing.assert_array_equal(ref_near, bf_near)
    # The far test point has an empty crop: invalid, zeros.
    assert not valid[-1].any()
    np.testing.assert_array_equal(nearest[-1], 0.0)
    assert valid[:6].all()  # a scene point is always in its own crop


def test_nearest_is_restricted_to_the_crop() -> None:
    # The query's global nearest neighbour lies outside the crop; the answer must not be it.
    points = np.array([[0.0, 0, 0], [0.1, 0, 0], [1.0, 0, 0]])
    index = SceneIndex(points)
    query = np.array([[0.95, 0.0, 0.0]])
    near, valid = index.nearest_in_crop_reference(query, np.zeros(3), 0.2)
    np.testing.assert_array_equal(near, [[0.1, 0, 0]])
    assert valid.all()
    fast, _ = index.nearest_in_crops(query[None], np.zeros((1, 3)), 0.2)
    np.testing.assert_array_equal(fast[0], near)


def test_thread_count_does_not_change_results(cloud: np.ndarray, rng: np.random.Generator) -> None:
    index = SceneIndex(cloud)
    centres = cloud[:20]
    queries = centres[:, None, :] + rng.normal(scale=0.1, size=(20, 16, 3))
    one = index.nearest_in_crops(queries, centres, 0.2, workers=1)
    two = index.nearest_in_crops(queries, centres, 0.2, workers=2)
    np.testing.assert_array_equal(one[0], two[0])
    np.testing.assert_array_equal(one[1], two[1])


def test_empty_batch(cloud: np.ndarray) -> None:
    nearest, valid = SceneIndex(cloud).nearest_in_crops(np.zeros((0, 5, 3)), np.zeros((0, 3)), 0.1)
    assert nearest.shape == (0, 5, 3) and valid.shape == (0, 5)


def test_scene_index_needs_points() -> None:
    with pytest.raises(ShapeError, match="at least 1"):
        SceneIndex(np.zeros((0, 3)))
    with pytest.raises(ShapeError):
        SceneIndex(np.zeros((4, 2)))


def test_a_given_tree_is_reused_and_a_foreign_one_refused() -> None:
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (500, 3))
    tree = cKDTree(pts)
    index = SceneIndex(pts, tree=tree)
    assert index.tree is tree
    np.testing.assert_array_equal(index.crop_indices(pts[0], 0.3),
                                  SceneIndex(pts).crop_indices(pts[0], 0.3))
    with pytest.raises(ShapeError, match="KD-tree of the 500 given points"):
        SceneIndex(pts, tree=cKDTree(pts[:400]))
    with pytest.raises(ShapeError, match="other coordinates"):
        SceneIndex(pts, tree=cKDTree(pts + 0.01))
