"""Conversions from afford_sim's arrays to rerun archetypes and conventions.

The quaternion reorder (afford_sim ``wxyz`` to rerun ``xyzw``) happens only here, on top of
:func:`afford_sim.geometry.rotations.matrix_to_quat`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array
from afford_sim.errors import ShapeError
from afford_sim.geometry.mesh import TriangleMesh, vertex_normals
from afford_sim.geometry.rotations import matrix_to_quat
from afford_sim.viz._rerun import rr

__all__ = ["colors_u8", "mesh3d", "quat_xyzw"]


def quat_xyzw(T_world_object: Array) -> Array:
    """Rotation of a pose as rerun's ``xyzw`` quaternion.

    Parameters
    ----------
    T_world_object : (4, 4) float64
        Pose; its rotation block is projected to the nearest rotation first.

    Returns
    -------
    quat_xyzw : (4,) float64
        Unit quaternion, scalar last (afford_sim's ``wxyz`` reordered; ``w >= 0``).
    """
    q_wxyz = matrix_to_quat(np.asarray(T_world_object, dtype=np.float64)[:3, :3])
    return np.asarray(q_wxyz[[1, 2, 3, 0]])


def colors_u8(colors: object, n: int, name: str) -> NDArray[np.uint8]:
    """Check per-point colours and convert them to uint8.

    Parameters
    ----------
    colors : (n, 3) or (n, 4) array_like
        RGB(A) as integers in 0..255 or floats in [0, 1].
    n : int
        Number of points.
    name : str
        Argument name used in messages.

    Returns
    -------
    colors : (n, 3) or (n, 4) uint8
        Colours in 0..255.

    Raises
    ------
    ShapeError
        Wrong shape, or floats outside [0, 1].
    """
    arr = np.asarray(colors)
    if arr.ndim != 2 or arr.shape[0] != n or arr.shape[1] not in (3, 4):
        raise ShapeError(
            f"{name}: expected ({n}, 3) or ({n}, 4) colours, one row per point, found "
            f"{arr.shape}; pass uint8 RGB(A) in 0..255 or floats in [0, 1]",
            name=name, expected=(n, 3), actual=arr.shape,
        )  # fmt: skip
    if np.issubdtype(arr.dtype, np.floating):
        if arr.size and (not np.all(np.isfinite(arr)) or arr.min() < 0 or arr.max() > 1):
            raise ShapeError(
                f"{name}: float colours must lie in [0, 1], found [{arr.min()}, {arr.max()}]; "
                "pass uint8 in 0..255 or divide by 255",
                name=name, expected=(n, 3), actual=arr.shape,
            )  # fmt: skip
        return np.round(arr * 255).astype(np.uint8)
    return np.clip(arr, 0, 255).astype(np.uint8)


def mesh3d(mesh: TriangleMesh, color: tuple[int, int, int]) -> rr.Mesh3D:
    """Build a ``Mesh3D`` with area-weighted vertex normals and one colour.

    Parameters
    ----------
    mesh : TriangleMesh
        Mesh in its own frame, metres.
    color : tuple of 3 int
        RGB in 0..255 (the albedo factor).

    Returns
    -------
    mesh : rerun.Mesh3D
        The archetype.
    """
    return rr.Mesh3D(
        vertex_positions=mesh.vertices,
        triangle_indices=mesh.faces,
        vertex_normals=vertex_normals(mesh.vertices, mesh.faces),
        albedo_factor=color,
    )
