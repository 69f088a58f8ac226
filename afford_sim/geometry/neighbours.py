"""Nearest neighbours restricted to a crop: the search at the heart of iT detection.

The detector asks, for every placed keypoint ``y`` of a test point ``p``, for the nearest scene
point *within the crop* ``C_p = {x : |x - p| <= r}`` (the authors build an octree per test point).
:class:`SceneIndex` answers this exactly in two ways:

- :meth:`SceneIndex.nearest_in_crops` (fast): the same search for a batch of test points, with
  one threaded ball query for all crops and the per-crop trees built and queried in a thread
  pool.
- :meth:`SceneIndex.nearest_in_crop_reference`: the faithful path, crop then KD-tree per test
  point, kept as the reference the fast path is tested and benchmarked against.

Both decide crop membership with the same arithmetic (:func:`squared_distances`) so they agree
exactly, apart from ties between equidistant scene points.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from afford_sim._checks import check_points
from afford_sim._typing import Array, Indices, Points3, Vector3
from afford_sim.errors import ShapeError

__all__ = ["SceneIndex", "squared_distances"]


def squared_distances(a: Array, b: Array) -> Array:
    """Squared Euclidean distances with a fixed operation order.

    Parameters
    ----------
    a, b : (..., 3) float64
        Points, metres; broadcastable.

    Returns
    -------
    d2 : (...,) float64
        ``dx*dx + dy*dy + dz*dz``, square metres.
    """
    d = a - b
    return np.asarray(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])


class SceneIndex:
    """A scene cloud with a KD-tree, built once and queried for many test points.

    Parameters
    ----------
    points : (n, 3) float64
        Scene points used for nearest-neighbour searches, world frame, metres.
    tree : scipy.spatial.cKDTree, optional
        A KD-tree of exactly ``points``, already built (1.7M points take 0.5 s); checked.
    """

    def __init__(self, points: Points3, *, tree: cKDTree | None = None) -> None:
        self.points = check_points(points, "points", min_count=1)
        if tree is not None and not (tree.n == len(self.points) and tree.m == 3
                                     and np.array_equal(tree.data, self.points)):  # fmt: skip
            raise ShapeError(
                f"tree: expected a KD-tree of the {len(self.points):,} given points, found one "
                f"of {tree.n:,} {tree.m}-d points or of other coordinates; build it with "
                "scipy.spatial.cKDTree(points) or leave it out"
            )
        self.tree = cKDTree(self.points) if tree is None else tree

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def crop_indices(self, centre: Vector3, radius_m: float) -> Indices:
        """Return the indices of the scene points within ``radius_m`` of ``centre`` (sorted).

        Parameters
        ----------
        centre : (3,) float64
            Crop centre, metres.
        radius_m : float
            Crop radius, metres (inclusive).

        Returns
        -------
        indices : (m,) intp
            Scene point indices inside the crop.
        """
        cand = np.asarray(
            self.tree.query_ball_point(centre, radius_m * (1.0 + 1e-9) + 1e-12, return_sorted=True),
            dtype=np.intp,
        )
        if len(cand) == 0:
            return cand
        inside = squared_distances(self.points[cand], centre) <= radius_m * radius_m
        return cand[inside]

    def nearest_in_crop_reference(
        self, queries: Points3, centre: Vector3, radius_m: float
    ) -> tuple[Points3, NDArray[np.bool_]]:
        """Nearest crop point of each query, by cropping then building a KD-tree (reference).

        Parameters
        ----------
        queries : (r, 3) float64
            Query points (placed keypoints), metres.
        centre : (3,) float64
            Test point, the crop centre, metres.
        radius_m : float
            Crop radius, metres.

        Returns
        -------
        nearest : (r, 3) float64
            Nearest crop point of each query (zeros where the crop is empty), metres.
        valid : (r,) bool
            False when the crop is empty.
        """
        crop = self.crop_indices(centre, radius_m)
        if len(crop) == 0:
            return np.zeros_like(queries), np.zeros(len(queries), dtype=bool)
        pts = self.points[crop]
        _, j = cKDTree(pts).query(queries, k=1)
        return pts[j], np.ones(len(queries), dtype=bool)

    def nearest_in_crops(
        self,
        queries: Array,
        centres: Points3,
        radius_m: float,
        *,
        workers: int | None = None,
    ) -> tuple[Array, NDArray[np.bool_]]:
        """Nearest crop point of every query of a batch of test points (fast, exact).

        The crops of the whole batch are found with one threaded ball query; each crop's small
        KD-tree is then built and queried in a thread pool (scipy releases the GIL), so the
        per-test-point work of the reference runs on every core with no Python loop in the
        way. Results equal :meth:`nearest_in_crop_reference`.

        Parameters
        ----------
        queries : (b, r, 3) float64
            Placed keypoints of ``b`` test points, metres.
        centres : (b, 3) float64
            The test points (crop centres), metres.
        radius_m : float
            Crop radius, metres.
        workers : int, optional
            Threads; ``None`` uses every core.

        Returns
        -------
        nearest : (b, r, 3) float64
            Nearest crop point of each query (zeros where the crop is empty), metres.
        valid : (b, r) bool
            False where the crop is empty.
        """
        b, r, _ = queries.shape
        n_threads = workers or os.cpu_count() or 1
        candidates = self.tree.query_ball_point(
            centres, radius_m * (1.0 + 1e-9) + 1e-12, workers=n_threads, return_sorted=True
        )
        nearest = np.zeros((b, r, 3))
        valid = np.zeros((b, r), dtype=bool)

        def one(i: int) -> None:
            cand = np.asarray(candidates[i], dtype=np.intp)
            if len(cand) == 0:
                return
            crop = cand[squared_distances(self.points[cand], centres[i]) <= radius_m * radius_m]
            if len(crop) == 0:
                return
            pts = self.points[crop]
            _, j = cKDTree(pts).query(queries[i], k=1)
            nearest[i] = pts[j]
            valid[i] = True

        if n_threads == 1 or b == 1:
            for i in range(b):
                one(i)
        else:
            with ThreadPoolExecutor(max_workers=n_threads) as pool:
                list(pool.map(one, range(b)))
        return nearest, valid
