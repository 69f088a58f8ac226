"""Rotation conversions: yaw, wxyz quaternions, angles."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.geometry.rotations import (
    matrix_to_quat,
    quat_to_matrix,
    rotation_angle,
    yaw_matrices,
    yaw_matrix,
)
from afford_sim.geometry.transforms import random_rigid_transform

S3 = np.sqrt(3.0) / 2.0


def test_yaw_matrix_hand_values() -> None:
    np.testing.assert_allclose(
        yaw_matrix(np.pi / 2), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15
    )
    np.testing.assert_allclose(
        yaw_matrix(np.pi / 6), [[S3, -0.5, 0], [0.5, S3, 0], [0, 0, 1]], atol=1e-15
    )
    np.testing.assert_allclose(yaw_matrix(np.pi), np.diag([-1.0, -1.0, 1.0]), atol=1e-15)
    np.testing.assert_array_equal(yaw_matrix(0.0), np.eye(3))


def test_yaw_is_counter_clockwise_seen_from_above() -> None:
    # +x turns towards +y for a small positive yaw; z is untouched.
    x = yaw_matrix(0.1) @ np.array([1.0, 0.0, 0.0])
    assert x[1] > 0
    z = yaw_matrix(1.234) @ np.array([0.3, -0.2, 0.7])
    assert z[2] == 0.7


def test_yaw_matrices_are_45_degree_steps() -> None:
    rots = yaw_matrices(8)
    assert rots.shape == (8, 3, 3)
    for o in range(8):
        np.testing.assert_allclose(rots[o], yaw_matrix(o * np.pi / 4), atol=1e-15)
    np.testing.assert_allclose(rots[2], yaw_matrix(np.pi / 2), atol=1e-15)
    # Consecutive orientations differ by one 45-degree step.
    np.testing.assert_allclose(rots[3], rots[1] @ rots[2], atol=1e-12)
    assert yaw_matrices(1).shape == (1, 3, 3)


def test_quat_to_matrix_is_scalar_first() -> None:
    theta = 0.8
    q = np.array([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)])  # w, x, y, z
    np.testing.assert_allclose(quat_to_matrix(q), yaw_matrix(theta), atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix([1, 0, 0, 0]), np.eye(3), atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix([0, 1, 0, 0]), np.diag([1.0, -1, -1]), atol=1e-15)


def test_quat_to_matrix_normalises() -> None:
    q = np.array([0.3, -0.1, 0.5, 0.2])
    np.testing.assert_allclose(quat_to_matrix(5.0 * q), quat_to_matrix(q), atol=1e-14)
    rot = quat_to_matrix(5.0 * q)
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-14)


def test_matrix_to_quat_hand_value() -> None:
    theta = -1.1
    np.testing.assert_allclose(
        matrix_to_quat(yaw_matrix(theta)),
        [np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)],
        atol=1e-14,
    )


@pytest.mark.parametrize("seed", range(4))
def test_quaternion_round_trip_wxyz(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rot = random_rigid_transform(rng)[:3, :3]
    q = matrix_to_quat(rot)
    assert q.shape == (4,)
    assert q[0] >= 0
    assert np.linalg.norm(q) == pytest.approx(1.0)
    np.testing.assert_allclose(quat_to_matrix(q), rot, atol=1e-12)
    # From a quaternion with w < 0 we get back the same rotation's w >= 0 representative.
    q2 = rng.normal(size=4)
    q2 /= np.linalg.norm(q2)
    q2 = -q2 if q2[0] > 0 else q2
    np.testing.assert_allclose(matrix_to_quat(quat_to_matrix(q2)), -q2, atol=1e-12)


@pytest.mark.parametrize("theta", [0.0, 0.2, 1.0, np.pi / 2, 3.0, np.pi])
def test_rotation_angle_of_yaw(theta: float) -> None:
    assert rotation_angle(yaw_matrix(theta)) == pytest.approx(theta, abs=1e-7)
    assert rotation_angle(yaw_matrix(-theta)) == pytest.approx(theta, abs=1e-7)


def test_rotation_angle_about_any_axis(rng: np.random.Generator) -> None:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    for angle in (0.1, 1.3, 2.9):
        q = np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis]
        assert rotation_angle(quat_to_matrix(q)) == pytest.approx(angle, abs=1e-9)
    # Rounding that pushes the trace a hair past 3 must not give NaN.
    assert rotation_angle(np.eye(3) * (1 + 1e-15)) == 0.0
