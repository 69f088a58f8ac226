"""Bounded .npz / .npy reading: hostile archives raise FileFormatError before allocating."""

from __future__ import annotations

import io
import struct
import tracemalloc
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import afford_sim.io.formats._npy as npy_module
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import FileFormatError
from afford_sim.io.formats._npz_archive import open_npz
from afford_sim.io.formats.npz import read_npz
from afford_sim.io.project.tensor import read_tensor, write_tensor

SMALL_PEAK_BYTES = 4 * 1024**2
"""A hostile file must be refused with less than this allocated (tracemalloc peak)."""


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


def _header(text: str, data: bytes = bytes(48)) -> bytes:
    """A version-1.0 .npy with the header text given verbatim (padded as numpy pads)."""
    text = text + " " * ((64 - (10 + len(text) + 1) % 64) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text)) + text.encode("latin1") + data


def _declaring(shape: tuple[int, ...], data: bytes = bytes(48)) -> bytes:
    return _header(f"{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}", data)


def _zip(path: Path, members: dict[str, bytes], method: int = zipfile.ZIP_STORED) -> Path:
    with zipfile.ZipFile(path, "w", method) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _patch_entries(path: Path, *, method: int | None = None, flags: int | None = None) -> None:
    """Set the compression method or flag bits of every entry (local and central headers)."""
    data = bytearray(path.read_bytes())
    for signature, flag_at, method_at in ((b"PK\x03\x04", 6, 8), (b"PK\x01\x02", 8, 10)):
        i = data.find(signature)
        while i >= 0:
            if flags is not None:
                data[i + flag_at : i + flag_at + 2] = struct.pack("<H", flags)
            if method is not None:
                data[i + method_at : i + method_at + 2] = struct.pack("<H", method)
            i = data.find(signature, i + 4)
    path.write_bytes(bytes(data))


def _peak_while_refused(read: Callable[[], Any], match: str) -> int:
    tracemalloc.start()
    try:
        with pytest.raises(FileFormatError, match=match):
            read()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _zeros_member(path: Path, header: bytes, n_bytes: int) -> Path:
    """A deflated archive whose points.npy is ``header`` then ``n_bytes`` zeros, streamed."""
    with (
        zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf,
        zf.open("points.npy", "w", force_zip64=True) as fh,
    ):
        fh.write(header)
        chunk = bytes(1 << 20)
        while n_bytes:
            k = min(n_bytes, len(chunk))
            fh.write(chunk[:k])
            n_bytes -= k
    return path


# --- valid archives read exactly as np.load reads them ---------------------------------------


@pytest.mark.parametrize("save", [np.savez, np.savez_compressed])
def test_valid_archive_reads_like_np_load(tmp_path: Path, save: Callable[..., None]) -> None:
    arrays = {
        "points": np.random.default_rng(0).random((7, 3)),
        "fortran": np.asfortranarray(np.arange(12.0).reshape(3, 4)),
        "scalar": np.int64(8),
        "text": np.array('{"a": 1}'),
        "empty": np.zeros((0, 3), dtype=np.int64),
        "big_endian": np.arange(5, dtype=">f4"),
    }
    path = tmp_path / "a.npz"
    save(path, **arrays)
    with np.load(path, allow_pickle=False) as ref, open_npz(path, "remedy") as archive:
        assert archive.files == ref.files
        for key in ref.files:
            got, want = archive[key], ref[key]
            assert got.dtype == want.dtype and got.shape == want.shape, key
            assert got.flags.f_contiguous == want.flags.f_contiguous, key
            np.testing.assert_array_equal(got, want)


# --- lying headers and bombs ------------------------------------------------------------------


def test_header_declaring_more_than_the_member_holds_is_refused_without_allocating(
    tmp_path: Path,
) -> None:
    path = _zip(tmp_path / "c.npz", {"points.npy": _declaring((10**10, 3))})  # was MemoryError
    peak = _peak_while_refused(lambda: read_npz(path), r"declares shape \(10000000000, 3\)")
    assert peak < SMALL_PEAK_BYTES


def test_bare_npy_declaring_more_than_the_file_holds_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "c.npy"
    path.write_bytes(_declaring((10**10, 3)))
    peak = _peak_while_refused(lambda: read_npz(path), r"c\.npy: .*declares shape")
    assert peak < SMALL_PEAK_BYTES


def test_zip_bomb_over_the_budget_is_refused_before_decompressing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    n_rows = 5_000_000  # 120 MB of zeros in a ~117 KB file
    header = _npy(np.zeros((n_rows, 3)))[:128]
    path = _zeros_member(tmp_path / "bomb.npz", header, n_rows * 24)
    assert path.stat().st_size < 200_000
    monkeypatch.setattr(npy_module, "NPZ_MEMORY_BUDGET_BYTES", 64 * 1024**2)
    peak = _peak_while_refused(lambda: read_npz(path), r"bomb\.npz: .*memory budget")
    assert peak < SMALL_PEAK_BYTES


def test_member_larger_than_its_header_declares_is_refused_before_decompressing(
    tmp_path: Path,
) -> None:
    header = _npy(np.zeros((2, 3)))[:128]  # declares 48 bytes of data, 120 MB follow
    path = _zeros_member(tmp_path / "bomb.npz", header, 120 * 1024**2)
    peak = _peak_while_refused(lambda: read_npz(path), r"declares shape \(2, 3\)")
    assert peak < SMALL_PEAK_BYTES


def test_single_array_over_the_budget_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "c.npz"
    np.savez(path, points=np.zeros((1000, 3)))
    monkeypatch.setattr(npy_module, "NPZ_MEMORY_BUDGET_BYTES", 1000)
    with pytest.raises(FileFormatError, match="memory budget") as err:
        read_npz(path)
    assert err.value.path == str(path)


# --- zip directory faults ---------------------------------------------------------------------


def test_unsupported_compression_method_is_refused(tmp_path: Path) -> None:
    path = _zip(tmp_path / "c.npz", {"points.npy": _npy(np.zeros((2, 3)))})
    _patch_entries(path, method=99)  # AES; zipfile raised NotImplementedError
    with pytest.raises(FileFormatError, match=r"compression method 99, expected stored"):
        read_npz(path)


def test_encrypted_member_is_refused(tmp_path: Path) -> None:
    path = _zip(tmp_path / "c.npz", {"points.npy": _npy(np.zeros((2, 3)))})
    _patch_entries(path, flags=0x1)  # zipfile raised RuntimeError: password required
    with pytest.raises(FileFormatError, match=r"'points\.npy' is encrypted"):
        read_npz(path)


def test_member_that_is_not_npy_is_refused(tmp_path: Path) -> None:
    members = {"points.npy": _npy(np.zeros((2, 3))), "readme.txt": b"hello"}
    path = _zip(tmp_path / "c.npz", members)
    with pytest.raises(FileFormatError, match=r"only \.npy members.*'readme\.txt'"):
        read_npz(path)


def test_duplicate_member_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    with zipfile.ZipFile(path, "w") as zf, pytest.warns(UserWarning, match="Duplicate"):
        zf.writestr("points.npy", _npy(np.zeros((2, 3))))
        zf.writestr("points.npy", _npy(np.ones((2, 3))))
    with pytest.raises(FileFormatError, match="appears twice"):
        read_npz(path)


def test_corrupt_deflate_stream_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    np.savez_compressed(path, points=np.random.default_rng(0).random((500, 3)))
    data = bytearray(path.read_bytes())
    for i in range(200, 260):
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))
    with pytest.raises(FileFormatError, match=r"c\.npz: cannot read the archive"):
        read_npz(path)


# --- broken .npy headers ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    [
        "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3 }",  # tokenize.TokenError
        "'''",  # tokenize.TokenError
        "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), 'x': 1}",
        "{'descr': 'zz9', 'fortran_order': False, 'shape': (2, 3)}",
        "[1, 2]",
        "(" * 3000 + ")" * 3000,
        "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), **x}",
    ],
)
def test_broken_npy_header_is_refused(tmp_path: Path, text: str) -> None:
    path = _zip(tmp_path / "c.npz", {"points.npy": _header(text)})
    with pytest.raises(FileFormatError, match="broken") as err:
        read_npz(path)
    assert str(path) in str(err.value) and err.value.path == str(path)


def test_object_dtype_in_a_structured_header_is_refused(tmp_path: Path) -> None:
    text = "{'descr': [('a', '|O')], 'fortran_order': False, 'shape': (6,)}"
    path = _zip(tmp_path / "c.npz", {"points.npy": _header(text)})
    with pytest.raises(FileFormatError, match="unpickling"):
        read_npz(path)


def test_npy_format_version_3_is_refused(tmp_path: Path) -> None:
    data = bytearray(_npy(np.zeros((2, 3))))
    data[6:8] = b"\x03\x00"
    path = _zip(tmp_path / "c.npz", {"points.npy": bytes(data)})
    with pytest.raises(FileFormatError, match=r"version 1\.0 or 2\.0, found \(3, 0\)"):
        read_npz(path)


# --- the same checks guard descriptor files ---------------------------------------------------


def _replace_member(path: Path, name: str, data: bytes) -> Path:
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    members[name] = data
    return _zip(path.with_name("edited.npz"), members, zipfile.ZIP_DEFLATED)


@pytest.fixture
def tensor_file(tmp_path: Path, place_bowl_tensor: InteractionTensor) -> Path:
    path = tmp_path / "t.npz"
    write_tensor(path, place_bowl_tensor)
    return path


def test_descriptor_with_a_lying_header_is_refused_without_allocating(tensor_file: Path) -> None:
    bad = _replace_member(tensor_file, "field_points.npy", _declaring((10**10, 3)))
    peak = _peak_while_refused(lambda: read_tensor(bad), r"field_points\.npy.*declares shape")
    assert peak < SMALL_PEAK_BYTES


def test_descriptor_with_a_corrupt_meta_member_is_refused(tensor_file: Path) -> None:
    with zipfile.ZipFile(tensor_file) as zf:
        info = zf.getinfo("meta.npy")
    data = bytearray(tensor_file.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 4
    for i in range(start, start + 40):  # inside meta's deflate stream: zlib.error or bad CRC
        data[i] ^= 0xFF
    tensor_file.write_bytes(bytes(data))
    with pytest.raises(FileFormatError, match=r"member 'meta\.npy'") as err:
        read_tensor(tensor_file)
    assert err.value.path == str(tensor_file)


def test_descriptor_zip_bomb_is_refused(tensor_file: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(npy_module, "NPZ_MEMORY_BUDGET_BYTES", 1024)
    with pytest.raises(FileFormatError, match=r"t\.npz: cannot read as an \.npz descriptor"):
        read_tensor(tensor_file)
