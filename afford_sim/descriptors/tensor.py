"""The single-affordance interaction tensor (iT): training from one example interaction.

Spec: ``shared/docs/it-method.md`` §1. Frames:

- ``object``: the query object's own frame (its mesh or cloud coordinates).
- ``scene``: the training scene object's frame, z up, metres.
- ``anchor`` (the descriptor frame): the scene frame translated so that the anchor scene point
  is the origin. Keypoints, provenance vectors, the bisector field and ``T_anchor_object`` are
  stored in it, unrotated (orientation 0). Orientation ``o`` is the yaw ``R_z(o * 2 pi / 8)`` about
  the anchor.

At test time the anchor is put on a test point ``p`` with yaw ``theta_o``; the object's pose is
``T_world_object = [R_world_descriptor R_z(theta_o) | p] @ T_anchor_object``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from afford_sim._checks import check_points, check_pose, check_shape
from afford_sim._typing import Array, Indices, Points3, Pose, Rotation, Vector3
from afford_sim.descriptors.bisector import compute_bisector
from afford_sim.descriptors.free_space import FreeSpaceConfig, blocked_reach_m, blocked_voxels
from afford_sim.descriptors.keypoints import (
    SAMPLERS,
    keypoint_weights,
    sample_keypoints,
    sample_source_keypoints,
)
from afford_sim.descriptors.provenance import (
    compute_provenance_vectors,
    estimate_anchor_normal,
    place_filter_mask,
)
from afford_sim.errors import ConfigError
from afford_sim.geometry.rotations import yaw_matrices
from afford_sim.geometry.transforms import compose, transform_points, translation

__all__ = [
    "FORMAT_VERSION",
    "InteractionTensor",
    "KeypointSet",
    "TensorConfig",
    "compute_interaction_tensor",
    "place_on_anchor",
]

FORMAT_VERSION = 1
"""Version of the descriptor layout; bumped on any incompatible change of stored arrays."""


@dataclass(frozen=True)
class TensorConfig:
    """Parameters of iT training (defaults are the authors').

    Attributes
    ----------
    n_keypoints : int
        Affordance keypoints per orientation (512).
    n_orientations : int
        Yaw orientations (8, i.e. 45 degree steps).
    clip_scale : float
        Clipping sphere factor ``s``; radius ``0.5 * s * diag(bbox(Q))`` (2.0).
    place_filter : bool or None
        Drop bisector points whose nearest scene point lies above them. ``None`` (default) applies
        it exactly when the affordance is ``"Place"``, as the authors' code does.
    lift_m : float
        Height the query's bottom-mid is lifted above the anchor by :func:`place_on_anchor`,
        metres (0.003).
    free_space : FreeSpaceConfig
        Voxels of the free-space check (our addition, :mod:`afford_sim.descriptors.free_space`).
    crop_radius_m : float or None
        Radius of the scene crop about the anchor, for the provenance vectors and at test time,
        metres. ``None`` (default) is the authors' half query diagonal. Our addition: a Fill
        example sets it so that the crop reaches the tap outlet above the container
        (``docs/method-notes.md``, "Fill sees its source").
    source_share : float
        With a ``source`` (Fill): share of keypoints and of weight on the bisector points whose
        provenance vectors end within ``source_radius_m`` of it (0.5; our addition, see
        :func:`~afford_sim.descriptors.keypoints.sample_source_keypoints`).
    source_radius_m : float
        Radius about the source of the scene points that count as the source, metres (0.05).
    """

    n_keypoints: int = 512
    n_orientations: int = 8
    clip_scale: float = 2.0
    place_filter: bool | None = None
    lift_m: float = 0.003
    free_space: FreeSpaceConfig = field(default_factory=FreeSpaceConfig)
    crop_radius_m: float | None = None
    source_share: float = 0.5
    source_radius_m: float = 0.05

    def __post_init__(self) -> None:
        if not 0.0 < self.source_share < 1.0:
            raise ConfigError(
                f"source_share: expected a fraction in (0, 1), found {self.source_share}"
            )
        if not self.source_radius_m > 0:
            raise ConfigError(
                f"source_radius_m: expected > 0 metres, found {self.source_radius_m}"
            )
        if self.crop_radius_m is not None and not (
            np.isfinite(self.crop_radius_m) and self.crop_radius_m > 0
        ):
            raise ConfigError(
                f"crop_radius_m: expected a positive radius in metres or None (the authors' "
                f"half query diagonal), found {self.crop_radius_m}"
            )
        if self.n_keypoints < 1:
            raise ConfigError(f"n_keypoints: expected >= 1, found {self.n_keypoints}")
        if self.n_orientations < 1:
            raise ConfigError(f"n_orientations: expected >= 1, found {self.n_orientations}")


@dataclass(frozen=True)
class KeypointSet:
    """One sampler's keypoints.

    Attributes
    ----------
    points : (n, 3) float64
        Keypoints in the anchor frame at orientation 0, metres.
    vectors : (n, 3) float64
        Provenance vectors (keypoint to nearest scene point), anchor frame, unrotated, metres.
    weights : (n,) float64
        Keypoint weights in [0, 1] (short vectors weigh more).
    field_index : (n,) intp
        Row of each keypoint in the tensor's bisector field.
    """

    points: Points3
    vectors: Points3
    weights: Array
    field_index: Indices

    @property
    def magnitudes(self) -> Array:
        """(n,) float64 provenance vector lengths, metres."""
        return np.asarray(np.linalg.norm(self.vectors, axis=1))


@dataclass(frozen=True)
class InteractionTensor:
    """A trained single-affordance interaction tensor.

    Attributes
    ----------
    affordance : str
        Affordance name, e.g. ``"Place"``.
    object_name : str
        Query object name, e.g. ``"bowl"``.
    field_points : (k, 3) float64
        Filtered bisector points, anchor frame, metres.
    field_vectors : (k, 3) float64
        Their provenance vectors, metres.
    keypoints : dict of str to KeypointSet
        Keypoints of each sampler (``"weighted"``, ``"uniform"``).
    T_anchor_object : (4, 4) float64
        Pose of the query object in the anchor frame at orientation 0.
    anchor_scene : (3,) float64
        The anchor scene point in the training scene frame, metres.
    query_diagonal_m : float
        Bounding-box diagonal of the placed query cloud, metres; the test crop radius is half.
    n_orientations : int
        Number of yaw orientations.
    blocked_voxels : (m, 3) int64
        Voxels of the object's surface away from the example's contact, anchor frame, in units
        of ``voxel_m`` (free-space check).
    voxel_m : float
        Edge of those voxels, metres.
    R_world_descriptor : (3, 3) float64
        Orientation of the descriptor frame in the world it is used in; identity for z-up scenes.
        :meth:`transformed` changes it so that a descriptor can follow a moved scene.
    crop_override_m : float or None
        Crop radius set at training (:attr:`TensorConfig.crop_radius_m`), metres; ``None``: the
        authors' half query diagonal.
    meta : dict
        JSON-serialisable metadata (parameters, seed, source hashes, timings).
    """

    affordance: str
    object_name: str
    field_points: Points3
    field_vectors: Points3
    keypoints: dict[str, KeypointSet]
    T_anchor_object: Pose
    anchor_scene: Vector3
    query_diagonal_m: float
    blocked_voxels: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    voxel_m: float = 0.005
    n_orientations: int = 8
    R_world_descriptor: Rotation = field(default_factory=lambda: np.eye(3))
    crop_override_m: float | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def crop_radius_m(self) -> float:
        """Radius of the scene crop about a test point, metres.

        Half the query diagonal (the authors'), unless the example set its own
        (:attr:`crop_override_m`, e.g. a Fill example whose crop reaches the tap).
        """
        if self.crop_override_m is not None:
            return float(self.crop_override_m)
        return 0.5 * self.query_diagonal_m

    @property
    def anchor_normal(self) -> Vector3:
        """(3,) float64 unit normal of the scene surface at the anchor, descriptor frame.

        Oriented towards the query object: the negated mean direction of the provenance
        vectors of the keypoints nearest the anchor (they point from the bisector onto the
        scene surface next to the contact). ``+z`` for Place on a table and for Fill on a
        basin floor. Derived from stored arrays, so every descriptor file has it.
        """
        pts = np.concatenate([ks.points for ks in self.keypoints.values()])
        vec = np.concatenate([ks.vectors for ks in self.keypoints.values()])
        return estimate_anchor_normal(pts, vec)

    @property
    def object_reach_m(self) -> float:
        """Distance from the anchor to the farthest blocked voxel corner, metres."""
        return blocked_reach_m(self.blocked_voxels, self.voxel_m)

    @property
    def yaws_rad(self) -> Array:
        """(n_orientations,) float64 yaw of each orientation, radians."""
        return np.arange(self.n_orientations) * 2.0 * np.pi / self.n_orientations

    def orientation_rotations(self) -> Array:
        """(n_orientations, 3, 3) float64 world rotation of each orientation's anchor frame."""
        return np.asarray(self.R_world_descriptor @ yaw_matrices(self.n_orientations))

    def transformed(self, pose: Pose) -> InteractionTensor:
        """Return the descriptor moved with a scene by ``pose`` (``T_new_old``).

        Only the rotation matters (keypoints are anchor-relative): a descriptor transformed with
        the same motion as a scene scores that scene exactly as before.
        """
        pose = check_pose(pose, "pose")
        return replace(self, R_world_descriptor=pose[:3, :3] @ self.R_world_descriptor)

    def object_pose(self, point: Vector3, orientation: int) -> Pose:
        """Pose ``T_world_object`` of the query object with the anchor on ``point``.

        Parameters
        ----------
        point : (3,) float64
            Test point in the world frame, metres.
        orientation : int
            Orientation index ``o``; yaw ``o * 2 pi / n_orientations``.

        Returns
        -------
        T_world_object : (4, 4) float64
            Maps object coordinates to world coordinates.
        """
        T_world_anchor = np.eye(4)
        T_world_anchor[:3, :3] = self.orientation_rotations()[orientation]
        T_world_anchor[:3, 3] = point
        return compose(T_world_anchor, self.T_anchor_object)


def place_on_anchor(query_points_object: Points3, anchor: Vector3, lift_m: float = 0.003) -> Pose:
    """Pose that puts the query's bottom-mid on the anchor, lifted along +z.

    Parameters
    ----------
    query_points_object : (n, 3) float64
        Query points in the object frame, metres.
    anchor : (3,) float64
        Anchor point in the scene frame, metres.
    lift_m : float
        Clearance above the anchor, metres (the authors' default 3 mm).

    Returns
    -------
    T_scene_object : (4, 4) float64
        A pure translation mapping object to scene coordinates.
    """
    q = check_points(query_points_object, "query_points_object", min_count=1)
    lo, hi = q.min(axis=0), q.max(axis=0)
    bottom_mid = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return translation(np.asarray(anchor, dtype=np.float64) - bottom_mid + [0.0, 0.0, lift_m])


def compute_interaction_tensor(
    query_points_object: Points3,
    scene_points: Points3,
    T_scene_object: Pose,
    anchor: Vector3,
    *,
    affordance: str,
    object_name: str,
    config: TensorConfig | None = None,
    rng: np.random.Generator | None = None,
    source: Vector3 | None = None,
) -> InteractionTensor:
    """Train an interaction tensor from one example interaction.

    Parameters
    ----------
    query_points_object : (n_q, 3) float64
        Dense query object cloud in its own frame, metres.
    scene_points : (n_s, 3) float64
        Dense scene object cloud, scene frame (z up), metres.
    T_scene_object : (4, 4) float64
        Pose of the query object in the scene for the example interaction.
    anchor : (3,) float64
        Anchor in the scene frame, metres; snapped to the nearest scene point, which becomes the
        descriptor origin (the authors' anchor is a scene point too).
    affordance : str
        Affordance name (``"Place"`` turns on the Place filter by default).
    object_name : str
        Query object name.
    config : TensorConfig, optional
        Training parameters; defaults are the authors'.
    rng : numpy.random.Generator, optional
        Randomness of the keypoint samplers; ``None`` means ``default_rng()``.
    source : (3,) float64, optional
        Where the interaction's source is in the scene frame (a Fill example's tap outlet),
        metres. With it, ``config.source_share`` of the keypoints and their weight lie on the
        bisector facing the source (our addition).

    Returns
    -------
    tensor : InteractionTensor
        The trained descriptor.

    Raises
    ------
    ShapeError, FrameError
        Bad arrays or a non-rigid pose.
    ConfigError
        Too few bisector points for the keypoint count, or an anchor far from the scene.
    """
    config = TensorConfig() if config is None else config
    rng = np.random.default_rng() if rng is None else rng
    q_obj = check_points(query_points_object, "query_points_object", min_count=4)
    scene = check_points(scene_points, "scene_points", min_count=4)
    T_so = check_pose(T_scene_object, "T_scene_object")
    anchor_in = check_shape(anchor, (3,), "anchor")
    t0 = time.perf_counter()

    snap_dist, snap_idx = cKDTree(scene).query(anchor_in, k=1)
    a = scene[int(snap_idx)]
    q = transform_points(T_so, q_obj)
    diag = float(np.linalg.norm(q.max(axis=0) - q.min(axis=0)))
    bis = compute_bisector(q, scene, clip_scale=config.clip_scale)
    t_bisector = time.perf_counter() - t0

    crop_radius = 0.5 * diag if config.crop_radius_m is None else float(config.crop_radius_m)
    vectors = compute_provenance_vectors(bis.points, scene, a, crop_radius)
    use_filter = affordance == "Place" if config.place_filter is None else config.place_filter
    n_before = len(vectors)
    keep = place_filter_mask(vectors) if use_filter else np.ones(len(vectors), dtype=bool)
    points, vectors = bis.points[keep], vectors[keep]
    mags = np.linalg.norm(vectors, axis=1)
    if len(mags) < config.n_keypoints:
        raise ConfigError(
            f"the example gives {len(mags)} bisector points after filtering but "
            f"{config.n_keypoints} keypoints are needed; check that the query object is placed "
            "next to the scene object (not far from or inside it) and sample both more densely"
        )
    weights = keypoint_weights(mags, float(mags.min()), float(mags.max()))
    points_anchor = points - a
    samples: dict[str, KeypointSet] = {}
    linked = None
    if source is not None:
        src = check_shape(source, (3,), "source")
        linked = np.linalg.norm(points + vectors - src, axis=1) <= config.source_radius_m
    for name in SAMPLERS:
        if linked is None:
            idx = sample_keypoints(mags, config.n_keypoints, name, rng)
            w = weights[idx]
        else:
            idx, w = sample_source_keypoints(
                mags, linked, config.n_keypoints, name, config.source_share, rng
            )
        samples[name] = KeypointSet(points_anchor[idx], vectors[idx], w, idx)
    blocked = blocked_voxels(q - a, scene - a, config.free_space)
    elapsed = time.perf_counter() - t0
    meta = {
        "format_version": FORMAT_VERSION,
        "affordance": affordance,
        "object": object_name,
        "units": "m",
        "up_axis": "+z",
        "params": {
            "n_keypoints": config.n_keypoints,
            "n_orientations": config.n_orientations,
            "clip_scale": config.clip_scale,
            "place_filter": bool(use_filter),
            "lift_m": config.lift_m,
            "free_space_voxel_m": config.free_space.voxel_m,
            "free_space_contact_dilation": config.free_space.contact_dilation,
            "crop_radius_m": crop_radius,
            **(
                {}
                if source is None
                else {
                    "source": [float(x) for x in np.asarray(source) - a],
                    "source_share": config.source_share,
                    "source_radius_m": config.source_radius_m,
                }
            ),
        },
        "stats": {
            "n_query_points": len(q_obj),
            "n_scene_points": len(scene),
            "n_scene_points_triangulated": bis.n_scene_used,
            "n_bisector_points": n_before,
            "n_field_points": len(points),
            "n_source_points": 0 if linked is None else int(linked.sum()),
            "anchor_snap_distance_m": float(snap_dist),
            "clip_radius_m": bis.clip_radius_m,
            "bisector_time_s": t_bisector,
            "train_time_s": elapsed,
        },
    }
    return InteractionTensor(
        affordance=affordance,
        object_name=object_name,
        field_points=points_anchor,
        field_vectors=vectors,
        keypoints=samples,
        T_anchor_object=compose(translation(-a), T_so),
        anchor_scene=a.copy(),
        query_diagonal_m=diag,
        blocked_voxels=blocked,
        voxel_m=config.free_space.voxel_m,
        n_orientations=config.n_orientations,
        crop_override_m=config.crop_radius_m,
        meta=meta,
    )
