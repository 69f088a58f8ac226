"""Logging afford-sim runs to rerun: scene, test points, detections, object poses, trajectories.

Every function takes an explicit ``recording`` (from :func:`~afford_sim.viz.session.
open_recording`); ``None`` means "not recording" and makes the call a no-op, so callers can pass
whatever :func:`~afford_sim.viz.session.recording_from_args` returned. Nothing here touches
rerun's global recording or the thread's current time: time-indexed data goes in with
``send_columns``. Entity paths and timelines are listed in :mod:`afford_sim.viz.blueprint`.
Arrays are in the world frame, metres; poses are ``T_world_object`` (4, 4); quaternions are
converted from afford_sim's ``wxyz`` to rerun's ``xyzw`` here, at the boundary.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points, check_shape
from afford_sim._typing import Array, Points3, Poses
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.viz._rerun import rr
from afford_sim.viz.blueprint import DETECTIONS, SCENE, SIM_TIMELINE, TEST_POINTS, TRAJECTORIES
from afford_sim.viz.conversions import colors_u8, mesh3d, quat_xyzw
from afford_sim.viz.detection_log import (
    find_mesh,
    log_detections,
    log_object_poses,
    log_poses,
    log_records,
)
from afford_sim.viz.detection_records import (
    UNKNOWN_COLOR,
    DetectionLike,
    VerdictsLike,
    as_records,
    as_verdicts,
    verdict_color,
)

__all__ = [
    "MAX_OBJECTS",
    "MAX_SCENE_POINTS",
    "Trajectory",
    "log_detection_run",
    "log_detections",
    "log_object_poses",
    "log_scene",
    "log_test_points",
    "log_trajectory",
]

log = logging.getLogger(__name__)

MAX_SCENE_POINTS = 500_000
"""Scene clouds above this many points are subsampled before logging."""
MAX_SCENE_NORMALS = 2_000
"""At most this many scene normals are drawn as arrows."""
NORMAL_LENGTH_M = 0.02
"""Length of a drawn normal, metres."""
TEST_POINT_RADIUS_M = 0.004
"""Radius of a test point, metres."""
TEST_POINT_COLOR = (90, 120, 255)
"""RGB of test points."""
PATH_RADIUS_M = 0.002
"""Radius of a trajectory's path, metres."""
MAX_OBJECTS = 100
"""Default number of detections (best first) whose object mesh :func:`log_detection_run` logs."""
Trajectory = tuple[Array, Poses]
"""``(times_s (k,), poses (k, 4, 4))``: simulated time in seconds and ``T_world_object``."""


def log_scene(
    recording: rr.RecordingStream | None,
    points: Points3,
    colors: NDArray[np.generic] | None = None,
    normals: Points3 | None = None,
    entity: str = SCENE,
    *,
    max_points: int = MAX_SCENE_POINTS,
    rng: np.random.Generator | None = None,
) -> int:
    """Log the scene cloud (static), subsampled above ``max_points``.

    Parameters
    ----------
    recording : rerun.RecordingStream or None
        Target recording; None does nothing.
    points : (n, 3) float64
        Scene points, world frame, metres.
    colors : (n, 3) or (n, 4) uint8, optional
        Per-point RGB(A), 0..255 (floats in [0, 1] are accepted too).
    normals : (n, 3) float64, optional
        Unit normals, world frame; up to ``MAX_SCENE_NORMALS`` of the logged points get an
        arrow under ``<entity>/normals``.
    entity : str
        Entity path.
    max_points : int
        Largest number of points logged; above it a uniform random subset is kept.
    rng : numpy.random.Generator, optional
        Draws the subsets; None means ``np.random.default_rng()``.

    Returns
    -------
    n_logged : int
        Number of points logged (0 when ``recording`` is None).

    Raises
    ------
    ShapeError
        ``points``, ``colors`` or ``normals`` have the wrong shape or non-finite values.
    """
    pts = check_points(points, "points")
    cols = None if colors is None else colors_u8(colors, len(pts), "colors")
    nrm = None if normals is None else check_shape(normals, (len(pts), 3), "normals")
    if max_points < 1:
        raise ConfigError(f"max_points: expected a positive integer, found {max_points}")
    if recording is None:
        return 0
    rng = np.random.default_rng() if rng is None else rng
    if len(pts) > max_points:
        keep = np.sort(rng.choice(len(pts), size=max_points, replace=False))
        pts = pts[keep]
        cols = None if cols is None else cols[keep]
        nrm = None if nrm is None else nrm[keep]
    recording.log(
        entity, rr.Points3D(pts, colors=cols, radii=rr.Radius.ui_points(1.5)), static=True
    )
    if nrm is not None and len(pts):
        pick = rng.choice(len(pts), size=min(MAX_SCENE_NORMALS, len(pts)), replace=False)
        recording.log(
            f"{entity}/normals",
            rr.Arrows3D(vectors=nrm[pick] * NORMAL_LENGTH_M, origins=pts[pick]),
            static=True,
        )
    return len(pts)


def log_test_points(
    recording: rr.RecordingStream | None, points: Points3, *, entity: str = TEST_POINTS
) -> int:
    """Log the test points (static).

    Parameters
    ----------
    recording : rerun.RecordingStream or None
        Target recording; None does nothing.
    points : (k, 3) float64
        Test points, world frame, metres.
    entity : str
        Entity path.

    Returns
    -------
    n_logged : int
        Number of points logged (0 when ``recording`` is None).
    """
    pts = check_points(points, "test_points")
    if recording is None:
        return 0
    recording.log(
        entity,
        rr.Points3D(pts, colors=TEST_POINT_COLOR, radii=TEST_POINT_RADIUS_M),
        static=True,
    )
    return len(pts)


def log_trajectory(
    recording: rr.RecordingStream | None,
    entity: str,
    times_s: Array,
    poses: Poses,
    *,
    mesh: TriangleMesh | None = None,
    color: tuple[int, int, int] = UNKNOWN_COLOR,
    path_entity: str | None = None,
) -> None:
    """Log an object's simulated motion on the ``sim_time`` timeline.

    ``entity`` gets one ``Transform3D`` per time (``sim_time`` is a duration timeline, seconds)
    and, if given, the mesh once (static, object frame); ``path_entity`` gets the path of the
    object origin as a static ``LineStrips3D`` in the world frame. Keep ``path_entity`` out of
    ``entity``'s subtree, which moves with the object.

    Parameters
    ----------
    recording : rerun.RecordingStream or None
        Target recording; None only checks the input.
    entity : str
        Entity path of the moving object.
    times_s : (k,) float64
        Simulated times, seconds.
    poses : (k, 4, 4) float64
        ``T_world_object`` at each time.
    mesh : TriangleMesh, optional
        Object mesh, object frame, metres.
    color : tuple of 3 int
        RGB of the mesh and the path.
    path_entity : str, optional
        Entity path of the path; default ``entity + "_path"`` (a sibling).

    Raises
    ------
    ShapeError
        ``times_s`` is not (k,), ``poses`` not (k, 4, 4), or they differ in ``k``.
    """
    times = check_shape(times_s, (None,), "times_s")
    T = check_shape(poses, (len(times), 4, 4), "poses")
    if recording is None or not len(times):
        return
    if mesh is not None:
        recording.log(entity, mesh3d(mesh, color), static=True)
    quats = np.array([quat_xyzw(t) for t in T])
    recording.send_columns(
        entity,
        indexes=[rr.TimeColumn(SIM_TIMELINE, duration=times)],
        columns=rr.Transform3D.columns(translation=T[:, :3, 3], quaternion=quats),
    )
    recording.log(
        f"{entity}_path" if path_entity is None else path_entity,
        rr.LineStrips3D([T[:, :3, 3]], colors=[color], radii=PATH_RADIUS_M),
        static=True,
    )


def log_detection_run(
    recording: rr.RecordingStream | None,
    *,
    scene_points: Points3,
    test_points: Points3,
    detections: Sequence[DetectionLike],
    meshes: Mapping[str, TriangleMesh] | None = None,
    verdicts: VerdictsLike | None = None,
    trajectories: Mapping[int, Trajectory | Any] | None = None,
    scene_colors: NDArray[np.generic] | None = None,
    scene_normals: Points3 | None = None,
    max_objects: int = MAX_OBJECTS,
    rng: np.random.Generator | None = None,
) -> None:
    """Log a whole detection run: what the CLI and the demo call.

    Parameters
    ----------
    recording : rerun.RecordingStream or None
        Target recording; None only checks the input.
    scene_points : (n, 3) float64
        Scene cloud, world frame, metres (see :func:`log_scene`).
    test_points : (k, 3) float64
        Test points, world frame, metres.
    detections : sequence of Detection or dict
        Detections, best first (as detection returns them).
    meshes : mapping of str to TriangleMesh, optional
        Query-object meshes (see :func:`log_object_poses`); without them no objects are drawn.
    verdicts : sequence or mapping, optional
        Physics verdicts (see :data:`~afford_sim.viz.detection_records.VerdictsLike`).
    trajectories : mapping of int to (times_s (t,), poses (t, 4, 4)), optional
        Simulated motion by detection index, seconds and ``T_world_object`` (or any object with
        ``as_arrays()`` returning that pair, e.g. ``afford_sim.validation.trajectory.
        Trajectory``; an empty one logs nothing); logged under
        ``world/trajectories/<i>/<affordance>`` (object) and ``world/trajectories/<i>/path``.
    scene_colors : (n, 3) uint8, optional
        Scene colours.
    scene_normals : (n, 3) float64, optional
        Scene unit normals.
    max_objects : int
        Object meshes are logged for the first ``max_objects`` detections only (and for every
        detection with a verdict or a trajectory).
    rng : numpy.random.Generator, optional
        Subsamples a large scene; None means ``np.random.default_rng()``.

    Raises
    ------
    ConfigError
        Bad detections or verdicts, or a trajectory index that is not a detection.
    ShapeError
        An array of the wrong shape.
    """
    check_points(scene_points, "scene_points")
    check_points(test_points, "test_points")
    records = as_records(detections)
    verdict_list = as_verdicts(verdicts, len(records))
    paths: dict[int, Trajectory] = {}
    for i, value in ({} if trajectories is None else trajectories).items():
        if not 0 <= int(i) < len(records):
            raise ConfigError(
                f"trajectories: detection index {i} is out of range for {len(records)} "
                "detections; key trajectories by the index of their detection"
            )
        as_arrays = getattr(value, "as_arrays", None)
        times_s, poses = value if as_arrays is None else as_arrays()
        times = check_shape(times_s, (None,), f"trajectories[{i}] times_s")
        paths[int(i)] = (times, check_shape(poses, (len(times), 4, 4), f"trajectories[{i}] poses"))
    log_scene(recording, scene_points, scene_colors, scene_normals, rng=rng)
    log_test_points(recording, test_points)
    if recording is None:
        return
    if records:
        log_records(recording, records, verdict_list, DETECTIONS)
    if meshes is not None:
        chosen = [
            i for i in range(len(records))
            if i < max_objects or verdict_list[i] is not None or i in paths
        ]  # fmt: skip
        log_poses(
            recording,
            [records[i] for i in chosen],
            [verdict_list[i] for i in chosen],
            meshes,
            DETECTIONS,
        )
    for i, (times_s, poses) in sorted(paths.items()):
        r = records[i]
        base = f"{TRAJECTORIES}/{r.index}"
        log_trajectory(
            recording,
            f"{base}/{rr.escape_entity_path_part(r.name)}",
            times_s,
            poses,
            mesh=None if meshes is None else find_mesh(meshes, r),
            color=verdict_color(verdict_list[r.index]),
            path_entity=f"{base}/path",
        )
