"""Mass properties of closed meshes (afford_sim.validation.rigid_body.mass_properties).

Computed with Eberly's polyhedral integrals in numpy (no trimesh import in a physics check):
checked against the closed forms of a box and a sphere, and bit for bit against trimesh's own
implementation, which it ports, on objects of the library.
"""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.rotations import rpy_matrix
from afford_sim.geometry.transforms import make_pose, transform_points
from afford_sim.validation.rigid_body import mass_properties


def test_a_turned_offset_box_has_its_closed_form_mass_and_inertia() -> None:
    a, b, c, rho = 0.3, 0.2, 0.1, 700.0
    box = box_mesh([0.0, 0.0, 0.0], [a, b, c])
    R = rpy_matrix(0.3, -0.4, 1.1)
    T = make_pose(R, np.array([5.0, -3.0, 2.0]))  # far from the origin: the offset matters
    turned = TriangleMesh(transform_points(T, box.vertices), box.faces)
    mass, com, inertia = mass_properties(turned, rho)
    m = rho * a * b * c
    assert mass == pytest.approx(m, rel=1e-12)
    np.testing.assert_allclose(com, transform_points(T, np.array([a, b, c]) / 2), atol=1e-12)
    local = np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * m / 12.0
    np.testing.assert_allclose(inertia, R @ local @ R.T, atol=1e-12 * m)


def _subdivide(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle in four at its edge midpoints (shared between neighbours)."""
    edges: dict[tuple[int, int], int] = {}
    verts = list(v)
    faces = []
    for tri in f:
        mids = []
        for i, j in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            key = (min(i, j), max(i, j))
            if key not in edges:
                edges[key] = len(verts)
                verts.append((verts[i] + verts[j]) / 2)
            mids.append(edges[key])
        ab, bc, ca = mids
        faces += [[tri[0], ab, ca], [tri[1], bc, ab], [tri[2], ca, bc], [ab, bc, ca]]
    return np.array(verts), np.array(faces)


def test_an_icosphere_approaches_the_solid_sphere() -> None:
    # a subdivided icosahedron on the unit sphere: volume and inertia approach 4/3 pi r^3 and
    # 2/5 m r^2 from below as the facets shrink
    t = (1 + 5**0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
                 dtype=float)  # fmt: skip
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]])  # fmt: skip
    for _ in range(4):
        v, f = _subdivide(v, f)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    mass, com, inertia = mass_properties(TriangleMesh(v, f), 1.0)
    sphere = 4.0 / 3.0 * np.pi
    assert 0.99 * sphere < mass < sphere
    np.testing.assert_allclose(com, 0.0, atol=1e-12)
    np.testing.assert_allclose(inertia, np.eye(3) * 0.4 * mass, rtol=2e-3, atol=1e-12)


@pytest.mark.parametrize("name", ["mug", "bowl", "hat", "laptop"])
def test_library_objects_match_trimesh_bit_for_bit(name: str) -> None:
    trimesh = pytest.importorskip("trimesh")
    from afford_sim.scenes import build_object

    mesh = build_object(name)
    mass, com, inertia = mass_properties(mesh, 650.0)
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    tm.density = 650.0
    assert mass == float(tm.mass)
    np.testing.assert_array_equal(com, tm.center_mass)
    np.testing.assert_array_equal(inertia, tm.moment_inertia)


def test_an_open_or_inside_out_mesh_is_refused() -> None:
    box = box_mesh([0.0, 0.0, 0.0], [0.1, 0.1, 0.1])
    with pytest.raises(ShapeError, match="closed mesh"):
        mass_properties(TriangleMesh(box.vertices, box.faces[:, ::-1]), 700.0)
    with pytest.raises(ShapeError, match="closed mesh"):
        mass_properties(TriangleMesh(box.vertices, box.faces[:0]), 700.0)


# --- the object's symmetry axes, cached on disk ----------------------------------------------


def test_symmetry_axes_are_cached_on_disk_and_a_bad_file_is_recomputed(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:  # type: ignore[no-untyped-def]
    import afford_sim.geometry.symmetry as symmetry
    import afford_sim.validation.rigid_body as rb
    from afford_sim.geometry.primitives import bowl_mesh

    can = bowl_mesh()  # a body of revolution: one axis, +-z
    calls: list[int] = []
    real = symmetry.symmetry_axes
    monkeypatch.setattr(symmetry, "symmetry_axes",
                        lambda *a, **k: calls.append(1) or real(*a, **k))  # fmt: skip
    monkeypatch.setattr(rb, "_SYMMETRY_CACHE", {})
    axes = rb.object_symmetry(can, cache_dir=tmp_path)
    assert len(axes) == 1 and abs(abs(axes[0][2]) - 1.0) < 1e-4 and calls == [1]
    files = list(tmp_path.glob("symmetry-*.npy"))
    assert len(files) == 1
    monkeypatch.setattr(rb, "_SYMMETRY_CACHE", {})  # a new process: read from disk
    np.testing.assert_array_equal(rb.object_symmetry(can, cache_dir=tmp_path), axes)
    assert calls == [1]
    files[0].write_bytes(b"not an npy file")
    monkeypatch.setattr(rb, "_SYMMETRY_CACHE", {})
    np.testing.assert_array_equal(rb.object_symmetry(can, cache_dir=tmp_path), axes)
    assert calls == [1, 1]  # recomputed and written again
    np.testing.assert_array_equal(np.load(files[0]), axes)
