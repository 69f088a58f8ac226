"""Bounded reading of numpy ``.npz`` archives and ``.npy`` files from untrusted sources.

``np.load`` trusts the file: it allocates whatever shape an ``.npy`` header declares (a header
declaring ``(10**10, 3)`` over 48 bytes of data raises :class:`MemoryError`), decompresses a
member of any size, and lets zipfile's :class:`NotImplementedError`, :class:`RuntimeError` or
the header parser's :class:`SyntaxError` escape. :func:`open_npz` and :func:`read_npy` check,
before any array is allocated or any member decompressed:

- the zip directory: every member ends in ``.npy`` (what ``np.savez`` writes), is stored or
  deflated (no other compression method), is not encrypted, and appears once; the declared
  (uncompressed) sizes of all members add up to at most :data:`NPZ_MEMORY_BUDGET_BYTES`;
- each member's ``.npy`` header when it is read: format version 1.0 or 2.0, a parseable header,
  no object dtype (pickles are never loaded), and a declared ``shape x itemsize`` equal to the
  data bytes the zip directory (or the file size) gives, within the budget.

zipfile never inflates a member past its declared size, so with these checks decompression and
allocation are bounded by the declared sizes and the budget: a zip bomb is refused from its
directory, and a lying header from the member's size. A consistent archive inside the budget
reads exactly as with ``np.load(path, allow_pickle=False)``. Every fault is a
:class:`~afford_sim.errors.FileFormatError` naming the file (and member), what was expected,
what was found and the remedy.
"""

from __future__ import annotations

import math
import struct
import tokenize
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from afford_sim.errors import FileFormatError

__all__ = [
    "NPZ_MEMORY_BUDGET_BYTES",
    "NpyHeader",
    "NpzArchive",
    "is_npy_file",
    "open_npz",
    "read_npy",
    "read_npy_header",
]

NPZ_MEMORY_BUDGET_BYTES = 2 * 1024**3
"""Most bytes of array data one ``.npz`` (all members) or ``.npy`` file may declare (2 GiB).

Checked before anything is decompressed or allocated. A point cloud of 89 million float64
points fits; for larger data, subsample it or split it over several files.
"""

_NPY_MAGIC = b"\x93NUMPY"
_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflated"}
_ENCRYPTED = 0x1
"""Bit 0 of a zip entry's general-purpose flags: the member is encrypted."""
_ARCHIVE_ERRORS = (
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
"""What zipfile and numpy raise on a corrupt archive (reading, not our checks)."""
_HEADER_ERRORS = (
    *_ARCHIVE_ERRORS,
    TypeError,
    KeyError,
    SyntaxError,
    RecursionError,
    tokenize.TokenError,
)
"""What numpy's ``.npy`` header parser raises on a broken header."""


def _budget() -> int:
    return int(NPZ_MEMORY_BUDGET_BYTES)  # read at call time, so tests can lower it


def _mib(n: int) -> str:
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


def _check_size(header: NpyHeader, stored: int, where: str, path: str, remedy: str) -> None:
    """Refuse a header whose data size differs from the bytes stored or exceeds the budget."""
    declared = header.nbytes
    if header.offset + declared != stored:
        raise FileFormatError(
            f"{where}: the .npy header declares shape {header.shape} of {header.dtype} = "
            f"{_mib(declared)} of data, but the file holds {_mib(max(stored - header.offset, 0))}"
            f"; the file is truncated or corrupt (nothing was allocated): {remedy}",
            path=path,
        )
    if declared > _budget():
        raise FileFormatError(
            f"{where}: the array is {_mib(declared)}, more than the {_mib(_budget())} memory "
            f"budget (NPZ_MEMORY_BUDGET_BYTES); subsample or split the data: {remedy}",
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
            _check_size(header, path.stat().st_size, where, str(path), remedy)
            fh.seek(0)
            return np.asarray(np.lib.format.read_array(fh, allow_pickle=False))
    except FileFormatError:
        raise
    except _ARCHIVE_ERRORS as err:
        raise FileFormatError(
            f"{where}: expected a numpy .npy array, found corrupt data "
            f"({type(err).__name__}: {err}); {remedy}",
            path=str(path),
        ) from err


class NpzArchive:
    """An open ``.npz`` whose members are checked before each is read (see the module doc).

    Use it like numpy's ``NpzFile``: ``key in archive``, ``archive[key]``, ``archive.files``,
    as a context manager or with :meth:`close`.

    Parameters
    ----------
    path : pathlib.Path
        The archive, for messages.
    archive : zipfile.ZipFile
        The open zip file (closed by :meth:`close`).
    members : dict of str to zipfile.ZipInfo
        Checked members by key (member name without ``.npy``).
    remedy : str
        How to get a good file, for messages.
    what : str
        What the file should be, for messages (``"<path>: cannot read <what>: ..."``).
    """

    def __init__(
        self,
        path: Path,
        archive: zipfile.ZipFile,
        members: dict[str, zipfile.ZipInfo],
        remedy: str,
        what: str,
    ) -> None:
        self.path = path
        self._zip = archive
        self._members = members
        self._remedy = remedy
        self._what = what

    @property
    def files(self) -> list[str]:
        """Keys of the arrays, in archive order."""
        return list(self._members)

    def __contains__(self, key: object) -> bool:
        return key in self._members

    def __getitem__(self, key: str) -> np.ndarray:
        info = self._members[key]
        path = str(self.path)
        where = f"{path}: cannot read {self._what} (member {info.filename!r})"
        try:
            with self._zip.open(info) as fp:
                header = read_npy_header(fp, where, path, self._remedy)
            _check_size(header, info.file_size, where, path, self._remedy)
            with self._zip.open(info) as fp:
                return np.asarray(np.lib.format.read_array(fp, allow_pickle=False))
        except FileFormatError:
            raise
        except _ARCHIVE_ERRORS as err:
            raise FileFormatError(
                f"{where}: expected a readable .npy member, found corrupt data "
                f"({type(err).__name__}: {err}); {self._remedy}",
                path=path,
            ) from err

    def close(self) -> None:
        """Close the underlying zip file."""
        self._zip.close()

    def __enter__(self) -> NpzArchive:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _check_members(
    path: Path, infos: list[zipfile.ZipInfo], where: str, remedy: str
) -> dict[str, zipfile.ZipInfo]:
    members: dict[str, zipfile.ZipInfo] = {}
    total = 0
    for info in infos:
        name = info.filename
        if not name.endswith(".npy"):
            raise FileFormatError(
                f"{where}: expected only .npy members (what np.savez writes), found member "
                f"{name!r}; this is another kind of zip file: {remedy}",
                path=str(path),
            )
        if info.flag_bits & _ENCRYPTED:
            raise FileFormatError(
                f"{where}: member {name!r} is encrypted, expected a plain numpy archive; save "
                f"it again without a password: {remedy}",
                path=str(path),
            )
        if info.compress_type not in _METHODS:
            raise FileFormatError(
                f"{where}: member {name!r} uses zip compression method {info.compress_type}, "
                "expected stored (0) or deflated (8) as np.savez / np.savez_compressed write; "
                f"save it again with numpy: {remedy}",
                path=str(path),
            )
        key = name[: -len(".npy")]
        if key in members:
            raise FileFormatError(
                f"{where}: member {name!r} appears twice, expected unique array names; the "
                f"file is corrupt: {remedy}",
                path=str(path),
            )
        members[key] = info
        total += info.file_size
    if total > _budget():
        raise FileFormatError(
            f"{where}: the archive declares {_mib(total)} of uncompressed data, more than the "
            f"{_mib(_budget())} memory budget (NPZ_MEMORY_BUDGET_BYTES; nothing was "
            f"decompressed); it is a zip bomb or too large: subsample or split the data, or "
            f"{remedy}",
            path=str(path),
        )
    return members


def open_npz(path: Path, remedy: str, *, what: str = "the archive") -> NpzArchive:
    """Open an ``.npz`` archive after checking its zip directory (see the module doc).

    Parameters
    ----------
    path : pathlib.Path
        An existing file.
    remedy : str
        How to get a good file, e.g. "rebuild it with `afford-sim train`".
    what : str
        What the file should be, for messages (``"<path>: cannot read <what>: ..."``), e.g.
        ``"as an .npz descriptor"``.

    Returns
    -------
    archive : NpzArchive
        The open archive; close it or use it as a context manager.

    Raises
    ------
    FileFormatError
        Not a zip file, a member that is not ``.npy``, encrypted or compressed with another
        method, a duplicate member, or more declared data than the budget.
    """
    where = f"{path}: cannot read {what}"
    try:
        archive = zipfile.ZipFile(path)
    except _ARCHIVE_ERRORS as err:
        raise FileFormatError(
            f"{where} ({type(err).__name__}: {err}); expected a numpy .npz (zip) archive: "
            f"{remedy}",
            path=str(path),
        ) from err
    try:
        members = _check_members(path, archive.infolist(), where, remedy)
    except BaseException:
        archive.close()
        raise
    return NpzArchive(path, archive, members, remedy, what)
