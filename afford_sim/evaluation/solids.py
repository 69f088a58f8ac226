"""Convex scene solids as half-space sets: which points lie inside the scene's geometry.

The generated rooms are unions of convex pieces
(:class:`afford_sim.scenes.rooms.assembly.ScenePart`),
so "is this point inside the scene" is exact: a point is inside a piece when it is on the inner
side of every face plane of the piece's hull. :func:`cylinder_offsets` samples the volume of a
vertical cylinder, which is how the ground truth asks whether the space an object needs is free.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from afford_sim._checks import check_points
from afford_sim._typing import Array, Points3

__all__ = ["ConvexSolids", "cylinder_offsets"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class ConvexSolids:
    """Convex pieces of a scene as face planes.

    Attributes
    ----------
    names : tuple of str
        Piece names, ``"<part>/<k>"`` like the MJCF geoms.
    parts : tuple of str
        Owning part of each piece (the name before the last ``/``).
    equations : tuple of (f, 4) float64
        Face planes ``n . x + d <= 0`` inside, unit outward normals ``n``, one array per piece.
    lo, hi : (k, 3) float64
        Bounding box of each piece, world frame, metres.
    """

    names: tuple[str, ...]
    parts: tuple[str, ...]
    equations: tuple[Array, ...]
    lo: Points3
    hi: Points3

    @classmethod
    def from_pieces(cls, pieces: Mapping[str, Points3]) -> ConvexSolids:
        """Build the planes of named convex pieces.

        Parameters
        ----------
        pieces : mapping of str to (n, 3) float64
            Vertices of each convex piece, world frame, metres. Flat or degenerate pieces
            (no volume) are skipped and logged.

        Returns
        -------
        solids : ConvexSolids
        """
        names, eqs, lo, hi = [], [], [], []
        for name, verts in pieces.items():
            v = check_points(verts, f"pieces[{name!r}]")
            try:
                hull = ConvexHull(v)
            except (QhullError, ValueError) as err:
                log.info("skipping degenerate piece %s: %s", name, str(err).splitlines()[0])
                continue
            names.append(str(name))
            eqs.append(np.asarray(hull.equations, dtype=np.float64))
            lo.append(v.min(axis=0))
            hi.append(v.max(axis=0))
        return cls(
            names=tuple(names),
            parts=tuple(n.rpartition("/")[0] or n for n in names),
            equations=tuple(eqs),
            lo=np.asarray(lo, dtype=np.float64).reshape(-1, 3),
            hi=np.asarray(hi, dtype=np.float64).reshape(-1, 3),
        )

    def inside(
        self, points: Points3, margin_m: float = 0.0, *, exclude: NDArray[np.bool_] | None = None
    ) -> NDArray[np.bool_]:
        """Which points lie deeper than ``margin_m`` inside some piece.

        Parameters
        ----------
        points : (n, 3) float64
            Points, world frame, metres.
        margin_m : float
            Depth a point must exceed inside a piece, metres (0: strictly inside).
        exclude : (k,) bool, optional
            Pieces to ignore (the hook an object hangs on).

        Returns
        -------
        inside : (n,) bool
        """
        pts = check_points(points, "points")
        out = np.zeros(len(pts), dtype=bool)
        if len(pts) == 0:
            return out
        p_lo, p_hi = pts.min(axis=0), pts.max(axis=0)
        near = np.all((self.lo - margin_m <= p_hi) & (self.hi + margin_m >= p_lo), axis=1)
        if exclude is not None:
            near &= ~exclude
        for k in np.flatnonzero(near).tolist():
            box = np.all((pts >= self.lo[k]) & (pts <= self.hi[k]), axis=1) & ~out
            if not box.any():
                continue
            eq = self.equations[k]
            depth = pts[box] @ eq[:, :3].T + eq[:, 3]
            out[np.flatnonzero(box)[np.all(depth < -margin_m, axis=1)]] = True
        return out

    def pieces_near(self, point: Points3, radius_m: float) -> NDArray[np.bool_]:
        """Pieces whose bounding box comes within ``radius_m`` of a point ((3,) float64, m)."""
        p = np.asarray(point, dtype=np.float64)
        gap = np.maximum(np.maximum(self.lo - p, p - self.hi), 0.0)
        return np.asarray(np.linalg.norm(gap, axis=1) <= radius_m)


def cylinder_offsets(radius_m: float, height_m: float, step_m: float, n_angles: int) -> Points3:
    """Sample points filling a vertical cylinder whose bottom centre is the origin.

    Parameters
    ----------
    radius_m, height_m : float
        Cylinder radius and height, metres.
    step_m : float
        Spacing of the rings across the radius and of the layers along the height, metres.
    n_angles : int
        Fewest points per ring; rings get more so that neighbours are at most ``step_m``
        apart (the axis itself gets one point per layer).

    Returns
    -------
    offsets : (m, 3) float64
        Sample points, metres: the axis, rings at radii up to ``radius_m`` (the outer ring on
        the surface), layers from ``z = 0`` to ``z = height_m`` inclusive.
    """
    n_rings = max(1, int(np.ceil(radius_m / step_m)))
    n_layers = max(1, int(np.ceil(height_m / step_m)))
    rings = [np.zeros((1, 2))]
    for r in np.linspace(0.0, radius_m, n_rings + 1)[1:]:
        n = max(n_angles, int(np.ceil(2.0 * np.pi * r / step_m)))
        a = np.arange(n) * 2.0 * np.pi / n
        rings.append(r * np.column_stack([np.cos(a), np.sin(a)]))
    disc = np.concatenate(rings)
    z = np.linspace(0.0, height_m, n_layers + 1)
    return np.concatenate([np.column_stack([disc, np.full(len(disc), zk)]) for zk in z])
