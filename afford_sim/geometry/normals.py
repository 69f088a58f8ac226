"""Surface normals of a point cloud at chosen points: local PCA, oriented toward a viewpoint.

A scan has no inside, so a plane fit alone cannot tell a board's top from its underside. The
normal at a point is the eigenvector of the smallest eigenvalue of the covariance of its ``k``
nearest cloud points, flipped to face the point's *viewpoint*: the camera that saw it (exact for
a scan, whose every point was seen from the side it faces) or, when cameras are unknown, a single
interior point such as the room's centre (a heuristic: wrong for the top of a board above it).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from afford_sim._checks import check_points
from afford_sim._typing import Points3
from afford_sim.errors import ShapeError

__all__ = ["estimate_normals", "fit_local_planes"]


def estimate_normals(
    cloud: Points3,
    at: Points3,
    viewpoints: Points3,
    *,
    k: int = 16,
    tree: cKDTree | None = None,
) -> Points3:
    """Estimate outward unit normals of a cloud's surface at given points.

    Parameters and errors are those of :func:`fit_local_planes`.

    Returns
    -------
    normals : (m, 3) float64
        Unit normals; a row of zeros where the neighbourhood is degenerate.
    """
    return fit_local_planes(cloud, at, viewpoints, k=k, tree=tree)[0]


def fit_local_planes(
    cloud: Points3,
    at: Points3,
    viewpoints: Points3,
    *,
    k: int = 16,
    tree: cKDTree | None = None,
) -> tuple[Points3, Points3]:
    """Fit a plane to the ``k`` nearest cloud points of each point: normal and projection.

    Projecting a noisy scan point onto the plane of its neighbours removes most of its noise
    along the normal (the plane's offset averages ``k`` points), which matters where a pose is
    built on the point: a support point 6 mm above the true surface (a Kinect's noise at 2 m)
    makes a placed object start 6 mm too high.

    Parameters
    ----------
    cloud : (n, 3) float64
        The cloud, world frame, metres; ``n >= 3``.
    at : (m, 3) float64
        Points where normals are wanted (usually cloud points), world frame, metres.
    viewpoints : (m, 3) or (3,) float64
        Where each point was seen from (its camera centre), or one point for all, world frame,
        metres. Normals are flipped to face it.
    k : int
        Neighbours of the plane fit (>= 3).
    tree : scipy.spatial.cKDTree, optional
        A KD-tree of ``cloud`` to reuse.

    Returns
    -------
    normals : (m, 3) float64
        Unit normals; a row of zeros where the neighbourhood is degenerate (all points on a line).
    projected : (m, 3) float64
        Each point moved along its normal onto its plane (unchanged where degenerate), metres.

    Raises
    ------
    ShapeError
        Bad arrays, ``k < 3`` or fewer than three cloud points.
    """
    pts = check_points(cloud, "cloud", min_count=3)
    query = check_points(at, "at")
    view = np.asarray(viewpoints, dtype=np.float64)
    if view.shape == (3,):
        view = np.broadcast_to(view, query.shape)
    if view.shape != query.shape or not np.isfinite(view).all():
        raise ShapeError(
            f"viewpoints: expected (3,) or {query.shape} finite metres (one per point of `at`), "
            f"found shape {view.shape}"
        )
    if k < 3:
        raise ShapeError(f"k: expected at least 3 neighbours for a plane fit, found {k}")
    if len(query) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    tree = cKDTree(pts) if tree is None else tree
    _, idx = tree.query(query, k=min(k, len(pts)))
    nb = pts[idx]
    mean = nb.mean(axis=1)
    centred = nb - mean[:, None, :]
    cov = np.einsum("mki,mkj->mij", centred, centred)
    evals, evecs = np.linalg.eigh(cov)
    normals = evecs[:, :, 0]
    towards = view - query
    flip = np.einsum("mi,mi->m", normals, towards) < 0
    normals[flip] *= -1.0
    degenerate = evals[:, 1] <= 1e-12 * np.maximum(evals[:, 2], 1e-300)
    normals[degenerate] = 0.0
    offset = np.einsum("mi,mi->m", query - mean, normals)
    projected = query - offset[:, None] * normals
    return np.asarray(normals), np.asarray(projected)
