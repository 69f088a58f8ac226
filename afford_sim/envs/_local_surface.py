"""Surface samples of a mesh inside one ball, at a chosen density (points per square metre).

The interaction tensor compares a test point's neighbourhood, within the descriptor's crop
radius, with its training scene, which was sampled at about 10^5 points per m^2 (300k points
on a table or shelf). A whole room sampled that densely is millions of points; an env asks at
one point at a time, so :func:`sample_surface_in_ball` samples only the surface inside the crop
ball, at the training density, in a few milliseconds.

Each triangle near the ball is sampled over the smaller of two domains that both contain its
part inside the ball: the triangle itself, or the disc where the ball cuts the triangle's plane.
Counts are Poisson with mean ``density x domain area`` and points outside the triangle or the
ball are dropped, so the result is a uniform (Poisson) sample of density ``density`` on the
surface inside the ball.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from afford_sim._typing import Array, Points3, Vector3
from afford_sim.geometry.mesh import PointCloud, TriangleMesh

__all__ = ["BallSampler", "CloudBall"]

_DEGENERATE_AREA_M2 = 1e-12
"""Triangles smaller than this are skipped, square metres."""


@dataclass(frozen=True, eq=False)
class BallSampler:
    """Per-triangle tables of a mesh for sampling inside balls.

    Attributes
    ----------
    origins : (f, 3) float64
        First vertex of each triangle, metres.
    edges : (f, 2, 3) float64
        The two edges from the first vertex, metres.
    normals : (f, 3) float64
        Unit normals.
    areas : (f,) float64
        Areas, square metres.
    centres : (f, 3) float64
        Centroids, metres.
    reach : (f,) float64
        Largest distance of a vertex from its centroid, metres.
    """

    origins: Points3
    edges: Array
    normals: Points3
    areas: Array
    centres: Points3
    reach: Array

    @classmethod
    def from_mesh(cls, mesh: TriangleMesh) -> BallSampler:
        """Build the tables of ``mesh`` (world frame, metres); degenerate triangles are dropped."""
        tri = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)]
        e = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]], axis=1)
        cross = np.cross(e[:, 0], e[:, 1])
        norm = np.linalg.norm(cross, axis=1)
        keep = 0.5 * norm > _DEGENERATE_AREA_M2
        tri, e, cross, norm = tri[keep], e[keep], cross[keep], norm[keep]
        centres = tri.mean(axis=1)
        reach = np.linalg.norm(tri - centres[:, None], axis=2).max(axis=1)
        return cls(tri[:, 0], e, cross / norm[:, None], 0.5 * norm, centres, reach)

    def sample(
        self, centre: Vector3, radius_m: float, density_m2: float, rng: np.random.Generator
    ) -> Points3:
        """Sample the surface inside the ball ``|x - centre| <= radius_m``.

        Parameters
        ----------
        centre : (3,) float64
            Ball centre, world frame, metres.
        radius_m : float
            Ball radius, metres.
        density_m2 : float
            Expected points per square metre of surface.
        rng : numpy.random.Generator
            Source of the samples.

        Returns
        -------
        points : (n, 3) float64
            Points on the surface inside the ball, world frame, metres (n may be 0).
        """
        p = np.asarray(centre, dtype=np.float64)
        near = np.flatnonzero(np.linalg.norm(self.centres - p, axis=1) <= radius_m + self.reach)
        out = []
        for f in near.tolist():
            n = self.normals[f]
            d = float((p - self.origins[f]) @ n)
            if abs(d) > radius_m:
                continue
            rho2 = radius_m * radius_m - d * d
            disc_area = np.pi * rho2
            if self.areas[f] <= disc_area:  # sample the whole triangle
                k = int(rng.poisson(density_m2 * self.areas[f]))
                uv = rng.random((k, 2))
                flip = uv.sum(axis=1) > 1.0
                uv[flip] = 1.0 - uv[flip]
            else:  # sample the disc the ball cuts from the triangle's plane
                k = int(rng.poisson(density_m2 * disc_area))
                r = np.sqrt(rng.random(k) * rho2)
                t = rng.random(k) * (2 * np.pi)
                u = self.edges[f, 0] / np.linalg.norm(self.edges[f, 0])
                w = np.cross(n, u)
                disc = (p - d * n) + r[:, None] * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * w)
                uv = self._barycentric(f, disc)
                uv = uv[(uv >= 0).all(axis=1) & (uv.sum(axis=1) <= 1.0)]
            pts = self.origins[f] + uv @ self.edges[f]
            out.append(pts[np.linalg.norm(pts - p, axis=1) <= radius_m])
        return np.concatenate(out) if out else np.zeros((0, 3))

    def _barycentric(self, f: int, points: Points3) -> Array:
        """(k, 2) coordinates ``(s, t)`` of in-plane points: ``x = origin + s e0 + t e1``."""
        e = self.edges[f]
        gram = e @ e.T
        rhs = (points - self.origins[f]) @ e.T
        return np.asarray(np.linalg.solve(gram, rhs.T).T)


@dataclass(frozen=True, eq=False)
class CloudBall:
    """A scan's own points inside balls (a scan has its own density; nothing is resampled).

    Attributes
    ----------
    points : (n, 3) float64
        The scan, world frame, metres.
    normals : (n, 3) float64
        Unit normals: the file's, or fitted to 32 neighbours and turned toward the scan's
        centre (:mod:`afford_sim.geometry.normals`; a heuristic for room scans).
    tree : scipy.spatial.cKDTree
        KD-tree of ``points``.
    """

    points: Points3
    normals: Points3
    tree: Any

    @classmethod
    def from_cloud(cls, cloud: PointCloud) -> CloudBall:
        """Index a scan (world frame, metres); normals are fitted when it has none."""
        from scipy.spatial import cKDTree

        from afford_sim.geometry.normals import estimate_normals

        tree = cKDTree(cloud.points)
        normals = cloud.normals
        if normals is None:
            normals = estimate_normals(cloud.points, cloud.points, cloud.points.mean(axis=0),
                                       k=32, tree=tree)  # fmt: skip
        return cls(cloud.points, np.asarray(normals, dtype=np.float64), tree)

    def observe(self, n_points: int, rng: np.random.Generator) -> tuple[Points3, Points3]:
        """Draw ``n_points`` scan points (with replacement when the scan is smaller) and normals."""
        replace = n_points > len(self.points)
        pick = rng.choice(len(self.points), size=n_points, replace=replace)
        return self.points[pick], self.normals[pick]

    def sample(
        self, centre: Vector3, radius_m: float, density_m2: float, rng: np.random.Generator
    ) -> Points3:
        """Return the scan points within ``radius_m`` of ``centre`` (density and rng unused)."""
        idx = self.tree.query_ball_point(np.asarray(centre, dtype=np.float64), radius_m)
        return self.points[np.sort(np.asarray(idx, dtype=np.intp))]
