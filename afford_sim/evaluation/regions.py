"""Horizontal regions of support: which points stand on them, and how far inside their edges.

A support annotation (:class:`afford_sim.scenes.rooms.annotations.SupportSurface`) is a polygon with
holes at a height. An object of footprint radius ``r`` stands on it at a point when the point is
in the region and at least ``r`` from every edge of the outline and of the holes (the whole
footprint disc is on the surface).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array
from afford_sim.scenes.rooms.annotations import SupportSurface

__all__ = ["boundary_distance", "on_support"]


def _segment_distance(points_xy: Array, polygon_xy: Array) -> Array:
    """Distance of each point to the closed polyline of a polygon, metres."""
    a = np.asarray(polygon_xy, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    ab = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    ap = points_xy[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("nij,ij->ni", ap, ab) / length2, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.asarray(np.linalg.norm(points_xy[:, None, :] - closest, axis=2).min(axis=1))


def boundary_distance(
    points_xy: Array, polygon_xy: Array, holes_xy: tuple[Array, ...] | list[Array] = ()
) -> Array:
    """Distance of points to the nearest edge of a region's outline or holes.

    Parameters
    ----------
    points_xy : (n, 2+) float64
        Points, metres (columns past the second are ignored).
    polygon_xy : (k, 2) float64
        Outline, metres.
    holes_xy : sequence of (m, 2) float64
        Holes, metres.

    Returns
    -------
    distance : (n,) float64
        Unsigned distance to the closest edge, metres.
    """
    pts = np.asarray(points_xy, dtype=np.float64)[:, :2]
    if len(pts) == 0:
        return np.zeros(0)
    d = _segment_distance(pts, polygon_xy)
    for hole in holes_xy:
        d = np.minimum(d, _segment_distance(pts, hole))
    return d


def on_support(
    points: Array, support: SupportSurface, radius_m: float, height_tol_m: float
) -> NDArray[np.bool_]:
    """Which points stand on a support with a disc of ``radius_m`` fully on it.

    Parameters
    ----------
    points : (n, 3) float64
        Points (the footprint centres), world frame, metres.
    support : SupportSurface
        The annotated surface.
    radius_m : float
        Footprint radius, metres.
    height_tol_m : float
        Largest height difference of a point from the surface, metres.

    Returns
    -------
    on : (n,) bool
    """
    pts = np.asarray(points, dtype=np.float64)
    on = np.abs(pts[:, 2] - support.height_m) <= height_tol_m
    if not on.any():
        return on
    idx = np.flatnonzero(on)
    inside = support.contains_xy(pts[idx])
    idx = idx[inside]
    far = boundary_distance(pts[idx], support.polygon_xy, support.holes_xy) >= radius_m
    out = np.zeros(len(pts), dtype=bool)
    out[idx[far]] = True
    return out
