"""The bisector surface (IBS): circumcentres, the mid-surface of two planes, the exact pre-crop."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay, cKDTree

from afford_sim.descriptors.bisector import Bisector, circumcentres, compute_bisector
from afford_sim.errors import ConfigError, ShapeError


def _sorted_rows(a: np.ndarray) -> np.ndarray:
    return a[np.lexsort(a.T[::-1])]


def _ball(rng: np.random.Generator, n: int, centre: tuple[float, ...], r: float) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    return np.asarray(centre) + r * d / np.linalg.norm(d, axis=1, keepdims=True)


def _bumpy_plane(rng: np.random.Generator, n: int, half: float) -> np.ndarray:
    """Points near z = 0 in general position (no four exactly coplanar)."""
    return np.c_[rng.uniform(-half, half, (n, 2)), 0.002 * rng.normal(size=n)]


# --- circumcentres -----------------------------------------------------------------------------


def test_circumcentre_of_regular_tetrahedron() -> None:
    regular = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    offset = np.array([0.3, -2.0, 5.0])
    tets = np.stack([regular, 0.01 * regular + offset])
    centres, valid = circumcentres(tets)
    assert centres.shape == (2, 3) and valid.shape == (2,)
    assert valid.all()
    np.testing.assert_allclose(centres, [[0, 0, 0], offset], atol=1e-12)


def test_circumcentre_of_corner_tetrahedron() -> None:
    corner = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]])
    centres, valid = circumcentres(corner)
    np.testing.assert_allclose(centres, [[0.5, 0.5, 0.5]], atol=1e-15)
    # The vertex order (and so the orientation sign) does not matter.
    flipped, _ = circumcentres(corner[:, [1, 0, 2, 3]])
    np.testing.assert_allclose(flipped, centres, atol=1e-15)
    assert valid.all()


def test_circumcentres_are_equidistant_from_the_vertices(rng: np.random.Generator) -> None:
    tets = rng.normal(size=(200, 4, 3))
    centres, valid = circumcentres(tets)
    assert valid.all()
    d = np.linalg.norm(tets - centres[:, None, :], axis=2)
    np.testing.assert_allclose(d, d[:, :1].repeat(4, axis=1), rtol=1e-9)


def test_flat_tetrahedra_are_invalid() -> None:
    flat = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])  # coplanar
    sliver = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0.5, 0.5, 1e-15]])
    good = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    centres, valid = circumcentres(np.stack([flat, good, sliver]))
    np.testing.assert_array_equal(valid, [False, True, False])
    np.testing.assert_array_equal(centres[[0, 2]], 0.0)
    assert np.all(np.isfinite(centres))


def test_circumcentres_of_no_tetrahedra() -> None:
    centres, valid = circumcentres(np.zeros((0, 4, 3)))
    assert centres.shape == (0, 3) and valid.shape == (0,)


# --- compute_bisector --------------------------------------------------------------------------


def test_two_parallel_planes_give_the_mid_plane() -> None:
    rng = np.random.default_rng(3)
    n = 1500
    top = np.c_[rng.uniform(0, 0.4, (n, 2)), np.full(n, 0.1)]  # query
    bottom = np.c_[rng.uniform(0, 0.4, (n, 2)), np.zeros(n)]  # scene
    bis = compute_bisector(top, bottom)
    assert isinstance(bis, Bisector)
    assert len(bis.points) > 2000
    z = bis.points[:, 2]
    # Away from the patches' edges every bisector point is on z = 0.05, up to the sampling
    # (the Voronoi vertex of sites with horizontal spacing h sits about h^2 / 0.2 off the plane).
    inner = np.all((bis.points[:, :2] > 0.05) & (bis.points[:, :2] < 0.35), axis=1)
    assert inner.sum() > 0.5 * len(z)
    assert np.abs(z[inner] - 0.05).max() < 0.005
    assert np.median(np.abs(z - 0.05)) < 0.001


def test_bisector_points_are_equidistant_from_query_and_scene(rng: np.random.Generator) -> None:
    # The defining property of the IBS: each point is as close to the query as to the scene,
    # and (empty circumsphere) no site is closer than that.
    query = _ball(rng, 600, (0.0, 0.0, 0.06), 0.05)
    scene = _bumpy_plane(rng, 3000, 0.3)
    bis = compute_bisector(query, scene)
    dq, _ = cKDTree(query).query(bis.points)
    ds, _ = cKDTree(scene).query(bis.points)
    np.testing.assert_allclose(dq, ds, rtol=1e-6, atol=1e-9)


def test_exact_pre_crop_equals_the_uncropped_triangulation(rng: np.random.Generator) -> None:
    # A 3 x 3 m scene: most of it lies beyond the pre-crop radius 2 rho + r_q. The result must
    # equal an independent computation on the whole, uncropped joint cloud.
    query = _ball(rng, 800, (0.0, 0.0, 0.06), 0.05)
    scene = _bumpy_plane(rng, 6000, 1.5)
    bis = compute_bisector(query, scene)
    assert bis.n_scene_used < len(scene) / 4  # the crop did drop most of the scene

    joint = np.concatenate([query, scene])
    simplices = Delaunay(joint).simplices
    n_query = (simplices < len(query)).sum(axis=1)
    centres, valid = circumcentres(joint[simplices[(n_query > 0) & (n_query < 4)]])
    centres = centres[valid]
    centroid = query.mean(axis=0)
    ref = centres[np.linalg.norm(centres - centroid, axis=1) <= bis.clip_radius_m]
    assert len(ref) == len(bis.points)
    np.testing.assert_allclose(_sorted_rows(bis.points), _sorted_rows(ref), atol=1e-9)


def test_far_scene_part_does_not_change_the_bisector(rng: np.random.Generator) -> None:
    query = _ball(rng, 800, (0.0, 0.0, 0.06), 0.05)
    scene = _bumpy_plane(rng, 4000, 0.5)
    far = np.c_[rng.uniform(5, 6, (20_000, 2)), rng.uniform(0, 1, 20_000)]
    near_only = compute_bisector(query, scene)
    with_far = compute_bisector(query, np.concatenate([scene, far]))
    assert with_far.n_scene_used == near_only.n_scene_used
    assert len(with_far.points) == len(near_only.points) > 0
    np.testing.assert_allclose(
        _sorted_rows(with_far.points), _sorted_rows(near_only.points), atol=1e-12
    )


@pytest.mark.parametrize("clip_scale", [1.0, 2.0, 3.5])
def test_clip_radius_is_half_scale_times_diagonal(
    rng: np.random.Generator, clip_scale: float
) -> None:
    query = rng.uniform([-0.05, -0.03, 0.01], [0.05, 0.03, 0.05], size=(500, 3))
    scene = _bumpy_plane(rng, 3000, 0.4)
    bis = compute_bisector(query, scene, clip_scale=clip_scale)
    diag = np.linalg.norm(query.max(axis=0) - query.min(axis=0))
    assert bis.clip_radius_m == pytest.approx(0.5 * clip_scale * diag, rel=1e-12)
    np.testing.assert_allclose(bis.query_centroid, query.mean(axis=0))
    dist = np.linalg.norm(bis.points - bis.query_centroid, axis=1)
    assert dist.max() <= bis.clip_radius_m
    if clip_scale > 1.0:
        # Points exist beyond the smallest sphere: the radius really is the scaled one.
        assert dist.max() > 0.5 * diag


def test_scene_beyond_the_crop_gives_an_empty_bisector(rng: np.random.Generator) -> None:
    query = _ball(rng, 100, (0.0, 0.0, 0.0), 0.05)
    scene = _ball(rng, 100, (10.0, 0.0, 0.0), 0.05)
    bis = compute_bisector(query, scene)
    assert bis.points.shape == (0, 3)
    assert bis.n_scene_used == 0


def test_bisector_errors(rng: np.random.Generator) -> None:
    q = rng.normal(size=(10, 3))
    with pytest.raises(ConfigError, match="clip_scale"):
        compute_bisector(q, q + 1, clip_scale=0.0)
    with pytest.raises(ShapeError, match="at least 4"):
        compute_bisector(q[:3], q + 1)
    with pytest.raises(ShapeError, match="scene_points"):
        compute_bisector(q, q[:, :2])
    bad = q.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ShapeError, match="finite"):
        compute_bisector(bad, q + 1)
