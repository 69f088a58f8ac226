"""NPZ point clouds: round trips with and without normals, single arrays, refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import FileFormatError, InputFileError
from afford_sim.geometry.mesh import PointCloud
from afford_sim.io.formats.npz import read_npz, write_npz


def test_round_trip_with_normals_is_exact(tmp_path: Path, cloud: PointCloud) -> None:
    path = tmp_path / "c.npz"
    write_npz(path, cloud)
    back = read_npz(path)
    np.testing.assert_array_equal(back.points, cloud.points)  # float64 stored: exact
    assert back.normals is not None and cloud.normals is not None
    np.testing.assert_array_equal(back.normals, cloud.normals)
    with np.load(path, allow_pickle=False) as archive:
        assert sorted(archive.files) == ["normals", "points"]


def test_round_trip_without_normals(tmp_path: Path, cloud: PointCloud) -> None:
    path = tmp_path / "c.npz"
    write_npz(path, PointCloud(cloud.points))
    back = read_npz(path)
    np.testing.assert_array_equal(back.points, cloud.points)
    assert back.normals is None


def test_single_array_under_any_name(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    np.savez(path, xyz=np.arange(6, dtype=np.float32).reshape(2, 3))
    np.testing.assert_array_equal(read_npz(path).points, [[0, 1, 2], [3, 4, 5]])


def test_integer_points_are_cast(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    np.savez(path, points=np.ones((4, 3), dtype=np.int16))
    assert read_npz(path).points.dtype == np.float64


def test_several_arrays_without_points(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    np.savez(path, a=np.zeros((2, 3)), b=np.zeros(4))
    with pytest.raises(
        FileFormatError,
        match=r"c\.npz: expected an array named 'points' .*"
        r"found a \(2, 3\), b \(4,\)",
    ):
        read_npz(path)


def test_wrong_shape(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    np.savez(path, points=np.zeros((5, 2)))
    with pytest.raises(
        FileFormatError,
        match=r"c\.npz: array 'points' has shape \(5, 2\), "
        r"expected \(n, 3\)",
    ):
        read_npz(path)


def test_normals_shape_mismatch(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    np.savez(path, points=np.zeros((5, 3)), normals=np.zeros((4, 3)))
    with pytest.raises(FileFormatError, match=r"'normals' has shape \(4, 3\), expected \(5, 3\)"):
        read_npz(path)


def test_object_arrays_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    points = np.empty(2, dtype=object)  # noqa: TID251 - building a hostile file on purpose
    points[:] = [[0, 0, 0], [1, 1, 1]]
    np.savez(path, points=points)
    with pytest.raises(
        FileFormatError,
        match=r"c\.npz: cannot read the archive .*pickles are "
        r"never loaded",
    ):
        read_npz(path)


def test_corrupt_archive(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    path.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(FileFormatError, match=r"c\.npz: cannot read the archive"):
        read_npz(path)


def test_missing_empty_and_non_finite(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"gone\.npz: file not found"):
        read_npz(tmp_path / "gone.npz")
    np.savez(tmp_path / "e.npz", points=np.zeros((0, 3)))
    with pytest.raises(InputFileError, match=r"e\.npz: expected at least one point, found 0") as e:
        read_npz(tmp_path / "e.npz")
    assert type(e.value) is InputFileError
    np.savez(tmp_path / "n.npz", points=np.array([[0, 0, np.nan], [1, 1, 1]]))
    with pytest.raises(FileFormatError, match=r"n\.npz: .*found 1 of 2 points with NaN"):
        read_npz(tmp_path / "n.npz")
