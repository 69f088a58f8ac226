"""Input checks for public boundaries (kornia-style ``check_shape``).

Public functions call these once; private helpers trust their inputs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from afford_sim._typing import Array, Points3, Pose
from afford_sim.errors import FrameError, ShapeError

__all__ = ["MAX_COORDINATE_M", "check_points", "check_pose", "check_shape"]

_RIGID_TOL = 1e-6
"""Tolerance on ``R.T @ R - I`` and ``det(R) - 1`` for a pose to count as rigid."""
MAX_COORDINATE_M = 1e6
"""Largest ``|x|`` of a pose translation or stored coordinate accepted from input, metres.

A thousand kilometres: far beyond any scene, far below where float64 round-off or MuJoCo's
"Nan, Inf" warnings start. Readers of descriptor files bound their coordinates with it too.
"""


def _fmt(shape: Sequence[int | None]) -> str:
    return "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"


def check_shape(
    array: object,
    shape: Sequence[int | None],
    name: str,
    *,
    finite: bool = True,
) -> Array:
    """Cast to float64 and check the shape.

    Parameters
    ----------
    array : array_like
        Input to check.
    shape : sequence of (int or None)
        Expected shape; ``None`` matches any length.
    name : str
        Argument name used in the error message.
    finite : bool
        Also require every value to be finite.

    Returns
    -------
    out : float64 ndarray
        The input as a float64 array of the expected shape.

    Raises
    ------
    ShapeError
        If the shape differs or a value is NaN or infinite.
    """
    try:
        out = np.asarray(array, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ShapeError(
            f"{name}: expected a numeric array of shape {_fmt(shape)}, found {type(array).__name__}"
            " that cannot be converted to float64; pass a numpy array of numbers",
            name=name,
            expected=shape,
        ) from err
    ok = out.ndim == len(shape) and all(
        s is None or s == d for s, d in zip(shape, out.shape, strict=False)
    )
    if not ok:
        raise ShapeError(
            f"{name}: expected shape {_fmt(shape)}, found {tuple(out.shape)}; "
            "reshape the array (points are rows of x, y, z in metres)",
            name=name,
            expected=shape,
            actual=out.shape,
        )
    if finite and out.size and not np.all(np.isfinite(out)):
        bad = int(np.count_nonzero(~np.isfinite(out)))
        raise ShapeError(
            f"{name}: expected finite values, found {bad} NaN or infinite entries; "
            "remove invalid points before calling (e.g. points[np.isfinite(points).all(1)])",
            name=name,
            expected=shape,
            actual=out.shape,
        )
    return out


def check_points(points: object, name: str = "points", *, min_count: int = 0) -> Points3:
    """Check an (n, 3) array of finite points.

    Parameters
    ----------
    points : (n, 3) array_like
        Points, metres.
    name : str
        Argument name used in messages.
    min_count : int
        Minimum number of rows.

    Returns
    -------
    points : (n, 3) float64
        The points as float64.

    Raises
    ------
    ShapeError
        Wrong shape, non-finite values or fewer than ``min_count`` rows.
    """
    out = check_shape(points, (None, 3), name)
    if out.shape[0] < min_count:
        raise ShapeError(
            f"{name}: expected at least {min_count} points, found {out.shape[0]}; "
            "pass a denser cloud or sample the mesh with more points",
            name=name,
            expected=(min_count, 3),
            actual=out.shape,
        )
    return out


def check_pose(pose: object, name: str = "pose") -> Pose:
    """Check a (4, 4) rigid homogeneous transform.

    Parameters
    ----------
    pose : (4, 4) array_like
        Homogeneous transform ``T_to_from``.
    name : str
        Argument name used in messages.

    Returns
    -------
    pose : (4, 4) float64
        The pose as float64.

    Raises
    ------
    ShapeError
        Wrong shape or non-finite values.
    FrameError
        The rotation block is not orthonormal with determinant +1, the last row is not
        ``[0, 0, 0, 1]``, or a translation component exceeds :data:`MAX_COORDINATE_M`.
    """
    out = check_shape(pose, (4, 4), name)
    rot = out[:3, :3]
    if not np.allclose(out[3], [0.0, 0.0, 0.0, 1.0], atol=_RIGID_TOL):
        raise FrameError(
            f"{name}: expected last row [0, 0, 0, 1], found {out[3].tolist()}; "
            "pass a homogeneous rigid transform"
        )
    if not np.allclose(rot.T @ rot, np.eye(3), atol=_RIGID_TOL) or abs(
        np.linalg.det(rot) - 1.0
    ) > _RIGID_TOL:
        raise FrameError(
            f"{name}: expected a rigid motion (orthonormal rotation, det +1), found "
            f"det={np.linalg.det(rot):.6g}; remove scaling or shear from the transform"
        )
    t = out[:3, 3]
    if np.any(np.abs(t) > MAX_COORDINATE_M):
        raise FrameError(
            f"{name}: expected a translation within +-{MAX_COORDINATE_M:g} m per axis, found "
            f"{t.tolist()}; poses are in metres: convert units or fix the transform"
        )
    return out
