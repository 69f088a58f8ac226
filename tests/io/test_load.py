"""The front door: dispatch by extension, load_points sampling, writers, hashing, real scans."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import ConfigError, InputFileError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.io import (
    SUPPORTED_EXTENSIONS,
    file_sha256,
    load_points,
    read_geometry,
    write_mesh,
    write_points,
)


@pytest.mark.parametrize("name", ["c.ply", "c.PCD", "c.npz", "c.Ply"])
@pytest.mark.parametrize("binary", [True, False])
def test_write_points_then_read_geometry(
    tmp_path: Path, cloud: PointCloud, name: str, binary: bool
) -> None:
    path = tmp_path / name
    write_points(path, cloud, binary=binary)
    back = read_geometry(path)
    assert isinstance(back, PointCloud)
    # PLY/PCD store float32 x y z; NPZ stores float64
    precision = np.float64 if name.endswith(".npz") else np.float32
    np.testing.assert_array_equal(back.points, cloud.points.astype(precision))


@pytest.mark.parametrize("name", ["m.ply", "m.stl", "m.obj", "m.STL"])
@pytest.mark.parametrize("binary", [True, False])
def test_write_mesh_then_read_geometry(
    tmp_path: Path, tetra_mesh: TriangleMesh, name: str, binary: bool
) -> None:
    path = tmp_path / name
    write_mesh(path, tetra_mesh, binary=binary)
    back = read_geometry(path)
    assert isinstance(back, TriangleMesh)
    exact = name.endswith(".obj") or (name.lower().endswith(".stl") and not binary)
    corners = tetra_mesh.vertices[tetra_mesh.faces]
    expected = corners if exact else corners.astype(np.float32)
    np.testing.assert_array_equal(back.vertices[back.faces], expected)


def test_unknown_extension_lists_supported(tmp_path: Path) -> None:
    path = tmp_path / "scan.xyz"
    path.write_text("1 2 3\n")
    with pytest.raises(
        InputFileError,
        match=r"scan\.xyz: unknown extension '\.xyz' .*supported "
        r"extensions are \.npz, \.obj, \.pcd, \.ply, \.stl",
    ):
        read_geometry(path)
    assert SUPPORTED_EXTENSIONS == (".npz", ".obj", ".pcd", ".ply", ".stl")


def test_unknown_extension_for_writers(tmp_path: Path, cloud: PointCloud) -> None:
    with pytest.raises(InputFileError, match=r"c\.stl: unknown extension .*\.npz, \.pcd, \.ply"):
        write_points(tmp_path / "c.stl", cloud)
    mesh = TriangleMesh(cloud.points[:3], np.array([[0, 1, 2]]))
    with pytest.raises(InputFileError, match=r"m\.pcd: unknown extension .*\.obj, \.ply, \.stl"):
        write_mesh(tmp_path / "m.pcd", mesh)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"absent\.ply: file not found .*check the path"):
        read_geometry(tmp_path / "absent.ply")
    with pytest.raises(InputFileError, match=r"absent\.ply: file not found"):
        file_sha256(tmp_path / "absent.ply")


def test_directory_is_not_a_file(tmp_path: Path) -> None:
    folder = tmp_path / "folder.ply"
    folder.mkdir()
    with pytest.raises(InputFileError, match=r"folder\.ply: expected a regular file"):
        read_geometry(folder)


def test_load_points_returns_clouds_as_they_are(tmp_path: Path, cloud: PointCloud) -> None:
    path = tmp_path / "c.npz"
    write_points(path, cloud)
    out = load_points(path, n_samples=7, rng=np.random.default_rng(0))
    assert len(out) == len(cloud)
    np.testing.assert_array_equal(out.points, cloud.points)


def test_load_points_samples_meshes_deterministically(
    tmp_path: Path, tetra_mesh: TriangleMesh
) -> None:
    path = tmp_path / "m.ply"
    write_mesh(path, tetra_mesh, binary=True)
    a = load_points(path, n_samples=500, rng=np.random.default_rng(42))
    b = load_points(path, n_samples=500, rng=np.random.default_rng(42))
    c = load_points(path, n_samples=500, rng=np.random.default_rng(43))
    assert a.points.shape == (500, 3)
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.allclose(a.points, c.points)
    # every sample lies inside the tetrahedron's bounding box
    lo, hi = tetra_mesh.bounds.astype(np.float32)
    assert np.all(a.points >= lo - 1e-9) and np.all(a.points <= hi + 1e-9)


def test_load_points_too_few_points(tmp_path: Path, cloud: PointCloud) -> None:
    path = tmp_path / "c.pcd"
    write_points(path, cloud)
    with pytest.raises(InputFileError, match=r"c\.pcd: expected at least 51 points, found 50"):
        load_points(path, n_samples=10, rng=None, min_points=51)
    assert len(load_points(path, n_samples=10, rng=None, min_points=50)) == 50


def test_load_points_bad_arguments(tmp_path: Path, tetra_mesh: TriangleMesh) -> None:
    path = tmp_path / "m.ply"
    write_mesh(path, tetra_mesh)
    with pytest.raises(ConfigError, match="n_samples"):
        load_points(path, n_samples=0, rng=None)
    with pytest.raises(ConfigError, match="min_points"):
        load_points(path, n_samples=5, rng=None, min_points=0)
    with pytest.raises(ConfigError, match=r"n_samples=5 is below min_points=10"):
        load_points(path, n_samples=5, rng=None, min_points=10)


def test_load_points_zero_area_mesh(tmp_path: Path) -> None:
    path = tmp_path / "flat.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")  # collinear: zero area
    with pytest.raises(InputFileError, match=r"flat\.obj: cannot sample the mesh"):
        load_points(path, n_samples=5, rng=np.random.default_rng(0))


def test_file_sha256(tmp_path: Path) -> None:
    path = tmp_path / "x.bin"
    data = bytes(range(256)) * 5000
    path.write_bytes(data)
    assert file_sha256(path) == hashlib.sha256(data).hexdigest()


# --- real data ---------------------------------------------------------------------------------


def _real(real_data_dir: Path, name: str) -> Path:
    path = real_data_dir / name
    if not path.exists():
        pytest.skip(f"{path} is absent")
    return path


@pytest.mark.real_data
def test_real_bowl(real_data_dir: Path) -> None:
    mesh = read_geometry(_real(real_data_dir, "bowl.ply"))
    assert isinstance(mesh, TriangleMesh)
    assert mesh.vertices.shape == (2472, 3)
    assert mesh.faces.shape == (2872, 3)
    np.testing.assert_allclose(
        mesh.bounds, [[-0.0735, -0.0636, 0.0], [0.0735, 0.0636, 0.0472]], atol=1e-3
    )


@pytest.mark.real_data
def test_real_kitchen5(real_data_dir: Path) -> None:
    mesh = read_geometry(_real(real_data_dir, "kitchen5.ply"))
    assert isinstance(mesh, TriangleMesh)
    assert mesh.vertices.shape == (32_138, 3)
    assert mesh.faces.shape == (58_736, 3)
    np.testing.assert_allclose(mesh.bounds, [[0, 0, 0], [3.2051, 2.8702, 2.4517]], atol=1e-3)
    assert mesh.area == pytest.approx(144.79, rel=1e-2)


@pytest.mark.real_data
def test_real_kitchen5_sampling_and_stool_as_is(real_data_dir: Path) -> None:
    kitchen = load_points(
        _real(real_data_dir, "kitchen5.ply"), n_samples=10_000, rng=np.random.default_rng(0)
    )
    assert kitchen.points.shape == (10_000, 3)
    stool = load_points(
        _real(real_data_dir, "scene-stool.pcd"), n_samples=10, rng=None, min_points=1000
    )
    assert len(stool) == 263_826
