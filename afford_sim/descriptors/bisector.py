"""The bisector surface (IBS) between a query object and a scene object.

Spec: ``shared/docs/it-method.md`` §1.3. A bisector point is a Voronoi vertex of the joint cloud
``X = Q ∪ S`` that belongs to the region of at least one query site and one scene site, which is
the circumcentre of a Delaunay tetrahedron with both kinds of vertex. Points farther than
``rho = 0.5 * clip_scale * diag(bbox(Q))`` from the query centroid are clipped.

Deviation from the authors' code (documented, exact): before triangulating we drop scene points
farther than ``2 rho + r_q`` from the query centroid, ``r_q`` the query cloud's radius about its
centroid. A kept vertex ``u`` (``|u - c| <= rho``) has an empty circumsphere of radius
``d <= |u - q| <= rho + r_q`` for the query site ``q`` it touches, so every site that could lie in
or on that sphere is within ``2 rho + r_q`` of ``c``: the kept vertices are identical with and
without the crop, and the triangulation is several times smaller. The authors' qhull output
parser also had small quirks (§10.5) that we do not reproduce.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import Delaunay

from afford_sim._checks import check_points
from afford_sim._typing import Points3, Vector3
from afford_sim.errors import ConfigError

__all__ = ["Bisector", "circumcentres", "compute_bisector"]

_QHULL_OPTIONS = "Qbb Qc Q12 QJ"
"""qhull options: scipy's defaults, with joggle instead of the point at infinity (Qz)."""

_DEGENERATE_REL = 1e-12
"""Tetrahedra with ``|6 V| < _DEGENERATE_REL * L**3`` (``L`` the longest edge) count as flat."""


@dataclass(frozen=True)
class Bisector:
    """A clipped bisector surface.

    Attributes
    ----------
    points : (k, 3) float64
        Bisector points in the scene frame, metres.
    query_centroid : (3,) float64
        Centroid of the placed query cloud, scene frame, metres.
    clip_radius_m : float
        Radius of the clipping sphere about ``query_centroid``, metres.
    n_scene_used : int
        Scene points that entered the triangulation after the exact pre-crop.
    """

    points: Points3
    query_centroid: Vector3
    clip_radius_m: float
    n_scene_used: int


def circumcentres(tetrahedra: NDArray[np.float64]) -> tuple[Points3, NDArray[np.bool_]]:
    """Circumcentres of tetrahedra.

    Parameters
    ----------
    tetrahedra : (m, 4, 3) float64
        Vertex positions, metres.

    Returns
    -------
    centres : (m, 3) float64
        Circumcentres (zero where degenerate), metres.
    valid : (m,) bool
        False for flat (degenerate) tetrahedra whose circumcentre is undefined.
    """
    a = tetrahedra[:, 0]
    b = tetrahedra[:, 1] - a
    c = tetrahedra[:, 2] - a
    d = tetrahedra[:, 3] - a
    cd = np.cross(c, d)
    db = np.cross(d, b)
    bc = np.cross(b, c)
    det = np.einsum("ij,ij->i", b, cd)
    longest = np.max(
        np.stack([np.einsum("ij,ij->i", e, e) for e in (b, c, d, c - b, d - b, d - c)]), axis=0
    )
    valid = np.abs(det) > _DEGENERATE_REL * longest**1.5
    num = (
        np.einsum("ij,ij->i", b, b)[:, None] * cd
        + np.einsum("ij,ij->i", c, c)[:, None] * db
        + np.einsum("ij,ij->i", d, d)[:, None] * bc
    )
    safe = np.where(valid, 2.0 * det, 1.0)
    centres = a + num / safe[:, None]
    centres[~valid] = 0.0
    return centres, valid


def compute_bisector(
    query_points: Points3, scene_points: Points3, *, clip_scale: float = 2.0
) -> Bisector:
    """Compute the clipped bisector surface between a placed query cloud and a scene cloud.

    Parameters
    ----------
    query_points : (n_q, 3) float64
        Query object points placed in the scene frame, metres.
    scene_points : (n_s, 3) float64
        Scene object points, scene frame, metres.
    clip_scale : float
        Factor ``s`` of the clipping radius ``rho = 0.5 * s * diag(bbox(Q))`` (default 2.0, the
        authors' GUI default, so ``rho`` is the full query bbox diagonal).

    Returns
    -------
    bisector : Bisector
        Bisector points within the clipping sphere.

    Raises
    ------
    ShapeError
        If either cloud is not (n, 3) finite or has fewer than 4 points.
    ConfigError
        If ``clip_scale`` is not positive.
    """
    q = check_points(query_points, "query_points", min_count=4)
    s = check_points(scene_points, "scene_points", min_count=4)
    if not clip_scale > 0:
        raise ConfigError(f"clip_scale: expected > 0, found {clip_scale}; the GUI default is 2.0")
    centroid = q.mean(axis=0)
    diag = float(np.linalg.norm(q.max(axis=0) - q.min(axis=0)))
    rho = 0.5 * clip_scale * diag
    r_q = float(np.sqrt(((q - centroid) ** 2).sum(axis=1).max()))
    keep = ((s - centroid) ** 2).sum(axis=1) <= (2.0 * rho + r_q) ** 2 * (1.0 + 1e-9)
    s_used = s[keep]
    if len(s_used) == 0:
        return Bisector(np.zeros((0, 3)), centroid, rho, 0)
    joint = np.concatenate([q, s_used])
    # Sampled faces of synthetic meshes are exactly coplanar, which makes qhull's default facet
    # merging take minutes; joggling ("QJ") triangulates in seconds. Circumcentres are computed
    # from the original, unjoggled coordinates.
    tri = Delaunay(joint, qhull_options=_QHULL_OPTIONS)
    simplices = tri.simplices[(tri.simplices < len(joint)).all(axis=1)]
    is_query = simplices < len(q)
    n_query = is_query.sum(axis=1)
    mixed = (n_query > 0) & (n_query < 4)
    centres, valid = circumcentres(joint[simplices[mixed]])
    centres = centres[valid]
    inside = ((centres - centroid) ** 2).sum(axis=1) <= rho**2
    return Bisector(centres[inside], centroid, rho, len(s_used))
