"""Detection on one scene file, as ``afford-sim detect`` runs it (single iT or agglomerated).

:func:`scene_candidates` reads a scene file into the z-up frame detection needs: the cloud for
nearest-neighbour searches (a mesh's dense area samples), the test candidates (a mesh's vertices,
as the authors, or surface samples; a cloud's points) and their normals.
:func:`detect_any` runs the single-iT detector (:func:`afford_sim.detect_affordance`) or the
multi-affordance one (:func:`~afford_sim.descriptors.multi_detection.detect_affordances`) with
the same settings and records them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from afford_sim.errors import InputFileError

__all__ = ["DetectSettings", "SceneCandidates", "detect_any", "scene_candidates"]


@dataclass(frozen=True)
class SceneCandidates:
    """A scene file read for detection, everything in ``frame``'s z-up frame (metres).

    Attributes
    ----------
    nn_points : (n, 3) float64
        Cloud of nearest-neighbour searches.
    candidates : (m, 3) float64
        Test-point candidates.
    normals : (m, 3) float64 or None
        Their outward normals, if known.
    kind : {"mesh", "points"}
        What the file held.
    frame : OrientedScene
        The way back to the file's frame.
    """

    nn_points: Any
    candidates: Any
    normals: Any
    kind: str
    frame: Any


@dataclass(frozen=True)
class DetectSettings:
    """How to detect: the options of ``afford-sim detect``."""

    threshold: float
    score: str = "code"
    method: str = "fast"
    free_space: bool = True
    mode: str = "best"
    sampler: str = "uniform"
    gpu: str | None = None
    """torch device of the GPU path (from :func:`afford_sim.gpu.resolve_device`); ``None``: the
    CPU path ``method``."""


def scene_candidates(
    path: str,
    dense_points: int,
    rng: np.random.Generator,
    options: Any = None,
    test_points: str = "vertices",
) -> SceneCandidates:
    """Read a scene file for detection (see :class:`SceneCandidates`).

    Everything is in the z-up frame of ``frame`` (an
    :class:`afford_sim.io.scene_frame.OrientedScene`), which maps results back to the file's.
    Mesh test candidates are its vertices (the authors') or ``test_points="surface"``:
    ``dense_points`` area-uniform surface samples with their faces' normals.
    """
    from afford_sim.geometry.mesh import TriangleMesh, triangle_normals, vertex_normals
    from afford_sim.geometry.sampling import sample_surface
    from afford_sim.io.scene_frame import read_scene

    frame = read_scene(path, options, rng)
    geometry = frame.geometry
    if isinstance(geometry, TriangleMesh):
        if len(geometry.faces) == 0:
            return SceneCandidates(geometry.vertices, geometry.vertices, None, "points", frame)
        sample = sample_surface(geometry, dense_points, rng)
        if test_points == "surface":
            normals = triangle_normals(geometry.vertices, geometry.faces)[sample.face_index]
            return SceneCandidates(sample.points, sample.points, normals, "mesh", frame)
        normals = vertex_normals(geometry.vertices, geometry.faces)
        return SceneCandidates(sample.points, geometry.vertices, normals, "mesh", frame)
    if len(geometry) < 2:
        raise InputFileError(
            f"{path}: expected a scene cloud of at least 2 points, found {len(geometry)}",
            path=str(path),
        )
    return SceneCandidates(geometry.points, geometry.points, geometry.normals, "points",
                           frame)  # fmt: skip


def detect_any(
    index: Any,
    test_points: Any,
    test_normals: Any,
    descriptor: Any,
    settings: DetectSettings,
    progress: Callable[[int, str], tuple[Callable[[int], None], Callable[[], None]]],
) -> tuple[Any, str, dict[str, Any]]:
    """Detect with a single iT or an agglomerated descriptor.

    Returns
    -------
    result : DetectionResult
    label : str
        What was detected (``"Place-bowl"``, ``"85 affordances"``).
    params : dict
        The settings as they ran (for the detections file's ``meta.params``).
    """
    from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor

    if isinstance(descriptor, AgglomeratedDescriptor):
        return _detect_multi(index, test_points, test_normals, descriptor, settings, progress)
    return _detect_single(index, test_points, test_normals, descriptor, settings, progress)


def _detect_multi(
    scene: Any, test_points: Any, test_normals: Any, descriptor: Any, s: DetectSettings,
    progress: Any,
) -> tuple[Any, str, dict[str, Any]]:  # fmt: skip
    from afford_sim.descriptors.multi_detection import MultiDetectionConfig
    from afford_sim.pipeline.detect import detect_multi

    # only the accepted detections are written, so what cannot reach the threshold is dropped
    # early (the same detections; MultiDetectionConfig.prune)
    mconfig = MultiDetectionConfig(threshold=s.threshold, score=s.score, method=s.method,
                                   free_space=s.free_space,
                                   prune=s.method in ("compiled", "field"))  # fmt: skip
    label = f"{descriptor.n_affordances} affordances"
    params = {"descriptor_kind": "agglomerated", "alpha": mconfig.alpha, "device": s.gpu or "cpu",
              "pruned_below_threshold": mconfig.prune and s.gpu is None}  # fmt: skip
    update, close = progress(len(test_points), label)
    try:
        result = detect_multi(scene, test_points, descriptor, mconfig, test_normals=test_normals,
                              progress=update, gpu=s.gpu)  # fmt: skip
    finally:
        close()
    return result, label, params


def _detect_single(
    scene: Any, test_points: Any, test_normals: Any, descriptor: Any, s: DetectSettings,
    progress: Any,
) -> tuple[Any, str, dict[str, Any]]:  # fmt: skip
    from afford_sim.descriptors.detection import DetectionConfig, detect_affordance

    config = DetectionConfig(threshold=s.threshold, score=s.score, mode=s.mode,
                             sampler=s.sampler, method=s.method,
                             free_space=s.free_space)  # fmt: skip
    label = f"{descriptor.affordance}-{descriptor.object_name}"
    params = {"descriptor_kind": "single", "alpha": config.alpha, "mode": config.mode,
              "sampler": config.sampler}  # fmt: skip
    update, close = progress(len(test_points), label)
    try:
        result = detect_affordance(scene, test_points, descriptor, config,
                                   test_normals=test_normals, progress=update)  # fmt: skip
    finally:
        close()
    return result, label, params
