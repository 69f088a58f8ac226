"""Rigid transforms as (4, 4) float64 homogeneous matrices.

Convention (used everywhere in afford_sim): column vectors. A transform named ``T_a_b`` maps
coordinates in frame ``b`` to frame ``a``: ``p_a = T_a_b @ p_b``, so frames chain as
``T_world_object = T_world_scene @ T_scene_object``. Translation is ``T[:3, 3]`` in metres and
batches are ``(k, 4, 4)``. Apply poses to point arrays only through :func:`transform_points` and
to direction vectors through :func:`transform_vectors`.
"""

from __future__ import annotations

import numpy as np

from afford_sim._typing import Points3, Pose, Rotation, Vector3

__all__ = [
    "compose",
    "invert",
    "make_pose",
    "random_rigid_transform",
    "transform_points",
    "transform_vectors",
    "translation",
]


def make_pose(rotation: Rotation | None = None, translation_m: Vector3 | None = None) -> Pose:
    """Build a pose from a rotation and a translation.

    Parameters
    ----------
    rotation : (3, 3) float64, optional
        Rotation block; identity when omitted.
    translation_m : (3,) float64, optional
        Translation in metres; zero when omitted.

    Returns
    -------
    pose : (4, 4) float64
        Homogeneous transform ``[[R, t], [0, 1]]``.
    """
    pose = np.eye(4)
    if rotation is not None:
        pose[:3, :3] = rotation
    if translation_m is not None:
        pose[:3, 3] = translation_m
    return pose


def translation(offset_m: Vector3) -> Pose:
    """Return the pure translation by ``offset_m``.

    Parameters
    ----------
    offset_m : (3,) float64
        Offset in metres.

    Returns
    -------
    pose : (4, 4) float64
        Homogeneous translation.
    """
    return make_pose(None, np.asarray(offset_m, dtype=np.float64))


def invert(pose: Pose) -> Pose:
    """Invert a rigid transform exactly (``R.T``, ``-R.T t``).

    Parameters
    ----------
    pose : (4, 4) float64
        Rigid transform ``T_a_b``.

    Returns
    -------
    inverse : (4, 4) float64
        ``T_b_a``.
    """
    rot = pose[:3, :3]
    out = np.eye(4)
    out[:3, :3] = rot.T
    out[:3, 3] = -rot.T @ pose[:3, 3]
    return out


def compose(*poses: Pose) -> Pose:
    """Chain transforms left to right: ``compose(T_a_b, T_b_c) == T_a_c``.

    Parameters
    ----------
    *poses : (4, 4) float64
        Transforms to multiply.

    Returns
    -------
    pose : (4, 4) float64
        Their product.
    """
    out = np.eye(4)
    for pose in poses:
        out = out @ pose
    return out


def transform_points(pose: Pose, points: Points3) -> Points3:
    """Apply a pose to points.

    Parameters
    ----------
    pose : (4, 4) float64
        ``T_a_b``.
    points : (..., 3) float64
        Points in frame ``b``, metres; any leading batch shape.

    Returns
    -------
    points_a : (..., 3) float64
        The same points in frame ``a``.
    """
    pts = np.asarray(points, dtype=np.float64)
    return pts @ pose[:3, :3].T + pose[:3, 3]


def transform_vectors(pose: Pose, vectors: Points3) -> Points3:
    """Rotate direction or displacement vectors by a pose (translation ignored).

    Parameters
    ----------
    pose : (4, 4) float64
        ``T_a_b``.
    vectors : (..., 3) float64
        Vectors in frame ``b``; any leading batch shape.

    Returns
    -------
    vectors_a : (..., 3) float64
        The vectors expressed in frame ``a``.
    """
    return np.asarray(vectors, dtype=np.float64) @ pose[:3, :3].T


def random_rigid_transform(
    rng: np.random.Generator | None = None, *, max_translation_m: float = 1.0
) -> Pose:
    """Draw a uniformly random rotation and a uniform translation.

    Parameters
    ----------
    rng : numpy.random.Generator, optional
        Source of randomness; ``None`` means ``default_rng()``.
    max_translation_m : float
        Each translation component is uniform in ``[-max, max]`` metres.

    Returns
    -------
    pose : (4, 4) float64
        A random rigid transform.
    """
    rng = np.random.default_rng() if rng is None else rng
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    from afford_sim.geometry.rotations import quat_to_matrix

    return make_pose(
        quat_to_matrix(q), rng.uniform(-max_translation_m, max_translation_m, size=3)
    )
