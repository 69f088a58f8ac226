"""Convex outlines in the plane: samples along them, grids and tests inside them (pure numpy).

A polygon is a ``(k, 2) float64`` array of ``x, y`` vertices, metres, counter-clockwise, without
the first vertex repeated (as in :mod:`afford_sim.scenes.modelling.polygons`). Used by the
physics check's footprint rays and by the ground truth's footprints; light to import (the
physics check must not pull in :mod:`afford_sim.scenes` and its mesh libraries).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from afford_sim._typing import Array

__all__ = ["grid_in_convex", "inside_convex", "outline_samples"]


def outline_samples(polygon_xy: ArrayLike, step_m: float) -> Array:
    """Points along a closed polygon's outline, its vertices included, at most ``step_m`` apart.

    Parameters
    ----------
    polygon_xy : (k, 2) float64
        Polygon, metres (one vertex, or two, come back as they are).
    step_m : float
        Largest spacing, metres (> 0).

    Returns
    -------
    points : (m, 2) float64
        From each vertex towards the next, metres.
    """
    ring = np.asarray(polygon_xy, dtype=np.float64).reshape(-1, 2)
    if len(ring) < 2:
        return ring
    out = []
    for a, b in zip(ring, np.roll(ring, -1, axis=0), strict=True):
        n = max(int(np.ceil(np.linalg.norm(b - a) / step_m)), 1)
        out.append(a + (b - a) * (np.arange(n) / n)[:, None])
    return np.concatenate(out)


def inside_convex(
    points_xy: ArrayLike, polygon_xy: ArrayLike, *, strict: bool = False
) -> np.ndarray:
    """Which points lie inside a counter-clockwise convex polygon.

    Parameters
    ----------
    points_xy : (n, 2) float64
        Query points, metres.
    polygon_xy : (k, 2) float64
        Convex polygon, counter-clockwise, metres; with fewer than 3 vertices nothing is inside.
    strict : bool
        Points on an edge count as outside (else as inside).

    Returns
    -------
    inside : (n,) bool
    """
    pts = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    ring = np.asarray(polygon_xy, dtype=np.float64).reshape(-1, 2)
    if len(ring) < 3:
        return np.zeros(len(pts), dtype=bool)
    inside = np.ones(len(pts), dtype=bool)
    for a, b in zip(ring, np.roll(ring, -1, axis=0), strict=True):
        cross = (b[0] - a[0]) * (pts[:, 1] - a[1]) - (b[1] - a[1]) * (pts[:, 0] - a[0])
        inside &= cross > 0.0 if strict else cross >= 0.0
    return inside


def grid_in_convex(polygon_xy: ArrayLike, step_m: float) -> Array:
    """Return the points of a ``step_m`` grid (its box's cell centres) inside a convex polygon.

    Parameters
    ----------
    polygon_xy : (k, 2) float64
        Convex polygon, counter-clockwise, metres.
    step_m : float
        Grid spacing, metres (> 0).

    Returns
    -------
    points : (m, 2) float64
        Metres; empty for a polygon of fewer than 3 vertices.
    """
    ring = np.asarray(polygon_xy, dtype=np.float64).reshape(-1, 2)
    lo, hi = ring.min(axis=0), ring.max(axis=0)
    gx, gy = (np.arange(lo[i] + step_m / 2, hi[i], step_m) for i in range(2))
    grid = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
    return grid[inside_convex(grid, ring)]
