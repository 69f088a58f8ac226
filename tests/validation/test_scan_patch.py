"""Height-field patches fitted from scan points: robust cells, filled holes, convex pieces."""

from __future__ import annotations

import time

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.validation.scan_patch import (
    ScanPatchConfig,
    fit_height_patch,
    patch_mesh,
    patch_pieces,
    patch_samples,
)

CONFIG = ScanPatchConfig()
N = 31
"""Samples per side of the test patches (45 cm at 1.5 cm)."""


def _plane(rng: np.random.Generator, n: int = 80_000, noise_m: float = 0.0,
           slope: float = 0.0) -> np.ndarray:  # fmt: skip
    xy = rng.uniform(-0.35, 0.35, (n, 2))
    return np.c_[xy, 0.5 + slope * xy[:, 0] + rng.normal(0.0, noise_m, n)]


def _fit(points: np.ndarray, config: ScanPatchConfig = CONFIG, z_top: float = 0.6):  # type: ignore[no-untyped-def]
    return fit_height_patch(points, np.zeros(2), N, 0.5, z_top, 0.3, config)


def test_patch_samples_cover_the_object_in_whole_tiles() -> None:
    n = patch_samples(0.05, CONFIG)
    assert (n - 1) % CONFIG.tile_cells == 0 and (n - 1) * CONFIG.cell_m >= CONFIG.size_m
    big = patch_samples(0.4, CONFIG)  # a chair: the patch grows past size_m
    assert (big - 1) * CONFIG.cell_m >= 2 * (0.4 + CONFIG.margin_m) - 1e-9


def test_a_sloped_plane_is_fitted_exactly(rng: np.random.Generator) -> None:
    patch = _fit(_plane(rng, slope=0.2))
    assert patch.heights.shape == (N, N) and patch.measured.all()
    x = patch.origin_xy[0] + patch.cell_m * np.arange(N)
    np.testing.assert_allclose(patch.heights, np.broadcast_to(0.5 + 0.2 * x, (N, N)), atol=2e-3)
    assert patch.floor_z == pytest.approx(0.5 - CONFIG.depth_below_m)


def test_noise_and_stray_points_are_trimmed(rng: np.random.Generator) -> None:
    points = _plane(rng, noise_m=0.003)
    strays = np.c_[rng.uniform(-0.35, 0.35, (1600, 2)), np.full(1600, 0.55)]  # 2 % flying pixels
    patch = _fit(np.concatenate([points, strays]))
    assert np.abs(patch.heights - 0.5).max() < 0.003  # the median of ~60 points per cell


def test_the_top_surface_wins_over_what_lies_under_it(rng: np.random.Generator) -> None:
    top = _plane(rng, noise_m=0.002)
    under = np.c_[rng.uniform(-0.35, 0.35, (160_000, 2)), rng.uniform(0.0, 0.48, 160_000)]
    patch = _fit(np.concatenate([top, under]))  # a fused mesh: underside, legs, floor below
    assert np.abs(patch.heights - 0.5).max() < 0.004


def test_smoothing_flattens_sensor_terraces_and_keeps_edges(rng: np.random.Generator) -> None:
    points = _plane(rng)
    points[:, 2] += 0.003 * np.floor(points[:, 1] / 0.03 % 2)  # 3 mm depth steps every 3 cm
    points[points[:, 0] > 0.1, 2] += 0.04  # a 4 cm edge
    raw = _fit(points, ScanPatchConfig(smooth_cells=0))
    smooth = _fit(points)
    low = raw.origin_xy[0] + raw.cell_m * np.arange(N) < 0.03  # away from the edge
    assert np.ptp(raw.heights[:, low]) > 0.0025 and np.ptp(smooth.heights[:, low]) < 0.002
    high = raw.origin_xy[0] + raw.cell_m * np.arange(N) > 0.13
    assert smooth.heights[:, high].min() > 0.535  # the edge stays 4 cm high and sharp


def test_small_holes_take_their_neighbours_and_large_ones_drop(rng: np.random.Generator) -> None:
    points = _plane(rng)
    small = np.hypot(points[:, 0] - 0.1, points[:, 1]) < 0.015  # a 3 cm occlusion shadow
    large = points[:, 0] < -0.12  # nothing seen beyond an edge
    patch = _fit(points[~small & ~large])
    assert not patch.measured.all()
    centre = (np.array([0.1, 0.0]) - patch.origin_xy) / patch.cell_m
    r, c = np.round(centre[::-1]).astype(int)
    assert not patch.measured[r, c] and patch.heights[r, c] == pytest.approx(0.5)
    assert patch.heights[:, 0] == pytest.approx(np.full(N, patch.floor_z))


def test_points_above_the_object_are_not_ground(rng: np.random.Generator) -> None:
    shelf = np.c_[rng.uniform(-0.35, 0.35, (30_000, 2)), np.full(30_000, 0.9)]
    patch = _fit(np.concatenate([_plane(rng), shelf]), z_top=0.6)
    assert np.abs(patch.heights - 0.5).max() < 1e-9


def test_no_points_give_the_floor(rng: np.random.Generator) -> None:
    patch = _fit(np.zeros((0, 3)))
    assert not patch.measured.any()
    np.testing.assert_allclose(patch.heights, patch.floor_z, atol=1e-12)
    nan = _fit(np.full((10, 3), np.nan))
    assert not nan.measured.any()


def test_the_patch_mesh_splits_cells_along_mujocos_diagonal(rng: np.random.Generator) -> None:
    patch = _fit(_plane(rng))
    mesh = patch_mesh(patch)
    assert mesh.vertices.shape == (N * N, 3) and mesh.faces.shape == (2 * (N - 1) ** 2, 3)
    first = mesh.faces[:: (N - 1) ** 2][:2]  # the two triangles of cell [0, 0]
    assert {tuple(f) for f in first} == {(0, 1, N + 1), (0, N + 1, N)}
    v = mesh.vertices[mesh.faces]
    normal_z = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])[:, 2]
    assert np.all(normal_z > 0)  # counter-clockwise seen from above


def test_convex_pieces_match_the_patch_from_above(rng: np.random.Generator) -> None:
    flat = _fit(_plane(rng))
    assert len(patch_pieces(flat, CONFIG)) == 1
    step = _plane(rng)
    step[step[:, 0] > 0.05, 2] += 0.04  # a book's edge across the patch
    patch = _fit(step)
    pieces = patch_pieces(patch, CONFIG)
    assert 2 <= len(pieces) < 200
    top = np.concatenate([p[p[:, 2] > patch.floor_z - CONFIG.base_m + 1e-9] for p in pieces])
    assert top[:, 2].max() == pytest.approx(patch.heights.max())
    near = patch_pieces(patch, CONFIG, within_m=0.05)
    assert len(near) <= len(pieces)
    assert all(np.abs(p[:, :2] - patch.centre_xy).max() <= 0.05 + patch.cell_m for p in near)


def test_a_patch_is_built_well_under_a_second(rng: np.random.Generator) -> None:
    points = _plane(rng, n=300_000, noise_m=0.002)  # a Kinect frame's worth
    t0 = time.process_time()  # CPU time: the shared machine's load does not count
    patch = _fit(points)
    patch_pieces(patch, CONFIG)
    assert time.process_time() - t0 < 0.5


def test_bad_settings_raise_config_error() -> None:
    with pytest.raises(ConfigError, match="cell_m"):
        ScanPatchConfig(cell_m=0.0)
    with pytest.raises(ConfigError, match="percentile"):
        ScanPatchConfig(percentile=120.0)
    with pytest.raises(ConfigError, match="min_points"):
        ScanPatchConfig(min_points=-1)
