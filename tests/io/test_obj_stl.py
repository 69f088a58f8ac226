"""OBJ and STL reading and writing: corner forms, negative indices, binary detection, welding."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import FileFormatError, InputFileError, ShapeError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.io.formats.obj import read_obj, write_obj
from afford_sim.io.formats.stl import read_stl, write_stl


def _write(tmp_path: Path, content: str | bytes, name: str) -> Path:
    path = tmp_path / name
    path.write_bytes(content.encode("ascii") if isinstance(content, str) else content)
    return path


def _corners(mesh: TriangleMesh) -> np.ndarray:
    """(m, 3, 3) triangle corner coordinates: what welding must preserve."""
    return mesh.vertices[mesh.faces]


# --- OBJ ---------------------------------------------------------------------------------------

OBJ_TEXT = """# a unit square and a triangle, every corner form
mtllib scene.mtl
o square
v 0 0 0
v 1 0 0 0.5 0.5 0.5
v 1 1 0
v 0 1 0
vt 0 0
vn 0 0 1
usemtl red
s off
f 1/1/1 2/1/1 3//1 4
g tri
v 2 0 0
f -3 -4/1 -1//1
l 1 2
"""


def test_obj_corner_forms_negative_indices_and_fans(tmp_path: Path) -> None:
    mesh = read_obj(_write(tmp_path, OBJ_TEXT, "m.obj"))
    assert isinstance(mesh, TriangleMesh)
    assert mesh.vertices.shape == (5, 3)
    # with 5 vertices defined, -3 -4 -1 are vertices 3, 2 and 5 (1-based)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [2, 1, 4]])


@pytest.mark.parametrize("ext", [".obj", ".OBJ"])
def test_obj_round_trip_is_exact(tmp_path: Path, tetra_mesh: TriangleMesh, ext: str) -> None:
    path = tmp_path / f"m{ext}"
    write_obj(path, tetra_mesh)
    back = read_obj(path)
    assert isinstance(back, TriangleMesh)
    np.testing.assert_array_equal(back.vertices, tetra_mesh.vertices)  # float64, 17 digits
    np.testing.assert_array_equal(back.faces, tetra_mesh.faces)


def test_obj_without_faces_is_a_cloud(tmp_path: Path) -> None:
    cloud = read_obj(_write(tmp_path, "v 1 2 3\nv 4 5 6\n", "c.obj"))
    assert isinstance(cloud, PointCloud)
    np.testing.assert_array_equal(cloud.points, [[1, 2, 3], [4, 5, 6]])


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("v 0 0 0\nv 1 0 zero\n", r"line 2 \('v 1 0 zero'\): expected numbers"),
        ("v 0 0\n", r"line 1 .*expected 'v x y z', found 2 numbers"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", r"line 4 .*1-based vertex index, found 0"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", r"line 4 .*integer vertex index, found 'x'"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", r"line 4 .*at least 3 corners, found 2"),
        ("v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", r"line 3 .*reaches before the first"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n", r"line 5: .*in 1\.\.3, found 9"),
    ],
)
def test_obj_bad_lines_name_the_line(tmp_path: Path, text: str, pattern: str) -> None:
    with pytest.raises(FileFormatError, match=r"m\.obj: " + pattern):
        read_obj(_write(tmp_path, text, "m.obj"))


def test_obj_missing_empty_and_non_finite(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"gone\.obj: file not found"):
        read_obj(tmp_path / "gone.obj")
    with pytest.raises(InputFileError, match=r"e\.obj: expected at least one point, found 0") as e:
        read_obj(_write(tmp_path, "# nothing\nvt 0 0\n", "e.obj"))
    assert type(e.value) is InputFileError
    # a mesh refuses a non-finite vertex; a cloud (no faces) drops it
    with pytest.raises(FileFormatError, match=r"n\.obj: .*found 1 of 3 vertices with NaN"):
        read_obj(_write(tmp_path, "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "n.obj"))
    cloud = read_obj(_write(tmp_path, "v 0 0 0\nv nan 0 0\nv 1e400 0 0\nv 1 2 3\n", "c.obj"))
    assert isinstance(cloud, PointCloud)
    np.testing.assert_array_equal(cloud.points, [[0, 0, 0], [1, 2, 3]])
    with pytest.raises(FileFormatError, match=r"a\.obj: expected at least one point with finite"):
        read_obj(_write(tmp_path, "v nan 0 0\n", "a.obj"))


# --- STL ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("binary", [True, False])
def test_stl_round_trip(tmp_path: Path, tetra_mesh: TriangleMesh, binary: bool) -> None:
    path = tmp_path / "m.stl"
    write_stl(path, tetra_mesh, binary=binary)
    back = read_stl(path)
    assert len(back.vertices) == 4  # shared corners welded back together
    # binary STL stores float32; ASCII is written with 17 significant digits (exact float64)
    expected = _corners(tetra_mesh).astype(np.float32 if binary else np.float64)
    np.testing.assert_array_equal(_corners(back), expected)


def _binary_stl(triangles: np.ndarray, header: bytes = b"solid but actually binary") -> bytes:
    records = np.zeros(len(triangles), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    records["v"] = triangles
    return header.ljust(80, b"\x00") + struct.pack("<I", len(triangles)) + records.tobytes()


SQUARE = np.array([[[0, 0, 0], [1, 0, 0], [1, 1, 0]], [[0, 0, 0], [1, 1, 0], [0, 1, 0]]])


def test_stl_binary_detected_by_size_not_solid_prefix(tmp_path: Path) -> None:
    mesh = read_stl(_write(tmp_path, _binary_stl(SQUARE), "s.stl"))
    assert mesh.vertices.shape == (4, 3)  # 6 corners welded to 4 vertices
    np.testing.assert_array_equal(_corners(mesh), SQUARE)
    assert mesh.area == pytest.approx(1.0)


def test_stl_ascii_hand_written(tmp_path: Path) -> None:
    text = "solid sq\n"
    for tri in SQUARE:
        text += " facet normal 0 0 1\n  outer loop\n"
        text += "".join(f"   vertex {x} {y} {z}\n" for x, y, z in tri)
        text += "  endloop\n endfacet\n"
    text += "endsolid sq\n"
    mesh = read_stl(_write(tmp_path, text, "s.stl"))
    np.testing.assert_array_equal(_corners(mesh), SQUARE)


def test_stl_binary_truncated(tmp_path: Path) -> None:
    data = _binary_stl(SQUARE, header=b"binary")[:-30]
    with pytest.raises(
        FileFormatError,
        match=r"s\.stl: binary STL header declares 2 "
        r"triangles, expected .* = 184 bytes, found 154 bytes \(1 complete",
    ):
        read_stl(_write(tmp_path, data, "s.stl"))


def test_stl_too_short(tmp_path: Path) -> None:
    with pytest.raises(FileFormatError, match=r"s\.stl: expected a binary STL .*found 10 bytes"):
        read_stl(_write(tmp_path, b"\x01" * 10, "s.stl"))


def test_stl_ascii_truncated_facet(tmp_path: Path) -> None:
    text = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
    with pytest.raises(
        FileFormatError,
        match=r"s\.stl: truncated body: the facet opened on "
        r"line 2 .*found 2 of 3 vertices",
    ):
        read_stl(_write(tmp_path, text, "s.stl"))


def test_stl_ascii_bad_facet(tmp_path: Path) -> None:
    text = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\n"
    text += "endfacet\nendsolid x\n"
    with pytest.raises(FileFormatError, match=r"line 7: expected 3 vertices .* found 2"):
        read_stl(_write(tmp_path, text, "s.stl"))
    with pytest.raises(FileFormatError, match=r"line 4 .*expected numbers after 'vertex'"):
        read_stl(_write(tmp_path, text.replace("vertex 0 0 0", "vertex 0 O 0"), "s.stl"))


def test_stl_empty_and_non_finite(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"e\.stl: expected at least one point, found 0"):
        read_stl(_write(tmp_path, _binary_stl(np.zeros((0, 3, 3))), "e.stl"))
    bad = SQUARE.astype(float)
    bad[1, 2, 0] = np.inf
    with pytest.raises(FileFormatError, match=r"n\.stl: .*found 1 of 6 vertices with NaN"):
        read_stl(_write(tmp_path, _binary_stl(bad), "n.stl"))


def test_stl_missing_file_and_faceless_write(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"gone\.stl: file not found"):
        read_stl(tmp_path / "gone.stl")
    with pytest.raises(ShapeError, match="at least one triangle"):
        write_stl(tmp_path / "x.stl", TriangleMesh(np.zeros((3, 3))))
    assert not (tmp_path / "x.stl").exists()
