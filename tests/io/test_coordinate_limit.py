"""The coordinate limit at the load boundary: |x| <= 1e6 m unless ``allow_huge`` / --allow-huge.

Values up to 1e300 used to load and then crash scipy's cKDTree inside ``detect``, far from the
file. ``read_geometry`` and ``load_points`` now refuse them with the file, the count and the
remedy; ``allow_huge=True`` reads the file as it is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from afford_sim import cli
from afford_sim.errors import InputFileError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.io import load_points, read_geometry, write_mesh, write_points
from afford_sim.io.formats.load import MAX_COORDINATE_M
from afford_sim.io.formats.ply import write_ply


def _huge_cloud(tmp_path: Path, name: str = "huge.ply") -> Path:
    """Four points, three values beyond 1e6 m in two of them, stored as float64."""
    points = np.array([[0.0, 0.0, 0.0], [1e300, 0.0, -1e300], [2e6, 1.0, 1.0], [1e6, -1e6, 0.0]])
    path = tmp_path / name
    if name.endswith(".npz"):
        write_points(path, PointCloud(points))
    else:  # float64 PLY: 1e300 survives (float32 would make it inf)
        write_ply(path, PointCloud(points), precision="float64")
    return path


@pytest.mark.parametrize("name", ["huge.ply", "huge.npz"])
def test_huge_coordinates_are_refused_with_the_remedy(tmp_path: Path, name: str) -> None:
    path = _huge_cloud(tmp_path, name)
    with pytest.raises(
        InputFileError,
        match=r"huge\.(ply|npz): expected coordinates within \+-1e\+06 m, found 3 values beyond "
        r"it in 2 of 4 points .*pass --allow-huge \(CLI\) / allow_huge=True",
    ) as info:
        read_geometry(path)
    assert info.value.path == str(path)
    with pytest.raises(InputFileError, match="allow_huge=True"):
        load_points(path, n_samples=10, rng=None)


def test_allow_huge_reads_them_as_they_are(tmp_path: Path) -> None:
    path = _huge_cloud(tmp_path)
    cloud = read_geometry(path, allow_huge=True)
    assert isinstance(cloud, PointCloud)
    assert cloud.points[1, 0] == 1e300
    assert len(load_points(path, n_samples=10, rng=None, allow_huge=True)) == 4


def test_limit_is_inclusive_and_applies_to_mesh_vertices(tmp_path: Path) -> None:
    assert MAX_COORDINATE_M == 1e6
    edge = TriangleMesh(
        np.array([[0, 0, 0], [1e6, 0, 0], [0, -1e6, 0]], float), np.array([[0, 1, 2]])
    )
    write_mesh(tmp_path / "edge.obj", edge)
    assert isinstance(read_geometry(tmp_path / "edge.obj"), TriangleMesh)
    big = TriangleMesh(edge.vertices * 1.5, edge.faces)
    write_mesh(tmp_path / "big.obj", big)
    with pytest.raises(InputFileError, match=r"big\.obj: .*found 2 values beyond it in 2 of 3 "
                       r"vertices"):  # fmt: skip
        read_geometry(tmp_path / "big.obj")
    with pytest.raises(InputFileError, match=r"big\.obj: .*--allow-huge"):
        load_points(tmp_path / "big.obj", n_samples=10, rng=None)
    assert isinstance(read_geometry(tmp_path / "big.obj", allow_huge=True), TriangleMesh)


def test_cli_train_and_detect_take_allow_huge(tmp_path: Path) -> None:
    parser = cli._build_parser()
    train = ["train", "--affordance", "Place", "--object", "o.ply", "--scene", "s.ply",
             "--anchor", "0", "0", "0", "-o", "d.npz"]  # fmt: skip
    assert parser.parse_args(train).allow_huge is False
    assert parser.parse_args([*train, "--allow-huge"]).allow_huge is True
    detect = ["detect", "s.ply", "--descriptor", "d.npz", "-o", "o.json"]
    assert parser.parse_args(detect).allow_huge is False
    assert parser.parse_args([*detect, "--allow-huge"]).allow_huge is True


def test_cli_train_error_names_the_flag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _huge_cloud(tmp_path)
    out = str(tmp_path / "d.npz")
    code = cli.main(["train", "--affordance", "Place", "--object", str(path), "--scene",
                     str(path), "--anchor", "0", "0", "0", "-o", out, "-q"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
    assert str(path) in err and "--allow-huge" in err
