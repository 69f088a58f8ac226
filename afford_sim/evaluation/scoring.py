"""Scores of every detector variant at the test points, as ``(n, n_affordances, n_o)`` arrays.

Every function returns raw scores (no free-space or surface-normal acceptance step), so the
evaluation ranks what each method itself says; ``n_o`` is 8 for methods that score yaw
orientations and 1 for the orientation-free baselines (whose pose uses orientation 0):

- :func:`score_single`: one single-affordance iT per affordance (the detector's default
  uniform keypoint sampler);
- :func:`score_agglomerated`: a multi-affordance descriptor scored once for all its
  affordances (compiled path), the wanted affordances' rows picked out;
- :func:`score_icp`: the paper's ICP baseline (inlier fraction of the aligned example);
- :func:`score_random` and :func:`score_normal_up`: trivial baselines (a uniform random number;
  the z component of the surface normal, high on any upward-facing surface).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from afford_sim._typing import Array, Points3, Pose
from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.descriptors.detection import DetectionConfig, score_test_points
from afford_sim.descriptors.icp_baseline import IcpConfig, icp_align, icp_scores
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, score_multi
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.geometry.bucket_grid import BucketGrid
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.transforms import compose, make_pose

__all__ = [
    "icp_pose",
    "score_agglomerated",
    "score_icp",
    "score_normal_up",
    "score_random",
    "score_single",
]


def score_single(
    index: SceneIndex,
    points: Points3,
    tensors: Sequence[InteractionTensor],
    config: DetectionConfig | None = None,
) -> Array:
    """Score each single-affordance iT at the test points.

    Parameters
    ----------
    index : SceneIndex
        Scene cloud, world frame (z up).
    points : (n, 3) float64
        Test points, world frame, metres.
    tensors : sequence of InteractionTensor
        One descriptor per affordance.
    config : DetectionConfig, optional
        Scoring parameters (the detector's defaults).

    Returns
    -------
    scores : (n, n_affordances, n_orientations) float64
    """
    config = DetectionConfig() if config is None else config
    if not tensors:
        return np.zeros((len(points), 0, 8))
    return np.stack([score_test_points(index, points, t, config) for t in tensors], axis=1)


def score_agglomerated(
    index: SceneIndex,
    points: Points3,
    desc: AgglomeratedDescriptor,
    names: Sequence[str],
    *,
    grid: BucketGrid | None = None,
    free_space_min_points: int | None = None,
) -> Array:
    """Score a multi-affordance descriptor and keep the rows of the named affordances.

    Parameters
    ----------
    index : SceneIndex
        Scene cloud, world frame (z up).
    points : (n, 3) float64
        Test points, world frame, metres.
    desc : AgglomeratedDescriptor
        The descriptor.
    names : sequence of str
        ``"<Affordance>-<object>"`` names wanted; one the descriptor lacks scores 0.
    grid : BucketGrid, optional
        The scene's bucket grid (shared by several descriptors).
    free_space_min_points : int, optional
        Run the detector's free-space check (:func:`~afford_sim.descriptors.multi_acceptance.
        blocked_placements`, the check ``afford-sim detect`` accepts with) on every
        (test point, affordance, orientation) of the named affordances that scores above 0, and
        score the placements it rejects (at least this many scene points inside the placed
        object) 0. ``None`` (default): the raw scores.

    Returns
    -------
    scores : (n, len(names), n_orientations) float64
    """
    from afford_sim.descriptors.multi_acceptance import blocked_placements
    from afford_sim.geometry.rotations import yaw_matrices

    all_scores = score_multi(index, points, desc, MultiDetectionConfig(method="compiled"),
                             grid=grid)  # fmt: skip
    ids = {f"{a}-{o}": i for i, (a, o) in enumerate(desc.names)}
    out = np.zeros((len(points), len(names), desc.n_orientations))
    for j, name in enumerate(names):
        if name in ids:
            out[:, j] = all_scores[:, ids[name]]
    if free_space_min_points is not None:
        named = np.array([ids.get(n, -1) for n in names])
        ii, jj, oo = np.nonzero((out > 0) & (named >= 0)[None, :, None])
        if len(ii):
            rejected = blocked_placements(index, points, desc, (ii, named[jj], oo),
                                          yaw_matrices(desc.n_orientations),
                                          free_space_min_points)  # fmt: skip
            out[ii[rejected], jj[rejected], oo[rejected]] = 0.0
    return out


def score_icp(
    index: SceneIndex,
    points: Points3,
    examples: Sequence[Points3],
    tensors: Sequence[InteractionTensor],
    config: IcpConfig,
    rng: np.random.Generator,
    *,
    return_poses: bool = False,
) -> Array | tuple[Array, Array]:
    """Score the ICP baseline of each affordance at the test points.

    Parameters
    ----------
    index : SceneIndex
        Scene cloud, world frame.
    points : (n, 3) float64
        Test points, world frame, metres.
    examples : sequence of (m, 3) float64
        Each affordance's training scene crop, anchor frame, metres.
    tensors : sequence of InteractionTensor
        The affordances' descriptors (only their crop radii are used).
    config : IcpConfig
        ICP parameters.
    rng : numpy.random.Generator
        Source of the example subsampling.
    return_poses : bool
        Also return the object pose of every score: the alignment that scored it.

    Returns
    -------
    scores : (n, n_affordances, config.n_orientations) float64
        Inlier fractions in [0, 1].
    T_world_object : (n, n_affordances, config.n_orientations, 4, 4) float64
        Only with ``return_poses``: the aligned anchor composed with each descriptor's
        ``T_anchor_object``.
    """
    out = np.zeros((len(points), len(tensors), config.n_orientations))
    poses = np.zeros((len(points), len(tensors), config.n_orientations, 4, 4))
    for j, (example, tensor) in enumerate(zip(examples, tensors, strict=True)):
        out[:, j], T = icp_scores(index, points, example, tensor.crop_radius_m, config, rng,
                                  return_poses=True)  # fmt: skip
        poses[:, j] = T @ tensor.T_anchor_object
    return (out, poses) if return_poses else out


def icp_pose(
    index: SceneIndex,
    point: Points3,
    orientation: int,
    example: Points3,
    tensor: InteractionTensor,
    config: IcpConfig,
) -> Pose:
    """Pose of the query object after the ICP baseline's alignment at one test point.

    Parameters
    ----------
    index : SceneIndex
        Scene cloud, world frame.
    point : (3,) float64
        Test point, world frame, metres.
    orientation : int
        Initial yaw index of the alignment.
    example : (m, 3) float64
        Training scene crop, anchor frame, metres (subsampled as :func:`score_icp` does).
    tensor : InteractionTensor
        Its descriptor (crop radius and ``T_anchor_object``).
    config : IcpConfig
        ICP parameters.

    Returns
    -------
    T_world_object : (4, 4) float64
        Maps object points to the world frame.
    """
    crop = index.points[index.crop_indices(point, tensor.crop_radius_m)]
    T0 = make_pose(yaw_matrix(orientation * 2.0 * np.pi / config.n_orientations), point)
    if len(crop) == 0:
        return compose(T0, tensor.T_anchor_object)
    T, _, _ = icp_align(example, crop, T0, config, start_distance_m=tensor.crop_radius_m)
    return compose(T, tensor.T_anchor_object)


def score_random(n_points: int, n_affordances: int, rng: np.random.Generator) -> Array:
    """Uniform random scores, ``(n_points, n_affordances, 1)`` float64 in [0, 1)."""
    return rng.random((n_points, n_affordances, 1))


def score_normal_up(normals: Points3, n_affordances: int) -> Array:
    """Score by the z component of each test point's unit normal, ``(n, n_affordances, 1)``.

    Parameters
    ----------
    normals : (n, 3) float64
        Unit surface normals at the test points, world frame (z up); zero rows score 0.
    n_affordances : int
        Affordances to repeat the score for.
    """
    z = np.asarray(normals, dtype=np.float64)[:, 2]
    return np.repeat(z[:, None, None], n_affordances, axis=1)
