"""Plane polygons for room layouts and support-surface annotations.

A polygon is a ``(k, 2) float64`` array of ``x, y`` vertices in the world
frame, metres, counter-clockwise seen from +z, without the first vertex repeated. A *region* is
an outer polygon minus zero or more hole polygons (the floor minus the furniture footprints).
Pure numpy; nothing here knows about furniture.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from afford_sim._typing import Array

__all__ = [
    "convex_polygons_overlap",
    "points_in_polygon",
    "points_in_region",
    "polygon_area",
    "rectangle_xy",
    "regular_polygon_xy",
    "transform_polygon",
]


def rectangle_xy(lo_xy: ArrayLike, hi_xy: ArrayLike) -> Array:
    """Axis-aligned rectangle between two corners.

    Parameters
    ----------
    lo_xy, hi_xy : (2,) float64
        Opposite corners, metres; ``hi_xy > lo_xy``.

    Returns
    -------
    polygon : (4, 2) float64
        Counter-clockwise corners, starting at ``lo_xy``.
    """
    (x0, y0), (x1, y1) = np.asarray(lo_xy, dtype=np.float64), np.asarray(hi_xy, dtype=np.float64)
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def regular_polygon_xy(
    center_xy: ArrayLike, radius: float, n: int, phase_rad: float = 0.0
) -> Array:
    """Regular ``n``-gon inscribed in a circle.

    Parameters
    ----------
    center_xy : (2,) float64
        Centre, metres.
    radius : float
        Circumradius, metres.
    n : int
        Number of vertices (>= 3).
    phase_rad : float
        Angle of the first vertex, radians.

    Returns
    -------
    polygon : (n, 2) float64
        Counter-clockwise vertices.
    """
    a = phase_rad + 2.0 * np.pi * np.arange(n) / n
    c = np.asarray(center_xy, dtype=np.float64)
    return c + radius * np.stack([np.cos(a), np.sin(a)], axis=1)


def transform_polygon(pose: ArrayLike, polygon_xy: ArrayLike) -> Array:
    """Move a polygon by the planar part of a pose (rotation about z and x, y translation).

    Parameters
    ----------
    pose : (4, 4) float64
        ``T_world_local``; only yaw and the x, y translation are used.
    polygon_xy : (k, 2) float64
        Polygon in the local frame, metres.

    Returns
    -------
    polygon : (k, 2) float64
        The polygon in the world frame (a rotation keeps it counter-clockwise).
    """
    p = np.asarray(polygon_xy, dtype=np.float64)
    T = np.asarray(pose, dtype=np.float64)
    return p @ T[:2, :2].T + T[:2, 3]


def polygon_area(polygon_xy: ArrayLike) -> float:
    """Signed area by the shoelace formula (positive when counter-clockwise), square metres.

    Parameters
    ----------
    polygon_xy : (k, 2) float64
        Vertices, metres.

    Returns
    -------
    area : float
        Signed area, square metres.
    """
    p = np.asarray(polygon_xy, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def points_in_polygon(points_xy: ArrayLike, polygon_xy: ArrayLike) -> np.ndarray:
    """Even-odd test of points against a simple polygon.

    Parameters
    ----------
    points_xy : (n, 2) float64
        Query points, metres (extra columns such as z are ignored).
    polygon_xy : (k, 2) float64
        Simple polygon, either orientation, metres.

    Returns
    -------
    inside : (n,) bool
        True strictly inside (points on an edge may go either way).
    """
    pts = np.asarray(points_xy, dtype=np.float64)[:, :2]
    poly = np.asarray(polygon_xy, dtype=np.float64)
    x, y = pts[:, 0:1], pts[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    straddle = (y0 > y) != (y1 > y)
    dy = np.where(y1 == y0, 1.0, y1 - y0)
    x_cross = x0 + (y - y0) * (x1 - x0) / dy
    crossings = np.count_nonzero(straddle & (x < x_cross), axis=1)
    return np.asarray(crossings % 2 == 1)


def points_in_region(
    points_xy: ArrayLike, outer_xy: ArrayLike, holes_xy: tuple[Array, ...] | list[Array] = ()
) -> np.ndarray:
    """Test points against a region: inside ``outer_xy`` and outside every hole.

    Parameters
    ----------
    points_xy : (n, 2) float64
        Query points, metres (extra columns are ignored).
    outer_xy : (k, 2) float64
        Outer boundary, metres.
    holes_xy : sequence of (m, 2) float64
        Holes, metres.

    Returns
    -------
    inside : (n,) bool
        True where the point lies in the region.
    """
    inside = points_in_polygon(points_xy, outer_xy)
    for hole in holes_xy:
        inside &= ~points_in_polygon(points_xy, hole)
    return inside


def _project(polygon: np.ndarray, axis: np.ndarray) -> tuple[float, float]:
    s = polygon @ axis
    return float(s.min()), float(s.max())


def convex_polygons_overlap(a_xy: ArrayLike, b_xy: ArrayLike, margin_m: float = 0.0) -> bool:
    """Separating-axis test of two convex polygons, with a clearance.

    Parameters
    ----------
    a_xy, b_xy : (k, 2) float64
        Convex polygons, metres.
    margin_m : float
        Required gap, metres: polygons closer than this count as overlapping. A negative margin
        lets them touch or interpenetrate by that much.

    Returns
    -------
    overlap : bool
        True when no separating axis leaves a gap of at least ``margin_m``.
    """
    a = np.asarray(a_xy, dtype=np.float64)
    b = np.asarray(b_xy, dtype=np.float64)
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        lengths = np.linalg.norm(normals, axis=1)
        for n in normals[lengths > 0] / lengths[lengths > 0, None]:
            a_lo, a_hi = _project(a, n)
            b_lo, b_hi = _project(b, n)
            if a_hi + margin_m <= b_lo or b_hi + margin_m <= a_lo:
                return False
    return True
