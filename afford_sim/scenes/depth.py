"""Depth-camera maths: pinhole intrinsics, look-at poses, back-projection, a Kinect noise model.

Pure numpy (no renderer): :mod:`afford_sim.sensing.scan` renders the depth images and calls these
functions, and tests check them on hand-made images.

Camera frame: the OpenCV optical frame, x right, y down, z forward along the optical axis.
``T_world_camera`` maps camera coordinates to world coordinates. Pixels are indexed
``depth[v, u]`` with ``v`` the row (0 at the top) and ``u`` the column; the ray through the
*centre* of pixel ``(u, v)`` is ``((u - cx) / fx, (v - cy) / fy, 1)`` in the camera frame. A
depth value is the z-depth along the optical axis (not the length of the ray), metres; 0 or a
non-finite value means no return.

Noise model (axial, Kinect v1 style). Nguyen, Izadi and Lovell, "Modeling Kinect Sensor Noise for
Improved 3D Reconstruction and Tracking", 3DIMPVT 2012, fit the axial (depth) noise of a
structured-light sensor as

    sigma_z(z) = a + b (z - z0)^2,  a = 0.0012 m, b = 0.0019 m^-1, z0 = 0.4 m,

for incidence angles below about 60 degrees (``z0 = 0`` gives the plain ``a + b z^2`` form).
Each valid pixel's depth gets independent Gaussian noise of that standard deviation, a random
fraction of valid pixels drops out (no return), and depths outside ``[min_range, max_range]``
give no return, like the sensor's 0.4-4.5 m working range. Lateral noise, quantisation and the
angle-dependent term of the fit are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from afford_sim._checks import check_pose, check_shape
from afford_sim._typing import Array, Indices, Points3, Pose
from afford_sim.errors import ConfigError, ShapeError

__all__ = [
    "CameraIntrinsics",
    "DepthNoiseModel",
    "NoisyDepth",
    "apply_depth_noise",
    "back_project",
    "look_at",
    "opencv_to_opengl",
    "voxel_downsample",
]


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a depth camera.

    Attributes
    ----------
    width, height : int
        Image size, pixels.
    fx, fy : float
        Focal lengths, pixels.
    cx, cy : float
        Principal point, pixels (pixel centres at integer coordinates).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fovy(cls, fovy_rad: float, width: int, height: int) -> CameraIntrinsics:
        """Intrinsics of an ideal camera with square pixels and a vertical field of view.

        This matches an OpenGL (MuJoCo) camera of ``fovy``: ``fy = (height / 2) / tan(fovy / 2)``
        and the principal point at the image centre, ``((width - 1) / 2, (height - 1) / 2)``.

        Parameters
        ----------
        fovy_rad : float
            Vertical field of view, radians, in (0, pi).
        width, height : int
            Image size, pixels.

        Returns
        -------
        intrinsics : CameraIntrinsics
            The intrinsics.
        """
        if not 0.0 < fovy_rad < np.pi or width < 1 or height < 1:
            raise ConfigError(
                f"camera: expected 0 < fovy < pi and a positive image size, found fovy "
                f"{fovy_rad} rad, {width} x {height} px; pass fovy in radians"
            )
        f = (height / 2.0) / np.tan(fovy_rad / 2.0)
        return cls(int(width), int(height), float(f), float(f), (width - 1) / 2.0,
                   (height - 1) / 2.0)  # fmt: skip

    @property
    def fovy_rad(self) -> float:
        """Vertical field of view, radians."""
        return float(2.0 * np.arctan((self.height / 2.0) / self.fy))

    @property
    def matrix(self) -> Array:
        """The (3, 3) float64 camera matrix ``K``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> Pose:
    """Pose of a camera at ``eye`` looking at ``target`` (OpenCV optical frame).

    Parameters
    ----------
    eye, target : (3,) float64
        Camera centre and the point on its optical axis, world frame, metres.
    up : (3,) float64
        World direction that appears up in the image; must not be parallel to the view.

    Returns
    -------
    T_world_camera : (4, 4) float64
        Camera-to-world pose: z along the view, x to the image right, y to the image bottom.
    """
    e = check_shape(eye, (3,), "eye")
    t = check_shape(target, (3,), "target")
    u = check_shape(up, (3,), "up")
    z = t - e
    norm = np.linalg.norm(z)
    x = np.cross(z, u)
    if norm == 0 or np.linalg.norm(x) < 1e-9 * norm:
        raise ShapeError(
            f"look_at: expected distinct eye and target and a view not parallel to up, found "
            f"eye {e.tolist()}, target {t.tolist()}, up {u.tolist()}; move the target"
        )
    z /= norm
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], axis=1)
    pose[:3, 3] = e
    return pose


def opencv_to_opengl(T_world_camera: Pose) -> Pose:
    """Turn an OpenCV optical frame (z forward, y down) into an OpenGL one (-z forward, y up).

    MuJoCo cameras use the OpenGL frame: its ``xyaxes`` are the first two columns of the
    rotation this returns.

    Parameters
    ----------
    T_world_camera : (4, 4) float64
        Camera pose in the OpenCV convention.

    Returns
    -------
    T_world_camgl : (4, 4) float64
        The same camera in the OpenGL convention.
    """
    return check_pose(T_world_camera, "T_world_camera") @ np.diag([1.0, -1.0, -1.0, 1.0])


def back_project(
    depth_m: Array, intrinsics: CameraIntrinsics, T_world_camera: Pose
) -> tuple[Points3, Indices]:
    """Back-project a depth image to world points.

    Parameters
    ----------
    depth_m : (height, width) float
        Z-depth per pixel, metres; 0 or non-finite means no return.
    intrinsics : CameraIntrinsics
        The camera's intrinsics (its size must match the image).
    T_world_camera : (4, 4) float64
        Camera-to-world pose, OpenCV optical frame.

    Returns
    -------
    points_world : (n, 3) float64
        One point per valid pixel, world frame, metres, in row-major pixel order.
    pixel_index : (n,) intp
        Flat index ``v * width + u`` of each point's pixel.
    """
    depth = np.asarray(depth_m, dtype=np.float64)
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise ShapeError(
            f"depth_m: expected shape ({intrinsics.height}, {intrinsics.width}) from the "
            f"intrinsics, found {depth.shape}; pass the image the intrinsics describe",
            name="depth_m",
            expected=(intrinsics.height, intrinsics.width),
            actual=depth.shape,
        )
    pose = check_pose(T_world_camera, "T_world_camera")
    flat = depth.ravel()
    index = np.flatnonzero(np.isfinite(flat) & (flat > 0))
    z = flat[index]
    v, u = np.divmod(index, intrinsics.width)
    points_camera = np.stack(
        [(u - intrinsics.cx) / intrinsics.fx * z, (v - intrinsics.cy) / intrinsics.fy * z, z],
        axis=1,
    )
    return points_camera @ pose[:3, :3].T + pose[:3, 3], index


@dataclass(frozen=True)
class DepthNoiseModel:
    """Noise and range limits of a simulated depth sensor (see the module docstring).

    Attributes
    ----------
    axial_a_m : float
        Constant term ``a`` of the axial noise, metres.
    axial_b_per_m : float
        Quadratic coefficient ``b``, 1/metres.
    axial_z0_m : float
        Offset ``z0`` of the quadratic, metres.
    dropout : float
        Probability that a valid pixel gives no return, in [0, 1).
    min_range_m, max_range_m : float
        Working range; depths outside it give no return, metres.
    """

    axial_a_m: float = 0.0012
    axial_b_per_m: float = 0.0019
    axial_z0_m: float = 0.4
    dropout: float = 0.02
    min_range_m: float = 0.4
    max_range_m: float = 4.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.dropout < 1.0 or not 0.0 <= self.min_range_m < self.max_range_m:
            raise ConfigError(
                f"depth noise: expected 0 <= dropout < 1 and 0 <= min_range < max_range, found "
                f"dropout {self.dropout}, range [{self.min_range_m}, {self.max_range_m}] m"
            )

    def sigma_m(self, depth_m: Array) -> Array:
        """Axial noise standard deviation ``a + b (z - z0)^2`` at z-depth ``depth_m``, metres."""
        z = np.asarray(depth_m, dtype=np.float64)
        return self.axial_a_m + self.axial_b_per_m * (z - self.axial_z0_m) ** 2


@dataclass(frozen=True, eq=False)
class NoisyDepth:
    """A depth image after the sensor model.

    Attributes
    ----------
    depth_m : (height, width) float64
        Noisy z-depth, metres; 0 where there is no return.
    n_in_range : int
        Pixels whose clean depth lay within the working range.
    n_dropped : int
        Of those, the pixels dropped at random.
    n_out_of_range : int
        Pixels with no clean return or a clean depth outside the working range.
    """

    depth_m: Array
    n_in_range: int
    n_dropped: int
    n_out_of_range: int


def apply_depth_noise(
    depth_m: Array, model: DepthNoiseModel, rng: np.random.Generator | None = None
) -> NoisyDepth:
    """Apply range limits, random dropouts and axial Gaussian noise to a clean depth image.

    Parameters
    ----------
    depth_m : (height, width) float
        Clean z-depth, metres; 0 or non-finite means no return.
    model : DepthNoiseModel
        The sensor model.
    rng : numpy.random.Generator, optional
        Source of randomness; ``None`` means ``default_rng()``.

    Returns
    -------
    noisy : NoisyDepth
        The noisy image and pixel counts.
    """
    rng = np.random.default_rng() if rng is None else rng
    clean = np.asarray(depth_m, dtype=np.float64)
    finite = np.where(np.isfinite(clean), clean, 0.0)
    in_range = (finite >= model.min_range_m) & (finite <= model.max_range_m) & (finite > 0)
    dropped = in_range & (rng.random(clean.shape) < model.dropout)
    keep = in_range & ~dropped
    noise = rng.standard_normal(clean.shape) * model.sigma_m(finite)
    noisy = np.where(keep, np.maximum(finite + noise, 0.0), 0.0)
    n_in = int(np.count_nonzero(in_range))
    return NoisyDepth(noisy, n_in, int(np.count_nonzero(dropped)), int(clean.size - n_in))


def voxel_downsample(points: Points3, voxel_m: float) -> Indices:
    """Keep one point per occupied voxel: the one nearest its voxel's centroid.

    Unlike averaging, this keeps real (noisy) samples, so the noise statistics of the cloud are
    those of the sensor; the density becomes about one point per ``voxel_m`` on every surface.

    Parameters
    ----------
    points : (n, 3) float64
        Points, metres.
    voxel_m : float
        Voxel edge, metres (> 0).

    Returns
    -------
    keep : (m,) intp
        Sorted indices of the kept points.
    """
    pts = check_shape(points, (None, 3), "points")
    if not voxel_m > 0:
        raise ConfigError(f"voxel size: expected a positive size in metres, found {voxel_m}")
    if len(pts) == 0:
        return np.zeros(0, dtype=np.intp)
    # one axis at a time: a 3M-point scan would otherwise hold several (n, 3) copies at once
    # (the demo's peak memory was set here)
    keys = np.zeros(len(pts), dtype=np.int64)
    for a in range(3):
        cell = np.floor(pts[:, a] / voxel_m).astype(np.int64)
        cell -= cell.min()
        keys *= int(cell.max()) + 1
        keys += cell
        del cell
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    del keys
    starts = np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[:-1]])
    del sorted_keys
    counts = np.diff(np.r_[starts, len(order)])
    dist2 = np.zeros(len(order))
    for a in range(3):
        coord = pts[order, a]
        centroid = np.add.reduceat(coord, starts) / counts
        coord -= np.repeat(centroid, counts)
        dist2 += coord * coord
        del coord
    dist = np.sqrt(dist2)
    best = np.minimum.reduceat(dist, starts)
    candidates = np.flatnonzero(dist == np.repeat(best, counts))
    group = np.repeat(np.arange(len(starts)), counts)[candidates]
    # Several points of a voxel may tie for the minimum: keep the first.
    first = candidates[np.r_[True, group[1:] != group[:-1]]]
    return np.sort(order[first]).astype(np.intp)
