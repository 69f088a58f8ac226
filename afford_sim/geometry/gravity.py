"""Where is up? Gravity for scans that come in a sensor's frame.

Every descriptor assumes +z is up (the training scenes are z-up). A Kinect, stereo or phone capture
comes in the camera frame (x right, y down, z forward), so before detection the scene is rotated by
``T_up_file``, the rotation that takes the scene's up direction (in file coordinates) to +z, and
the detected poses are mapped back to the file's frame (``T_file_object = inv(T_up_file) @
T_up_object``), so that a robot can use them as they are.

The up direction is either given (``--up X Y Z``) or estimated (``--up auto``): the dominant
*supporting* plane of the scene — the plane with the most points among those whose normal axis
lies within ``max_tilt_rad`` of a prior up (the sensor's own up: ``-y`` for a camera-frame
capture) — is found by RANSAC on a subsample and refined by a least-squares fit of its inliers.
Up is its normal on the sensor's side: a sensor sees only the side of a surface that faces it, so
the side is known for certain, whatever convention the capture's frame follows (the OpenGL
camera frame, y up and z backward, is common too: the floor capture in the project's sensor data
is one). A table top, a floor or a counter each qualify; walls do not. A ceiling would (it faces
the sensor too): where one dominates, give ``--up`` explicitly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afford_sim._checks import check_points, check_shape
from afford_sim._typing import Points3, Pose, Vector3
from afford_sim.errors import ConfigError

__all__ = [
    "CAMERA_UP",
    "ORIGIN",
    "UpEstimate",
    "UpEstimateConfig",
    "estimate_up",
    "rotation_to_z_up",
]

CAMERA_UP: Vector3 = np.array([0.0, -1.0, 0.0])
"""Up in the optical camera frame of ROS/PCL captures (x right, y down, z forward)."""
ORIGIN: Vector3 = np.zeros(3)
"""The sensor's position in its own frame."""
_PARALLEL_TOL = 1e-12
"""Squared sine below which two unit vectors count as parallel."""


def rotation_to_z_up(up: Vector3) -> Pose:
    """Smallest rotation taking the direction ``up`` to +z.

    Parameters
    ----------
    up : (3,) float64
        The scene's up direction in file coordinates; any non-zero length.

    Returns
    -------
    T_up_file : (4, 4) float64
        Rotation (no translation) mapping file coordinates to a z-up frame:
        ``T_up_file[:3, :3] @ up / |up| == (0, 0, 1)``.

    Raises
    ------
    ConfigError
        If ``up`` is zero or not finite.
    """
    u = check_shape(up, (3,), "up", finite=False)
    norm = float(np.linalg.norm(u))
    if not np.isfinite(norm) or norm == 0.0:
        raise ConfigError(f"up: expected a non-zero finite direction (x, y, z), found {u.tolist()}")
    u = u / norm
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(u, z)
    s2 = float(axis @ axis)
    c = float(u @ z)
    T = np.eye(4)
    if s2 < _PARALLEL_TOL:
        if c < 0.0:  # up is -z: half a turn about x
            T[:3, :3] = np.diag([1.0, -1.0, -1.0])
        return T
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    T[:3, :3] = np.eye(3) + k + k @ k * ((1.0 - c) / s2)
    return T


@dataclass(frozen=True)
class UpEstimateConfig:
    """Settings of :func:`estimate_up`.

    Attributes
    ----------
    max_tilt_rad : float
        Largest angle between a candidate plane's normal axis and the prior up, radians (60 deg:
        a Kinect looking down at a table sees it 35-45 deg from its -y; walls are ~90 deg off).
    inlier_distance_m : float
        Distance from the plane within which a point supports it, metres (1 cm: a few times the
        depth noise of a Kinect at 1 m).
    iterations : int
        RANSAC hypotheses.
    max_points : int
        Points subsampled for RANSAC (the refinement uses the same subsample).
    min_inlier_fraction : float
        Share of the (subsampled) points a plane needs to count as a support.
    """

    max_tilt_rad: float = float(np.deg2rad(60.0))
    inlier_distance_m: float = 0.01
    iterations: int = 400
    max_points: int = 20_000
    min_inlier_fraction: float = 0.05


@dataclass(frozen=True)
class UpEstimate:
    """The estimated up direction and the plane it came from.

    Attributes
    ----------
    up : (3,) float64
        Unit up direction in file coordinates (the supporting plane's normal, prior side).
    plane_point : (3,) float64
        A point of the plane (the inliers' centroid), file coordinates, metres.
    inlier_fraction : float
        Share of the subsampled points within ``inlier_distance_m`` of the plane.
    tilt_rad : float
        Angle between ``up`` and the prior, radians.
    """

    up: Vector3
    plane_point: Vector3
    inlier_fraction: float
    tilt_rad: float


def estimate_up(
    points: Points3,
    prior_up: Vector3 = CAMERA_UP,
    rng: np.random.Generator | None = None,
    config: UpEstimateConfig | None = None,
    *,
    viewpoint: Vector3 | None = ORIGIN,
) -> UpEstimate:
    """Estimate up as the normal of the scene's dominant supporting plane.

    Parameters
    ----------
    points : (n, 3) float64
        Scene points in file coordinates, metres (finite).
    prior_up : (3,) float64
        The sensor's idea of up in file coordinates (``CAMERA_UP`` for a camera-frame capture,
        +z for a scan that is already z-up); only planes whose normal axis lies within
        ``config.max_tilt_rad`` of it (either sign) count.
    rng : numpy.random.Generator, optional
        Source of the subsample and the RANSAC hypotheses.
    config : UpEstimateConfig, optional
        Tolerances.
    viewpoint : (3,) float64 or None
        Where the sensor was, file coordinates, metres (the origin for a camera-frame capture).
        Up is the plane's normal on this side; ``None`` (or a viewpoint on the plane) takes the
        prior's side instead.

    Returns
    -------
    estimate : UpEstimate

    Raises
    ------
    ConfigError
        If no plane within the tilt bound holds ``min_inlier_fraction`` of the points: give the
        up direction explicitly (``--up X Y Z``).
    """
    cfg = config or UpEstimateConfig()
    pts = check_points(points)
    prior = rotation_to_z_up(prior_up)[2, :3]  # the unit prior, checked
    rng = np.random.default_rng() if rng is None else rng
    if len(pts) > cfg.max_points:
        pts = pts[rng.choice(len(pts), cfg.max_points, replace=False)]
    best_count = 0
    best_normal: Vector3 | None = None
    best_origin = np.zeros(3)
    cos_tilt = np.cos(cfg.max_tilt_rad)
    if len(pts) >= 3:
        triples = rng.integers(0, len(pts), size=(cfg.iterations, 3))
        a, b, c = pts[triples[:, 0]], pts[triples[:, 1]], pts[triples[:, 2]]
        normals = np.cross(b - a, c - a)
        lengths = np.linalg.norm(normals, axis=1)
        ok = lengths > 1e-12
        normals[ok] /= lengths[ok, None]
        for i in np.flatnonzero(ok & (np.abs(normals @ prior) >= cos_tilt)):
            count = int(np.count_nonzero(np.abs((pts - a[i]) @ normals[i]) < cfg.inlier_distance_m))
            if count > best_count:
                best_count, best_normal, best_origin = count, normals[i], a[i]
    need = cfg.min_inlier_fraction * len(pts)
    if best_normal is None or best_count < max(need, 3):
        raise ConfigError(
            f"--up auto: expected a supporting plane within {np.rad2deg(cfg.max_tilt_rad):.0f} deg "
            f"of the prior up {np.round(prior, 3).tolist()} holding at least "
            f"{cfg.min_inlier_fraction:.0%} of the points, found "
            f"{'none' if best_normal is None else f'at most {best_count / len(pts):.1%}'}; give "
            "the scene's up in file coordinates with --up X Y Z (e.g. --up 0 -1 0 for a camera "
            "frame capture)"
        )
    inliers = pts[np.abs((pts - best_origin) @ best_normal) < cfg.inlier_distance_m]
    centroid = inliers.mean(axis=0)
    normal = np.linalg.svd(inliers - centroid, full_matrices=False)[2][-1]
    side = prior
    if viewpoint is not None:
        eye = check_shape(viewpoint, (3,), "viewpoint") - centroid
        if abs(eye @ normal) > cfg.inlier_distance_m:
            side = eye
    normal = normal if normal @ side >= 0.0 else -normal
    return UpEstimate(
        up=normal,
        plane_point=centroid,
        inlier_fraction=len(inliers) / len(pts),
        tilt_rad=float(np.arccos(np.clip(normal @ prior, -1.0, 1.0))),
    )
