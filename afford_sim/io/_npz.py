"""Checked reading of afford-sim ``.npz`` descriptor files (single and agglomerated).

One place decides what a readable descriptor archive is: a real ``.npz`` (not a bare ``.npy``),
read with ``allow_pickle=False``, holding a JSON ``meta`` object, whose arrays have the expected
shape, dtype kind and finite values. Every fault is a :class:`~afford_sim.errors.FileFormatError`
naming the file and the remedy.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.errors import FileFormatError
from afford_sim.io._files import PathLike, require_file

__all__ = ["get_array", "open_descriptor_npz"]

_WRITERS = "`afford-sim train` or `afford-sim agglomerate`"


def open_descriptor_npz(path: PathLike) -> tuple[Path, Any, dict[str, Any]]:
    """Open a descriptor archive and parse its metadata.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file.

    Returns
    -------
    path, data, meta : pathlib.Path, numpy NpzFile, dict
        The checked path, the open archive (close it, or use it as a context manager) and the
        parsed ``meta`` object.

    Raises
    ------
    InputFileError
        Missing file.
    FileFormatError
        Not an ``.npz``, a bare ``.npy`` body, no ``meta`` entry, or metadata that is not a JSON
        object.
    """
    p = require_file(path)
    try:
        data = np.load(p, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as err:
        raise FileFormatError(
            f"{p}: cannot read as an .npz descriptor ({err}); pass a file written by {_WRITERS}",
            path=str(p),
        ) from err
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise FileFormatError(
            f"{p}: holds a single .npy array, not an .npz descriptor; pass a file written by "
            f"{_WRITERS}",
            path=str(p),
        )
    if "meta" not in data.files:
        data.close()
        raise FileFormatError(
            f"{p}: no 'meta' entry, so this is not an afford-sim descriptor; pass a file "
            f"written by {_WRITERS}",
            path=str(p),
        )
    try:
        meta = json.loads(str(np.asarray(data["meta"])))
    except (json.JSONDecodeError, ValueError) as err:
        data.close()
        raise FileFormatError(
            f"{p}: descriptor metadata is not valid JSON ({err}); rebuild the descriptor",
            path=str(p),
        ) from err
    if not isinstance(meta, dict):
        data.close()
        raise FileFormatError(
            f"{p}: descriptor metadata is not a JSON object; rebuild the descriptor", path=str(p)
        )
    return p, data, meta


def get_array(
    data: Any,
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
    data : numpy NpzFile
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
    try:
        arr = np.asarray(data[key])
    except (ValueError, OSError, zipfile.BadZipFile) as err:
        raise FileFormatError(
            f"{path}: descriptor array '{key}' cannot be read ({err}); descriptor files hold "
            f"plain numeric arrays only: {remedy}",
            path=str(path),
        ) from err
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
