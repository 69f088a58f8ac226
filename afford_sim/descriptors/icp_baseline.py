"""The paper's ICP baseline for affordance detection (issue 4, item 4).

The paper compares iT with "the score of the best ICP alignment between the example and the test
crop". Our reading of it, implemented here:

- The *example* is the training scene crop around the anchor, in the anchor frame (the scene frame
  translated so that the anchor is the origin, see :mod:`afford_sim.descriptors.tensor`),
  subsampled to ``IcpConfig.max_points`` with the injected rng.
- For a test point ``p`` and each yaw orientation ``o`` the example starts at
  ``T_scene_anchor = [R_z(o * 2 pi / n) | p]`` and is aligned onto the *test crop* (scene points
  within ``crop_radius_m`` of ``p``) by point-to-point ICP (:func:`icp_align`).
- The score of ``(p, o)`` is the inlier fraction after alignment: the fraction of example points
  within ``inlier_distance_m`` of the test crop. It lies in ``[0, 1]``; the detector's answer is
  the best orientation, ``scores.max(axis=1)``.

Pure numpy and scipy; no I/O, no global state, randomness injected (house style 3, 16).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from afford_sim._checks import check_points, check_pose
from afford_sim._typing import Array, Points3, Pose, Rotation
from afford_sim.errors import ConfigError
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.rotations import yaw_matrices
from afford_sim.geometry.transforms import transform_points

__all__ = ["IcpConfig", "icp_align", "icp_scores"]

_MIN_PAIRS = 3
"""Fewest accepted correspondences for a Kabsch update (a rigid fit needs three points)."""


@dataclass(frozen=True)
class IcpConfig:
    """Parameters of the ICP baseline.

    Attributes
    ----------
    max_iterations : int
        Most ICP iterations per alignment (30).
    tolerance_m : float
        Convergence tolerance, metres (1e-5): ICP stops once the rejection distance has reached
        ``inlier_distance_m`` and no source point moves more than this in one iteration.
    inlier_distance_m : float
        Distance below which a source point counts as an inlier of the target, metres (0.01);
        also the final correspondence rejection distance.
    n_orientations : int
        Yaw orientations tried as initial poses, ``theta_o = o * 2 pi / n`` (8).
    max_points : int
        Most example points used; larger examples are subsampled with the rng (2000).
    """

    max_iterations: int = 30
    tolerance_m: float = 1e-5
    inlier_distance_m: float = 0.01
    n_orientations: int = 8
    max_points: int = 2000

    def __post_init__(self) -> None:
        if self.max_iterations < 1:
            raise ConfigError(f"max_iterations: expected >= 1, found {self.max_iterations}")
        if not self.tolerance_m >= 0.0:
            raise ConfigError(f"tolerance_m: expected >= 0 metres, found {self.tolerance_m}")
        if not self.inlier_distance_m > 0.0:
            raise ConfigError(
                f"inlier_distance_m: expected > 0 metres, found {self.inlier_distance_m}"
            )
        if self.n_orientations < 1:
            raise ConfigError(f"n_orientations: expected >= 1, found {self.n_orientations}")
        if self.max_points < 1:
            raise ConfigError(f"max_points: expected >= 1, found {self.max_points}")


def _kabsch(src: Points3, dst: Points3) -> tuple[Rotation, Array]:
    """Least-squares rigid motion ``dst ~ R @ src + t`` with ``det(R) = +1`` (no reflection)."""
    mu_s = src.mean(axis=0)
    mu_d = dst.mean(axis=0)
    h = (src - mu_s).T @ (dst - mu_d)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    if d == 0.0:
        d = 1.0
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rot, mu_d - rot @ mu_s


def _rejection_schedule(start_m: float, end_m: float, n_iterations: int) -> Array:
    """Rejection distances, geometric from ``start_m`` to ``end_m`` over the first half, metres."""
    start_m = max(start_m, end_m)
    n_shrink = max(n_iterations // 2, 1)
    steps = np.minimum(np.arange(n_iterations, dtype=np.float64) / n_shrink, 1.0)
    return np.asarray(start_m * (end_m / start_m) ** steps)


def _icp(
    source: Points3, tree: cKDTree, T_init: Pose, start_distance_m: float, config: IcpConfig
) -> tuple[Pose, float, float]:
    """ICP on valid inputs with a prebuilt target tree; see :func:`icp_align`."""
    T = T_init.copy()
    current = transform_points(T, source)
    for max_d in _rejection_schedule(
        start_distance_m, config.inlier_distance_m, config.max_iterations
    ):
        dist, idx = tree.query(current, k=1, distance_upper_bound=max_d)
        keep = np.isfinite(dist)
        if np.count_nonzero(keep) < _MIN_PAIRS:
            break
        rot, t = _kabsch(current[keep], tree.data[idx[keep]])
        moved = current @ rot.T + t
        step_m = float(np.sqrt(np.max(np.sum((moved - current) ** 2, axis=1))))
        current = moved
        delta = np.eye(4)
        delta[:3, :3] = rot
        delta[:3, 3] = t
        T = delta @ T
        if max_d <= config.inlier_distance_m and step_m < config.tolerance_m:
            break
    dist, _ = tree.query(current, k=1, distance_upper_bound=config.inlier_distance_m)
    inliers = dist[np.isfinite(dist)]
    rmse_m = float(np.sqrt(np.mean(inliers**2))) if len(inliers) else float("inf")
    return T, rmse_m, float(len(inliers) / len(source))


def icp_align(
    source: Points3,
    target: Points3,
    T_init: Pose,
    config: IcpConfig | None = None,
    *,
    start_distance_m: float | None = None,
) -> tuple[Pose, float, float]:
    """Align ``source`` onto ``target`` by point-to-point ICP.

    Each iteration pairs every moved source point with its nearest target point (scipy
    ``cKDTree``), drops pairs farther than a rejection distance and updates the pose with the SVD
    (Kabsch) solution, reflections excluded. The rejection distance shrinks geometrically from
    ``start_distance_m`` to ``config.inlier_distance_m`` over the first half of the iterations and
    then stays there; ICP stops early once it is there and the largest point step is below
    ``config.tolerance_m``, or when fewer than three pairs remain.

    Parameters
    ----------
    source : (n, 3) float64
        Points to move, in their own frame ``source``, metres; ``n >= 1``.
    target : (m, 3) float64
        Points to align onto, in frame ``target``, metres; ``m >= 1``.
    T_init : (4, 4) float64
        Initial guess ``T_target_source``.
    config : IcpConfig, optional
        ICP parameters; ``None`` means ``IcpConfig()``.
    start_distance_m : float, optional
        First rejection distance, metres (the crop radius in :func:`icp_scores`). ``None`` means
        half the bounding-box diagonal of ``target``.

    Returns
    -------
    T_target_source : (4, 4) float64
        Rigid pose (``det R = +1``) mapping source points into the target frame.
    rmse_m : float
        Root mean square distance of the inlier source points to the target, metres; ``inf``
        when there is no inlier.
    inlier_fraction : float
        Fraction of source points within ``config.inlier_distance_m`` of the target after
        alignment, in ``[0, 1]``.

    Raises
    ------
    ShapeError
        If a cloud is not ``(n, 3)``, is empty or holds non-finite values, or ``T_init`` is not
        a ``(4, 4)`` transform.
    """
    config = IcpConfig() if config is None else config
    source_ = check_points(source, "source", min_count=1)
    target_ = check_points(target, "target", min_count=1)
    T0 = check_pose(T_init, "T_init")
    if start_distance_m is None:
        start_distance_m = 0.5 * float(np.linalg.norm(np.ptp(target_, axis=0)))
    return _icp(source_, cKDTree(target_), T0, start_distance_m, config)


def icp_scores(
    scene: SceneIndex,
    test_points: Points3,
    example_points_anchor: Points3,
    crop_radius_m: float,
    config: IcpConfig | None = None,
    rng: np.random.Generator | None = None,
    *,
    return_poses: bool = False,
) -> Array | tuple[Array, Array]:
    """Score test points by the inlier fraction of the best-aligned example (ICP baseline).

    This is our reading of the paper's "score of the best ICP alignment between the example and
    the test crop" (module docstring): for test point ``p`` and orientation ``o`` the example
    starts at ``[R_z(o * 2 pi / n) | p]``, is aligned by :func:`icp_align` onto the scene points
    within ``crop_radius_m`` of ``p`` (rejection distance shrinking from ``crop_radius_m`` to
    ``config.inlier_distance_m``), and scores the fraction of its points within
    ``config.inlier_distance_m`` of that crop. A test point with an empty crop scores 0.

    Parameters
    ----------
    scene : SceneIndex
        The test scene cloud, world frame, metres.
    test_points : (k, 3) float64
        Test points (candidate anchor positions), world frame, metres; ``k`` may be 0.
    example_points_anchor : (n, 3) float64
        The training scene crop around the anchor, anchor frame (anchor at the origin, z up),
        metres; ``n >= 1``. Subsampled without replacement to ``config.max_points`` (once, shared
        by all test points).
    crop_radius_m : float
        Test crop radius, metres (> 0); e.g. ``0.5 * InteractionTensor.query_diagonal_m``.
    config : IcpConfig, optional
        ICP parameters; ``None`` means ``IcpConfig()``.
    rng : numpy.random.Generator, optional
        Source of randomness for the subsampling; ``None`` means ``default_rng()``.
    return_poses : bool
        Also return the alignment each score came from (what a physics check of an ICP
        detection must drop: the pose that scored, not a new alignment with another subsample).

    Returns
    -------
    scores : (k, n_orientations) float64
        Inlier fraction in ``[0, 1]`` per test point and initial orientation.
    T_scene_anchor : (k, n_orientations, 4, 4) float64
        Only with ``return_poses``: the aligned anchor pose per test point and orientation,
        world frame (the initial pose where the crop is empty).

    Raises
    ------
    ShapeError
        If the point arrays are not ``(n, 3)`` finite, or the example is empty.
    ConfigError
        If ``crop_radius_m`` is not positive.
    """
    config = IcpConfig() if config is None else config
    rng = np.random.default_rng() if rng is None else rng
    tests = check_points(test_points, "test_points")
    example = check_points(example_points_anchor, "example_points_anchor", min_count=1)
    if not crop_radius_m > 0.0:
        raise ConfigError(
            f"crop_radius_m: expected > 0 metres, found {crop_radius_m}; "
            "use half the query's bounding-box diagonal"
        )
    if len(example) > config.max_points:
        example = example[np.sort(rng.choice(len(example), config.max_points, replace=False))]
    rotations = yaw_matrices(config.n_orientations)
    scores = np.zeros((len(tests), config.n_orientations), dtype=np.float64)
    poses = np.tile(np.eye(4), (len(tests), config.n_orientations, 1, 1))
    poses[:, :, :3, :3] = rotations[None]
    poses[:, :, :3, 3] = tests[:, None]
    for i, p in enumerate(tests):
        crop = scene.points[scene.crop_indices(p, crop_radius_m)]
        if len(crop) == 0:
            continue
        tree = cKDTree(crop)
        for o in range(config.n_orientations):
            poses[i, o], _, scores[i, o] = _icp(example, tree, poses[i, o], crop_radius_m, config)
    return (scores, poses) if return_poses else scores
