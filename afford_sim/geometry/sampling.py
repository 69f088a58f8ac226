"""Seeded surface sampling: meshes become dense point clouds.

Area-weighted uniform sampling as in the interaction-tensor training tool ("make dense"): a
triangle is picked with probability proportional to its area, then a uniform point inside it,
``p = (1 - sqrt(r1)) A + sqrt(r1) (1 - r2) B + sqrt(r1) r2 C`` with ``r1, r2 ~ U[0, 1)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afford_sim._typing import Indices, Points3
from afford_sim.errors import ShapeError
from afford_sim.geometry.mesh import TriangleMesh, triangle_areas

__all__ = ["SurfaceSample", "sample_surface"]


@dataclass(frozen=True)
class SurfaceSample:
    """Points drawn on a mesh surface.

    Attributes
    ----------
    points : (n, 3) float64
        Sampled points in the mesh frame, metres.
    face_index : (n,) intp
        Index of the triangle each point lies on.
    """

    points: Points3
    face_index: Indices


def sample_surface(
    mesh: TriangleMesh, n_points: int, rng: np.random.Generator | None = None
) -> SurfaceSample:
    """Sample points uniformly by area on a mesh surface.

    Parameters
    ----------
    mesh : TriangleMesh
        Mesh with at least one non-degenerate triangle.
    n_points : int
        Number of points to draw (> 0).
    rng : numpy.random.Generator, optional
        Source of randomness; ``None`` means ``default_rng()``.

    Returns
    -------
    sample : SurfaceSample
        The points and the triangle each came from.

    Raises
    ------
    ShapeError
        If the mesh has no faces or zero area, or ``n_points < 1``.
    """
    rng = np.random.default_rng() if rng is None else rng
    if n_points < 1:
        raise ShapeError(
            f"n_points: expected a positive count, found {n_points}; ask for at least 1 point",
            name="n_points",
        )
    if len(mesh.faces) == 0:
        raise ShapeError(
            "mesh: expected triangles to sample, found a mesh with no faces; "
            "load it as a point cloud instead",
            name="mesh",
            expected=(None, 3),
            actual=mesh.faces.shape,
        )
    areas = triangle_areas(mesh.vertices, mesh.faces)
    total = areas.sum()
    if not total > 0:
        raise ShapeError(
            "mesh: expected a positive surface area, found 0 (all triangles degenerate); "
            "check the file's units and faces",
            name="mesh",
        )
    cdf = np.cumsum(areas / total)
    cdf[-1] = 1.0
    face = np.searchsorted(cdf, rng.random(n_points), side="right").astype(np.intp)
    face = np.minimum(face, len(areas) - 1)
    r1 = np.sqrt(rng.random(n_points))[:, None]
    r2 = rng.random(n_points)[:, None]
    tri = mesh.vertices[mesh.faces[face]]
    points = (1.0 - r1) * tri[:, 0] + r1 * (1.0 - r2) * tri[:, 1] + r1 * r2 * tri[:, 2]
    return SurfaceSample(points=points, face_index=face)
