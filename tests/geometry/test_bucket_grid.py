"""Bucket grid: every point in its bucket, tight boxes, super-cells cover every bucket."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ConfigError, ShapeError
from afford_sim.geometry.bucket_grid import build_bucket_grid


@pytest.fixture
def cloud() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.uniform([-0.5, 0.0, 0.2], [0.5, 0.3, 0.9], size=(3_000, 3))


@pytest.mark.parametrize(("bucket_m", "factor"), [(0.05, 4), (0.1, 1), (0.013, 3)])
def test_points_sorted_into_tight_boxes(cloud: np.ndarray, bucket_m: float, factor: int) -> None:
    grid = build_bucket_grid(cloud, bucket_m=bucket_m, super_factor=factor)
    np.testing.assert_array_equal(np.sort(grid.order), np.arange(len(cloud)))
    np.testing.assert_array_equal(grid.points, cloud[grid.order])
    assert grid.bucket_start[0] == 0 and grid.bucket_start[-1] == len(cloud)
    ijk = np.floor((grid.points - grid.origin) / grid.bucket_m).astype(int)
    ijk = np.minimum(ijk, grid.dims - 1)
    for c in range(grid.n_buckets):
        pts = grid.points[grid.bucket_start[c] : grid.bucket_start[c + 1]]
        assert len(pts) > 0
        np.testing.assert_array_equal(grid.bucket_lo[c], pts.min(axis=0))
        np.testing.assert_array_equal(grid.bucket_hi[c], pts.max(axis=0))
        cells = ijk[grid.bucket_start[c] : grid.bucket_start[c + 1]]
        assert (cells == cells[0]).all()
        lin = (cells[0, 0] * grid.dims[1] + cells[0, 1]) * grid.dims[2] + cells[0, 2]
        assert grid.bucket_of[lin] == c
    assert (grid.bucket_of >= 0).sum() == grid.n_buckets
    np.testing.assert_array_equal(np.sort(grid.super_buckets), np.arange(grid.n_buckets))
    for s in range(len(grid.super_start) - 1):
        members = grid.super_buckets[grid.super_start[s] : grid.super_start[s + 1]]
        if len(members) == 0:
            assert np.isinf(grid.super_lo[s]).all()
            continue
        np.testing.assert_array_equal(grid.super_lo[s], grid.bucket_lo[members].min(axis=0))
        np.testing.assert_array_equal(grid.super_hi[s], grid.bucket_hi[members].max(axis=0))


def test_single_point_and_memory() -> None:
    grid = build_bucket_grid(np.array([[1.0, 2.0, 3.0]]))
    assert grid.n_buckets == 1 and tuple(grid.dims) == (1, 1, 1)
    assert grid.nbytes > 0


def test_huge_extent_gets_larger_buckets() -> None:
    pts = np.array([[0.0, 0.0, 0.0], [100.0, 100.0, 100.0]])
    grid = build_bucket_grid(pts, bucket_m=0.01)
    assert grid.bucket_m > 0.01
    assert int(grid.dims.prod()) <= 1 << 26


@pytest.mark.parametrize(("kwargs", "field"), [({"bucket_m": 0.0}, "bucket_m"),
                                               ({"super_factor": 0}, "super_factor")])
def test_bad_parameters(cloud: np.ndarray, kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        build_bucket_grid(cloud, **kwargs)  # type: ignore[arg-type]


def test_bad_points() -> None:
    with pytest.raises(ShapeError):
        build_bucket_grid(np.zeros((4, 2)))


@pytest.mark.parametrize(("spacing_m", "want"), [(0.0015, 0.02), (0.002, 0.02), (0.005, 0.03)])
def test_the_bucket_edge_follows_the_cloud_density(spacing_m: float, want: float) -> None:
    """A plane sampled every 1.5-2 mm holds 60-140 points within 1 cm (dense: 2 cm buckets),
    one every 5 mm about 12 (3 cm buckets), counted here by the area of the 1 cm disc."""
    from scipy.spatial import cKDTree

    from afford_sim.geometry.bucket_grid import DENSE_NEIGHBOURS_1CM, bucket_edge_for

    g = np.arange(0.0, 0.4, spacing_m)
    plane = np.c_[np.repeat(g, len(g)), np.tile(g, len(g)), np.zeros(len(g) ** 2)]
    in_disc = np.pi * 0.01**2 / spacing_m**2
    assert (in_disc >= DENSE_NEIGHBOURS_1CM) == (want == 0.02)  # the expectation, by area
    assert bucket_edge_for(plane, cKDTree(plane)) == want
