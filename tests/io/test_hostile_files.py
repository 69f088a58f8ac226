"""Corrupt and malicious geometry files: typed errors, fast, without allocating what they declare.

Regressions of a fuzzing campaign: each file here raised an untyped exception (OverflowError,
ValueError, ...) or expanded to hundreds of megabytes before failing. Every reader must raise a
:class:`~afford_sim.errors.FileFormatError` naming the file, quickly, with a small peak memory.
"""

from __future__ import annotations

import struct
import tracemalloc
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import FileFormatError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.io import read_geometry
from afford_sim.io.formats.lzf import LZFError, lzf_decompress

PEAK_LIMIT_BYTES = 8 * 1024**2
"""Most a reader may allocate on the small hostile files below (they declare far more)."""


@pytest.fixture(scope="module", autouse=True)
def _lzf_decoder_loaded() -> None:
    """Load the compiled LZF decoder (numba, once per process) before any peak is traced: the
    limits below are on what a hostile file makes the readers allocate, not on the import."""
    assert lzf_decompress(bytes([0x00, 0x2A]), 1) == b"*"


@pytest.fixture
def peak_memory() -> Iterator[Callable[[], int]]:
    """Trace allocations during the test; call the fixture's value to read the peak (bytes)."""
    tracemalloc.start()
    try:
        yield lambda: tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _write(tmp_path: Path, name: str, content: str | bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(content.encode("ascii") if isinstance(content, str) else content)
    return path


def _raises_small(path: Path, pattern: str, peak: Callable[[], int]) -> FileFormatError:
    with pytest.raises(FileFormatError, match=pattern) as info:
        read_geometry(path)
    assert peak() < PEAK_LIMIT_BYTES
    assert info.value.path == str(path)
    assert str(path) in str(info.value)
    return info.value


# --- PLY ---------------------------------------------------------------------------------------

TRIANGLE_HEAD = (
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
    "0 0 0\n1 0 0\n0 1 0\n"
)


@pytest.mark.parametrize("count", ["inf", "nan", "-inf", "3.5", "-3"])
def test_ply_ascii_face_count_not_an_integer(tmp_path: Path, count: str) -> None:
    # `inf` raised OverflowError, `nan` ValueError (int() of a float token)
    path = _write(tmp_path, "t.ply", TRIANGLE_HEAD + f"{count} 0 1 2\n")
    with pytest.raises(
        FileFormatError, match=r"t\.ply: 'face' record 0: expected a non-negative integer list"
    ):
        read_geometry(path)


def test_ply_ascii_face_index_infinite(tmp_path: Path) -> None:
    path = _write(tmp_path, "t.ply", TRIANGLE_HEAD + "3 0 1 inf\n")
    with pytest.raises(FileFormatError, match=r"t\.ply: 'face' .*found a value beyond \+-2\^53"):
        read_geometry(path)


def test_ply_binary_list_length_2_31(tmp_path: Path, peak_memory: Callable[[], int]) -> None:
    # a uint list length >= 2^31 made numpy raise ValueError building the record dtype
    head = TRIANGLE_HEAD.split("end_header")[0].replace("ascii", "binary_little_endian")
    head = head.replace("list uchar int", "list uint int")
    body = np.zeros(9, "<f4").tobytes() + struct.pack("<I", 2**31) + bytes(12)
    path = _write(tmp_path, "t.ply", (head + "end_header\n").encode("ascii") + body)
    _raises_small(path, r"t\.ply: truncated body: expected 1 'face' records", peak_memory)


def test_ply_ascii_list_length_huge(tmp_path: Path, peak_memory: Callable[[], int]) -> None:
    path = _write(tmp_path, "t.ply", TRIANGLE_HEAD + "4000000000 0 1 2\n")
    _raises_small(path, r"t\.ply: truncated body: expected 1 'face' records", peak_memory)


@pytest.mark.parametrize("encoding", ["ascii", "binary_little_endian"])
def test_ply_huge_declared_vertex_count(
    tmp_path: Path, peak_memory: Callable[[], int], encoding: str
) -> None:
    head = (
        f"ply\nformat {encoding} 1.0\nelement vertex 100000000000000000000\nproperty float x\n"
        "property float y\nproperty float z\nend_header\n"
    )
    body = b"0 0 0\n" if encoding == "ascii" else bytes(12)
    path = _write(tmp_path, "t.ply", head.encode("ascii") + body)
    _raises_small(
        path,
        r"t\.ply: truncated body: expected 100000000000000000000 'vertex' records",
        peak_memory,
    )


@pytest.mark.parametrize("encoding", ["ascii", "binary_little_endian"])
def test_ply_element_without_properties_takes_no_room(
    tmp_path: Path, peak_memory: Callable[[], int], encoding: str
) -> None:
    # count 1e20 with no properties: ValueError (ascii) / OverflowError (binary) before
    head = (
        f"ply\nformat {encoding} 1.0\nelement marker 100000000000000000000\nelement vertex 2\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n"
    )
    pts = np.array([[1, 2, 3], [4, 5, 6]], dtype="<f4")
    body = b"1 2 3\n4 5 6\n" if encoding == "ascii" else pts.tobytes()
    cloud = read_geometry(_write(tmp_path, "t.ply", head.encode("ascii") + body))
    assert isinstance(cloud, PointCloud)
    np.testing.assert_array_equal(cloud.points, pts)
    assert peak_memory() < PEAK_LIMIT_BYTES


def test_ply_face_element_without_properties(tmp_path: Path) -> None:
    head = TRIANGLE_HEAD.replace("element face 1", "element face 100000000000000000000")
    head = head.replace("property list uchar int vertex_indices\n", "")
    with pytest.raises(FileFormatError, match=r"t\.ply: element 'face' .*no list property"):
        read_geometry(_write(tmp_path, "t.ply", head))


def test_ply_declared_size_over_memory_budget(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a file that holds what it declares, over a (shrunken) budget: refused before decoding
    monkeypatch.setattr("afford_sim.io._files.MEMORY_BUDGET_BYTES", 1000)
    for encoding in ("ascii", "binary_little_endian"):
        head = (
            f"ply\nformat {encoding} 1.0\nelement vertex 100\nproperty float x\nproperty float y"
            "\nproperty float z\nend_header\n"
        ).encode("ascii")
        body = b"0 0 0\n" * 100 if encoding == "ascii" else bytes(1200)
        with pytest.raises(
            FileFormatError,
            match=r"t\.ply: element 'vertex' \(header line 3\) of 100 records declares 2,400 "
            r"bytes, expected at most the readers' memory budget of 1,000 bytes",
        ):
            read_geometry(_write(tmp_path, "t.ply", head + body))


# --- OBJ ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("corner", "pattern"),
    [
        ("99999999999999999999", r"found '99999999999999999999', larger than any file"),
        ("9" * 5000, r"expected an integer vertex index"),  # int() digit limit: ValueError
        ("-99999999999999999999", r"relative index -99999999999999999999 reaches before"),
        ("1e5", r"expected an integer vertex index, found '1e5'"),
    ],
)
def test_obj_face_index_out_of_int64(tmp_path: Path, corner: str, pattern: str) -> None:
    # `f 1 2 99999999999999999999` raised OverflowError converting the index list to int64
    path = _write(tmp_path, "m.obj", f"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 {corner}\n")
    with pytest.raises(FileFormatError, match=r"m\.obj: line 4 .*" + pattern):
        read_geometry(path)


# --- PCD and LZF -------------------------------------------------------------------------------


def _pcd_head(width: int, height: int, data: str) -> bytes:
    return (
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {width * height}\n"
        f"DATA {data}\n"
    ).encode("ascii")


def _lzf_bomb(n_tokens: int) -> bytes:
    """One literal byte, then ``n_tokens`` back-references of 264 bytes at distance 1."""
    return bytes([0x00, 0x2A]) + bytes([0xE0, 0xFF, 0x00]) * n_tokens


def test_lzf_stops_at_the_declared_size(peak_memory: Callable[[], int]) -> None:
    bomb = _lzf_bomb(100_000)  # 300 kB expanding to 26 MB
    with pytest.raises(LZFError, match=r"decompresses past the declared 12 bytes"):
        lzf_decompress(bomb, 12)
    assert peak_memory() < 2 * len(bomb) + 64 * 1024
    with pytest.raises(LZFError, match=r"expected a non-negative decompressed size, found -1"):
        lzf_decompress(b"", -1)


def test_pcd_lzf_bomb_within_a_small_declared_size(
    tmp_path: Path, peak_memory: Callable[[], int]
) -> None:
    # declared 12 bytes (one point) but the stream expanded to 26 MB (264 MB in the campaign)
    stream = _lzf_bomb(100_000)
    body = struct.pack("<II", len(stream), 12) + stream
    path = _write(tmp_path, "b.pcd", _pcd_head(1, 1, "binary_compressed") + body)
    err = _raises_small(path, r"b\.pcd: corrupt binary_compressed body: ", peak_memory)
    assert "past the declared 12 bytes" in str(err)


def test_pcd_declared_size_over_memory_budget(
    tmp_path: Path, peak_memory: Callable[[], int]
) -> None:
    # 10^18 points: refused before decompressing or allocating anything
    n = 10**9
    body = struct.pack("<II", 3, 0xFFFFFFFF) + bytes(3)
    path = _write(tmp_path, "b.pcd", _pcd_head(n, n, "binary_compressed") + body)
    _raises_small(path, r"b\.pcd: POINTS 10+ \(x y z as float64\) declares .*memory budget",
                  peak_memory)  # fmt: skip


def test_pcd_uncompressed_size_over_shrunken_budget(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # x y z fit (10 * 24 bytes) but the 10 records of 92 bytes to decompress do not
    monkeypatch.setattr("afford_sim.io._files.MEMORY_BUDGET_BYTES", 500)
    head = _pcd_head(10, 1, "binary_compressed").replace(b"FIELDS x y z", b"FIELDS x y z pad")
    head = head.replace(b"SIZE 4 4 4", b"SIZE 4 4 4 8").replace(b"TYPE F F F", b"TYPE F F F F")
    head = head.replace(b"COUNT 1 1 1", b"COUNT 1 1 1 10")
    body = struct.pack("<II", 3, 920) + bytes(3)
    with pytest.raises(
        FileFormatError,
        match=r"b\.pcd: DATA binary_compressed of POINTS 10 \* 92 bytes \(uncompressed\) "
        r"declares 920 bytes, expected at most the readers' memory budget of 500 bytes",
    ):
        read_geometry(_write(tmp_path, "b.pcd", head + body))


# --- STL ---------------------------------------------------------------------------------------


def test_stl_binary_with_solid_header_and_wrong_count(tmp_path: Path) -> None:
    # a binary file whose 80-byte header starts with "solid" was parsed as ASCII, and ended in
    # a misleading "0 triangles" error
    tri = np.zeros(1, dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    data = b"solid exported".ljust(80, b" ") + struct.pack("<I", 10**6) + tri.tobytes()
    with pytest.raises(
        FileFormatError,
        match=r"s\.stl: binary STL header declares 1000000 triangles, expected 84 \+ 50 \* "
        r"1000000 = 50000084 bytes, found 134 bytes \(1 complete triangles\)",
    ):
        read_geometry(_write(tmp_path, "s.stl", data))


def test_stl_ascii_facet_opened_twice(tmp_path: Path) -> None:
    # four corners for one triangle: ValueError reshaping the welded indices
    text = (
        "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
        "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\n"
        "endfacet\nendsolid s\n"
    )
    with pytest.raises(
        FileFormatError, match=r"s\.stl: line 5: expected 'endfacet' for the facet opened on line 2"
    ):
        read_geometry(_write(tmp_path, "s.stl", text))


# --- valid files still read --------------------------------------------------------------------


def test_valid_small_files_still_read(tmp_path: Path) -> None:
    mesh = read_geometry(_write(tmp_path, "t.ply", TRIANGLE_HEAD + "3 0 1 2\n"))
    assert isinstance(mesh, TriangleMesh)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2]])
    obj = read_geometry(_write(tmp_path, "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -1\n"))
    assert isinstance(obj, TriangleMesh)
    np.testing.assert_array_equal(obj.faces, [[0, 1, 2]])


def test_ascii_body_read_in_chunks_keeps_line_numbers(tmp_path: Path) -> None:
    n = 200_000  # 2.8 MB: the body is split in several chunks
    head = (
        f"ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n"
    )
    rows = ["0.25 0.5 0.75"] * n
    assert len(read_geometry(_write(tmp_path, "t.ply", head + "\n".join(rows) + "\n"))) == n
    rows[150_000] = "0.25 bad 0.75"  # body line 150000 (0-based) after 7 header lines
    with pytest.raises(
        FileFormatError, match=r"t\.ply: line 150008: expected numbers, found 'bad'"
    ):
        read_geometry(_write(tmp_path, "t.ply", head + "\n".join(rows) + "\n"))
