"""PCD reading and writing: the three encodings, PCL's quirks, LZF bodies and every error."""

from __future__ import annotations

import logging
import struct
from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import ConfigError, FileFormatError, InputFileError
from afford_sim.geometry.mesh import PointCloud
from afford_sim.io.formats.lzf import lzf_compress, lzf_decompress
from afford_sim.io.formats.pcd import read_pcd, write_pcd


def _header(
    n: int,
    data: str,
    fields: str = "x y z",
    size: str = "4 4 4",
    type_: str = "F F F",
    count: str | None = "1 1 1",
    version: str = "0.7",
) -> str:
    lines = [
        f"# .PCD v{version} - Point Cloud Data file format",
        f"VERSION {version}",
        f"FIELDS {fields}",
        f"SIZE {size}",
        f"TYPE {type_}",
    ]
    if count is not None:
        lines.append(f"COUNT {count}")
    lines += [f"WIDTH {n}", "HEIGHT 1"]
    if version == "0.7":
        lines.append("VIEWPOINT 0 0 0 1 0 0 0")
    lines += [f"POINTS {n}", f"DATA {data}"]
    return "\n".join(lines) + "\n"


def _write(tmp_path: Path, header: str, body: bytes = b"", name: str = "t.pcd") -> Path:
    path = tmp_path / name
    path.write_bytes(header.encode("ascii") + body)
    return path


# a record with a COUNT>1 field before x, an rgb field, a '_' padding field and normals after
RICH = {
    "fields": "intensity fpfh x rgb _ y z normal_x",
    "size": "2 4 4 4 1 4 8 4",
    "type_": "U F F U I F F F",
    "count": "1 3 1 1 4 1 1 1",
}
RICH_DTYPE = np.dtype(
    [
        ("intensity", "<u2"),
        ("fpfh", "<f4", (3,)),
        ("x", "<f4"),
        ("rgb", "<u4"),
        ("pad", "<i1", (4,)),
        ("y", "<f4"),
        ("z", "<f8"),
        ("normal_x", "<f4"),
    ]
)


def _rich_records(n: int) -> np.ndarray:
    rng = np.random.default_rng(3)
    rec = np.zeros(n, dtype=RICH_DTYPE)
    rec["intensity"] = rng.integers(0, 60000, n)
    rec["fpfh"] = rng.normal(size=(n, 3))
    rec["x"], rec["y"], rec["z"] = rng.normal(size=(3, n))
    rec["rgb"] = rng.integers(0, 2**32 - 1, n)
    rec["pad"] = -1
    rec["normal_x"] = np.nan  # ignored fields may hold anything
    return rec


def _rich_xyz(rec: np.ndarray) -> np.ndarray:
    return np.stack([rec["x"], rec["y"], rec["z"]], axis=1).astype(np.float64)


# --- round trips -------------------------------------------------------------------------------


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_round_trip_float32(tmp_path: Path, cloud: PointCloud, encoding: str) -> None:
    path = tmp_path / "c.pcd"
    write_pcd(path, cloud, encoding=encoding)  # type: ignore[arg-type]
    back = read_pcd(path)
    assert path.read_bytes().split(b"DATA ")[1].startswith(encoding.encode())
    # x y z are float32 in the file: exact to the float32 values
    np.testing.assert_array_equal(back.points, cloud.points.astype(np.float32))
    np.testing.assert_allclose(back.points, cloud.points, rtol=1e-7, atol=1e-7)


def test_compressed_round_trip_larger_cloud(tmp_path: Path) -> None:
    rng = np.random.default_rng(11)
    points = np.round(rng.uniform(-1, 1, size=(3000, 3)), 2)  # repetitive bytes: real matches
    path = tmp_path / "c.pcd"
    write_pcd(path, PointCloud(points), encoding="binary_compressed")
    size = path.stat().st_size
    assert size < 3000 * 12  # it did compress
    np.testing.assert_array_equal(read_pcd(path).points, points.astype(np.float32))


def test_binary_with_pcl_trailing_padding(tmp_path: Path) -> None:
    pts = np.array([[1, 2, 3], [4, 5, 6]], dtype="<f4")
    path = _write(tmp_path, _header(2, "binary"), pts.tobytes() + b"\x00" * 4093)
    np.testing.assert_array_equal(read_pcd(path).points, pts)


def test_binary_rich_fields_and_counts(tmp_path: Path) -> None:
    rec = _rich_records(20)
    path = _write(tmp_path, _header(20, "binary", **RICH), rec.tobytes() + b"\x00" * 100)
    np.testing.assert_array_equal(read_pcd(path).points, _rich_xyz(rec))


def test_compressed_rich_fields_are_structure_of_arrays(tmp_path: Path) -> None:
    rec = _rich_records(20)
    soa = b"".join(np.ascontiguousarray(rec[name]).tobytes() for name in RICH_DTYPE.names or ())
    stream = lzf_compress(soa)
    body = struct.pack("<II", len(stream), len(soa)) + stream + b"\x00" * 7
    path = _write(tmp_path, _header(20, "binary_compressed", **RICH), body)
    np.testing.assert_array_equal(read_pcd(path).points, _rich_xyz(rec))


def test_compressed_hand_built_lzf_stream(tmp_path: Path) -> None:
    # points (1, 1, 2), (1, 1, 2), (1, 1, 3) as x x x | y y y | z z z float32 (1.0 = 00 00 80 3f)
    one, two, three = (struct.pack("<f", v) for v in (1.0, 2.0, 3.0))
    stream = bytes([0x03]) + one  # literal run of 4 bytes: x0
    stream += bytes([0x40, 0x03])  # back-reference, len (2) + 2 = 4, distance 3 + 1 = 4: x1
    # x2 y0 y1 y2: 16 bytes copied from 4 back (overlapping), the extended form:
    # ctrl 0xE0 -> len 7, + extra byte 7 = 14, + 2 = 16; distance (0 << 8) + 3 + 1 = 4
    stream += bytes([0xE0, 0x07, 0x03])
    stream += bytes([0x03]) + two + bytes([0x40, 0x03])  # z0 literal, z1 back-reference
    stream += bytes([0x03]) + three  # z2 literal
    expected_soa = one * 6 + two * 2 + three
    body = struct.pack("<II", len(stream), len(expected_soa)) + stream
    path = _write(tmp_path, _header(3, "binary_compressed"), body)
    np.testing.assert_array_equal(read_pcd(path).points, [[1, 1, 2], [1, 1, 2], [1, 1, 3]])


def test_ascii_rich_fields(tmp_path: Path) -> None:
    header = _header(
        2, "ascii", fields="rgb x n y z", size="4 4 4 4 4", type_="U F F F F", count="1 1 3 1 1"
    )
    body = b"4294967295 0.5 1 2 3 -1.25 2\n\n12 1e-3 0 0 0 2 nan5\n"
    with pytest.raises(
        FileFormatError, match=r"t\.pcd: line 14: expected 7 numbers \(sum of COUNT\), found 8"
    ):
        read_pcd(_write(tmp_path, header, body.replace(b"nan5", b"3 4")))
    path = _write(tmp_path, header, body.replace(b"nan5", b"3"))
    np.testing.assert_allclose(read_pcd(path).points, [[0.5, -1.25, 2], [1e-3, 2, 3]], rtol=1e-7)


def test_version_06_header_without_viewpoint_or_count(tmp_path: Path) -> None:
    header = _header(1, "ascii", version="0.6", count=None)
    assert "VIEWPOINT" not in header
    np.testing.assert_array_equal(
        read_pcd(_write(tmp_path, header, b"1 2 3\n")).points, [[1, 2, 3]]
    )


# --- errors ------------------------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"nope\.pcd: file not found.*check the path"):
        read_pcd(tmp_path / "nope.pcd")


def test_truncated_header_without_data_line(tmp_path: Path) -> None:
    header = _header(3, "binary").split("DATA")[0]
    with pytest.raises(FileFormatError, match=r"t\.pcd: truncated header: expected a 'DATA"):
        read_pcd(_write(tmp_path, header))


@pytest.mark.parametrize(
    ("old", "new", "pattern"),
    [
        ("WIDTH 3", "WIDTH three", r"line 7 \('WIDTH three'\): expected non-negative integers"),
        ("SIZE 4 4 4", "SIZE 4 4 x", r"line 4 .*bad number"),
        ("DATA binary", "DATA binary_lz4", r"line 11 .*unknown DATA encoding"),
        ("TYPE F F F", "TYPE F F Q", r"line 5 .*unsupported field type Q"),
        ("SIZE 4 4 4", "SIZE 4 4 2", r"line 5 .*unsupported field type F of size 2"),
        ("COUNT 1 1 1", "COUNT 1 1", r"line 6 .*expected 3 values, found 2"),
        ("POINTS 3", "POINTS 4", r"line 10 .*expected POINTS = WIDTH \* HEIGHT"),
        ("VIEWPOINT 0 0 0 1 0 0 0", "VIEWPOINT 0 0 0", r"line 9 .*expected 7 numbers"),
    ],
)
def test_corrupt_header_names_the_line(tmp_path: Path, old: str, new: str, pattern: str) -> None:
    header = _header(3, "binary").replace(old, new)
    with pytest.raises(FileFormatError, match=r"t\.pcd: " + pattern):
        read_pcd(_write(tmp_path, header, b"\x00" * 36))


def test_missing_required_header_line(tmp_path: Path) -> None:
    header = _header(3, "binary").replace("TYPE F F F\n", "")
    with pytest.raises(FileFormatError, match=r"t\.pcd: header has no TYPE line"):
        read_pcd(_write(tmp_path, header, b"\x00" * 36))


def test_binary_body_truncated(tmp_path: Path) -> None:
    path = _write(tmp_path, _header(10, "binary"), b"\x00" * 60)
    with pytest.raises(
        FileFormatError,
        match=r"t\.pcd: truncated body: expected 10 points "
        r"\(120 bytes of DATA binary\), found 60 bytes",
    ):
        read_pcd(path)


def test_ascii_body_truncated(tmp_path: Path) -> None:
    path = _write(tmp_path, _header(3, "ascii"), b"0 0 0\n1 1 1\n")
    with pytest.raises(FileFormatError, match=r"expected 3 points \(3 rows .*found 2 rows"):
        read_pcd(path)


def test_compressed_body_truncated(tmp_path: Path) -> None:
    raw = np.arange(30, dtype="<f4").tobytes()
    stream = lzf_compress(raw)
    body = struct.pack("<II", len(stream), len(raw)) + stream[:-5]
    with pytest.raises(
        FileFormatError,
        match=rf"expected 10 points \({len(stream)} compressed "
        rf"bytes .*found {len(stream) - 5} compressed bytes",
    ):
        read_pcd(_write(tmp_path, _header(10, "binary_compressed"), body))


def test_compressed_corrupt_stream(tmp_path: Path) -> None:
    stream = bytes([0x40, 0x10]) + b"\x00" * 10  # back-reference before any output
    body = struct.pack("<II", len(stream), 12) + stream
    with pytest.raises(FileFormatError, match=r"t\.pcd: corrupt binary_compressed body: LZF"):
        read_pcd(_write(tmp_path, _header(1, "binary_compressed"), body))


def test_compressed_size_mismatch(tmp_path: Path) -> None:
    body = struct.pack("<II", 2, 99) + b"\x00\x00"
    with pytest.raises(FileFormatError, match=r"gives 99 uncompressed bytes, expected .* = 12"):
        read_pcd(_write(tmp_path, _header(1, "binary_compressed"), body))


def test_missing_xyz_lists_fields_found(tmp_path: Path) -> None:
    header = _header(1, "ascii", fields="x y rgb")
    with pytest.raises(FileFormatError, match=r"found FIELDS x y rgb \(missing z\)"):
        read_pcd(_write(tmp_path, header, b"1 2 3\n"))


def test_non_finite_points_are_dropped(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    pts = np.array([[1, 2, 3], [np.nan, 0, 0], [0, np.inf, 0], [4, 5, 6]], dtype="<f4")
    path = _write(tmp_path, _header(4, "binary"), pts.tobytes())
    with caplog.at_level(logging.INFO, logger="afford_sim.io"):
        cloud = read_pcd(path)
    np.testing.assert_array_equal(cloud.points, [[1, 2, 3], [4, 5, 6]])
    assert "t.pcd: dropped 2 of 4 points with NaN or infinite coordinates" in caplog.text


def test_no_finite_point_is_refused(tmp_path: Path) -> None:
    pts = np.full((3, 3), np.nan, dtype="<f4")
    path = _write(tmp_path, _header(3, "binary"), pts.tobytes())
    with pytest.raises(
        FileFormatError,
        match=r"t\.pcd: expected at least one point with finite coordinates, found 3 of 3 "
        r"points with NaN or infinite x/y/z",
    ):
        read_pcd(path)


def _organized(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """A PCL-style organised capture: label x y z rgba, NaN x y z where a pixel has no depth."""
    rng = np.random.default_rng(9)
    n = width * height
    rec = np.zeros(n, dtype=[("label", "<u4"), ("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
                             ("rgba", "<u4")])  # fmt: skip
    rec["label"] = rng.integers(0, 5, n)
    rec["x"], rec["y"], rec["z"] = rng.uniform(-1, 1, (3, n))
    rec["rgba"] = rng.integers(0, 2**32 - 1, n)
    no_depth = rng.random(n) < 0.3
    no_depth[:2] = True  # first pixels, as at an image border
    for axis in "xyz":
        rec[axis][no_depth] = np.nan
    return rec, no_depth


ORGANIZED = {"fields": "label x y z rgba", "size": "4 4 4 4 4", "type_": "U F F F U",
             "count": "1 1 1 1 1"}  # fmt: skip


def _organized_header(width: int, height: int, data: str) -> str:
    header = _header(width * height, data, **ORGANIZED)
    return header.replace(f"WIDTH {width * height}\nHEIGHT 1", f"WIDTH {width}\nHEIGHT {height}")


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_organized_capture_drops_pixels_without_depth(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, encoding: str
) -> None:
    # refused before with "expected finite coordinates, found ... points with NaN"
    width, height = 8, 6
    rec, no_depth = _organized(width, height)
    if encoding == "ascii":
        rows = [" ".join(repr(v) for v in row) for row in rec.tolist()]  # nan as "nan"
        body = ("\n".join(rows) + "\n").encode("ascii")
    elif encoding == "binary":
        body = rec.tobytes()
    else:
        soa = b"".join(np.ascontiguousarray(rec[f]).tobytes() for f in rec.dtype.names or ())
        stream = lzf_compress(soa)
        body = struct.pack("<II", len(stream), len(soa)) + stream
    path = _write(tmp_path, _organized_header(width, height, encoding), body)
    with caplog.at_level(logging.INFO, logger="afford_sim.io"):
        cloud = read_pcd(path)
    keep = ~no_depth
    assert len(cloud) == int(keep.sum()) < width * height
    expected = np.stack([rec["x"], rec["y"], rec["z"]], axis=1)[keep].astype(np.float64)
    np.testing.assert_array_equal(cloud.points, expected)  # file order kept
    assert f"dropped {int(no_depth.sum())} of {width * height} points" in caplog.text


def test_empty_cloud_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"t\.pcd: expected at least one point, found 0") as e:
        read_pcd(_write(tmp_path, _header(0, "binary")))
    assert type(e.value) is InputFileError


def test_write_rejects_unknown_encoding(tmp_path: Path, cloud: PointCloud) -> None:
    with pytest.raises(ConfigError, match="encoding"):
        write_pcd(tmp_path / "c.pcd", cloud, encoding="lz4")  # type: ignore[arg-type]


# --- real data ---------------------------------------------------------------------------------


@pytest.mark.real_data
def test_scene_stool(real_data_dir: Path) -> None:
    path = real_data_dir / "scene-stool.pcd"
    if not path.exists():
        pytest.skip(f"{path} is absent")
    cloud = read_pcd(path)
    assert len(cloud) == 263_826
    lo, hi = cloud.points.min(axis=0), cloud.points.max(axis=0)
    np.testing.assert_allclose(lo, [-0.3028, -0.1238, -0.1796], atol=1e-3)
    np.testing.assert_allclose(hi, [0.3471, 0.5261, 0.2144], atol=1e-3)
    np.testing.assert_allclose(cloud.points[242171], [0.0364, 0.0637, 0.2144], atol=1e-3)


@pytest.mark.real_data
def test_real_organized_capture_learn3(real_data_dir: Path) -> None:
    # PCL's learn3.pcd: 640 x 480 organised capture, NaN x y z where the sensor saw no depth
    path = real_data_dir / "sensor" / "learn3.pcd"
    if not path.exists():
        pytest.skip(f"{path} is absent (PCL's test data, in shared/data/real/sensor/)")
    cloud = read_pcd(path)
    # the finite rows, decoded here without the reader: label x y z rgba, structure of arrays
    data = path.read_bytes()
    start = data.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    compressed, size = struct.unpack_from("<II", data, start)
    raw = lzf_decompress(data[start + 8 : start + 8 + compressed], size)
    n = 640 * 480
    xyz = np.frombuffer(raw, "<f4", 3 * n, 4 * n).reshape(3, n).T
    finite = np.isfinite(xyz).all(axis=1)
    assert len(cloud) == int(finite.sum()) == 206_139
    np.testing.assert_array_equal(cloud.points, xyz[finite].astype(np.float64))
