"""Mesh primitives: boxes, surfaces of revolution, the demo bowl, merging."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.geometry.mesh import TriangleMesh, triangle_normals
from afford_sim.geometry.primitives import bowl_mesh, box_mesh, merge_meshes, revolve_profile


def _edge_use(mesh: TriangleMesh) -> tuple[np.ndarray, np.ndarray]:
    """Directed edges of every face and their undirected keys."""
    f = mesh.faces
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    return directed, np.sort(directed, axis=1)


def assert_closed_and_consistent(mesh: TriangleMesh) -> None:
    """Every edge is shared by exactly two faces that traverse it in opposite directions."""
    directed, undirected = _edge_use(mesh)
    _, counts = np.unique(undirected, axis=0, return_counts=True)
    assert np.all(counts == 2), "open or non-manifold edges"
    _, dcounts = np.unique(directed, axis=0, return_counts=True)
    assert np.all(dcounts == 1), "two faces run the same way along an edge (flipped winding)"


def signed_volume(mesh: TriangleMesh) -> float:
    a, b, c = (mesh.vertices[mesh.faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def test_box_mesh_is_closed_with_outward_winding() -> None:
    lo, hi = np.array([-0.1, 0.2, 0.0]), np.array([0.3, 0.5, 0.7])
    box = box_mesh(lo, hi)
    assert box.vertices.shape == (8, 3) and box.faces.shape == (12, 3)
    assert_closed_and_consistent(box)
    a, b, c = hi - lo
    assert box.area == pytest.approx(2 * (a * b + b * c + c * a))
    np.testing.assert_array_equal(box.bounds, [lo, hi])
    assert signed_volume(box) == pytest.approx(a * b * c)  # positive: outward
    normals = triangle_normals(box.vertices, box.faces)
    face_centres = box.vertices[box.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", face_centres - (lo + hi) / 2, normals) > 0)
    # Each normal is an axis direction.
    np.testing.assert_allclose(np.abs(normals).max(axis=1), 1.0)


@pytest.mark.parametrize(
    ("lo", "hi"), [([0, 0, 0], [1, 1, 0]), ([0, 0, 0], [1, -1, 1]), ([0, 0], [1, 1])]
)
def test_box_mesh_bad_corners_are_errors(lo: list[float], hi: list[float]) -> None:
    with pytest.raises(ShapeError):
        box_mesh(lo, hi)


def test_bowl_mesh_has_the_size_of_the_authors_bowl() -> None:
    bowl = bowl_mesh()
    lo, hi = bowl.bounds
    np.testing.assert_allclose(hi - lo, [0.146, 0.146, 0.047], atol=1e-3)
    assert lo[2] == 0.0  # base at z = 0
    np.testing.assert_allclose((lo + hi)[:2] / 2, [0.0, 0.0], atol=1e-12)  # on the z axis
    assert_closed_and_consistent(bowl)
    # A thick-walled bowl holds far less material than the cylinder around it.
    vol = signed_volume(bowl)
    assert 0 < vol < 0.5 * np.pi * 0.073**2 * 0.047
    # The foot is flat: some faces at z = 0 point straight down.
    normals = triangle_normals(bowl.vertices, bowl.faces)
    on_base = np.all(bowl.vertices[bowl.faces][:, :, 2] == 0.0, axis=1)
    assert on_base.any()
    np.testing.assert_allclose(normals[on_base], [[0, 0, -1]] * int(on_base.sum()), atol=1e-12)


def test_bowl_mesh_parameters() -> None:
    bowl = bowl_mesh(radius_m=0.1, height_m=0.06, n_segments=32)
    lo, hi = bowl.bounds
    np.testing.assert_allclose(hi, [0.1, 0.1, 0.06], atol=1e-12)
    assert lo[2] == 0.0
    assert_closed_and_consistent(bowl)


def test_revolve_profile_cylinder_area() -> None:
    n, r, h = 64, 0.2, 0.5
    # bottom centre, rim of the bottom, rim of the top, top centre: a closed cylinder.
    cyl = revolve_profile(np.array([[0.0, 0.0], [r, 0.0], [r, h], [0.0, h]]), n_segments=n)
    assert_closed_and_consistent(cyl)
    side = n * 2 * r * np.sin(np.pi / n) * h
    caps = 2 * 0.5 * n * r * r * np.sin(2 * np.pi / n)
    assert cyl.area == pytest.approx(side + caps, rel=1e-12)
    assert signed_volume(cyl) == pytest.approx(caps / 2 * h, rel=1e-12)


def test_revolve_profile_bad_shape() -> None:
    with pytest.raises(ShapeError):
        revolve_profile(np.zeros((4, 3)))


def test_merge_meshes_offsets_faces() -> None:
    a = box_mesh([0, 0, 0], [1, 1, 1])
    b = box_mesh([2, 0, 0], [3, 2, 1])
    merged = merge_meshes(a, b)
    assert merged.vertices.shape == (16, 3) and merged.faces.shape == (24, 3)
    np.testing.assert_array_equal(merged.faces[12:], b.faces + 8)
    np.testing.assert_array_equal(merged.vertices[merged.faces[12:]], b.vertices[b.faces])
    assert merged.area == pytest.approx(a.area + b.area)
    np.testing.assert_array_equal(merged.bounds, [[0, 0, 0], [3, 2, 1]])
