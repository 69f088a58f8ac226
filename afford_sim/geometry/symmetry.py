"""Continuous rotational symmetry of an object: the axis a pose error should not count.

A can rolled about its axis, a nail turned about its shank or a ball turned any way is the same
object in the same place, so pose benchmarks measure rotation error modulo the object's
symmetries (BOP's MSSD, ADD-S). :func:`symmetry_axes` finds the axes of continuous rotational
symmetry of a surface: among the principal axes through the centroid, those about which the
surface turned by several angles maps onto itself within a tolerance. :func:`symmetric_angle`
is then the rotation between two poses that the symmetry does not absorb.

Pure numpy (and scipy's KD-tree).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from afford_sim._checks import check_points
from afford_sim._typing import Points3, Pose

__all__ = ["SYMMETRY_ANGLES_DEG", "symmetric_angle", "symmetry_axes"]

SYMMETRY_ANGLES_DEG = (17.0, 45.0, 90.0, 133.0)
"""Turns tried about each candidate axis (an odd one rules out a many-sided prism's discrete
symmetry: a hexagonal pencil is 60-degree symmetric, not continuously)."""


def _turn(axis: NDArray[np.float64], angle_rad: float) -> NDArray[np.float64]:
    """Rotation matrix of ``angle_rad`` about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1.0 - np.cos(angle_rad)) * (k @ k)


def symmetry_axes(
    points: Points3, tol_m: float = 0.001, *, n_queries: int = 2000
) -> NDArray[np.float64]:
    """Return the axes of continuous rotational symmetry of a surface sample.

    Parameters
    ----------
    points : (n, 3) float64
        Points spread evenly and densely over the object's surface (area-weighted samples,
        tens of thousands: their spacing adds to the distances measured), object frame, metres.
    tol_m : float
        How much farther from the surface the turned points may lie than unturned ones
        (99th percentiles of the distance to the nearest other sample, whose floor is the
        sample spacing), metres (1 mm: a turn that moves the surface less is invisible to a
        gripper and to the pose tolerances of a check).
    n_queries : int
        Points turned (an even subset of ``points``, left out of the reference).

    Returns
    -------
    axes : (k, 3) float64
        Unit axes (object frame) through the centroid, k = 0 (no symmetry), 1 (a body of
        revolution) or 3 (a sphere: every axis, reported as the principal axes).
    """
    pts = check_points(points, "points", min_count=10)
    centre = pts.mean(axis=0)
    rel = pts - centre
    _, vecs = np.linalg.eigh(rel.T @ rel)
    pick = np.zeros(len(rel), dtype=bool)
    pick[:: max(2, len(rel) // n_queries)] = True
    query, tree = rel[pick], cKDTree(rel[~pick])
    floor = float(np.quantile(tree.query(query)[0], 0.99))  # the spacing, unturned
    tol = floor + float(tol_m)
    found = []
    for k in range(3):
        axis = vecs[:, k]
        ok = True
        for angle in SYMMETRY_ANGLES_DEG:
            turned = query @ _turn(axis, float(np.radians(angle))).T
            d, _ = tree.query(turned)
            if float(np.quantile(d, 0.99)) > tol:
                ok = False
                break
        if ok:
            found.append(axis)
    if len(found) >= 2:  # two symmetry axes make every axis one: a sphere
        return np.asarray(vecs.T, dtype=np.float64)
    return np.asarray(found, dtype=np.float64).reshape(-1, 3)


def symmetric_angle(T_a: Pose, T_b: Pose, axes: NDArray[np.float64] | None = None) -> float:
    """Return the rotation between two poses of an object, modulo its symmetry (rad).

    Parameters
    ----------
    T_a, T_b : (4, 4) float64
        ``T_world_object`` of the two poses.
    axes : (k, 3) float64, optional
        The object's symmetry axes (:func:`symmetry_axes`): none, the full rotation angle; one
        axis ``a``, the angle between ``R_a a`` and ``R_b a`` (the least rotation among those
        that differ by a turn about ``a``); three (a sphere), 0.

    Returns
    -------
    angle : float
        In [0, pi] radians.
    """
    k = 0 if axes is None else len(axes)
    if k >= 3:
        return 0.0
    if k == 1:
        assert axes is not None
        u, v = T_a[:3, :3] @ axes[0], T_b[:3, :3] @ axes[0]
        return float(np.arctan2(np.linalg.norm(np.cross(u, v)), float(u @ v)))
    r = T_a[:3, :3].T @ T_b[:3, :3]
    sin = 0.5 * float(np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]))
    return float(np.arctan2(sin, 0.5 * (np.trace(r) - 1.0)))  # exact near 0, unlike arccos
