"""Reading a user's scene into the frame detection needs: z up, at the density it resolves.

Real captures come as the sensor gives them: in the camera frame (y down, z forward), dense (a
640 x 480 Kinect frame is ~200k valid points on a table), with NaN pixels (dropped by the
readers). Every descriptor assumes +z is up, so :func:`read_scene`

1. reads the file (:func:`afford_sim.io.read_geometry`; invalid cloud points are dropped there);
2. rotates it to z-up by ``T_up_file`` when the scene's up is given (``up=(x, y, z)``, file
   coordinates) or estimated (``up="auto"``: the dominant supporting plane,
   :func:`afford_sim.geometry.gravity.estimate_up`);
3. thins a cloud denser than ``voxel_m`` to one real sample per voxel
   (:func:`afford_sim.scenes.depth.voxel_downsample`), so that the neighbour search and the
   free-space check cost what the descriptor resolves, not what the sensor delivers.

Detections are computed in the up frame and reported back in the file's frame
(:meth:`OrientedScene.to_file`), with ``T_up_file`` recorded in the detections' meta
(:meth:`OrientedScene.meta`), so that a robot can use them directly.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from afford_sim._typing import Pose
from afford_sim.errors import ConfigError
from afford_sim.geometry.gravity import estimate_up, rotation_to_z_up
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.geometry.transforms import invert, transform_points, transform_vectors
from afford_sim.io._files import PathLike

__all__ = [
    "DEFAULT_VOXEL_M",
    "OrientedScene",
    "SceneOptions",
    "median_spacing",
    "parse_up",
    "read_scene",
]

log = logging.getLogger(__name__)

DEFAULT_VOXEL_M = 0.002
"""Default thinning voxel, metres. Thinning always lowers scores a little (the nearest scene point
of a keypoint's tip is farther away), most for objects with millimetre provenance vectors (a
book): on the Kinect table captures (1.4 mm spacing) 2 mm lowers the 99th percentile of
scores by 0.009-0.020 and keeps 97-100 % of the accepted set, 4 mm by 0.029-0.051 and 92-100 %
(``python validation/voxel_fidelity.py``, validation/RESULTS.md). Pass a larger ``--voxel`` for
speed."""
_SPACING_SAMPLE = 2000
"""Points whose nearest-neighbour distance estimates a cloud's spacing."""


@dataclass(frozen=True)
class SceneOptions:
    """How to read a user's scene (the CLI's ``--up``, ``--voxel``, ``--allow-huge``).

    Attributes
    ----------
    up : "auto", (3,) float or None
        The scene's up in file coordinates; ``"auto"`` estimates it from the dominant supporting
        plane; ``None`` means the file is already z-up (generated rooms, kitchen5).
    prior_up : (3,) float
        The sensor's own up for ``up="auto"`` (``-y``: the camera frame of ROS/PCL captures).
    voxel_m : float or None
        Thin clouds whose median spacing is below this, metres; ``None`` or 0 keeps every point.
    allow_huge : bool
        Accept coordinates beyond 1e6 m.
    """

    up: Literal["auto"] | tuple[float, float, float] | None = None
    prior_up: tuple[float, float, float] = (0.0, -1.0, 0.0)
    voxel_m: float | None = DEFAULT_VOXEL_M
    allow_huge: bool = False

    def __post_init__(self) -> None:
        if self.voxel_m is not None and not (np.isfinite(self.voxel_m) and self.voxel_m >= 0):
            raise ConfigError(
                f"voxel_m: expected a size >= 0 in metres (0 keeps every point), found "
                f"{self.voxel_m}"
            )
        if self.up is not None and self.up != "auto":
            rotation_to_z_up(np.asarray(self.up, dtype=np.float64))  # a clear error if zero


@dataclass(frozen=True)
class OrientedScene:
    """A scene in the z-up frame detection runs in, and the way back to the file's frame.

    Attributes
    ----------
    geometry : PointCloud or TriangleMesh
        The scene in the up frame, metres (thinned if it was denser than the voxel).
    T_up_file : (4, 4) float64
        Rotation from file coordinates to the up frame (identity for a z-up file).
    n_file_points : int
        Valid points (or vertices) the file held, before thinning.
    notes : list of str
        What was done, for the user (estimated up, points thinned).
    """

    geometry: PointCloud | TriangleMesh
    T_up_file: Pose
    n_file_points: int
    notes: list[str] = field(default_factory=list)

    def to_file(self, T_up_object: Pose) -> Pose:
        """Map a pose from the up frame to the file's frame.

        Parameters
        ----------
        T_up_object : (4, 4) or (k, 4, 4) float64
            Object pose(s) in the up frame.

        Returns
        -------
        T_file_object : same shape
            ``inv(T_up_file) @ T_up_object``.
        """
        return invert(self.T_up_file) @ T_up_object

    def points_to_file(self, points_up: np.ndarray) -> np.ndarray:
        """Map ``(n, 3)`` points (metres) from the up frame to the file's frame."""
        return transform_points(invert(self.T_up_file), points_up)

    def detection_to_file(self, detection: Any) -> Any:
        """Return a :class:`~afford_sim.descriptors.detection.Detection` in the file's frame."""
        if np.array_equal(self.T_up_file, np.eye(4)):
            return detection
        return replace(
            detection,
            point=self.points_to_file(np.asarray(detection.point)[None])[0],
            T_world_object=self.to_file(detection.T_world_object),
        )

    def detections_to_file(self, detections: Sequence[Any]) -> list[Any]:
        """:meth:`detection_to_file` of many detections, their points and poses mapped at once.

        The same arithmetic as one by one (one inverse of ``T_up_file``, then a matmul per
        pose and point): equal poses, and points equal up to the last bit of a batched matmul's
        rounding (8.9e-16 m over 10k random detections). The demo's 10,361 detections of learn3
        took 0.98 s one by one (cProfile); 10k take 0.1 s here.
        """
        if np.array_equal(self.T_up_file, np.eye(4)) or not detections:
            return list(detections)
        T_file_up = invert(self.T_up_file)
        points = transform_points(T_file_up, np.array([d.point for d in detections], float))
        poses = T_file_up @ np.stack([d.T_world_object for d in detections])
        return [replace(d, point=p, T_world_object=T)
                for d, p, T in zip(detections, points, poses, strict=True)]  # fmt: skip

    def meta(self) -> dict[str, Any]:
        """JSON-ready record of the frame: ``T_up_file`` (row-major) and the notes."""
        return {
            "T_up_file": [[float(x) for x in row] for row in self.T_up_file],
            "frame": "poses and points are in the file's frame; T_up_file took the scene to z-up "
            "for detection",
            "n_file_points": self.n_file_points,
            "notes": list(self.notes),
        }


def median_spacing(points: np.ndarray, rng: np.random.Generator) -> float:
    """Median nearest-neighbour distance of a cloud (metres), from a random sample of points.

    Exact duplicates do not count: each sampled point's spacing is the distance to its nearest
    *other position* (among its 8 nearest points), so a capture that stores most points twice
    (the authors' ``scene-stool.pcd``: 64 % of its points) reports its real spacing, not 0.
    """
    return _spacing_and_duplicates(points, rng)[0]


def _spacing_and_duplicates(points: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    """Median spacing (metres, duplicates skipped) and the sampled share with a duplicate."""
    from scipy.spatial import cKDTree

    if len(points) < 2:
        return float("inf"), 0.0
    sample = points[rng.choice(len(points), min(_SPACING_SAMPLE, len(points)), replace=False)]
    k = min(8, len(points))
    dist, _ = cKDTree(points).query(sample, k=k)
    others = dist[:, 1:]
    nearest = np.where(others > 0.0, others, np.inf).min(axis=1)
    return float(np.median(nearest)), float(np.mean(others[:, 0] == 0.0))


def _rotated(geometry: PointCloud | TriangleMesh, T: Pose) -> PointCloud | TriangleMesh:
    if isinstance(geometry, TriangleMesh):
        return replace(geometry, vertices=transform_points(T, geometry.vertices))
    normals = None if geometry.normals is None else transform_vectors(T, geometry.normals)
    return replace(geometry, points=transform_points(T, geometry.points), normals=normals)


def _up_rotation(
    geometry: PointCloud | TriangleMesh, options: SceneOptions, rng: np.random.Generator
) -> tuple[Pose, list[str]]:
    if options.up is None:
        return np.eye(4), []
    if options.up != "auto":
        up = np.asarray(options.up, dtype=np.float64)
        return rotation_to_z_up(up), [f"up given as {np.round(up, 4).tolist()} (file frame)"]
    points = geometry.vertices if isinstance(geometry, TriangleMesh) else geometry.points
    prior = np.asarray(options.prior_up, dtype=np.float64)
    est = estimate_up(points, prior, rng)
    note = (
        f"up estimated from the dominant supporting plane: {np.round(est.up, 3).tolist()} in the "
        f"file frame ({np.degrees(est.tilt_rad):.0f} deg from the sensor's "
        f"{np.round(prior, 3).tolist()}, {est.inlier_fraction:.0%} of the points on it)"
    )
    if isinstance(geometry, TriangleMesh):
        # measured: kitchen5.ply (a z-up room mesh) with --up auto took a cabinet front for the
        # support plane, and none of the demo's 24 placements held
        note += (
            "; a mesh carries no sensor frame, and the estimate looks for a plane facing the "
            "prior's axis: if the file is already z-up (a room reconstruction), leave --up out"
        )
    return rotation_to_z_up(est.up), [note]


def read_scene(
    path: PathLike, options: SceneOptions | None = None, rng: np.random.Generator | None = None
) -> OrientedScene:
    """Read a scene file, turn it z-up and thin it (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        A cloud or mesh file (PLY, PCD, OBJ, STL, NPZ).
    options : SceneOptions, optional
        Up, voxel and coordinate bound; z-up and the default voxel by default.
    rng : numpy.random.Generator, optional
        Source of the up estimate's RANSAC and the spacing sample.

    Returns
    -------
    scene : OrientedScene

    Raises
    ------
    InputFileError, FileFormatError
        Missing or corrupt file (:func:`afford_sim.io.read_geometry`).
    ConfigError
        ``up="auto"`` found no supporting plane (give ``up`` explicitly).
    """
    from afford_sim.io.formats.load import read_geometry
    from afford_sim.scenes.depth import voxel_downsample

    opts = options or SceneOptions()
    rng = np.random.default_rng() if rng is None else rng
    geometry = read_geometry(path, allow_huge=opts.allow_huge)
    T_up_file, notes = _up_rotation(geometry, opts, rng)
    if opts.up is not None:
        geometry = _rotated(geometry, T_up_file)
    n_file = len(geometry.vertices if isinstance(geometry, TriangleMesh) else geometry.points)
    if isinstance(geometry, PointCloud) and opts.voxel_m and n_file > 1:
        spacing, duplicated = _spacing_and_duplicates(geometry.points, rng)
        if spacing < opts.voxel_m or duplicated > 0.0:  # a voxel keeps one of each duplicate
            keep = voxel_downsample(geometry.points, opts.voxel_m)
            normals = None if geometry.normals is None else geometry.normals[keep]
            geometry = replace(geometry, points=geometry.points[keep], normals=normals)
            twice = f", {duplicated:.0%} of its points stored twice or more" if duplicated else ""
            notes.append(
                f"thinned from {n_file:,} to {len(keep):,} points ({opts.voxel_m * 1000:g} mm "
                f"voxels; the capture's spacing was {spacing * 1000:.1f} mm{twice})"
            )
    for note in notes:
        log.info("%s: %s", path, note)
    return OrientedScene(geometry, T_up_file, n_file, notes)


def parse_up(values: Sequence[str] | None) -> Literal["auto"] | tuple[float, float, float] | None:
    """Parse the CLI's ``--up auto`` or ``--up X Y Z`` (``None`` when absent).

    Raises
    ------
    ConfigError
        Anything else: the message shows both forms.
    """
    if values is None:
        return None
    if len(values) == 1 and values[0].lower() == "auto":
        return "auto"
    try:
        xyz = tuple(float(v) for v in values)
    except ValueError:
        xyz = ()
    if len(xyz) != 3 or not all(np.isfinite(xyz)) or not any(xyz):
        raise ConfigError(
            f"--up: expected 'auto' or three numbers X Y Z (the scene's up in file coordinates, "
            f"e.g. --up 0 -1 0 for a camera-frame capture), found {' '.join(values)!r}"
        )
    return (xyz[0], xyz[1], xyz[2])

