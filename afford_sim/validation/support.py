"""Which scene part should carry an object at its predicted pose (support inference).

When a check is given no support, it infers one from the predicted pose, before anything is
simulated, with the same numpy geometry for every engine (both collide the scene as the same
convex pieces):

- **Place, Fill**: the scene piece met first by vertical rays cast down from the object's lowest
  points (the object's collision vertices within ``config.support_band_m`` of its lowest one).
  A ray that starts inside a piece meets it at 0 when the start lies within
  ``config.support_inside_m`` of the piece's upper surface, and ignores it when deeper (inside
  a wall).
- **Hang**: the scene piece nearest to the object (the one in contact, if any), floor pieces
  excluded (a hanging object must not be carried by the floor).

The support is reported as a *part* name: a piece ``"table_0/3"`` belongs to part ``"table_0"``
(:func:`part_of`), and any piece of that part may carry the object. A mesh scene decomposed into
``"scene/<k>"`` pieces is one part, ``"scene"``; it has no floor part.

Distances to a piece use its hull's face planes: for a point outside, the largest signed
plane distance, which is exact where the closest feature is a face and a lower bound near
edges and corners; that is enough to rank pieces.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from afford_sim._typing import Array, Points3, Pose
from afford_sim.validation.config import ValidationConfig

__all__ = ["SceneHulls", "in_part", "infer_support", "part_of"]

_PARALLEL_EPS = 1e-9
"""Face normals with ``|n_z|`` under this are vertical (parallel to the ray); dimensionless."""
_INSIDE_TOL_M = 1e-9
"""Slack of the ray-slab test, metres (numerical, not a validation tolerance)."""


def part_of(geom: str) -> str:
    """Return the part a scene geom belongs to (``"table_0/3"`` -> ``"table_0"``)."""
    return geom.rsplit("/", 1)[0] if "/" in geom else geom


def in_part(geom: str, name: str) -> bool:
    """Whether a scene geom is ``name`` or lies under it in the ``"/"`` path of piece names.

    ``in_part("table_1/0", "table_1")`` and ``in_part("table_1", "table_1")`` hold, but
    ``in_part("table_10/0", "table_1")`` does not: names are matched by path segment, never by
    text prefix (``table_1`` is not ``table_10``).
    """
    return geom == name or geom.startswith(name + "/")


@dataclass(frozen=True)
class SceneHulls:
    """Face planes of the static convex scene pieces, stacked for vectorised queries.

    Attributes
    ----------
    names : tuple of str
        Piece names, in the order given.
    normals : (p, 3) float64
        Outward unit normals of every hull face of every piece, world frame.
    offsets : (p,) float64
        Plane offsets, metres: a point ``x`` is inside a piece when ``normals @ x + offsets <= 0``
        for all its faces.
    starts : (k,) int
        Index of each piece's first face in ``normals``.
    """

    names: tuple[str, ...]
    normals: Array
    offsets: Array
    starts: np.ndarray

    @classmethod
    def from_pieces(cls, pieces_world: Mapping[str, Points3]) -> SceneHulls:
        """Build from convex pieces ``name -> (n, 3)`` vertices (world frame, metres)."""
        from scipy.spatial import ConvexHull, QhullError

        names, normals, offsets, starts = [], [], [], []
        total = 0
        for name, vertices in pieces_world.items():
            v = np.asarray(vertices, dtype=np.float64)
            try:
                eq = ConvexHull(v).equations
            except QhullError:  # a flat piece (a scanned floor patch): joggle it into a slab
                eq = ConvexHull(v, qhull_options="QJ").equations
            names.append(str(name))
            normals.append(eq[:, :3])
            offsets.append(eq[:, 3])
            starts.append(total)
            total += len(eq)
        if not names:
            return cls((), np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.intp))
        return cls(tuple(names), np.concatenate(normals), np.concatenate(offsets),
                   np.asarray(starts, dtype=np.intp))  # fmt: skip

    def ray_down(self, points_world: Points3, inside_tol_m: float = np.inf) -> Array:
        """Distance down (along world -z) from each point to each piece.

        Parameters
        ----------
        points_world : (m, 3) float64
            Ray origins, world frame, metres.
        inside_tol_m : float
            An origin inside a piece counts as on it (distance 0) only when it lies at most
            this far below the piece's upper surface; deeper, the piece is not below the point
            (the point is in a wall, say) and counts as missed. Metres.

        Returns
        -------
        distances : (m, k) float64
            Metres to the first point of each piece below (0 when the origin is inside it);
            ``inf`` where the ray misses.
        """
        s = points_world @ self.normals.T + self.offsets  # (m, p): > 0 outside the face
        nz = self.normals[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            # inside face i along x - t e_z:  s_i - t nz_i <= 0
            lower = np.where(nz > _PARALLEL_EPS, s / nz, -np.inf)
            upper = np.where(nz < -_PARALLEL_EPS, s / nz, np.inf)
        blocked = (np.abs(nz) <= _PARALLEL_EPS) & (s > _INSIDE_TOL_M)
        t_raw = np.maximum.reduceat(lower, self.starts, axis=1)  # < 0: below the upper surface
        t_lo = np.maximum(t_raw, 0.0)
        t_hi = np.minimum.reduceat(upper, self.starts, axis=1)
        hit = ~np.logical_or.reduceat(blocked, self.starts, axis=1) & (t_lo <= t_hi + _INSIDE_TOL_M)
        hit &= t_raw >= -inside_tol_m
        return np.where(hit, t_lo, np.inf)

    def distances(self, points_world: Points3) -> Array:
        """Plane-bound distance from a point set to each piece, metres.

        Parameters
        ----------
        points_world : (m, 3) float64
            Points, world frame, metres.

        Returns
        -------
        distances : (k,) float64
            For each piece, the smallest over the points of the largest signed face distance
            (negative: a point is inside the piece).
        """
        s = points_world @ self.normals.T + self.offsets
        return np.maximum.reduceat(s, self.starts, axis=1).min(axis=0)


def _lowest(points_object: Points3, T_world_object: Pose, band_m: float) -> Points3:
    points = points_object @ T_world_object[:3, :3].T + T_world_object[:3, 3]
    z = points[:, 2]
    return points[z <= z.min() + band_m]


def infer_support(
    hulls: SceneHulls,
    points_object: Points3,
    T_world_object: Pose,
    kind: str,
    config: ValidationConfig,
) -> str:
    """Infer the scene part that should carry the object at its predicted pose.

    Parameters
    ----------
    hulls : SceneHulls
        The static scene pieces.
    points_object : (n, 3) float64
        The object's collision vertices, object frame, metres.
    T_world_object : (4, 4) float64
        The predicted pose.
    kind : {"place", "hang", "fill"}
        Affordance criterion.
    config : ValidationConfig
        Supplies ``support_band_m``, ``support_inside_m`` and ``floor_prefix``.

    Returns
    -------
    support : str
        Part name (see :func:`part_of`), or ``""`` when nothing lies below (Place, Fill) or no
        piece but the floor exists (Hang).
    """
    if not hulls.names:
        return ""
    if kind == "hang":
        d = hulls.distances(points_object @ T_world_object[:3, :3].T + T_world_object[:3, 3])
        floor = np.array([in_part(n, config.floor_prefix) for n in hulls.names])
        d = np.where(floor, np.inf, d)
        k = int(np.argmin(d))
        return part_of(hulls.names[k]) if np.isfinite(d[k]) else ""
    lowest = _lowest(points_object, T_world_object, config.support_band_m)
    t = hulls.ray_down(lowest, inside_tol_m=config.support_inside_m)
    nearest = t.min(axis=0)  # (k,) first hit of any lowest point, per piece
    k = int(np.argmin(nearest))
    return part_of(hulls.names[k]) if np.isfinite(nearest[k]) else ""
