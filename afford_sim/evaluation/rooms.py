"""Generated rooms scanned for evaluation: the scene, its truth and the simulated RGB-D cloud.

The room comes from :func:`afford_sim.scenes.rooms.generate.generate_scene` (kind and seed), the
cloud
from the simulated scanner of :mod:`afford_sim.sensing.scan` (MuJoCo depth rendering, headless:
``MUJOCO_GL=egl`` is set when unset, before mujoco is imported). The room and the scan draw from
two generators seeded alike, as ``afford-sim scene scan`` and ``validation/eval_pr.py`` do.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from afford_sim._typing import Points3
from afford_sim.evaluation.truth import TruthScene
from afford_sim.scenes.rooms.generate import Scene, generate_scene

__all__ = ["ScannedRoom", "scan_room"]


@dataclass(frozen=True, eq=False)
class ScannedRoom:
    """A generated room and its simulated scan.

    Attributes
    ----------
    scene : Scene
        The room (mesh, convex parts, annotations), world frame.
    truth : TruthScene
        Its annotations and solids for the labels.
    cloud : (n, 3) float64
        Fused scan points, world frame, metres.
    viewpoints : (n, 3) float64
        Centre of the camera that saw each point, world frame, metres.
    """

    scene: Scene
    truth: TruthScene
    cloud: Points3
    viewpoints: Points3


BASIN_VIEW_HEIGHT_M = 1.5
"""Height of the camera that looks into each sink (a standing person's eyes), metres."""
BASIN_VIEW_BACK_M = 0.45
"""Horizontal distance of that camera from the spot under the tap, towards the room, metres."""


def basin_views(annotations: Any, room_size_m: Any) -> np.ndarray:
    """One camera per tap looking down into its basin, from in front of the sink.

    The ring of room cameras (1.4-1.6 m high, metres away) never sees a basin's floor 25 cm
    below the worktop, so without these views no Fill could be detected or labelled in a
    scanned kitchen. A person or a robot about to fill a cup looks into the sink first.

    Parameters
    ----------
    annotations : SceneAnnotations
        The room's annotations (its taps and basins).
    room_size_m : (3,) float
        Interior width, depth and height, metres.

    Returns
    -------
    T_world_camera : (n_taps, 4, 4) float64
        OpenCV optical frames looking at the basin floor under each outlet.
    """
    from afford_sim.scenes.depth import look_at

    centre = np.array([float(room_size_m[0]) / 2, float(room_size_m[1]) / 2])
    poses = []
    for tap in annotations.taps:
        floor = np.array([*tap.point[:2], annotations.support(tap.basin).height_m])
        out = centre - floor[:2]
        out /= max(float(np.linalg.norm(out)), 1e-9)
        eye = np.array([*(floor[:2] + BASIN_VIEW_BACK_M * out), BASIN_VIEW_HEIGHT_M])
        poses.append(look_at(eye, floor))
    return np.stack(poses) if poses else np.zeros((0, 4, 4))


def scan_room(kind: str, seed: int, n_views: int) -> ScannedRoom:
    """Generate a room and scan it with ``n_views`` simulated depth cameras (and sink views).

    Besides the ring of ``n_views`` cameras, one camera looks into each sink
    (:func:`basin_views`).

    Parameters
    ----------
    kind : str
        ``"kitchen"``, ``"living"`` or ``"office"``.
    seed : int
        Seed of the room and of the scan (two generators seeded alike).
    n_views : int
        Cameras of the scan.

    Returns
    -------
    room : ScannedRoom

    Raises
    ------
    DependencyNotInstalled
        If MuJoCo (or its OpenGL backend) is missing.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    from afford_sim.scenes.mjcf import scene_to_mjcf
    from afford_sim.scenes.rooms.annotations import annotations_to_dict
    from afford_sim.sensing.scan import ScanConfig, obstacles_from_annotations, simulate_scan

    scene = generate_scene(kind, np.random.default_rng(seed))
    doc = annotations_to_dict(scene, {"seed": seed})
    scan = simulate_scan(
        scene_to_mjcf(scene), doc["room_size_m"], obstacles_from_annotations(doc),
        ScanConfig(n_views=n_views), np.random.default_rng(seed),
        extra_poses=basin_views(scene.annotations, doc["room_size_m"]),
    )  # fmt: skip
    cameras = np.stack([v.T_world_camera[:3, 3] for v in scan.views])
    cloud = np.asarray(scan.points_world, dtype=np.float64)
    return ScannedRoom(scene, TruthScene.from_scene(scene), cloud, cameras[scan.view_index])
