"""Rotation conversions. The only module that converts between rotation representations.

Quaternions are always ``wxyz`` (scalar first) inside afford_sim. Yaw ``theta`` is the right-handed
rotation about +z (counter-clockwise seen from above), as in the interaction-tensor code.
"""

from __future__ import annotations

import numpy as np

from afford_sim._typing import Array, Rotation

__all__ = [
    "matrix_to_quat",
    "quat_to_matrix",
    "rotation_angle",
    "rpy_matrix",
    "yaw_matrices",
    "yaw_matrix",
]


def yaw_matrix(theta_rad: float) -> Rotation:
    """Rotation about +z by ``theta_rad``.

    Parameters
    ----------
    theta_rad : float
        Yaw angle, radians, counter-clockwise seen from +z.

    Returns
    -------
    rotation : (3, 3) float64
        ``R_z(theta)``.
    """
    c, s = np.cos(theta_rad), np.sin(theta_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_matrices(n_orientations: int) -> Array:
    """Yaw rotations for orientation indices ``o = 0..n-1``, ``theta_o = o * 2 pi / n``.

    Parameters
    ----------
    n_orientations : int
        Number of orientations (8 in the interaction tensor).

    Returns
    -------
    rotations : (n_orientations, 3, 3) float64
        ``R_z(theta_o)`` for each orientation.
    """
    return np.stack([yaw_matrix(o * 2.0 * np.pi / n_orientations) for o in range(n_orientations)])


def rpy_matrix(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Rotation:
    """Rotation from roll, pitch and yaw about the fixed axes x, then y, then z.

    ``R = R_z(yaw) @ R_y(pitch) @ R_x(roll)``: a point is first turned about +x by ``roll_rad``,
    then about +y by ``pitch_rad``, then about +z by ``yaw_rad`` (all right-handed, fixed axes).

    Parameters
    ----------
    roll_rad, pitch_rad, yaw_rad : float
        Angles, radians.

    Returns
    -------
    rotation : (3, 3) float64
        The rotation matrix.
    """
    cr, sr = np.cos(roll_rad), np.sin(roll_rad)
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return np.asarray(yaw_matrix(yaw_rad) @ ry @ rx)


def quat_to_matrix(quat_wxyz: Array) -> Rotation:
    """Convert a unit quaternion (w, x, y, z) to a rotation matrix.

    Parameters
    ----------
    quat_wxyz : (4,) float64
        Quaternion, scalar first; normalised here.

    Returns
    -------
    rotation : (3, 3) float64
        The rotation matrix.
    """
    w, x, y, z = np.asarray(quat_wxyz, dtype=np.float64) / np.linalg.norm(quat_wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(rotation: Rotation) -> Array:
    """Convert a rotation matrix to a unit quaternion (w, x, y, z) with ``w >= 0``.

    Parameters
    ----------
    rotation : (3, 3) float64
        Rotation matrix.

    Returns
    -------
    quat_wxyz : (4,) float64
        Quaternion, scalar first.
    """
    from scipy.spatial.transform import Rotation as _R

    q = _R.from_matrix(rotation).as_quat(scalar_first=True)
    return q if q[0] >= 0 else -q


def rotation_angle(rotation: Rotation) -> float:
    """Angle of a rotation matrix, radians in ``[0, pi]``.

    Parameters
    ----------
    rotation : (3, 3) float64
        Rotation matrix.

    Returns
    -------
    angle : float
        Rotation angle in radians.
    """
    c = (np.trace(rotation) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))
