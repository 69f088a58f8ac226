"""Small geometry fixtures for the file-edge tests."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.geometry.mesh import PointCloud, TriangleMesh


@pytest.fixture
def tetra_mesh() -> TriangleMesh:
    """A tetrahedron with non-round coordinates (so float32 rounding shows), outward winding."""
    vertices = np.array(
        [[0.0, 0.0, 0.0], [0.1234567891, 0.0, 0.0], [0.0, 0.2345678912, 0.0], [0.0, 0.0, 0.3]]
    )
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return TriangleMesh(vertices, faces)


@pytest.fixture
def cloud() -> PointCloud:
    """Fifty seeded points in a 1 m cube, with unit normals."""
    rng = np.random.default_rng(7)
    points = rng.uniform(-0.5, 0.5, size=(50, 3))
    normals = rng.normal(size=(50, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return PointCloud(points, normals)
