"""Tests for the ICP baseline (afford_sim.descriptors.icp_baseline)."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.descriptors.icp_baseline import IcpConfig, icp_align, icp_scores
from afford_sim.errors import ConfigError, ShapeError
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.primitives import box_mesh, merge_meshes
from afford_sim.geometry.rotations import rotation_angle, rpy_matrix
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.transforms import invert, make_pose, transform_points

RADIUS_M = 0.15
"""Crop radius of the score tests, metres."""


def _table_scene(rng: np.random.Generator) -> np.ndarray:
    """Thin table top with three tall boxes near the anchor: a non-planar, asymmetric example."""
    mesh = merge_meshes(
        box_mesh([-0.5, -0.5, -0.002], [0.5, 0.5, 0.0]),
        box_mesh([0.02, -0.03, 0.0], [0.08, 0.05, 0.12]),
        box_mesh([-0.09, -0.08, 0.0], [-0.03, -0.02, 0.14]),
        box_mesh([-0.06, 0.04, 0.0], [-0.01, 0.09, 0.10]),
    )
    return sample_surface(mesh, 60_000, rng).points


def _example(points: np.ndarray, anchor: np.ndarray) -> np.ndarray:
    index = SceneIndex(points)
    return points[index.crop_indices(anchor, RADIUS_M)] - anchor


def test_config_rejects_bad_values() -> None:
    with pytest.raises(ConfigError, match="max_iterations"):
        IcpConfig(max_iterations=0)
    with pytest.raises(ConfigError, match="inlier_distance_m"):
        IcpConfig(inlier_distance_m=0.0)


@pytest.mark.parametrize("inverse", [False, True])
def test_icp_align_recovers_small_rigid_motion(inverse: bool) -> None:
    rng = np.random.default_rng(0)
    cloud = rng.uniform(-0.1, 0.1, size=(1500, 3))
    T_true = make_pose(rpy_matrix(0.05, -0.04, 0.08), np.array([0.01, -0.008, 0.012]))
    if inverse:
        T_true = invert(T_true)
    target = transform_points(T_true, cloud)
    T, rmse_m, inliers = icp_align(cloud, target, np.eye(4), start_distance_m=0.05)
    rot_err = np.degrees(rotation_angle(T[:3, :3].T @ T_true[:3, :3]))
    assert rot_err < 0.5
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 1e-3
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    assert rmse_m < 1e-3
    assert inliers > 0.99


def test_icp_align_shape_errors() -> None:
    with pytest.raises(ShapeError):
        icp_align(np.zeros((5, 2)), np.zeros((5, 3)), np.eye(4))
    with pytest.raises(ShapeError):
        icp_align(np.zeros((0, 3)), np.zeros((5, 3)), np.eye(4))


def test_icp_scores_own_location_and_wall() -> None:
    rng = np.random.default_rng(1)
    points = _table_scene(rng)
    anchor = np.array([0.0, 0.0, 0.0])
    example = _example(points, anchor)
    cfg = IcpConfig(max_points=500)
    own = icp_scores(SceneIndex(points), anchor[None], example, RADIUS_M, cfg, rng)
    assert own.shape == (1, 8)
    assert own[0, 0] > 0.99

    wall = sample_surface(box_mesh([-0.5, -0.01, 0.0], [0.5, 0.01, 1.0]), 40_000, rng).points
    tests = np.array([[0.0, -0.01, 0.5], [0.2, 0.01, 0.3]])
    low = icp_scores(SceneIndex(wall), tests, example, RADIUS_M, cfg, rng)
    assert low.shape == (2, 8)
    # About 60 % of the example is table top, which ICP can lay flat on the wall; the boxes cannot
    # follow, so the wall scores well below the example's own location (observed ~0.63).
    assert low.max() < 0.75
    assert own.max() - low.max() > 0.25


def test_icp_scores_seeded_determinism_and_empty() -> None:
    points = _table_scene(np.random.default_rng(2))
    index = SceneIndex(points)
    example = _example(points, np.zeros(3))
    tests = np.array([[0.0, 0.0, 0.0], [0.2, 0.1, 0.0]])
    cfg = IcpConfig(max_points=300, max_iterations=10)
    a = icp_scores(index, tests, example, RADIUS_M, cfg, np.random.default_rng(7))
    b = icp_scores(index, tests, example, RADIUS_M, cfg, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    assert a.dtype == np.float64
    assert np.all((a >= 0.0) & (a <= 1.0))
    empty = icp_scores(index, np.zeros((0, 3)), example, RADIUS_M, cfg, np.random.default_rng(7))
    assert empty.shape == (0, 8)
    far = icp_scores(index, np.array([[5.0, 5.0, 5.0]]), example, RADIUS_M, cfg, None)
    np.testing.assert_array_equal(far, np.zeros((1, 8)))
    with pytest.raises(ConfigError, match="crop_radius_m"):
        icp_scores(index, tests, example, 0.0, cfg, None)


def test_icp_scores_return_the_alignment_that_scored() -> None:
    """The poses are where the example lands: a scene moved by a known motion is recovered."""
    rng = np.random.default_rng(3)
    points = _table_scene(rng)
    example = _example(points, np.zeros(3))
    T_true = make_pose(rpy_matrix(0.0, 0.0, 0.06), np.array([0.012, -0.009, 0.0]))
    moved = transform_points(T_true, points)
    tests = np.array([[0.0, 0.0, 0.0], [5.0, 5.0, 5.0]])  # the second has an empty crop
    cfg = IcpConfig(max_points=400)
    plain = icp_scores(SceneIndex(moved), tests, example, RADIUS_M, cfg, np.random.default_rng(4))
    scores, poses = icp_scores(SceneIndex(moved), tests, example, RADIUS_M, cfg,
                               np.random.default_rng(4), return_poses=True)  # fmt: skip
    np.testing.assert_array_equal(scores, plain)
    assert poses.shape == (2, 8, 4, 4)
    assert scores[0, 0] > 0.95
    assert np.linalg.norm(poses[0, 0, :3, 3] - T_true[:3, 3]) < 2e-3
    assert np.degrees(rotation_angle(poses[0, 0, :3, :3].T @ T_true[:3, :3])) < 1.0
    # no crop: the initial pose, yaw o * 45 deg at the test point
    assert np.allclose(poses[1, 2, :3, 3], tests[1])
    assert np.isclose(np.degrees(rotation_angle(poses[1, 2, :3, :3])), 90.0)
