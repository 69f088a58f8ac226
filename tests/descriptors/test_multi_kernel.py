"""Compiled kernel: exact bounded crop nearest neighbours; a clean error without numba."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from afford_sim.descriptors import _multi_kernel
from afford_sim.errors import DependencyNotInstalled
from afford_sim.geometry.bucket_grid import build_bucket_grid

pytest.importorskip("numba")


def _brute(points: np.ndarray, q: np.ndarray, c: np.ndarray, r: float, bound: np.ndarray):
    idx = np.full(len(q), -1)
    for i in range(len(q)):
        d = points - c[i]
        inside = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2] <= r * r
        e = points - q[i]
        d2 = np.where(inside, (e * e).sum(axis=1), np.inf)
        k = int(np.argmin(d2))
        if d2[k] < bound[i] ** 2:
            idx[i] = k
    return idx


@pytest.mark.parametrize("bucket_m", [0.02, 0.07, 0.3])
def test_nearest_in_crop_equals_brute_force(bucket_m: float) -> None:
    rng = np.random.default_rng(1)
    plane = np.c_[rng.uniform(-1, 1, (4_000, 2)), rng.normal(0, 0.002, 4_000)]
    blob = rng.normal([0.3, 0.2, 0.4], 0.05, (1_000, 3))
    points = np.concatenate([plane, blob])
    grid = build_bucket_grid(points, bucket_m=bucket_m)
    q = rng.uniform([-1.5, -1.5, -0.5], [1.5, 1.5, 1.5], (600, 3))
    c = points[rng.integers(0, len(points), 600)]
    radius = 0.6
    for bounded, bound in ((False, np.full(600, np.inf)), (True, rng.uniform(0.0, 0.8, 600))):
        got, d2 = _multi_kernel.nearest_in_crops_compiled(grid, q, c, radius, bound)
        want = _brute(points, q, c, radius, bound)
        assert (want >= 0).sum() > 50
        assert (want < 0).any() == bounded
        np.testing.assert_array_equal(got, want)
        found = got >= 0
        np.testing.assert_allclose(d2[found], ((points[got[found]] - q[found]) ** 2).sum(1))


def test_empty_crop_finds_nothing() -> None:
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    grid = build_bucket_grid(points)
    got, _ = _multi_kernel.nearest_in_crops_compiled(
        grid, np.array([[0.5, 0.5, 0.0]]), np.array([[5.0, 5.0, 5.0]]), 0.1
    )
    assert got[0] == -1


def test_missing_numba_raises_dependency_error(monkeypatch: pytest.MonkeyPatch) -> None:
    _multi_kernel.load_kernels.cache_clear()
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.delitem(sys.modules, "afford_sim.descriptors._multi_jit", raising=False)
    try:
        with pytest.raises(DependencyNotInstalled, match="pip install"):
            _multi_kernel.load_kernels()
    finally:
        _multi_kernel.load_kernels.cache_clear()
