"""Area-weighted surface sampling."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.sampling import SurfaceSample, sample_surface


def _two_triangles(area_ratio: float = 3.0) -> TriangleMesh:
    """Two disjoint right triangles in z = 0 and z = 1 with areas 0.5 and 0.5 * area_ratio."""
    s = np.sqrt(area_ratio)
    vertices = np.array(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [s, 0, 1], [0, s, 1]], dtype=np.float64
    )
    return TriangleMesh(vertices, np.array([[0, 1, 2], [3, 4, 5]]))


def _skew_mesh() -> TriangleMesh:
    """Four non-coplanar triangles in general position (a tetrahedron with odd coordinates)."""
    vertices = np.array([[0.1, -0.2, 0.05], [0.9, 0.1, -0.3], [0.2, 0.8, 0.4], [-0.3, 0.2, 1.1]])
    return TriangleMesh(vertices, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))


def test_counts_shapes_and_types(rng: np.random.Generator) -> None:
    sample = sample_surface(box_mesh([0, 0, 0], [1, 2, 3]), 1234, rng)
    assert isinstance(sample, SurfaceSample)
    assert sample.points.shape == (1234, 3)
    assert sample.points.dtype == np.float64
    assert sample.face_index.shape == (1234,)
    assert np.issubdtype(sample.face_index.dtype, np.integer)
    assert sample.face_index.min() >= 0 and sample.face_index.max() < 12
    assert sample_surface(box_mesh([0, 0, 0], [1, 1, 1]), 1, rng).points.shape == (1, 3)


def test_points_lie_on_the_triangles_they_name(rng: np.random.Generator) -> None:
    mesh = _skew_mesh()
    sample = sample_surface(mesh, 5000, rng)
    tri = mesh.vertices[mesh.faces[sample.face_index]]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    rel = sample.points - a
    # On the plane of the named triangle...
    assert np.abs(np.einsum("ij,ij->i", rel, normal)).max() < 1e-12
    # ... and inside it: barycentric coordinates in [0, 1].
    e1, e2 = b - a, c - a
    d11, d12, d22 = (np.einsum("ij,ij->i", x, y) for x, y in ((e1, e1), (e1, e2), (e2, e2)))
    r1, r2 = np.einsum("ij,ij->i", rel, e1), np.einsum("ij,ij->i", rel, e2)
    den = d11 * d22 - d12 * d12
    v = (d22 * r1 - d12 * r2) / den
    w = (d11 * r2 - d12 * r1) / den
    assert v.min() >= -1e-12 and w.min() >= -1e-12 and (v + w).max() <= 1 + 1e-12
    # Every triangle gets points (the sample does not sit on one face only).
    assert set(np.unique(sample.face_index)) == {0, 1, 2, 3}


def test_faces_are_picked_in_proportion_to_area() -> None:
    # Areas 1 : 3, 40k draws: chi-square with 1 degree of freedom, p = 0.001 critical value.
    n = 40_000
    sample = sample_surface(_two_triangles(3.0), n, np.random.default_rng(3))
    observed = np.bincount(sample.face_index, minlength=2)
    expected = np.array([0.25, 0.75]) * n
    chi2 = float((((observed - expected) ** 2) / expected).sum())
    assert chi2 < 10.83, (observed, expected)
    # The large triangle's points are on it (z = 1), the small one's at z = 0.
    np.testing.assert_allclose(sample.points[:, 2], sample.face_index, atol=1e-12)


def test_points_are_uniform_inside_a_triangle() -> None:
    # The sub-triangle at vertex A scaled by 1/2 holds 1/4 of the area. Without the sqrt in the
    # sampling formula, points crowd towards A and this fraction would be 1/2.
    mesh = TriangleMesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    pts = sample_surface(mesh, 20_000, np.random.default_rng(4)).points
    near_a = (pts[:, 0] + pts[:, 1]) <= 0.5
    assert near_a.mean() == pytest.approx(0.25, abs=0.015)
    # And the centroid of the sample is the triangle's centroid.
    np.testing.assert_allclose(pts.mean(axis=0), [1 / 3, 1 / 3, 0], atol=0.01)


def test_seeded_determinism() -> None:
    mesh = _skew_mesh()
    a = sample_surface(mesh, 300, np.random.default_rng(9))
    b = sample_surface(mesh, 300, np.random.default_rng(9))
    c = sample_surface(mesh, 300, np.random.default_rng(10))
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.face_index, b.face_index)
    assert not np.array_equal(a.points, c.points)
    assert sample_surface(mesh, 10, None).points.shape == (10, 3)


def test_area_weighting_ignores_degenerate_faces(rng: np.random.Generator) -> None:
    # A zero-area sliver next to a real triangle never receives points.
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [3, 0, 0]])
    mesh = TriangleMesh(vertices, np.array([[0, 3, 4], [0, 1, 2], [0, 3, 4]]))
    sample = sample_surface(mesh, 2000, rng)
    assert np.all(sample.face_index == 1)


def test_no_faces_is_an_error() -> None:
    with pytest.raises(ShapeError, match="no faces"):
        sample_surface(TriangleMesh(np.zeros((3, 3))), 10)


def test_zero_area_is_an_error() -> None:
    flat = TriangleMesh(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]), np.array([[0, 1, 2]]))
    with pytest.raises(ShapeError, match="area"):
        sample_surface(flat, 10)


@pytest.mark.parametrize("n", [0, -5])
def test_non_positive_count_is_an_error(n: int) -> None:
    with pytest.raises(ShapeError, match="n_points") as info:
        sample_surface(box_mesh([0, 0, 0], [1, 1, 1]), n)
    assert info.value.name == "n_points"
