"""NPZ point clouds: numpy archives with a ``points`` array and optional ``normals``.

The archive holds ``points`` as ``(n, 3)``, or a single array of any name; ``normals``, when
present, must have the same shape. Archives are always opened with ``allow_pickle=False``, so an
archive with object arrays is refused instead of running code.
"""

from __future__ import annotations

import logging
import zipfile
import zlib
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points
from afford_sim.errors import FileFormatError
from afford_sim.geometry.mesh import PointCloud
from afford_sim.io._files import PathLike, check_finite, check_not_empty, require_file
from afford_sim.io.atomic import atomic_write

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


def _load(path: Path) -> dict[str, NDArray[np.generic]]:
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # a bare .npy array
            return {"points": np.asarray(loaded)}
        with loaded as archive:
            return {name: archive[name] for name in archive.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        raise FileFormatError(
            f"{path}: cannot read the archive ({err}); expected a numpy .npz of numeric arrays "
            "(object arrays are refused, pickles are never loaded); save it again with "
            "np.savez_compressed",
            path=str(path),
        ) from err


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
        If the archive is corrupt, holds object arrays, has no usable points array, an array has
        the wrong shape or type, or a value is NaN or infinite.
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
