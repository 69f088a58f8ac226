"""PLY reading and writing: round trips, hand-written files, skipped elements and every error."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import ConfigError, FileFormatError, InputFileError, ShapeError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.io.formats.ply import read_ply, write_ply


def _write(tmp_path: Path, text: str, body: bytes = b"", name: str = "t.ply") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode("ascii") + body)
    return path


# --- round trips -------------------------------------------------------------------------------


@pytest.mark.parametrize("binary", [True, False])
def test_cloud_round_trip_float32(tmp_path: Path, cloud: PointCloud, binary: bool) -> None:
    path = tmp_path / "c.ply"
    write_ply(path, cloud, binary=binary)
    back = read_ply(path)
    assert isinstance(back, PointCloud)
    assert back.points.dtype == np.float64
    # float32 in the file: exact to the float32 values, 1e-7 relative to the originals
    np.testing.assert_array_equal(back.points, cloud.points.astype(np.float32))
    np.testing.assert_allclose(back.points, cloud.points, rtol=1e-7, atol=1e-7)
    if cloud.normals is None:
        assert back.normals is None
    else:  # written as nx ny nz (float32) and normalised on reading
        np.testing.assert_allclose(back.normals, cloud.normals, atol=1e-6)


@pytest.mark.parametrize("binary", [True, False])
def test_cloud_round_trip_float64_exact(tmp_path: Path, cloud: PointCloud, binary: bool) -> None:
    path = tmp_path / "c.ply"
    write_ply(path, cloud, binary=binary, precision="float64")
    back = read_ply(path)
    np.testing.assert_array_equal(back.points if isinstance(back, PointCloud) else 0, cloud.points)


@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_mesh_round_trip(
    tmp_path: Path, tetra_mesh: TriangleMesh, binary: bool, precision: str
) -> None:
    path = tmp_path / "m.ply"
    write_ply(path, tetra_mesh, binary=binary, precision=precision)  # type: ignore[arg-type]
    back = read_ply(path)
    assert isinstance(back, TriangleMesh)
    np.testing.assert_array_equal(back.faces, tetra_mesh.faces)
    np.testing.assert_array_equal(back.vertices, tetra_mesh.vertices.astype(precision))


def test_written_header_is_standard(tmp_path: Path, tetra_mesh: TriangleMesh) -> None:
    path = tmp_path / "m.ply"
    write_ply(path, tetra_mesh)
    head = path.read_bytes().split(b"end_header\n")[0].decode()
    assert "format binary_little_endian 1.0" in head
    assert "property float x" in head
    assert "element face 4" in head
    assert "property list uchar int vertex_indices" in head


# --- hand-written files ------------------------------------------------------------------------

ASCII_QUAD = """ply
format ascii 1.0
comment a unit square as one quad
element vertex 4
property float x
property float y
property float z
element face 1
property list uchar int vertex_indices
end_header
0 0 0
1 0 0
1 1 0
0 1 0
4 0 1 2 3
"""


def test_ascii_quad_becomes_two_triangles(tmp_path: Path) -> None:
    mesh = read_ply(_write(tmp_path, ASCII_QUAD))
    assert isinstance(mesh, TriangleMesh)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3]])
    assert mesh.area == pytest.approx(1.0)


def test_ascii_mixed_polygons_fan_in_order(tmp_path: Path) -> None:
    text = """ply
format ascii 1.0
element vertex 5
property double x
property double y
property double z
element face 2
property list uchar uint vertex_index
end_header
0 0 0
1 0 0
2 1 0
1 2 0
0 1 0
3 4 0 1
5 0 1 2 3 4
"""
    mesh = read_ply(_write(tmp_path, text))
    assert isinstance(mesh, TriangleMesh)
    np.testing.assert_array_equal(mesh.faces, [[4, 0, 1], [0, 1, 2], [0, 2, 3], [0, 3, 4]])


def test_ascii_extra_properties_any_order_and_unknown_elements(tmp_path: Path) -> None:
    text = """ply
format ascii 1.0
element camera 1
property list uchar float k
property uchar id
element vertex 2
property uchar red
property float nx
property double z
property float x
property short y
property uchar green
element material 2
property list ushort int ids
end_header
3 1.5 2.5 3.5 9
255 0.5 3.25 1.5 -2 17
0 0.5 6.5 4.5 7 18
2 1 2
0
"""
    cloud = read_ply(_write(tmp_path, text))
    assert isinstance(cloud, PointCloud)
    np.testing.assert_array_equal(cloud.points, [[1.5, -2, 3.25], [4.5, 7, 6.5]])


def test_big_endian_binary_via_struct(tmp_path: Path) -> None:
    header = """ply
format binary_big_endian 1.0
element vertex 3
property double x
property float y
property double z
property uchar alpha
element face 1
property list uint short vertex_index
end_header
"""
    body = b"".join(
        struct.pack(">dfdB", x, y, z, 7) for x, y, z in [(0, 0, 0), (1, 0, 0.5), (0, 2, 1)]
    )
    body += struct.pack(">I3h", 3, 0, 1, 2)
    mesh = read_ply(_write(tmp_path, header, body))
    assert isinstance(mesh, TriangleMesh)
    np.testing.assert_array_equal(mesh.vertices, [[0, 0, 0], [1, 0, 0.5], [0, 2, 1]])
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2]])


def test_binary_skips_unknown_elements_with_variable_lists(tmp_path: Path) -> None:
    header = """ply
format binary_little_endian 1.0
element tag 3
property uchar id
property list uchar float values
property list short uchar flags
element vertex 4
property float x
property float y
property float z
element face 2
property uchar kind
property list uchar int vertex_indices
element edge 2
property list uchar int ends
end_header
"""
    tags = struct.pack("<BB2fh", 1, 2, 0.5, 0.25, 0) + struct.pack("<BBh3B", 2, 0, 3, 1, 2, 3)
    tags += struct.pack("<BB1fh1B", 3, 1, 9.0, 1, 4)
    verts = struct.pack("<12f", 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0)
    faces = struct.pack("<BB4i", 9, 4, 0, 1, 2, 3) + struct.pack("<BB3i", 9, 3, 2, 3, 0)
    edges = struct.pack("<B2i", 2, 0, 1) + struct.pack("<B3i", 3, 0, 1, 2)
    mesh = read_ply(_write(tmp_path, header, tags + verts + faces + edges))
    assert isinstance(mesh, TriangleMesh)
    np.testing.assert_array_equal(mesh.vertices[:, :2], [[0, 0], [1, 0], [1, 1], [0, 1]])
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [2, 3, 0]])


def test_binary_skips_unknown_element_with_constant_lists(tmp_path: Path) -> None:
    header = """ply
format binary_little_endian 1.0
element normal_list 2
property list uchar float n
element vertex 1
property float x
property float y
property float z
end_header
"""
    body = struct.pack("<B3fB3f", 3, 1, 2, 3, 3, 4, 5, 6) + struct.pack("<3f", 7, 8, 9)
    cloud = read_ply(_write(tmp_path, header, body))
    np.testing.assert_array_equal(cloud.points if isinstance(cloud, PointCloud) else 0, [[7, 8, 9]])


def test_face_element_with_zero_faces_gives_a_cloud(tmp_path: Path) -> None:
    text = ASCII_QUAD.replace("element face 1", "element face 0").replace("4 0 1 2 3\n", "")
    assert isinstance(read_ply(_write(tmp_path, text)), PointCloud)


# --- errors ------------------------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"missing\.ply: file not found.*check the path"):
        read_ply(tmp_path / "missing.ply")


def test_truncated_header(tmp_path: Path) -> None:
    path = _write(tmp_path, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n")
    with pytest.raises(FileFormatError, match=r"t\.ply: truncated header.*'end_header'"):
        read_ply(path)


def test_not_a_ply_file(tmp_path: Path) -> None:
    with pytest.raises(FileFormatError, match=r"t\.ply: line 1: expected the magic word 'ply'"):
        read_ply(_write(tmp_path, "solid cube\n"))


@pytest.mark.parametrize(
    ("old", "new", "pattern"),
    [
        ("element vertex 4", "element vertex four", r"line 4 .*bad element line"),
        ("format ascii 1.0", "format binary_middle_endian 1.0", r"line 2 .*unknown format"),
        ("property float y", "property float128 y", r"line 6 .*unsupported property type"),
        ("property list uchar int", "property list float int", r"line 9 .*integer type"),
        ("comment a unit", "colour a unit", r"line 3 .*unknown header keyword"),
    ],
)
def test_corrupt_header_names_the_line(tmp_path: Path, old: str, new: str, pattern: str) -> None:
    with pytest.raises(FileFormatError, match=r"t\.ply: " + pattern):
        read_ply(_write(tmp_path, ASCII_QUAD.replace(old, new)))


def test_binary_body_truncated(tmp_path: Path) -> None:
    header = "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
    header += "property float y\nproperty float z\nend_header\n"
    body = struct.pack("<6f", 0, 0, 0, 1, 1, 1) + b"\x00\x00"
    with pytest.raises(
        FileFormatError,
        match=r"t\.ply: truncated body: expected 4 'vertex' "
        r"records .*found 2 complete records",
    ):
        read_ply(_write(tmp_path, header, body))


def test_binary_face_list_truncated(tmp_path: Path) -> None:
    header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
    header += "property float y\nproperty float z\nelement face 2\n"
    header += "property list uchar int vertex_indices\nend_header\n"
    body = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<B3i", 3, 0, 1, 2)
    body += struct.pack("<B2i", 3, 0, 1)
    with pytest.raises(FileFormatError, match=r"expected 2 'face' records .*found 1 complete"):
        read_ply(_write(tmp_path, header, body))


def test_ascii_body_truncated(tmp_path: Path) -> None:
    text = ASCII_QUAD.replace("0 1 0\n4 0 1 2 3\n", "")
    with pytest.raises(FileFormatError, match=r"expected 4 'vertex' records .*found 3 complete"):
        read_ply(_write(tmp_path, text))


def test_ascii_body_not_numbers(tmp_path: Path) -> None:
    text = ASCII_QUAD.replace("1 1 0\n", "1 one 0\n")
    with pytest.raises(FileFormatError, match=r"t\.ply: line 13: expected numbers, found 'one'"):
        read_ply(_write(tmp_path, text))


def test_non_finite_vertices(tmp_path: Path) -> None:
    text = ASCII_QUAD.replace("1 0 0\n", "nan 0 0\n").replace("1 1 0\n", "1 inf 0\n")
    with pytest.raises(
        FileFormatError,
        match=r"t\.ply: .*found 2 of 4 vertices with NaN or "
        r"infinite.*clean the file",
    ):
        read_ply(_write(tmp_path, text))


@pytest.mark.parametrize("binary", [True, False])
def test_cloud_drops_non_finite_points_with_their_normals(tmp_path: Path, binary: bool) -> None:
    points = np.array([[0, 0, 0], [np.nan, 0, 0], [1, 2, 3], [0, -np.inf, 0], [4, 5, 6]])
    normals = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0], [np.nan, 0, 0], [1, 0, 0]], float)
    text = "ply\nformat ascii 1.0\nelement vertex 5\n" + "".join(
        f"property float {a}\n" for a in ("x", "y", "z", "nx", "ny", "nz")
    )
    rows = np.concatenate([points, normals], axis=1)
    if binary:
        path = _write(tmp_path, text.replace("ascii", "binary_little_endian") + "end_header\n",
                      rows.astype("<f4").tobytes())  # fmt: skip
    else:
        body = "".join(" ".join(repr(v) for v in r) + "\n" for r in rows.tolist())
        path = _write(tmp_path, text + "end_header\n" + body)
    cloud = read_ply(path)
    assert isinstance(cloud, PointCloud) and cloud.normals is not None
    np.testing.assert_array_equal(cloud.points, points[[0, 2, 4]])
    np.testing.assert_array_equal(cloud.normals, normals[[0, 2, 4]])


def test_cloud_without_finite_point_is_refused(tmp_path: Path) -> None:
    text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
    text += "property float z\nend_header\nnan 0 0\n0 inf 0\n"
    with pytest.raises(FileFormatError, match=r"t\.ply: expected at least one point with finite"):
        read_ply(_write(tmp_path, text))


def test_missing_xyz_lists_fields_found(tmp_path: Path) -> None:
    text = ASCII_QUAD.replace("property float z", "property float w")
    with pytest.raises(FileFormatError, match=r"lacks properties z.*found x, y, w"):
        read_ply(_write(tmp_path, text))


def test_no_vertex_element(tmp_path: Path) -> None:
    text = "ply\nformat ascii 1.0\nelement point 1\nproperty float x\nend_header\n1\n"
    with pytest.raises(FileFormatError, match=r"expected a 'vertex' element, found .*point"):
        read_ply(_write(tmp_path, text))


def test_empty_cloud_is_refused(tmp_path: Path) -> None:
    text = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
    text += "property float z\nend_header\n"
    with pytest.raises(InputFileError, match=r"t\.ply: expected at least one point, found 0") as e:
        read_ply(_write(tmp_path, text))
    assert type(e.value) is InputFileError


def test_face_index_out_of_range(tmp_path: Path) -> None:
    text = ASCII_QUAD.replace("4 0 1 2 3", "3 0 1 4")
    with pytest.raises(FileFormatError, match=r"indices in \[0, 3\], found triangle 0"):
        read_ply(_write(tmp_path, text))


def test_face_without_index_list(tmp_path: Path) -> None:
    text = ASCII_QUAD.replace("vertex_indices", "corners")
    with pytest.raises(FileFormatError, match=r"no list property 'vertex_indices'.*found corners"):
        read_ply(_write(tmp_path, text))


def test_write_rejects_bad_precision(tmp_path: Path, cloud: PointCloud) -> None:
    with pytest.raises(ConfigError, match="precision"):
        write_ply(tmp_path / "c.ply", cloud, precision="float16")  # type: ignore[arg-type]
    assert not (tmp_path / "c.ply").exists()


def test_write_rejects_empty_cloud(tmp_path: Path) -> None:
    with pytest.raises(ShapeError, match="at least 1"):
        write_ply(tmp_path / "c.ply", PointCloud(np.zeros((0, 3))))


@pytest.mark.parametrize("binary", [True, False])
def test_cloud_normals_round_trip(tmp_path: Path, binary: bool) -> None:
    from afford_sim.geometry.mesh import PointCloud
    from afford_sim.io import read_geometry, write_points

    rng = np.random.default_rng(0)
    normals = rng.normal(size=(20, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    normals[3] = 0.0  # unknown stays unknown
    write_points(tmp_path / "n.ply", PointCloud(rng.random((20, 3)), normals), binary=binary)
    back = read_geometry(tmp_path / "n.ply")
    assert isinstance(back, PointCloud) and back.normals is not None
    assert np.allclose(back.normals, normals, atol=1e-6)


def test_non_finite_normals_are_refused(tmp_path: Path) -> None:
    from afford_sim.errors import FileFormatError
    from afford_sim.io import read_geometry

    text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
    text += "property float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
    text += "end_header\n0 0 0 0 0 1\n1 0 0 nan 0 1\n"
    (tmp_path / "bad.ply").write_text(text, encoding="ascii")
    with pytest.raises(FileFormatError, match="normals"):
        read_geometry(tmp_path / "bad.ply")
