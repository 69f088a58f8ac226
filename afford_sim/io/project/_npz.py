"""Checked reading of afford-sim ``.npz`` descriptor files (single and agglomerated).

One place decides what a readable descriptor archive is: a real ``.npz`` (not a bare ``.npy``),
read with the bounded checks of :mod:`afford_sim.io.formats._npz_archive` (never a pickle, never
more
memory than the archive declares and the budget allows), holding a JSON ``meta`` object, whose
arrays have the expected shape, dtype kind and finite values. Every fault is a
:class:`~afford_sim.errors.FileFormatError` naming the file and the remedy.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.errors import FileFormatError
from afford_sim.io._files import PathLike, require_file
from afford_sim.io._json import parse_json
from afford_sim.io.formats._npy import is_npy_file
from afford_sim.io.formats._npz_archive import NpzArchive, open_npz

__all__ = ["get_array", "open_descriptor_npz"]

_WRITERS = "`afford-sim train` or `afford-sim agglomerate`"


def open_descriptor_npz(path: PathLike) -> tuple[Path, NpzArchive, dict[str, Any]]:
    """Open a descriptor archive and parse its metadata.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file.

    Returns
    -------
    path, data, meta : pathlib.Path, NpzArchive, dict
        The checked path, the open archive (close it, or use it as a context manager) and the
        parsed ``meta`` object.

    Raises
    ------
    InputFileError
        Missing file.
    FileFormatError
        Not an ``.npz``, a bare ``.npy`` body, an archive that fails the checks of
        :func:`~afford_sim.io.formats._npz_archive.open_npz` (zip bombs, lying headers, object
        arrays),
        no ``meta`` entry, or metadata that is not a JSON object.
    """
    p = require_file(path)
    remedy = f"pass a file written by {_WRITERS}"
    if is_npy_file(p):
        raise FileFormatError(
            f"{p}: holds a single .npy array, not an .npz descriptor; {remedy}", path=str(p)
        )
    data = open_npz(p, remedy, what="as an .npz descriptor")
    try:
        meta = _read_meta(p, data)
    except BaseException:
        data.close()
        raise
    return p, data, meta


def _read_meta(p: Path, data: NpzArchive) -> dict[str, Any]:
    if "meta" not in data.files:
        raise FileFormatError(
            f"{p}: no 'meta' entry, so this is not an afford-sim descriptor; pass a file "
            f"written by {_WRITERS}",
            path=str(p),
        )
    raw = data["meta"]
    if raw.ndim != 0 or raw.dtype.kind != "U":
        raise FileFormatError(
            f"{p}: descriptor metadata is an array of shape {raw.shape} and dtype {raw.dtype}, "
            "expected one JSON string; rebuild the descriptor",
            path=str(p),
        )
    meta = parse_json(
        str(raw), p, what="descriptor metadata (the JSON 'meta' entry)",
        remedy="rebuild the descriptor", allow_nan=True,
    )  # fmt: skip
    if not isinstance(meta, dict):
        raise FileFormatError(
            f"{p}: descriptor metadata is a JSON {type(meta).__name__}, expected a JSON object; "
            "rebuild the descriptor",
            path=str(p),
        )
    return meta


def get_array(
    data: NpzArchive,
    key: str,
    path: PathLike,
    shape: tuple[int | None, ...],
    *,
    remedy: str,
    kinds: str = "biuf",
) -> np.ndarray:
    """Return array ``key`` after checking presence, readability, shape, dtype kind, finiteness.

    Parameters
    ----------
    data : NpzArchive
        The open archive.
    key : str
        Array name.
    path : str or os.PathLike
        File name for messages.
    shape : tuple of (int or None)
        Expected shape; ``None`` matches any length.
    remedy : str
        What to tell the user, e.g. "rebuild it with `afford-sim train`".
    kinds : str
        Allowed numpy dtype kinds (``"f"`` float, ``"iu"`` integers, ...).

    Returns
    -------
    array : numpy.ndarray
        The array as stored.
    """
    if key not in data:
        raise FileFormatError(
            f"{path}: descriptor array '{key}' is missing; the file was written by an "
            f"incompatible version or is another kind of file: {remedy}",
            path=str(path),
        )
    arr = data[key]  # FileFormatError when corrupt, over the budget or an object array
    ok = arr.ndim == len(shape) and all(
        s is None or s == d for s, d in zip(shape, arr.shape, strict=False)
    )
    if not ok or arr.dtype.kind not in kinds:
        expected = tuple("n" if s is None else s for s in shape)
        raise FileFormatError(
            f"{path}: descriptor array '{key}' has shape {arr.shape} and dtype {arr.dtype}, "
            f"expected {expected}; the file is corrupt: {remedy}",
            path=str(path),
        )
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise FileFormatError(
            f"{path}: descriptor array '{key}' holds NaN or infinite values; the file is "
            f"corrupt: {remedy}",
            path=str(path),
        )
    return arr
