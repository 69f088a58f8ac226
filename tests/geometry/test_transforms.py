"""Rigid transforms: composition, inversion, application to batches, random draws."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim._checks import check_pose
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.transforms import (
    compose,
    invert,
    make_pose,
    random_rigid_transform,
    transform_points,
    transform_vectors,
    translation,
)


def test_make_pose_places_blocks() -> None:
    rot = yaw_matrix(0.3)
    pose = make_pose(rot, [1.0, -2.0, 3.0])
    assert pose.shape == (4, 4)
    assert pose.dtype == np.float64
    np.testing.assert_array_equal(pose[:3, :3], rot)
    np.testing.assert_array_equal(pose[:3, 3], [1.0, -2.0, 3.0])
    np.testing.assert_array_equal(pose[3], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(make_pose(), np.eye(4))


def test_translation_moves_the_origin() -> None:
    np.testing.assert_array_equal(transform_points(translation([1, 2, 3]), np.zeros(3)), [1, 2, 3])


def test_transform_points_hand_values() -> None:
    # A quarter turn about +z takes x to y (counter-clockwise seen from above), then translates.
    pose = make_pose(yaw_matrix(np.pi / 2), [0.5, 0.0, -1.0])
    out = transform_points(pose, np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 3.0]]))
    np.testing.assert_allclose(out, [[0.5, 1.0, -1.0], [-1.5, 0.0, 2.0]], atol=1e-15)


@pytest.mark.parametrize("batch_shape", [(3,), (7, 3), (2, 5, 3), (0, 3)])
def test_transform_points_any_batch_shape_matches_homogeneous_product(
    rng: np.random.Generator, batch_shape: tuple[int, ...]
) -> None:
    pose = random_rigid_transform(rng)
    pts = rng.normal(size=batch_shape)
    out = transform_points(pose, pts)
    assert out.shape == batch_shape
    flat = pts.reshape(-1, 3)
    homogeneous = np.c_[flat, np.ones(len(flat))] @ pose.T
    np.testing.assert_allclose(out.reshape(-1, 3), homogeneous[:, :3], atol=1e-12)


def test_transform_vectors_ignores_translation(rng: np.random.Generator) -> None:
    pose = random_rigid_transform(rng, max_translation_m=5.0)
    vec = rng.normal(size=(4, 6, 3))
    out = transform_vectors(pose, vec)
    assert out.shape == vec.shape
    np.testing.assert_allclose(out, vec @ pose[:3, :3].T, atol=1e-12)
    # Differences of moved points are moved vectors.
    a, b = rng.normal(size=(2, 3))
    np.testing.assert_allclose(
        transform_points(pose, a) - transform_points(pose, b),
        transform_vectors(pose, a - b),
        atol=1e-12,
    )


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_invert_compose_is_identity(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pose = random_rigid_transform(rng, max_translation_m=3.0)
    np.testing.assert_allclose(compose(pose, invert(pose)), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(compose(invert(pose), pose), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(invert(pose), np.linalg.inv(pose), atol=1e-12)
    pts = rng.normal(size=(10, 3))
    np.testing.assert_allclose(
        transform_points(invert(pose), transform_points(pose, pts)), pts, atol=1e-12
    )


def test_compose_chains_left_to_right(rng: np.random.Generator) -> None:
    a, b, c = (random_rigid_transform(rng) for _ in range(3))
    np.testing.assert_allclose(compose(a, b, c), a @ b @ c, atol=1e-12)
    np.testing.assert_array_equal(compose(), np.eye(4))
    # T_a_c = T_a_b @ T_b_c: applying the composite equals applying c then b then a.
    p = rng.normal(size=(5, 3))
    np.testing.assert_allclose(
        transform_points(compose(a, b), p), transform_points(a, transform_points(b, p)), atol=1e-12
    )
    np.testing.assert_allclose(invert(compose(a, b)), compose(invert(b), invert(a)), atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_random_rigid_transform_is_rigid(seed: int) -> None:
    pose = random_rigid_transform(np.random.default_rng(seed), max_translation_m=0.25)
    rot = pose[:3, :3]
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_array_equal(pose[3], [0.0, 0.0, 0.0, 1.0])
    assert np.all(np.abs(pose[:3, 3]) <= 0.25)
    check_pose(pose)  # the library's own rigidity check accepts it


def test_random_rigid_transform_is_seeded() -> None:
    a = random_rigid_transform(np.random.default_rng(42))
    b = random_rigid_transform(np.random.default_rng(42))
    c = random_rigid_transform(np.random.default_rng(43))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert random_rigid_transform(None).shape == (4, 4)


def test_random_rotations_are_spread_uniformly() -> None:
    # Haar-uniform rotations have E[R] = 0 and E[trace R] = 0; a biased sampler (e.g. unnormalised
    # quaternions from uniform cubes, or uniform Euler angles) fails one of these.
    rng = np.random.default_rng(5)
    rots = np.stack([random_rigid_transform(rng)[:3, :3] for _ in range(3000)])
    assert np.abs(rots.mean(axis=0)).max() < 0.05
    # The angle of a uniform rotation has density (1 - cos t) / pi: mean pi/2 + 2/pi.
    angles = np.arccos(np.clip((np.trace(rots, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert angles.mean() == pytest.approx(np.pi / 2 + 2 / np.pi, abs=0.03)
