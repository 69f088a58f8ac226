"""Mesh and cloud containers and per-triangle quantities."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh, triangle_areas, triangle_normals
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.transforms import make_pose

RIGHT = np.array([[0.0, 0, 0], [2, 0, 0], [0, 3, 0], [1, 1, 1]])


def test_triangle_areas_and_normals_hand_values() -> None:
    faces = np.array([[0, 1, 2], [0, 2, 1], [0, 1, 0]])
    np.testing.assert_allclose(triangle_areas(RIGHT, faces), [3.0, 3.0, 0.0])
    np.testing.assert_allclose(
        triangle_normals(RIGHT, faces), [[0, 0, 1], [0, 0, -1], [0, 0, 0]], atol=1e-15
    )
    assert triangle_areas(RIGHT, np.zeros((0, 3), dtype=np.int64)).shape == (0,)


def test_triangle_mesh_checks_faces() -> None:
    with pytest.raises(ShapeError, match="missing vertices"):
        TriangleMesh(RIGHT, np.array([[0, 1, 4]]))
    with pytest.raises(ShapeError, match="integer"):
        TriangleMesh(RIGHT, np.array([[0.0, 1.0, 2.0]]))
    with pytest.raises(ShapeError):
        TriangleMesh(np.zeros((3, 2)), np.array([[0, 1, 2]]))
    empty = TriangleMesh(RIGHT)
    assert empty.faces.shape == (0, 3) and empty.area == 0.0


def test_mesh_transformed_moves_vertices_only() -> None:
    mesh = TriangleMesh(RIGHT, np.array([[0, 1, 2]]))
    moved = mesh.transformed(make_pose(yaw_matrix(np.pi / 2), [0, 0, 1]))
    np.testing.assert_allclose(moved.vertices[1], [0, 2, 1], atol=1e-15)
    np.testing.assert_array_equal(moved.faces, mesh.faces)
    assert moved.area == pytest.approx(mesh.area)


def test_point_cloud_normals_follow_rotation_not_translation() -> None:
    cloud = PointCloud(np.array([[1.0, 0, 0]]), np.array([[1.0, 0, 0]]))
    moved = cloud.transformed(make_pose(yaw_matrix(np.pi / 2), [5, 0, 0]))
    np.testing.assert_allclose(moved.points, [[5, 1, 0]], atol=1e-15)
    assert moved.normals is not None
    np.testing.assert_allclose(moved.normals, [[0, 1, 0]], atol=1e-15)
    assert len(moved) == 1


def test_point_cloud_checks() -> None:
    with pytest.raises(ShapeError, match="one normal per point"):
        PointCloud(np.zeros((3, 3)), np.zeros((2, 3)))
    with pytest.raises(ShapeError, match="finite"):
        PointCloud(np.array([[0.0, np.nan, 0.0]]))
    assert len(PointCloud(np.zeros((0, 3)))) == 0
