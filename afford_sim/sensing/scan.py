"""Simulated RGB-D scans of a scene: MuJoCo depth rendering, a sensor model, view fusion.

:func:`simulate_scan` places ``K`` virtual depth cameras around the room at about 1.5 m height,
all looking at the room's centre (:func:`place_cameras`), renders each depth image with
``mujoco.Renderer`` (occlusion comes from the rendering itself), applies the Kinect-style sensor
model of :mod:`afford_sim.scenes.depth` (axial noise ``a + b (z - z0)^2``, random dropouts, no
return outside the working range), back-projects every view to world points and fuses them
into one cloud, optionally thinned by a voxel grid to a uniform density.

MuJoCo is imported only inside :func:`render_depth`. Rendering needs an OpenGL context: headless
machines set ``MUJOCO_GL=egl`` *before* mujoco is first imported (``afford-sim scene scan``
does so when the variable is unset) and need the system packages ``libegl1 libegl-mesa0
libgl1-mesa-dri libgbm1 libopengl0``.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from afford_sim._typing import Array, Points3, Poses
from afford_sim.errors import ConfigError, DependencyNotInstalled
from afford_sim.scenes.depth import (
    CameraIntrinsics,
    DepthNoiseModel,
    NoisyDepth,
    apply_depth_noise,
    back_project,
    look_at,
    opencv_to_opengl,
    voxel_downsample,
)

__all__ = [
    "Scan",
    "ScanConfig",
    "ScanView",
    "obstacles_from_annotations",
    "place_cameras",
    "render_depth",
    "simulate_scan",
]

log = logging.getLogger(__name__)

_MUJOCO_PIP = 'pip install "mujoco==4.0.1"'
_GL_REMEDY = (
    "set MUJOCO_GL=egl before the first `import mujoco` and install the system packages "
    "libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libopengl0"
)


@dataclass(frozen=True)
class ScanConfig:
    """How a scene is scanned.

    Attributes
    ----------
    n_views : int
        Number of cameras ``K``.
    width, height : int
        Depth image size, pixels (640 x 480 like a Kinect v1).
    fovy_rad : float
        Vertical field of view, radians (43 degrees like a Kinect v1).
    camera_height_m : float
        Mean camera height above the floor, metres.
    height_jitter_m : float
        Half-width of the uniform jitter of each camera's height, metres.
    target_height_m : float
        Mean height of the room-centre point the cameras look at, metres.
    target_jitter_m : float
        Half-width of the uniform jitter of each view's target height, metres (some views look
        down at tables and the floor, some up at shelves and hooks).
    wall_margin_m : float
        Distance of the camera ring inside the room's boundary, metres.
    obstacle_clearance_m : float
        Cameras keep at least this far from every part's bounding box, metres.
    noise : DepthNoiseModel
        Sensor model.
    voxel_m : float or None
        Voxel edge of the final thinning, metres; ``None`` keeps every point.
    """

    n_views: int = 8
    width: int = 640
    height: int = 480
    fovy_rad: float = float(np.deg2rad(43.0))
    camera_height_m: float = 1.5
    height_jitter_m: float = 0.1
    target_height_m: float = 1.0
    target_jitter_m: float = 0.3
    wall_margin_m: float = 0.45
    obstacle_clearance_m: float = 0.15
    noise: DepthNoiseModel = field(default_factory=DepthNoiseModel)
    voxel_m: float | None = 0.005

    def __post_init__(self) -> None:
        if self.n_views < 1 or self.width < 1 or self.height < 1:
            raise ConfigError(
                f"scan: expected at least one view and a positive image size, found "
                f"{self.n_views} views of {self.width} x {self.height} px"
            )
        if self.voxel_m is not None and not self.voxel_m > 0:
            raise ConfigError(f"scan: voxel size must be positive or None, found {self.voxel_m}")

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """Intrinsics of every camera."""
        return CameraIntrinsics.from_fovy(self.fovy_rad, self.width, self.height)


@dataclass(frozen=True, eq=False)
class ScanView:
    """One camera of a scan.

    Attributes
    ----------
    T_world_camera : (4, 4) float64
        Camera-to-world pose, OpenCV optical frame.
    clean_depth_m : (height, width) float64
        Rendered z-depth, metres (far-plane values where nothing was hit).
    noisy : NoisyDepth
        The depth after the sensor model, with its pixel counts.
    """

    T_world_camera: Array
    clean_depth_m: Array
    noisy: NoisyDepth


@dataclass(frozen=True, eq=False)
class Scan:
    """A fused scan.

    Attributes
    ----------
    points_world : (n, 3) float64
        Fused points, world frame, metres.
    view_index : (n,) intp
        Camera each point came from.
    intrinsics : CameraIntrinsics
        Intrinsics of every camera.
    views : tuple of ScanView
        The cameras, in order.
    stats : dict
        Pixel and point counts and timings (JSON-serialisable).
    """

    points_world: Points3
    view_index: np.ndarray
    intrinsics: CameraIntrinsics
    views: tuple[ScanView, ...]
    stats: dict[str, Any]


def obstacles_from_annotations(doc: Mapping[str, Any]) -> Array:
    """Bounding boxes of the furniture listed in an ``annotations.json`` document.

    Parameters
    ----------
    doc : mapping
        The parsed document (schema in :mod:`afford_sim.scenes.rooms.annotations`).

    Returns
    -------
    boxes : (k, 2, 3) float64
        ``[min, max]`` corners of each non-structural part, world frame, metres.
    """
    boxes = []
    for part in doc.get("parts", []):
        if part.get("mount") == "structure":
            continue
        xy = np.asarray(part["footprint_xy"], dtype=np.float64)
        z = np.asarray(part["z_range_m"], dtype=np.float64)
        boxes.append([[*xy.min(axis=0), z[0]], [*xy.max(axis=0), z[1]]])
    return np.asarray(boxes, dtype=np.float64).reshape(-1, 2, 3)


def place_cameras(
    room_size_m: Sequence[float],
    obstacles: Array,
    config: ScanConfig,
    rng: np.random.Generator | None = None,
) -> Poses:
    """Ring of cameras inside the room, each looking at the room's centre.

    Camera ``k`` sits at angle ``theta0 + 2 pi k / K`` on an ellipse ``wall_margin_m`` inside
    the walls (``theta0`` random), at ``camera_height_m`` plus jitter, and looks at the point
    above the room's centre at ``target_height_m`` plus jitter; a camera that would sit in or
    near a part's bounding box is moved towards the centre.

    Parameters
    ----------
    room_size_m : (3,) float
        Interior width, depth and height, metres (interior ``[0, W] x [0, D]``).
    obstacles : (k, 2, 3) float64
        Bounding boxes to keep the cameras out of, metres.
    config : ScanConfig
        Number of views and placement settings.
    rng : numpy.random.Generator, optional
        Source of randomness; ``None`` means ``default_rng()``.

    Returns
    -------
    T_world_camera : (K, 4, 4) float64
        Camera poses, OpenCV optical frame.
    """
    rng = np.random.default_rng() if rng is None else rng
    w, d = float(room_size_m[0]), float(room_size_m[1])
    boxes = np.asarray(obstacles, dtype=np.float64).reshape(-1, 2, 3)
    pad = config.obstacle_clearance_m
    centre = np.array([w / 2, d / 2])
    radii = np.array([max(w / 2 - config.wall_margin_m, 0.3), max(d / 2 - config.wall_margin_m,
                                                                   0.3)])  # fmt: skip
    theta0 = float(rng.uniform(0.0, 2.0 * np.pi))
    poses = []
    for k in range(config.n_views):
        theta = theta0 + 2.0 * np.pi * k / config.n_views
        z = config.camera_height_m + float(rng.uniform(-1.0, 1.0)) * config.height_jitter_m
        target_z = config.target_height_m + float(rng.uniform(-1.0, 1.0)) * config.target_jitter_m
        target = np.array([*centre, target_z])
        direction = radii * np.array([np.cos(theta), np.sin(theta)])
        for shrink in np.linspace(1.0, 0.2, 9):
            eye = np.array([*(centre + shrink * direction), z])
            inside = np.all((eye >= boxes[:, 0] - pad) & (eye <= boxes[:, 1] + pad), axis=1)
            if not inside.any():
                break
        poses.append(look_at(eye, target))
    return np.stack(poses)


def render_depth(mjcf_xml: str, camera_poses: Poses, intrinsics: CameraIntrinsics) -> Array:
    """Render z-depth images of an MJCF scene from cameras added at run time.

    Parameters
    ----------
    mjcf_xml : str
        The scene's MJCF (with a ``<worldbody>``).
    camera_poses : (K, 4, 4) float64
        ``T_world_camera`` of each view, OpenCV optical frame.
    intrinsics : CameraIntrinsics
        Image size and field of view of every camera (square pixels, centred principal point).

    Returns
    -------
    depth_m : (K, height, width) float64
        Z-depth per pixel, metres; pixels that see nothing hold the far-plane distance.

    Raises
    ------
    DependencyNotInstalled
        If mujoco is missing or no OpenGL context can be made (the message says what to do).
    ConfigError
        If the MJCF has no worldbody.
    """
    try:
        import mujoco
    except ImportError as err:
        raise DependencyNotInstalled(
            f"simulated scans render with MuJoCo, which is not installed: {_MUJOCO_PIP}"
        ) from err
    except Exception as err:  # e.g. MUJOCO_GL=osmesa without libosmesa6
        raise DependencyNotInstalled(f"mujoco failed to import ({err}); {_GL_REMEDY}") from err
    end = mjcf_xml.rfind("</worldbody>")
    if end < 0:
        raise ConfigError("MJCF: expected a <worldbody> element to add cameras to, found none")
    fovy_deg = float(np.rad2deg(intrinsics.fovy_rad))
    cameras = []
    for k, pose in enumerate(np.asarray(camera_poses, dtype=np.float64)):
        gl = opencv_to_opengl(pose)
        axes = " ".join(f"{v:.9f}" for v in (*gl[:3, 0], *gl[:3, 1]))
        pos = " ".join(f"{v:.9f}" for v in gl[:3, 3])
        cameras.append(
            f'<camera name="scan_{k}" pos="{pos}" xyaxes="{axes}" fovy="{fovy_deg:.9f}"/>'
        )
    xml = mjcf_xml[:end] + "\n".join(cameras) + "\n" + mjcf_xml[end:]
    model = mujoco.MjModel.from_xml_string(xml)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), intrinsics.width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), intrinsics.height)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    if not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY"):
        # MuJoCo would fall back to GLFW, which aborts the whole process without a display.
        raise DependencyNotInstalled(
            f"no OpenGL backend: MUJOCO_GL is unset and there is no display; {_GL_REMEDY}"
        )
    try:
        renderer = mujoco.Renderer(model, intrinsics.height, intrinsics.width)
    except Exception as err:
        raise DependencyNotInstalled(f"MuJoCo could not open an OpenGL context ({err}); "
                                     f"{_GL_REMEDY}") from err  # fmt: skip
    try:
        renderer.enable_depth_rendering()
        images = []
        for k in range(len(cameras)):
            renderer.update_scene(data, camera=f"scan_{k}")
            images.append(np.asarray(renderer.render(), dtype=np.float64))
    finally:
        renderer.close()
    return np.stack(images)


def fuse_views(
    depths_m: Array,
    camera_poses: Poses,
    config: ScanConfig,
    rng: np.random.Generator | None = None,
) -> Scan:
    """Apply the sensor model to clean depth images, back-project and fuse them.

    Parameters
    ----------
    depths_m : (K, height, width) float64
        Clean z-depth images, metres.
    camera_poses : (K, 4, 4) float64
        ``T_world_camera`` of each view.
    config : ScanConfig
        Intrinsics, sensor model and voxel size.
    rng : numpy.random.Generator, optional
        Source of the noise; ``None`` means ``default_rng()``.

    Returns
    -------
    scan : Scan
        The fused cloud (``stats`` without timings).
    """
    rng = np.random.default_rng() if rng is None else rng
    intrinsics = config.intrinsics
    views, clouds, owners = [], [], []
    for k, (depth, pose) in enumerate(zip(depths_m, camera_poses, strict=True)):
        noisy = apply_depth_noise(depth, config.noise, rng)
        points, _ = back_project(noisy.depth_m, intrinsics, pose)
        views.append(ScanView(np.asarray(pose), np.asarray(depth), noisy))
        clouds.append(points)
        owners.append(np.full(len(points), k, dtype=np.intp))
    points = np.concatenate(clouds) if clouds else np.zeros((0, 3))
    owner = np.concatenate(owners) if owners else np.zeros(0, dtype=np.intp)
    n_raw = len(points)
    if config.voxel_m is not None:
        keep = voxel_downsample(points, config.voxel_m)
        points, owner = points[keep], owner[keep]
    stats: dict[str, Any] = {
        "n_views": len(views),
        "image_size_px": [intrinsics.width, intrinsics.height],
        "fovy_rad": intrinsics.fovy_rad,
        "n_pixels": int(sum(v.clean_depth_m.size for v in views)),
        "n_in_range": int(sum(v.noisy.n_in_range for v in views)),
        "n_dropped": int(sum(v.noisy.n_dropped for v in views)),
        "n_out_of_range": int(sum(v.noisy.n_out_of_range for v in views)),
        "n_points_raw": int(n_raw),
        "n_points": len(points),
        "voxel_m": config.voxel_m,
    }
    return Scan(points, owner, intrinsics, tuple(views), stats)


def simulate_scan(
    mjcf_xml: str,
    room_size_m: Sequence[float],
    obstacles: Array,
    config: ScanConfig | None = None,
    rng: np.random.Generator | None = None,
    extra_poses: Poses | None = None,
) -> Scan:
    """Scan a scene: place cameras, render depth, apply the sensor model, fuse.

    Parameters
    ----------
    mjcf_xml : str
        The scene's MJCF (``scene.xml`` of ``afford-sim scene generate``).
    room_size_m : (3,) float
        Interior width, depth and height, metres.
    obstacles : (k, 2, 3) float64
        Furniture bounding boxes the cameras keep out of (:func:`obstacles_from_annotations`).
    config : ScanConfig, optional
        Scan settings; defaults to :class:`ScanConfig()`.
    rng : numpy.random.Generator, optional
        Source of the camera jitter and of the noise; ``None`` means ``default_rng()``.
    extra_poses : (k, 4, 4) float64, optional
        More cameras (``T_world_camera``, OpenCV optical frame) after the ring's, e.g. views into
        a sink (:func:`afford_sim.scenes.depth.look_at`).

    Returns
    -------
    scan : Scan
        The fused cloud; ``stats`` holds ``render_s``, ``fuse_s`` and ``views_per_s`` too.
    """
    config = ScanConfig() if config is None else config
    rng = np.random.default_rng() if rng is None else rng
    poses = place_cameras(room_size_m, obstacles, config, rng)
    if extra_poses is not None and len(extra_poses):
        poses = np.concatenate([poses, np.asarray(extra_poses, dtype=np.float64).reshape(-1, 4, 4)])
    t0 = time.perf_counter()
    depths = render_depth(mjcf_xml, poses, config.intrinsics)
    t1 = time.perf_counter()
    scan = fuse_views(depths, poses, config, rng)
    t2 = time.perf_counter()
    scan.stats.update(
        {"render_s": t1 - t0, "fuse_s": t2 - t1, "views_per_s": len(poses) / max(t1 - t0, 1e-9)}
    )
    log.debug("scan: %s", scan.stats)
    return scan
