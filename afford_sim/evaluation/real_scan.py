"""Place ground truth of real RGB-D captures with per-point object labels (the OSD table scenes).

The captures (``shared/data/real/sensor/learn*.pcd``) are in the camera frame (x right, y down,
z forward) and label every pixel: one label for the background (table, walls; the most frequent
label) and one per object. The truth is built from those labels and the points, never from an iT:

1. :func:`labelled_scan` fits the dominant plane of the background points by RANSAC
   (:func:`fit_plane`), the table top, and moves everything into a *table frame*: z up along the
   plane normal (towards the camera), the origin at the centre of the plane's inliers. The
   detectors run in that frame, as they need z up.
2. :func:`real_place_labels`: a test point affords placing an object of footprint radius ``r``
   and height ``h`` when it lies on a support, which is either the table plane or the top face
   of a labelled object (its points within ``top_band_m`` of its highest point), with the
   footprint disc covered by observed points of that support (``min_coverage`` of its grid
   cells; unobserved cells such as occlusion shadows count against it), and when fewer than
   ``min_blocking_points`` scene points lie in the cylinder of radius ``r`` from
   ``height_tol_m`` above the support up to ``h``.
3. :func:`real_scan_pieces` turns the capture into convex collision pieces for the physics check:
   the table plane's inliers as a 3 cm slab, each object as the hull of its points and their
   shadow on the table (boxes and cans are convex; what the camera did not see is filled in).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError, cKDTree

from afford_sim._checks import check_points
from afford_sim._typing import Array, Points3, Pose, Vector3
from afford_sim.errors import ShapeError
from afford_sim.evaluation.config import TruthConfig
from afford_sim.evaluation.footprint import ObjectFootprint
from afford_sim.geometry.transforms import transform_points

__all__ = ["LabelledScan", "fit_plane", "labelled_scan", "real_place_labels", "real_scan_pieces"]

log = logging.getLogger(__name__)

_TABLE_SLAB_M = 0.03
"""Thickness of the table's collision slab below its plane, metres."""


def fit_plane(
    points: Points3, rng: np.random.Generator, inlier_m: float, iterations: int
) -> tuple[Vector3, float, NDArray[np.bool_]]:
    """Fit the dominant plane of a cloud by RANSAC, refined by least squares on its inliers.

    Parameters
    ----------
    points : (n, 3) float64
        Points, any frame, metres; ``n >= 3``.
    rng : numpy.random.Generator
        Source of the hypotheses.
    inlier_m : float
        Largest distance of an inlier from the plane, metres.
    iterations : int
        Hypotheses (three random points each).

    Returns
    -------
    normal : (3,) float64
        Unit normal ``n`` of the plane ``n . x + d = 0``.
    d : float
        Offset, metres.
    inliers : (n,) bool
        Points within ``inlier_m`` of the refined plane.
    """
    pts = check_points(points, "points", min_count=3)
    best_n, best_d, best_count = np.array([0.0, 0.0, 1.0]), 0.0, -1
    for _ in range(iterations):
        a, b, c = pts[rng.choice(len(pts), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            continue
        n /= norm
        d = -float(n @ a)
        count = int(np.count_nonzero(np.abs(pts @ n + d) <= inlier_m))
        if count > best_count:
            best_n, best_d, best_count = n, d, count
    inl = np.abs(pts @ best_n + best_d) <= inlier_m
    centre = pts[inl].mean(axis=0)
    _, _, vt = np.linalg.svd(pts[inl] - centre, full_matrices=False)
    n = vt[2] if vt[2] @ best_n >= 0 else -vt[2]
    d = -float(n @ centre)
    return n, d, np.abs(pts @ n + d) <= inlier_m


@dataclass(frozen=True, eq=False)
class LabelledScan:
    """A labelled capture in its table frame.

    Attributes
    ----------
    points_table : (n, 3) float64
        Valid points, table frame (z up, the table plane at z = 0), metres.
    labels : (n,) int64
        Label of each point.
    background : int
        The background label (table, walls).
    table : (n,) bool
        Points on the table plane (background plane inliers).
    T_table_camera : (4, 4) float64
        Maps camera-frame points into the table frame.
    """

    points_table: Points3
    labels: NDArray[np.int64]
    background: int
    table: NDArray[np.bool_]
    T_table_camera: Pose

    @property
    def camera_table(self) -> Vector3:
        """Camera centre in the table frame, (3,) float64, metres."""
        return np.asarray(self.T_table_camera[:3, 3], dtype=np.float64)

    def objects(self) -> list[int]:
        """Labels of the objects (every label but the background)."""
        return [int(k) for k in np.unique(self.labels) if k != self.background]


def labelled_scan(
    points_camera: Points3,
    labels: NDArray[np.integer],
    rng: np.random.Generator,
    config: TruthConfig | None = None,
) -> LabelledScan:
    """Fit the table plane of a labelled capture and express it in the table frame.

    Parameters
    ----------
    points_camera : (n, 3) float64
        Valid (finite) points, camera frame, metres.
    labels : (n,) integer
        Label of each point; the most frequent one is the background.
    rng : numpy.random.Generator
        Source of the RANSAC hypotheses.
    config : TruthConfig, optional
        ``plane_inlier_m`` and ``plane_iterations``.

    Returns
    -------
    scan : LabelledScan

    Raises
    ------
    ShapeError
        If the arrays do not match or hold fewer than three background points.
    """
    config = TruthConfig() if config is None else config
    pts = check_points(points_camera, "points_camera", min_count=3)
    lab = np.asarray(labels).astype(np.int64).ravel()
    if lab.shape != (len(pts),):
        raise ShapeError(
            f"labels: expected one label per point ({len(pts)}), found shape {lab.shape}",
            name="labels",
        )
    values, counts = np.unique(lab, return_counts=True)
    background = int(values[np.argmax(counts)])
    bg = np.flatnonzero(lab == background)
    n, d, inl = fit_plane(pts[bg], rng, config.plane_inlier_m, config.plane_iterations)
    if d < 0:  # the camera (origin) must be above the table: n . 0 + d > 0
        n, d = -n, -d
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    x /= np.linalg.norm(x)
    R_table_camera = np.stack([x, np.cross(n, x), n])
    centre = pts[bg[inl]].mean(axis=0)
    T = np.eye(4)
    T[:3, :3] = R_table_camera
    T[:3, 3] = -R_table_camera @ centre
    table = np.zeros(len(pts), dtype=bool)
    table[bg[inl]] = True
    return LabelledScan(transform_points(T, pts), lab, background, table, T)


def _coverage(support_xy: Array, centres_xy: Array, radius_m: float, cell_m: float) -> Array:
    """Fraction of each disc's grid cells that hold a support point."""
    if len(support_xy) == 0:
        return np.zeros(len(centres_xy))
    keys = np.unique(np.floor(support_xy / cell_m).astype(np.int64), axis=0)
    occupied = {(int(a), int(b)) for a, b in keys}
    k = int(np.ceil(radius_m / cell_m)) + 1
    grid = np.stack(np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1)), -1).reshape(-1, 2)
    out = np.zeros(len(centres_xy))
    for i, c in enumerate(centres_xy):
        cells = np.floor(c / cell_m).astype(np.int64) + grid
        in_disc = np.linalg.norm((cells + 0.5) * cell_m - c, axis=1) <= radius_m
        cells = cells[in_disc]
        out[i] = np.mean([(int(a), int(b)) in occupied for a, b in cells]) if len(cells) else 0.0
    return out


def real_place_labels(
    scan: LabelledScan,
    test_points: Points3,
    footprint: ObjectFootprint,
    config: TruthConfig | None = None,
) -> NDArray[np.bool_]:
    """Place ground truth of test points of a labelled capture (rules in the module docstring).

    Parameters
    ----------
    scan : LabelledScan
        The capture in its table frame.
    test_points : (m, 3) float64
        Test points, table frame, metres.
    footprint : ObjectFootprint
        The query object (radius and height are used).
    config : TruthConfig, optional
        Tolerances.

    Returns
    -------
    labels : (m,) bool
    """
    config = TruthConfig() if config is None else config
    tests = check_points(test_points, "test_points")
    pts = scan.points_table
    r, h = footprint.radius_m, footprint.height_m
    supports: list[tuple[float, Points3]] = [(0.0, pts[scan.table])]
    for k in scan.objects():
        own = pts[scan.labels == k]
        top = own[own[:, 2] >= own[:, 2].max() - config.top_band_m]
        supports.append((float(np.median(top[:, 2])), top))
    tree = cKDTree(pts[:, :2])
    out = np.zeros(len(tests), dtype=bool)
    for height, surface in supports:
        idx = np.flatnonzero((np.abs(tests[:, 2] - height) <= config.height_tol_m) & ~out)
        if not len(idx):
            continue
        cover = _coverage(surface[:, :2], tests[idx, :2], r, config.coverage_cell_m)
        idx = idx[cover >= config.min_coverage]
        for i in idx.tolist():
            near = np.asarray(tree.query_ball_point(tests[i, :2], r), dtype=np.int64)
            z = pts[near, 2] - height
            blocking = np.count_nonzero((z > config.height_tol_m) & (z <= h))
            out[i] = blocking < config.min_blocking_points
    return out


def _hull_vertices(points: Points3) -> Points3 | None:
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return None
    return np.asarray(points[hull.vertices], dtype=np.float64)


def real_scan_pieces(scan: LabelledScan) -> dict[str, Points3]:
    """Convex collision pieces of a capture, table frame (see the module docstring).

    Parameters
    ----------
    scan : LabelledScan
        The capture.

    Returns
    -------
    pieces : dict of str to (k, 3) float64
        ``"table/0"`` and ``"object_<label>/0"`` -> hull vertices, metres; objects whose points
        span no volume are left out (logged).
    """
    pts = scan.points_table
    xy = pts[scan.table, :2]
    pieces: dict[str, Points3] = {}
    slab = np.concatenate([np.column_stack([xy, np.zeros(len(xy))]),
                           np.column_stack([xy, np.full(len(xy), -_TABLE_SLAB_M)])])  # fmt: skip
    table = _hull_vertices(slab)
    if table is not None:
        pieces["table/0"] = table
    for k in scan.objects():
        own = pts[(scan.labels == k) & (pts[:, 2] > 0.0)]
        if len(own) < 4:
            continue
        hull = _hull_vertices(
            np.concatenate([own, np.column_stack([own[:, :2], np.zeros(len(own))])])
        )
        if hull is None:
            log.info("object %d spans no volume; left out of the physics scene", k)
            continue
        pieces[f"object_{k}/0"] = hull
    return pieces
