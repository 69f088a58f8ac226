"""Preconditions shared by every reader and writer of the file edge.

A path must name an existing regular file, a cloud must hold points, and every coordinate must
be finite. Each check raises the typed error of :mod:`afford_sim.errors` with a message that
names the file, says what was expected and what came, and how to fix it.

Sizes a file declares (element counts times record sizes, uncompressed sizes) are checked
against the bytes the file holds and against :data:`MEMORY_BUDGET_BYTES` before anything is
allocated, so a corrupt or malicious header fails at once with a typed error instead of
allocating gigabytes. Point clouds drop their invalid (NaN or infinite) points; meshes refuse
them. Coordinates beyond :data:`MAX_COORDINATE_M` are refused at the load boundary unless the
caller passes ``allow_huge=True``.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import MAX_COORDINATE_M as _MAX_COORDINATE_M
from afford_sim._typing import Points3
from afford_sim.errors import FileFormatError, InputFileError

__all__ = [
    "MAX_COORDINATE_M",
    "MEMORY_BUDGET_BYTES",
    "PathLike",
    "check_budget",
    "check_finite",
    "check_magnitude",
    "check_not_empty",
    "drop_invalid_points",
    "require_file",
]

log = logging.getLogger(__name__)

PathLike: TypeAlias = str | os.PathLike[str]
"""A file path as a string or :class:`os.PathLike`."""

MEMORY_BUDGET_BYTES = 2 * 1024**3
"""Most bytes (2 GiB) a reader allocates for what a file's header declares.

Checked before allocating: a binary PLY element's ``count * record size``, a PCD's ``POINTS *
point step`` (the LZF-uncompressed size of ``binary_compressed``), the decoded arrays of an ASCII
body. A larger declaration is refused with :class:`~afford_sim.errors.FileFormatError`; split or
decimate a genuinely larger file (e.g. PCL's ``pcl_voxel_grid``) before reading it.
"""

MAX_COORDINATE_M = _MAX_COORDINATE_M
"""Largest accepted ``|x|``, ``|y|`` or ``|z|`` of a loaded file, metres (1000 km).

Scenes are rooms and objects; larger values are corrupt files or wrong units (they overflow the
nearest-neighbour trees of detection). :func:`~afford_sim.io.formats.load.read_geometry` and
:func:`~afford_sim.io.formats.load.load_points` refuse them unless called with ``allow_huge=True``
(``--allow-huge`` on the command line).
"""


def require_file(path: PathLike) -> Path:
    """Return ``path`` as a :class:`~pathlib.Path` after checking it names a regular file.

    Parameters
    ----------
    path : str or os.PathLike
        File to read.

    Returns
    -------
    path : pathlib.Path
        The same path.

    Raises
    ------
    InputFileError
        If nothing exists at ``path`` or it is not a regular file.
    """
    p = Path(path)
    if not p.exists():
        raise InputFileError(
            f"{p}: file not found (looked for {p.absolute()}); check the path and the working "
            "directory",
            path=str(p),
        )
    if not p.is_file():
        raise InputFileError(
            f"{p}: expected a regular file, found a directory or special file; pass the path "
            "of a geometry file",
            path=str(p),
        )
    return p


def check_not_empty(n_points: int, path: Path, what: str = "points") -> None:
    """Refuse a file that holds no points.

    Parameters
    ----------
    n_points : int
        Number of points (or vertices) read.
    path : pathlib.Path
        File they came from, for the message.
    what : str
        Noun for the message ("points" or "vertices").

    Raises
    ------
    InputFileError
        If ``n_points`` is 0.
    """
    if n_points == 0:
        raise InputFileError(
            f"{path}: expected at least one point, found 0 {what}; the file is valid but empty, "
            "export the geometry again or pass another file",
            path=str(path),
        )


def check_finite(points: Points3, path: Path, what: str = "points") -> None:
    """Refuse coordinates that are NaN or infinite.

    Parameters
    ----------
    points : (n, 3) float64
        Coordinates read from the file, metres.
    path : pathlib.Path
        File they came from, for the message.
    what : str
        Noun for the message ("points" or "vertices").

    Raises
    ------
    FileFormatError
        If any coordinate is NaN or infinite; the message gives how many rows are bad.
    """
    bad_rows = ~np.isfinite(points).all(axis=1)
    n_bad = int(np.count_nonzero(bad_rows))
    if n_bad:
        first = int(np.flatnonzero(bad_rows)[0])
        raise FileFormatError(
            f"{path}: expected finite coordinates, found {n_bad} of {len(points)} {what} with NaN "
            f"or infinite x/y/z (first at index {first}); clean the file, e.g. remove invalid "
            "points with PCL's removeNaNFromPointCloud or points[np.isfinite(points).all(1)], "
            "and save it again",
            path=str(path),
        )


def check_budget(n_bytes: int, path: Path, what: str) -> None:
    """Refuse a declared size larger than :data:`MEMORY_BUDGET_BYTES` before allocating it.

    Parameters
    ----------
    n_bytes : int
        Bytes the file's header asks for (any size: Python integers do not overflow).
    path : pathlib.Path
        File that declares it, for the message.
    what : str
        What declares it, e.g. ``"element 'vertex' (header line 3): 10 records of 12 bytes"``.

    Raises
    ------
    FileFormatError
        If ``n_bytes`` exceeds the budget.
    """
    if n_bytes > MEMORY_BUDGET_BYTES:
        raise FileFormatError(
            f"{path}: {what} declares {n_bytes:,} bytes, expected at most the readers' memory "
            f"budget of {MEMORY_BUDGET_BYTES:,} bytes (afford_sim.io._files.MEMORY_BUDGET_BYTES);"
            " the header is corrupt, or the file is too large: decimate or split it first",
            path=str(path),
        )


def drop_invalid_points(
    points: Points3, path: Path, *attributes: NDArray[np.float64] | None
) -> tuple[Points3, list[NDArray[np.float64] | None]]:
    """Drop the points of a cloud that have a NaN or infinite coordinate.

    Organised captures (PCL, ROS) store NaN where a pixel has no depth; those rows carry no
    point. They are removed, with the per-point attributes of the same rows, and the count is
    logged at INFO level.

    Parameters
    ----------
    points : (n, 3) float64
        Coordinates read from the file, metres.
    path : pathlib.Path
        File they came from, for the log and the message.
    *attributes : (n, ...) ndarray or None
        Per-point arrays (normals, ...) to filter alike; ``None`` stays ``None``.

    Returns
    -------
    points : (k, 3) float64
        The rows with finite coordinates, in file order, ``k >= 1``.
    attributes : list of (k, ...) ndarray or None
        The same rows of each attribute.

    Raises
    ------
    FileFormatError
        If no point has finite coordinates.
    """
    valid = np.isfinite(points).all(axis=1)
    n_bad = len(points) - int(np.count_nonzero(valid))
    if n_bad == 0:
        return points, list(attributes)
    if n_bad == len(points):
        raise FileFormatError(
            f"{path}: expected at least one point with finite coordinates, found {n_bad} of "
            f"{n_bad} points with NaN or infinite x/y/z; the capture holds no valid point, "
            "check the sensor's depth output or pass another file",
            path=str(path),
        )
    log.info(
        "%s: dropped %d of %d points with NaN or infinite coordinates (no depth)",
        path, n_bad, len(points),
    )  # fmt: skip
    return points[valid], [None if a is None else a[valid] for a in attributes]


def check_magnitude(points: Points3, path: PathLike, what: str, *, allow_huge: bool) -> None:
    """Refuse coordinates larger than :data:`MAX_COORDINATE_M` unless ``allow_huge``.

    Parameters
    ----------
    points : (n, 3) float64
        Finite coordinates read from the file, metres.
    path : str or os.PathLike
        File they came from, for the message.
    what : str
        Noun for the message ("points" or "vertices").
    allow_huge : bool
        Accept any finite value.

    Raises
    ------
    InputFileError
        If a coordinate exceeds the limit and ``allow_huge`` is false; the message gives how
        many values do.
    """
    if allow_huge or len(points) == 0:
        return
    big = np.abs(points) > MAX_COORDINATE_M
    n_big = int(np.count_nonzero(big))
    if n_big:
        largest = float(np.abs(points).max())
        raise InputFileError(
            f"{path}: expected coordinates within +-{MAX_COORDINATE_M:g} m, found {n_big} "
            f"values beyond it in {int(np.count_nonzero(big.any(axis=1)))} of {len(points)} "
            f"{what} (largest |value| {largest:.3g}); the file is corrupt or not in metres: "
            "rescale it, or pass --allow-huge (CLI) / allow_huge=True to read it as it is",
            path=str(path),
        )
