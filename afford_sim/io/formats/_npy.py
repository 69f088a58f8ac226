"""Bounded reading of one ``.npy`` array: parse its header, check the size, then read.

``np.load`` allocates whatever shape an ``.npy`` header declares (a header declaring
``(10**10, 3)`` over 48 bytes of data raises :class:`MemoryError`) and lets the header parser's
:class:`tokenize.TokenError` or :class:`SyntaxError` escape. Here the header is parsed first
(format 1.0 or 2.0, no object dtype, non-negative dimensions), and its ``shape x itemsize`` must
equal the data bytes actually stored (the file size, or an ``.npz`` member's size from the zip
directory) and fit :data:`NPZ_MEMORY_BUDGET_BYTES` before anything is allocated. A consistent
array reads exactly as ``np.load(..., allow_pickle=False)`` reads it.
:mod:`afford_sim.io.formats._npz_archive` applies the same checks to every member of an archive.
"""

from __future__ import annotations

import math
import struct
import tokenize
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from afford_sim.errors import FileFormatError
from afford_sim.io._files import MEMORY_BUDGET_BYTES

__all__ = [
    "NPZ_MEMORY_BUDGET_BYTES",
    "READ_ERRORS",
    "NpyHeader",
    "budget_bytes",
    "check_npy_size",
    "describe_bytes",
    "is_npy_file",
    "read_npy",
    "read_npy_header",
]

NPZ_MEMORY_BUDGET_BYTES = MEMORY_BUDGET_BYTES
"""Most bytes of array data one ``.npz`` (all members) or ``.npy`` file may declare (2 GiB).

Checked before anything is decompressed or allocated. A point cloud of 89 million float64
points fits; for larger data, subsample it or split it over several files.
"""

_NPY_MAGIC = b"\x93NUMPY"
READ_ERRORS = (
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    zlib.error,
    struct.error,
    OSError,
    EOFError,
    ValueError,
    OverflowError,
    RuntimeError,  # zipfile: encrypted member, NotImplementedError for an unknown method
)
"""What zipfile, zlib and numpy raise on a corrupt file or archive (reading, not our checks)."""
_HEADER_ERRORS = (
    *READ_ERRORS,
    TypeError,
    KeyError,
    SyntaxError,
    RecursionError,
    tokenize.TokenError,
)
"""What numpy's ``.npy`` header parser raises on a broken header."""


def budget_bytes() -> int:
    """Return :data:`NPZ_MEMORY_BUDGET_BYTES`, read at call time (tests lower it)."""
    return int(NPZ_MEMORY_BUDGET_BYTES)


def describe_bytes(n: int) -> str:
    """Return ``n`` bytes for a message: ``"48 bytes"`` or ``"114.4 MiB"``."""
    return f"{n / 1024**2:.1f} MiB" if n >= 1024**2 else f"{n} bytes"


@dataclass(frozen=True)
class NpyHeader:
    """The parsed header of one ``.npy`` array.

    Attributes
    ----------
    shape : tuple of int
        Declared shape.
    fortran_order : bool
        Column-major data.
    dtype : numpy.dtype
        Declared dtype (never an object dtype).
    offset : int
        Bytes before the data (magic, version, header).
    """

    shape: tuple[int, ...]
    fortran_order: bool
    dtype: np.dtype[Any]
    offset: int

    @property
    def nbytes(self) -> int:
        """Bytes of data the header declares (exact, no overflow)."""
        return math.prod(self.shape) * self.dtype.itemsize


def read_npy_header(fp: IO[bytes], where: str, path: str, remedy: str) -> NpyHeader:
    """Parse the ``.npy`` header at the start of ``fp`` without reading any data.

    Parameters
    ----------
    fp : binary file object
        Positioned at the start of the ``.npy`` bytes.
    where : str
        Start of every message: the file (and member), e.g. ``"a.npz: cannot read the
        archive (member 'points.npy')"``.
    path : str
        The file, for the error's ``path``.
    remedy : str
        How to get a good file.

    Returns
    -------
    header : NpyHeader
        Shape, order, dtype and data offset.

    Raises
    ------
    FileFormatError
        Not an ``.npy``, an unsupported version, a broken header, an object dtype or a negative
        dimension.
    """
    fmt = np.lib.format
    try:
        version = fmt.read_magic(fp)
        if version == (1, 0):
            shape, fortran_order, dtype = fmt.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, fortran_order, dtype = fmt.read_array_header_2_0(fp)
        else:
            raise FileFormatError(
                f"{where}: expected .npy format version 1.0 or 2.0, found {version}; save the "
                f"arrays again with numpy's np.savez (plain numeric arrays): {remedy}",
                path=path,
            )
        offset = fp.tell()
    except FileFormatError:
        raise
    except _HEADER_ERRORS as err:
        raise FileFormatError(
            f"{where}: expected a numpy .npy array header, found a broken one "
            f"({type(err).__name__}: {str(err)[:200]}); the file is corrupt: {remedy}",
            path=path,
        ) from err
    if dtype.hasobject:
        raise FileFormatError(
            f"{where}: expected a plain numeric or text array, found dtype {dtype} holding "
            f"Python objects, which would need unpickling (never done); {remedy}",
            path=path,
        )
    if any(d < 0 for d in shape):
        raise FileFormatError(
            f"{where}: expected non-negative dimensions, found shape {shape}; the file is "
            f"corrupt: {remedy}",
            path=path,
        )
    return NpyHeader(tuple(shape), bool(fortran_order), dtype, int(offset))


def check_npy_size(header: NpyHeader, stored: int, where: str, path: str, remedy: str) -> None:
    """Refuse a header whose data size differs from the bytes stored or exceeds the budget.

    Parameters
    ----------
    header : NpyHeader
        The parsed header.
    stored : int
        Bytes of the whole ``.npy`` (header included): the file size or the member's
        uncompressed size from the zip directory.
    where, path, remedy : str
        Start of the message, the file, and how to get a good one.

    Raises
    ------
    FileFormatError
        A size mismatch (truncated, padded or lying header) or more than the budget.
    """
    declared = header.nbytes
    if header.offset + declared != stored:
        raise FileFormatError(
            f"{where}: the .npy header declares shape {header.shape} of {header.dtype} = "
            f"{describe_bytes(declared)} of data, but the file holds "
            f"{describe_bytes(max(stored - header.offset, 0))}; the file is truncated or corrupt "
            f"(nothing was allocated): {remedy}",
            path=path,
        )
    if declared > budget_bytes():
        raise FileFormatError(
            f"{where}: the array is {describe_bytes(declared)}, more than the "
            f"{describe_bytes(budget_bytes())} memory budget (NPZ_MEMORY_BUDGET_BYTES); "
            f"subsample or split the data: {remedy}",
            path=path,
        )


def is_npy_file(path: Path) -> bool:
    """Tell whether ``path`` starts with the ``.npy`` magic (a bare array, not an archive)."""
    try:
        with path.open("rb") as fh:
            return fh.read(len(_NPY_MAGIC)) == _NPY_MAGIC
    except OSError:
        return False


def read_npy(path: Path, remedy: str, *, what: str = "the .npy array") -> np.ndarray:
    """Read a bare ``.npy`` file after checking its header against its size and the budget.

    Parameters
    ----------
    path : pathlib.Path
        An existing ``.npy`` file.
    remedy : str
        How to get a good file.
    what : str
        What the file should be, for messages (``"<path>: cannot read <what>: ..."``).

    Returns
    -------
    array : numpy.ndarray
        The array, as ``np.load(path, allow_pickle=False)`` returns it.

    Raises
    ------
    FileFormatError
        Any fault of :func:`read_npy_header`, a size mismatch, or over the budget.
    """
    where = f"{path}: cannot read {what}"
    try:
        with path.open("rb") as fh:
            header = read_npy_header(fh, where, str(path), remedy)
            check_npy_size(header, path.stat().st_size, where, str(path), remedy)
            fh.seek(0)
            return np.asarray(np.lib.format.read_array(fh, allow_pickle=False))
    except FileFormatError:
        raise
    except READ_ERRORS as err:
        raise FileFormatError(
            f"{where}: expected a numpy .npy array, found corrupt data "
            f"({type(err).__name__}: {err}); {remedy}",
            path=str(path),
        ) from err
