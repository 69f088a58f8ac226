"""Bounded reading of numpy ``.npz`` archives from untrusted sources.

``np.load`` trusts the file: it allocates whatever shape an ``.npy`` header declares (a header
declaring ``(10**10, 3)`` over 48 bytes of data raises :class:`MemoryError`), decompresses a
member of any size, and lets zipfile's :class:`NotImplementedError`, :class:`RuntimeError` or
the header parser's :class:`tokenize.TokenError` escape. :func:`open_npz` checks, before any
array is allocated or any member decompressed:

- the zip directory: every member ends in ``.npy`` (what ``np.savez`` writes), is stored or
  deflated (no other compression method), is not encrypted, and appears once; the declared
  (uncompressed) sizes of all members add up to at most :data:`NPZ_MEMORY_BUDGET_BYTES`;
- each member's ``.npy`` header when it is read (:mod:`afford_sim.io.formats._npy`): format version
1.0
  or 2.0, a parseable header, no object dtype (pickles are never loaded), and a declared
  ``shape x itemsize`` equal to the data bytes the zip directory gives, within the budget.

zipfile never inflates a member past its declared size, so with these checks decompression and
allocation are bounded by the declared sizes and the budget: a zip bomb is refused from its
directory, and a lying header from the member's size. A consistent archive inside the budget
reads exactly as with ``np.load(path, allow_pickle=False)``. Every fault is a
:class:`~afford_sim.errors.FileFormatError` naming the file (and member), what was expected,
what was found and the remedy.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from types import TracebackType

import numpy as np

from afford_sim.errors import FileFormatError
from afford_sim.io.formats._npy import (
    NPZ_MEMORY_BUDGET_BYTES,
    READ_ERRORS,
    budget_bytes,
    check_npy_size,
    describe_bytes,
    read_npy_header,
)

__all__ = ["NPZ_MEMORY_BUDGET_BYTES", "NpzArchive", "open_npz"]

_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflated"}
_ENCRYPTED = 0x1
"""Bit 0 of a zip entry's general-purpose flags: the member is encrypted."""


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
            check_npy_size(header, info.file_size, where, path, self._remedy)
            with self._zip.open(info) as fp:
                return np.asarray(np.lib.format.read_array(fp, allow_pickle=False))
        except FileFormatError:
            raise
        except READ_ERRORS as err:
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
    if total > budget_bytes():
        raise FileFormatError(
            f"{where}: the archive declares {describe_bytes(total)} of uncompressed data, more "
            f"than the {describe_bytes(budget_bytes())} memory budget (NPZ_MEMORY_BUDGET_BYTES; "
            f"nothing was decompressed); it is a zip bomb or too large: subsample or split the "
            f"data, or "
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
    except READ_ERRORS as err:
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
