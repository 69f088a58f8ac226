"""NPZ point clouds: numpy archives with a ``points`` array and optional ``normals``.

The archive holds ``points`` as ``(n, 3)``, or a single array of any name; ``normals``, when
present, must have the same shape. Archives are read with the bounded checks of
:mod:`afford_sim.io.formats._npz_archive` and :mod:`afford_sim.io.formats._npy`: object arrays are
refused
instead of running code, and no array is allocated before its declared size is checked against
the archive and :data:`~afford_sim.io.formats._npy.NPZ_MEMORY_BUDGET_BYTES`.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points
from afford_sim.errors import FileFormatError
from afford_sim.geometry.mesh import PointCloud
from afford_sim.io._files import PathLike, check_finite, check_not_empty, require_file
from afford_sim.io.atomic import atomic_write
from afford_sim.io.formats._npy import is_npy_file, read_npy
from afford_sim.io.formats._npz_archive import open_npz

__all__ = ["read_npz", "write_npz"]

log = logging.getLogger(__name__)


def _as_points(array: NDArray[np.generic], name: str, path: Path) -> NDArray[np.float64]:
    if array.ndim != 2 or array.shape[1] != 3:
        raise FileFormatError(
            f"{path}: array '{name}' has shape {array.shape}, expected (n, 3) rows of x, y, z; "
            "save the cloud as np.savez(path, points=points) with points of shape (n, 3)",
            path=str(path),
        )
    if array.dtype.kind not in "iuf":
        raise FileFormatError(
            f"{path}: array '{name}' has dtype {array.dtype}, expected a real numeric type; "
            "save float coordinates",
            path=str(path),
        )
    return array.astype(np.float64)


_REMEDY = (
    "expected a numpy .npz of numeric arrays (object arrays are refused, pickles are never "
    "loaded); save it again with np.savez_compressed(path, points=points)"
)


def _load(path: Path) -> dict[str, NDArray[np.generic]]:
    """Every array of the archive (a bare ``.npy`` as ``points``), read within the budget."""
    if is_npy_file(path):
        return {"points": read_npy(path, _REMEDY, what="the array")}
    with open_npz(path, _REMEDY) as archive:
        return {name: archive[name] for name in archive.files}


def read_npz(path: PathLike) -> PointCloud:
    """Read a point cloud from a numpy ``.npz`` archive.

    Parameters
    ----------
    path : str or os.PathLike
        The archive. It holds ``points`` ``(n, 3)`` (or exactly one array of that shape under
        any name) and optionally ``normals`` ``(n, 3)``.

    Returns
    -------
    cloud : PointCloud
        Points ``(n, 3) float64`` in metres, with normals when the archive has them.

    Raises
    ------
    InputFileError
        If the file is missing or holds 0 points.
    FileFormatError
        If the archive is corrupt, holds object arrays or members other than ``.npy`` arrays,
        declares more data than it holds or than the memory budget, has no usable points array,
        an array has the wrong shape or type, or a value is NaN or infinite.
    """
    p = require_file(path)
    arrays = _load(p)
    if "points" in arrays:
        name = "points"
    elif len(arrays) == 1:
        (name,) = arrays
    else:
        found = ", ".join(f"{k} {v.shape}" for k, v in arrays.items()) or "none"
        raise FileFormatError(
            f"{p}: expected an array named 'points' (or a single array), found {found}; save "
            "the cloud as np.savez(path, points=points)",
            path=str(p),
        )
    points = _as_points(arrays[name], name, p)
    check_not_empty(len(points), p)
    check_finite(points, p)
    normals = None
    if "normals" in arrays and name == "points":
        normals = _as_points(arrays["normals"], "normals", p)
        if normals.shape != points.shape:
            raise FileFormatError(
                f"{p}: 'normals' has shape {normals.shape}, expected {points.shape} like "
                "'points'; save one normal per point or none",
                path=str(p),
            )
        check_finite(normals, p, "normals")
    return PointCloud(points, normals)


def write_npz(path: PathLike, cloud: PointCloud) -> None:
    """Write a point cloud as a compressed numpy archive, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; its folder must exist. An existing file is replaced only when the
        write succeeds.
    cloud : PointCloud
        Points (and normals, if any) are stored as float64 ``points`` and ``normals``, so they
        read back exactly.

    Raises
    ------
    ShapeError
        If the cloud has no point.
    """
    points = check_points(cloud.points, "points", min_count=1)
    normals = cloud.normals

    def write(handle: BinaryIO) -> None:
        if normals is None:
            np.savez_compressed(handle, points=points)
        else:
            np.savez_compressed(handle, points=points, normals=normals)

    atomic_write(path, write)
