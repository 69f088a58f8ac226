"""Preconditions shared by every reader and writer of the file edge.

A path must name an existing regular file, a cloud must hold points, and every coordinate must
be finite. Each check raises the typed error of :mod:`afford_sim.errors` with a message that
names the file, says what was expected and what came, and how to fix it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TypeAlias

import numpy as np

from afford_sim._typing import Points3
from afford_sim.errors import FileFormatError, InputFileError

__all__ = ["PathLike", "check_finite", "check_not_empty", "require_file"]

PathLike: TypeAlias = str | os.PathLike[str]
"""A file path as a string or :class:`os.PathLike`."""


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
