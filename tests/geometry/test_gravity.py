"""Up from a scan: the rotation to z-up, and the supporting-plane estimate on synthetic and real
captures (camera frame, y down; OpenGL frame, y up and z backward)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.geometry.gravity import CAMERA_UP, estimate_up, rotation_to_z_up
from afford_sim.geometry.rotations import rpy_matrix


@pytest.mark.parametrize(
    "up", [(0, 0, 1), (0, 0, -1), (0, -1, 0), (1, 2, 3), (1e-9, 0, -1), (-3, 0.5, 0)]
)
def test_rotation_to_z_up_takes_up_to_z_and_is_a_rotation(up: tuple[float, ...]) -> None:
    T = rotation_to_z_up(np.array(up, dtype=float))
    R = T[:3, :3]
    u = np.array(up, dtype=float) / np.linalg.norm(up)
    np.testing.assert_allclose(R @ u, [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_array_equal(T[:3, 3], 0.0)


def test_rotation_to_z_up_rejects_a_zero_direction() -> None:
    with pytest.raises(ConfigError, match="non-zero finite direction"):
        rotation_to_z_up(np.zeros(3))


def _table_scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A z-up table top (1 x 0.8 m at z = 0.7) with a box on it and a wall, seen by a camera at
    (0, -1.2, 1.4) pitched 40 deg down, returned in the camera's optical frame (y down)."""
    table = np.c_[rng.uniform(-0.5, 0.5, (6000, 2)) * [1, 0.8], np.full(6000, 0.7)]
    box = np.c_[rng.uniform(-0.1, 0.1, (800, 2)), rng.uniform(0.7, 0.9, 800)]
    wall = np.c_[rng.uniform(-1, 1, 1500), np.full(1500, 0.6), rng.uniform(0.0, 1.6, 1500)]
    world = np.vstack([table, box, wall])
    world += rng.normal(0, 0.003, world.shape)  # Kinect-like depth noise
    # optical frame: z forward (world +y tilted 40 deg down), x right (world +x), y down
    pitch = np.deg2rad(40.0)
    forward = np.array([0, np.cos(pitch), -np.sin(pitch)])
    right = np.array([1.0, 0, 0])
    down = np.cross(forward, right)
    R_world_cam = np.c_[right, down, forward]
    eye = np.array([0, -1.2, 1.4])
    points_cam = (world - eye) @ R_world_cam
    up_cam = R_world_cam.T @ np.array([0, 0, 1.0])
    return points_cam, up_cam


def test_estimate_up_finds_the_table_in_a_camera_frame_capture(rng: np.random.Generator) -> None:
    points, up_true = _table_scene(rng)
    est = estimate_up(points, CAMERA_UP, rng)
    assert np.degrees(np.arccos(np.clip(est.up @ up_true, -1, 1))) < 1.0
    assert est.inlier_fraction > 0.5


def test_estimate_up_in_an_opengl_frame_capture(rng: np.random.Generator) -> None:
    points, up_true = _table_scene(rng)
    flip = rpy_matrix(np.pi, 0.0, 0.0)  # optical -> OpenGL camera frame (y up, z backward)
    est = estimate_up(points @ flip.T, CAMERA_UP, rng)
    assert np.degrees(np.arccos(np.clip(est.up @ (flip @ up_true), -1, 1))) < 1.0


def test_estimate_up_refuses_a_scene_without_a_support(rng: np.random.Generator) -> None:
    wall = np.c_[rng.uniform(-1, 1, 3000), rng.uniform(-1, 1, 3000), np.full(3000, 2.0)]
    blob = rng.normal(0, 0.3, (3000, 3))
    with pytest.raises(ConfigError, match="--up X Y Z"):
        estimate_up(np.vstack([wall, blob]), CAMERA_UP, rng)


@pytest.mark.real_data
@pytest.mark.parametrize(
    "name", ["learn3.pcd", "learn20.pcd", "learn28.pcd", "learn36.pcd",
             "milk_cartoon_all_small_clorox.pcd"],
)  # fmt: skip
def test_estimate_up_on_real_captures_puts_nothing_under_the_support(
    real_data_dir: Path, name: str
) -> None:
    """A sensor looking at a table top or a floor sees nothing below the support's plane; with up
    wrong (flipped or a wall) about a sixth of the points (the objects) would lie below it."""
    from afford_sim.io import read_geometry

    points = read_geometry(real_data_dir / "sensor" / name).points
    est = estimate_up(points, CAMERA_UP, np.random.default_rng(0))
    height = (points - est.plane_point) @ est.up
    assert np.mean(height < -0.02) < 0.01
    assert np.mean(height > 0.02) > 0.05  # the objects on it
    assert est.inlier_fraction > 0.5
