"""Single-affordance detection: where and how a trained iT fits in an unseen scene.

Spec: ``shared/docs/it-method.md`` §2. For each test point ``p``: crop the scene to the sphere of
radius ``0.5 diag(Q)`` about ``p``; place the descriptor's keypoints with the anchor on ``p`` in
each of the 8 yaw orientations; find each keypoint's nearest crop point; compare the test vectors
with the provenance vectors (:mod:`afford_sim.descriptors.scoring`); score every
(orientation) and accept scores ``>= threshold``.

Deviations from the authors' code, on purpose:

- Every row is scored. The original CUDA launch leaves the last 128 rows of each 2048-row batch
  unscored (about 6 % of rows; orientations 3 and 7 of a single descriptor can never reach 1);
  we do not reproduce that bug (§2.5).
- Test points at the origin and test points with tiny crops are scored like any other (the
  original skips them without advancing its loop, §10.2). An empty crop scores 0.
- ``threshold`` is inclusive in both modes (the original's all-orientations mode is strict).
- Accepted placements also pass a free-space check by default (our addition, see
  :mod:`afford_sim.descriptors.free_space`); ``free_space=False`` turns it off. When the
  caller knows the surface normals at the test points (meshes), the surface must also face like
  the training anchor's (``normal_check``): surface samples carry no inside/outside, so without
  normals the underside of a board thicker than the object looks like free space.
- In ``"best"`` mode a test point keeps its best orientation that passes these checks.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points, check_shape
from afford_sim._typing import Array, Points3, Pose, Vector3
from afford_sim.descriptors.free_space import FREE_SPACE_MIN_POINTS, count_blocking_points
from afford_sim.descriptors.keypoints import SAMPLERS
from afford_sim.descriptors.placing import map_placed_batches, select_test_points
from afford_sim.descriptors.scoring import SCORE_KINDS, entry_terms, normaliser
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import ConfigError
from afford_sim.geometry.neighbours import SceneIndex

__all__ = [
    "METHODS",
    "MODES",
    "NORMAL_MIN_COS",
    "Detection",
    "DetectionConfig",
    "DetectionResult",
    "detect_affordance",
    "map_placed_batches",
    "score_test_points",
    "select_test_points",
]

MODES = ("best", "all")
"""Acceptance modes: best orientation per test point, or every orientation above threshold."""
METHODS = ("fast", "reference")
"""Nearest-neighbour paths: batched global KD-tree, or crop + KD-tree per test point."""
NORMAL_MIN_COS = 0.5
"""Normal check: smallest cosine between a test point's normal and the rotated anchor normal
(within 60 degrees), single and multi-affordance detection alike (our addition)."""


@dataclass(frozen=True)
class DetectionConfig:
    """Parameters of single-affordance detection.

    Attributes
    ----------
    threshold : float
        Acceptance threshold ``tau`` on the normalised score (0.5, the authors' PredictionT).
    alpha : float
        Base tolerance ``alpha`` of the code's score, ``sigma = alpha (1 + w)`` (0.4).
    score : {"code", "paper"}
        Score formula (see :mod:`afford_sim.descriptors.scoring`).
    mode : {"best", "all"}
        ``"best"``: one detection per test point at its best orientation (the authors' Debug >= 1);
        ``"all"``: one per accepted (test point, orientation) (Debug 0).
    sampler : {"uniform", "weighted"}
        Which keypoint set to score with; the authors' single-affordance test uses uniform.
    method : {"fast", "reference"}
        Nearest-neighbour path; both give the same scores.
    batch_size : int
        Test points per task of the fast path's thread pool.
    free_space : bool
        Reject accepted placements whose object would cut through scene points (our addition).
    free_space_min_points : int
        Scene points inside the object's surface voxels that reject a placement
        (:data:`~afford_sim.descriptors.free_space.FREE_SPACE_MIN_POINTS`, 5).
    normal_check : bool
        With test-point normals given, require the surface to face like the training anchor's
        (our addition).
    normal_min_cos : float
        Smallest cosine between a test point's normal and the rotated anchor normal
        (:data:`NORMAL_MIN_COS`, 0.5, i.e. within 60 degrees).
    """

    threshold: float = 0.5
    alpha: float = 0.4
    score: str = "code"
    mode: str = "best"
    sampler: str = "uniform"
    method: str = "fast"
    batch_size: int = 8
    free_space: bool = True
    free_space_min_points: int = FREE_SPACE_MIN_POINTS
    normal_check: bool = True
    normal_min_cos: float = NORMAL_MIN_COS

    def __post_init__(self) -> None:
        for name, value, allowed in (
            ("score", self.score, SCORE_KINDS),
            ("mode", self.mode, MODES),
            ("sampler", self.sampler, SAMPLERS),
            ("method", self.method, METHODS),
        ):
            if value not in allowed:
                raise ConfigError(f"{name}: expected one of {allowed}, found {value!r}")
        if not 0.0 <= self.threshold <= 1.0:
            raise ConfigError(f"threshold: expected a value in [0, 1], found {self.threshold}")
        if not self.alpha > 0:
            raise ConfigError(f"alpha: expected > 0, found {self.alpha}; the authors use 0.4")
        if self.batch_size < 1:
            raise ConfigError(f"batch_size: expected a positive integer, found {self.batch_size}")


@dataclass(frozen=True)
class Detection:
    """One accepted affordance location and pose.

    Attributes
    ----------
    affordance : str
        Affordance name.
    object_name : str
        Query object name.
    point : (3,) float64
        Scene test point the descriptor's anchor was put on, world frame, metres.
    orientation : int
        Orientation index ``o``.
    yaw_rad : float
        Yaw ``o * 2 pi / n_orientations`` about the descriptor's up axis, radians.
    score : float
        Normalised score in [0, 1].
    T_world_object : (4, 4) float64
        Pose of the query object.
    """

    affordance: str
    object_name: str
    point: Vector3
    orientation: int
    yaw_rad: float
    score: float
    T_world_object: Pose

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict in the detections-file schema (see README)."""
        return {
            "affordance": self.affordance,
            "object": self.object_name,
            "point": [float(x) for x in self.point],
            "orientation": int(self.orientation),
            "yaw": float(self.yaw_rad),
            "score": float(self.score),
            "pose": [[float(x) for x in row] for row in self.T_world_object],
        }


@dataclass(frozen=True)
class DetectionResult:
    """Scores of every test point and the accepted detections.

    Attributes
    ----------
    test_points : (n, 3) float64
        Test points, world frame, metres.
    scores : (n, n_orientations) float64
        Score of every test point and orientation.
    detections : list of Detection
        Accepted detections, sorted by descending score.
    stats : dict
        Timings (seconds) and counts.
    """

    test_points: Points3
    scores: Array
    detections: list[Detection]
    stats: dict[str, float] = field(default_factory=dict)


def _rows(tensor: InteractionTensor, sampler: str) -> tuple[Array, Array, Array]:
    """World-oriented keypoint offsets, rotated vectors and weights, row = o * n + i."""
    ks = tensor.keypoints[sampler]
    rot = tensor.orientation_rotations()
    offsets = np.einsum("oij,nj->oni", rot, ks.points).reshape(-1, 3)
    vectors = np.einsum("oij,nj->oni", rot, ks.vectors).reshape(-1, 3)
    weights = np.tile(ks.weights, tensor.n_orientations)
    return offsets, vectors, weights


def score_test_points(
    scene: SceneIndex,
    test_points: Points3,
    tensor: InteractionTensor,
    config: DetectionConfig | None = None,
    *,
    progress: Callable[[int], None] | None = None,
) -> Array:
    """Score every orientation of a descriptor at every test point.

    Parameters
    ----------
    scene : SceneIndex
        Scene cloud for nearest-neighbour searches, world frame.
    test_points : (n, 3) float64
        Test points, world frame, metres.
    tensor : InteractionTensor
        Trained descriptor.
    config : DetectionConfig, optional
        Detection parameters.
    progress : callable, optional
        Called with the number of test points finished since the last call.

    Returns
    -------
    scores : (n, n_orientations) float64
        Normalised scores in [0, 1].
    """
    config = DetectionConfig() if config is None else config
    pts = check_points(test_points, "test_points")
    offsets, vectors, weights = _rows(tensor, config.sampler)
    n_kp = len(tensor.keypoints[config.sampler].weights)
    norm = normaliser(weights[:n_kp], kind=config.score)
    radius = tensor.crop_radius_m
    scores = np.zeros((len(pts), tensor.n_orientations))

    def handle(start: int, placed: Array, nearest: Array, valid: NDArray[np.bool_]) -> None:
        terms = entry_terms(
            nearest - placed, vectors, weights, alpha=config.alpha, kind=config.score
        )
        terms = np.where(valid, terms, 0.0)
        if norm > 0:
            per_o = terms.reshape(len(placed), tensor.n_orientations, n_kp).sum(axis=2) / norm
            scores[start : start + len(placed)] = per_o

    map_placed_batches(
        scene, pts, offsets, radius, handle,
        method=config.method, batch_size=config.batch_size, progress=progress,
    )  # fmt: skip
    return scores


def _accept(
    scene: SceneIndex,
    pts: Points3,
    normals: Points3 | None,
    tensor: InteractionTensor,
    scores: Array,
    config: DetectionConfig,
) -> tuple[list[tuple[int, int]], dict[str, int]]:
    """Choose the accepted (test point, orientation) pairs, checking best orientations first.

    In ``"best"`` mode a test point keeps the highest-scoring orientation that passes the
    normal and free-space checks (a rejected best orientation does not hide a valid second
    one); in ``"all"`` mode every passing orientation is kept.
    """
    rotations = tensor.orientation_rotations()
    anchor_normals = rotations @ tensor.anchor_normal
    use_free = config.free_space and len(tensor.blocked_voxels) > 0
    reach = tensor.object_reach_m
    counts = {"rejected_free_space": 0, "rejected_normal": 0}
    pairs: list[tuple[int, int]] = []
    for i in np.flatnonzero((scores >= config.threshold).any(axis=1)):
        crop: Points3 | None = None
        for o in np.argsort(-scores[i], kind="stable"):
            if scores[i, o] < config.threshold:
                break
            if normals is not None and config.normal_check:
                n = normals[i]
                if np.linalg.norm(n) > 0 and n @ anchor_normals[o] < config.normal_min_cos:
                    counts["rejected_normal"] += 1
                    continue
            if use_free:
                if crop is None:
                    crop = scene.points[scene.crop_indices(pts[i], reach)]
                blocking = count_blocking_points(
                    tensor.blocked_voxels, crop, pts[i], rotations[o], tensor.voxel_m
                )
                if blocking >= config.free_space_min_points:
                    counts["rejected_free_space"] += 1
                    continue
            pairs.append((int(i), int(o)))
            if config.mode == "best":
                break
    return pairs, counts


def detect_affordance(
    scene: SceneIndex,
    test_points: Points3,
    tensor: InteractionTensor,
    config: DetectionConfig | None = None,
    *,
    test_normals: Points3 | None = None,
    progress: Callable[[int], None] | None = None,
) -> DetectionResult:
    """Detect one affordance at the given test points.

    Parameters
    ----------
    scene : SceneIndex
        Scene cloud for nearest-neighbour searches, world frame.
    test_points : (n, 3) float64
        Test points, world frame, metres.
    tensor : InteractionTensor
        Trained descriptor.
    config : DetectionConfig, optional
        Detection parameters.
    test_normals : (n, 3) float64, optional
        Outward unit normals of the scene surface at the test points (e.g. the face normals of
        a mesh); rows of zeros mean "unknown". When given, a placement is accepted only where
        the surface faces like the training anchor's (``normal_min_cos``): a bowl is not placed
        on the underside of a board. ``stats["normal_check"]`` is 1.0 when the check ran.
    progress : callable, optional
        Called with the number of test points finished since the last call.

    Returns
    -------
    result : DetectionResult
        Scores of every test point and orientation and the accepted detections with poses.
    """
    config = DetectionConfig() if config is None else config
    pts = check_points(test_points, "test_points")
    t0 = time.perf_counter()
    scores = score_test_points(scene, pts, tensor, config, progress=progress)
    elapsed = time.perf_counter() - t0
    normals = None if test_normals is None else check_shape(test_normals, (len(pts), 3), "normals")
    pairs, rejected = _accept(scene, pts, normals, tensor, scores, config)
    yaws = tensor.yaws_rad
    detections = [
        Detection(
            affordance=tensor.affordance,
            object_name=tensor.object_name,
            point=pts[i].copy(),
            orientation=o,
            yaw_rad=float(yaws[o]),
            score=float(scores[i, o]),
            T_world_object=tensor.object_pose(pts[i], o),
        )
        for i, o in pairs
    ]
    detections.sort(key=lambda d: -d.score)
    stats = {
        "n_test_points": float(len(pts)),
        "n_detections": float(len(detections)),
        "n_rejected_free_space": float(rejected["rejected_free_space"]),
        "n_rejected_normal": float(rejected["rejected_normal"]),
        "normal_check": float(normals is not None and config.normal_check),
        "score_time_s": elapsed,
        "test_points_per_s": len(pts) / elapsed if elapsed > 0 else float("inf"),
    }
    return DetectionResult(test_points=pts, scores=scores, detections=detections, stats=stats)
