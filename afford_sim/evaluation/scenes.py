"""Evaluation scenes: a scanned generated room or a labelled capture, with test points and truth.

Both builders draw the test points (:mod:`afford_sim.evaluation.test_points`), move each onto
the plane of its 32 nearest cloud points with a camera-facing normal (as ``afford-sim demo``
does: the scanner's depth noise would otherwise lift or sink every pose built on a point), and
label the moved points for every affordance of the :class:`~afford_sim.evaluation.detectors.\
DetectorSet` that has truth in the scene (captures: Place only).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Points3
from afford_sim.evaluation.config import TruthConfig
from afford_sim.evaluation.detectors import DetectorSet, EvaluationScene
from afford_sim.evaluation.real_scan import labelled_scan, real_place_labels, real_scan_pieces
from afford_sim.evaluation.rooms import scan_room
from afford_sim.evaluation.test_points import sample_from_masks, sample_test_points
from afford_sim.evaluation.truth import orientation_labels
from afford_sim.geometry.normals import fit_local_planes
from afford_sim.scenes.depth import voxel_downsample

__all__ = ["CAPTURE_VOXEL_M", "capture_scene", "room_scene"]

CAPTURE_VOXEL_M = 0.005
"""Captures are thinned to one point per 5 mm voxel, the simulated scans' density (metres)."""
_PLANE_NEIGHBOURS = 32
"""Cloud points of each test point's local plane fit."""


def room_scene(
    kind: str,
    seed: int,
    split: str,
    n_views: int,
    counts: Mapping[str, int],
    detectors: DetectorSet,
    rng: np.random.Generator,
    config: TruthConfig | None = None,
) -> EvaluationScene:
    """Generate and scan a room, draw its test points and label them for every affordance.

    Parameters
    ----------
    kind : str
        ``"kitchen"``, ``"living"`` or ``"office"``.
    seed : int
        Seed of the room and its scan.
    split : str
        ``"dev"`` or ``"held_out"``.
    n_views : int
        Cameras of the simulated scan.
    counts : mapping of str to int
        Test points per tag (:func:`~afford_sim.evaluation.test_points.sample_test_points`).
    detectors : DetectorSet
        The affordances to label (their footprints).
    rng : numpy.random.Generator
        Source of the test points.
    config : TruthConfig, optional
        Tolerances of the labels.

    Returns
    -------
    scene : EvaluationScene
    """
    from afford_sim.validation import scene_pieces

    config = TruthConfig() if config is None else config
    room = scan_room(kind, seed, n_views)
    idx, tags = sample_test_points(room.cloud, room.scene.annotations, counts, rng)
    normals, on_plane = fit_local_planes(room.cloud, room.cloud[idx], room.viewpoints[idx],
                                         k=_PLANE_NEIGHBOURS)  # fmt: skip
    per_yaw = {n: orientation_labels(room.truth, on_plane, fp, config)
               for n, fp in zip(detectors.names, detectors.footprints, strict=True)}  # fmt: skip
    labels = {n: np.asarray(y.any(axis=1), dtype=bool) for n, y in per_yaw.items()}
    taps = room.scene.annotations.taps
    sources = np.array([t.point for t in taps], dtype=np.float64).reshape(-1, 3) if taps else None
    return EvaluationScene(f"{kind}-seed{seed}", kind, split, room.cloud, on_plane, normals, tags,
                           labels, scene_pieces(room.scene), sources, per_yaw)  # fmt: skip


def capture_scene(
    name: str,
    points_camera: Points3,
    labels: NDArray[np.integer],
    counts: Mapping[str, int],
    detectors: DetectorSet,
    rng: np.random.Generator,
    config: TruthConfig | None = None,
) -> EvaluationScene:
    """Put a labelled real capture in its table frame, with test points and Place labels.

    Parameters
    ----------
    name : str
        Scene name.
    points_camera : (n, 3) float64
        Valid points of the capture, camera frame, metres.
    labels : (n,) integer
        Per-point object labels (the most frequent one is the background).
    counts : mapping of str to int
        Test points per tag: ``"table"`` (table-plane points), ``"top"`` (points of the objects'
        top faces) and ``"uniform"``.
    detectors : DetectorSet
        The affordances; only Place ones are labelled.
    rng : numpy.random.Generator
        Source of RANSAC and of the test points.
    config : TruthConfig, optional
        Tolerances.

    Returns
    -------
    scene : EvaluationScene
        Kind ``"sensor"``, split ``"dev"``, world frame = the table frame.
    """
    config = TruthConfig() if config is None else config
    keep = voxel_downsample(points_camera, CAPTURE_VOXEL_M)
    scan = labelled_scan(points_camera[keep], np.asarray(labels)[keep], rng, config)
    pts = scan.points_table
    top = np.zeros(len(pts), dtype=bool)
    for k in scan.objects():
        own = scan.labels == k
        top |= own & (pts[:, 2] >= pts[own, 2].max() - config.top_band_m)
    idx, tags = sample_from_masks(len(pts), {"table": scan.table, "top": top}, counts, rng)
    normals, on_plane = fit_local_planes(pts, pts[idx], scan.camera_table, k=_PLANE_NEIGHBOURS)
    place = {n: real_place_labels(scan, on_plane, fp, config)
             for n, fp in zip(detectors.names, detectors.footprints, strict=True)
             if fp.kind == "Place"}  # fmt: skip
    return EvaluationScene(name, "sensor", "dev", pts, on_plane, normals, tags, place,
                           real_scan_pieces(scan))  # fmt: skip
