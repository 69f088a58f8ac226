"""The detector variants of an evaluation, scored on one scene, and their top detections checked.

:class:`DetectorSet` holds what every variant needs (single iTs, agglomerated descriptors, ICP
examples, the objects' footprints); :func:`score_variants` scores the test points of an
:class:`EvaluationScene` with each variant (:mod:`afford_sim.evaluation.scoring`), and
:func:`top_k_verdicts` drops each variant's best ``k`` detections per affordance in MuJoCo
(:func:`afford_sim.validation.validate_poses_in`, support inferred). Variant names: ``"single"``,
``"icp"``, ``"random"``, ``"normal_up"`` and the keys of ``DetectorSet.descs``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array, Points3
from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.descriptors.free_space import FREE_SPACE_MIN_POINTS
from afford_sim.descriptors.icp_baseline import IcpConfig
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import ConfigError, SimulationError
from afford_sim.evaluation.footprint import ObjectFootprint
from afford_sim.evaluation.scoring import (
    icp_pose,
    score_agglomerated,
    score_icp,
    score_normal_up,
    score_random,
    score_single,
)
from afford_sim.geometry.bucket_grid import build_bucket_grid
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.kinds import CHECKABLE_KINDS
from afford_sim.scenes.depth import voxel_downsample

__all__ = ["DetectorSet", "EvaluationScene", "score_network", "score_variants", "top_k_verdicts"]

log = logging.getLogger(__name__)

"""Affordance kinds with a physical criterion (:data:`afford_sim.kinds.KINDS`)."""
BASELINES = ("single", "icp", "random", "normal_up")
"""Variant names that are not agglomerated descriptors."""


@dataclass
class DetectorSet:
    """The evaluated affordances and what each variant scores them with.

    Attributes
    ----------
    names : list of str
        ``"<Affordance>-<object>"`` of each evaluated affordance.
    tensors : list of InteractionTensor
        Single-affordance descriptor of each (also the poses of every variant but ICP).
    footprints : list of ObjectFootprint
        The query objects relative to their anchors (for the labels).
    descs : dict of str to AgglomeratedDescriptor
        Agglomerated variants by name.
    examples : list of (m, 3) float64
        ICP examples (training scene crops, anchor frame, metres).
    icp : IcpConfig
        ICP parameters.
    icp_voxel_m : float or None
        ICP aligns onto the scene cloud thinned to one point per voxel of this edge (metres;
        ``None``: the whole cloud). Its crops are up to 1.6 m across (Sit), and a KD-tree per
        test point of a full-density crop dominates the run otherwise.
    """

    names: list[str]
    tensors: list[InteractionTensor]
    footprints: list[ObjectFootprint]
    descs: dict[str, AgglomeratedDescriptor]
    examples: list[Points3]
    icp: IcpConfig = field(default_factory=IcpConfig)
    icp_voxel_m: float | None = 0.01
    networks: dict[str, Any] = field(default_factory=dict)
    """Saliency networks scored as detectors by name: ``(network, payload)`` of
    :func:`afford_sim.io.project.saliency.read_model_file` (the paper's m-PointNet++ row)."""
    free_space: frozenset[str] = frozenset()
    """Agglomerated variants (keys of ``descs``) scored after the detector's free-space check
    (:func:`~afford_sim.evaluation.scoring.score_agglomerated`'s ``free_space_min_points``,
    ``FREE_SPACE_MIN_POINTS`` blocking points reject); the others rank raw scores."""

    def icp_index(self, cloud: Points3) -> SceneIndex:
        """Return the index ICP aligns onto: ``cloud`` thinned by ``icp_voxel_m``."""
        if self.icp_voxel_m is None:
            return SceneIndex(cloud)
        return SceneIndex(cloud[voxel_downsample(cloud, self.icp_voxel_m)])


@dataclass
class EvaluationScene:
    """One evaluation scene.

    Attributes
    ----------
    name, kind, split : str
        Scene name; room kind (``"kitchen"``...) or ``"sensor"``; ``"dev"`` or ``"held_out"``.
    cloud : (n, 3) float64
        Scene cloud, world frame (z up), metres.
    test_points : (m, 3) float64
        Test points (on their local planes), world frame, metres.
    normals : (m, 3) float64
        Unit normals at the test points.
    tags : list of str
        How each test point was drawn.
    labels : dict of str to (m,) bool
        Ground truth per affordance; affordances without truth in this scene are absent.
    pieces : dict of str to (k, 3) float64
        Static convex collision pieces, world frame, metres.
    sources_world : (s, 3) float64 or None
        The scene's liquid sources (annotated tap outlets) a Fill is checked under; ``None``
        where there are none (a Fill there is ``"not_checkable"``).
    orientation_labels : dict of str to (m, 8) bool
        Ground truth per affordance and yaw orientation (generated rooms; ``labels`` is its
        any-orientation reduction): what a detection at a given orientation is judged by.
        Empty where only per-point labels exist (captures).
    """

    name: str
    kind: str
    split: str
    cloud: Points3
    test_points: Points3
    normals: Points3
    tags: list[str]
    labels: dict[str, NDArray[np.bool_]]
    pieces: dict[str, Points3]
    sources_world: Points3 | None = None
    orientation_labels: dict[str, NDArray[np.bool_]] = field(default_factory=dict)


def score_variants(
    scene: EvaluationScene,
    detectors: DetectorSet,
    variants: Sequence[str],
    rng: np.random.Generator,
    *,
    poses: dict[str, Array] | None = None,
) -> tuple[dict[str, Array], dict[str, float]]:
    """Score the scene's test points with every variant.

    Single iTs and ICP score only the affordances the scene has labels for (0 elsewhere).

    Parameters
    ----------
    scene : EvaluationScene
    detectors : DetectorSet
    variants : sequence of str
        Variant names (module docstring).
    rng : numpy.random.Generator
        Source of the random baseline and of ICP's example subsampling.
    poses : dict, optional
        Filled with the object poses of variants whose pose is not the single descriptor's:
        ``poses["icp"]``, (m, n_affordances, 8, 4, 4) float64 ``T_world_object``, the alignment
        behind each ICP score (for :func:`top_k_verdicts`).

    Returns
    -------
    scores : dict of str to (m, n_affordances, n_o) float64
    seconds : dict of str to float
        Scoring time of each variant.

    Raises
    ------
    ConfigError
        On an unknown variant name.
    """
    known = {*BASELINES, *detectors.descs, *detectors.networks}
    unknown = [v for v in variants if v not in known]
    if unknown:
        raise ConfigError(
            f"variants: unknown {unknown}; expected {', '.join(BASELINES)} or one of the "
            f"agglomerated descriptors {sorted(detectors.descs)}"
        )
    index = SceneIndex(scene.cloud)
    grid = None
    m, n_aff = len(scene.test_points), len(detectors.names)
    active = [j for j, n in enumerate(detectors.names) if n in scene.labels]
    scores: dict[str, Array] = {}
    seconds: dict[str, float] = {}
    for v in variants:
        t0 = time.perf_counter()
        if v in detectors.descs:
            grid = build_bucket_grid(scene.cloud, bucket_m=0.03) if grid is None else grid
            checked = FREE_SPACE_MIN_POINTS if v in detectors.free_space else None
            s = score_agglomerated(index, scene.test_points, detectors.descs[v], detectors.names,
                                   grid=grid, free_space_min_points=checked)  # fmt: skip
        elif v in ("single", "icp"):
            s = np.zeros((m, n_aff, 8))
            tensors = [detectors.tensors[j] for j in active]
            if v == "single":
                s[:, active] = score_single(index, scene.test_points, tensors)
            else:
                examples = [detectors.examples[j] for j in active]
                s[:, active], T = score_icp(detectors.icp_index(scene.cloud), scene.test_points,
                                            examples, tensors, detectors.icp, rng,
                                            return_poses=True)  # fmt: skip
                if poses is not None:
                    poses[v] = np.tile(np.eye(4), (m, n_aff, 8, 1, 1))
                    poses[v][:, active] = T
        elif v in detectors.networks:
            network, payload = detectors.networks[v]
            radius = max(t.crop_radius_m for t in detectors.tensors)  # the data set's crops
            s = score_network(scene.cloud, scene.test_points, network, payload, detectors.names,
                              rng, radius)  # fmt: skip
        elif v == "random":
            s = score_random(m, n_aff, rng)
        else:
            s = score_normal_up(scene.normals, n_aff)
        scores[v] = s
        seconds[v] = time.perf_counter() - t0
    return scores, seconds


def score_network(
    cloud: Points3,
    test_points: Points3,
    network: Any,
    payload: dict[str, Any],
    names: Sequence[str],
    rng: np.random.Generator,
    crop_radius_m: float | None = None,
) -> Array:
    """Score test points with a saliency network alone (the paper's m-PointNet++ detector).

    Each test point's crop is the data set's: ``n_points`` random scene points within the crop
    radius, minus the test point, centred on it (a crop with fewer points is padded by drawing
    with repetition). The network's sigmoid output of an affordance is its score at every
    orientation (the network predicts no orientation); affordances the network does not know
    score 0.

    Parameters
    ----------
    cloud : (n, 3) float64
        Scene cloud, world frame, metres.
    test_points : (m, 3) float64
        Test points, world frame, metres.
    network, payload
        From :func:`afford_sim.io.project.saliency.read_model_file`.
    names : sequence of str
        ``"<Affordance>-<object>"`` of each score column.
    rng : numpy.random.Generator
        Draws the crops.
    crop_radius_m : float, optional
        Crop radius, metres: the data set's (``saliency dataset`` takes the library's largest);
        0.806884 (the authors') by default.

    Returns
    -------
    scores : (m, len(names), 8) float64
    """
    from scipy.spatial import cKDTree

    from afford_sim.saliency.training import predict

    n_pts = int(network.config.n_points)
    radius = 0.806884 if crop_radius_m is None else float(crop_radius_m)
    tree = cKDTree(cloud)
    crops = np.zeros((len(test_points), n_pts, 3), dtype=np.float32)
    for i, p in enumerate(test_points):
        idx = np.asarray(tree.query_ball_point(p, radius), dtype=np.int64)
        if len(idx) == 0:
            continue
        pick = rng.choice(idx, size=n_pts, replace=len(idx) < n_pts)
        crops[i] = cloud[pick] - p
    probs = predict(network, crops)
    column = {f"{a}-{o}": k for k, (a, o) in enumerate(payload["names"])}
    out = np.zeros((len(test_points), len(names), 8))
    for j, name in enumerate(names):
        if name in column:
            out[:, j, :] = probs[:, column[name]][:, None]
    return out


def top_k_verdicts(
    scene: EvaluationScene,
    scores: dict[str, Array],
    detectors: DetectorSet,
    k: int,
    *,
    threads: int = 2,
    poses: dict[str, Array] | None = None,
) -> dict[str, dict[str, list[str]]]:
    """Physics verdicts of each variant's ``k`` best detections per Place/Hang/Fill affordance.

    A detection is a test point at its best orientation; its pose is the single descriptor's
    ``T_world_object`` there (orientation 0 for the orientation-free baselines) or, for
    ``"icp"``, the ICP alignment that scored it (``poses["icp"]`` from :func:`score_variants`;
    without it the alignment is run again on the whole example). Equal poses are validated
    once.

    Parameters
    ----------
    scene : EvaluationScene
        Its ``pieces`` are the static collision geometry.
    scores : dict of str to (m, n_affordances, n_o) float64
        From :func:`score_variants`.
    detectors : DetectorSet
    k : int
        Detections per (variant, affordance); 0 validates nothing.
    threads : int
        Threads of the batch validator.
    poses : dict of str to (m, n_affordances, n_o, 4, 4) float64, optional
        ``T_world_object`` of each detection for the variants whose pose is their own (ICP).

    Returns
    -------
    verdicts : dict of str to dict of str to list of str
        ``verdicts[variant][affordance]``: the verdicts (``"stable"``, ...) in rank order;
        affordances whose physics model cannot be built are left out (logged).
    """
    from afford_sim.scenes import build_object, object_spec
    from afford_sim.validation.criteria import FillOpening
    from afford_sim.validation.engine import CollisionScene, make_engine

    out: dict[str, dict[str, list[str]]] = {v: {} for v in scores}
    if k <= 0:
        return out
    engine = make_engine("mujoco")
    collision = CollisionScene(pieces=scene.pieces)
    poses = poses or {}
    index = detectors.icp_index(scene.cloud) if "icp" in scores and "icp" not in poses else None
    for j, name in enumerate(detectors.names):
        if name.split("-", 1)[0] not in CHECKABLE_KINDS or name not in scene.labels:
            continue
        tensor = detectors.tensors[j]
        jobs: dict[tuple[str, int, int], Array] = {}
        picks: dict[str, list[tuple[str, int, int]]] = {}
        for v, s in scores.items():
            best, orient = s[:, j].max(axis=1), s[:, j].argmax(axis=1)
            keys = []
            for i in np.argsort(-best, kind="stable")[:k].tolist():
                # variants with their own poses (ICP) key by name; the rest share the iT pose
                key = (v if v in poses or v == "icp" else "it", i, int(orient[i]))
                if key not in jobs:
                    p = scene.test_points[i]
                    if v in poses:
                        jobs[key] = poses[v][i, j, key[2]]
                    elif v == "icp":
                        assert index is not None
                        jobs[key] = icp_pose(index, p, key[2], detectors.examples[j], tensor,
                                             detectors.icp)  # fmt: skip
                    else:
                        jobs[key] = tensor.object_pose(p, key[2])
                keys.append(key)
            picks[v] = keys
        cavity = object_spec(tensor.object_name).parts.get("cavity")
        opening = None if cavity is None else FillOpening(np.asarray(cavity.center), cavity.radius)
        try:
            checker = engine.checker(collision, build_object(tensor.object_name))
            results = checker.check_many(list(jobs.values()), name,
                                         sources_world=scene.sources_world,
                                         fill_opening=opening, threads=threads)  # fmt: skip
        except SimulationError as err:
            log.warning("%s %s: physics model failed (%s); no verdicts", scene.name, name, err)
            continue
        verdict = {key: r.verdict for key, r in zip(jobs, results, strict=True)}
        for v, keys in picks.items():
            out[v][name] = [verdict[key] for key in keys]
    return out
