"""Pose checks on scans: each pose against a height-field patch of the scan built around it.

:class:`ScanChecker` holds a scan (points of a point cloud, or dense surface samples of an
open scan mesh) and one query object. For every pose it fits a patch of the scan under and
around the object's footprint (:func:`~afford_sim.validation.scan_patch.fit_height_patch`)
and runs the shared protocol (:func:`~afford_sim.validation.protocol.check_pose`) on it:

- **MuJoCo**: the patch as tiles of ``hfield`` geoms in one model compiled per object
  (:mod:`afford_sim.validation.hfield`; its friction is made stiff by ``impratio`` rather than
  the no-slip solver, see :class:`~afford_sim.validation.scan_patch.ScanPatchConfig`);
- **PyBullet**: the same patch as static convex pieces that match it from above within
  ``merge_tolerance_m`` (:func:`~afford_sim.validation.scan_patch.patch_pieces`; a triangle
  mesh never lets a box come to rest in Bullet), within the object's reach, replaced for
  every pose.

The patch is a scanned surface, so a pose starting in it (a scan's noise, a detector's few
millimetres) is lifted out by at most ``max_release_lift_m`` and its verdict records the lift.
The support is the scan itself (part ``"scene"``). A height field has no overhangs, so Hang
is ``"not_checkable"`` on a scan; Fill needs a source (``sources_world``) as everywhere.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from afford_sim._checks import check_points, check_pose
from afford_sim._typing import Points3, Pose
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.criteria import FillOpening
from afford_sim.validation.hfield import SCAN_PART, build_scan_physics, object_radius
from afford_sim.validation.mujoco_scene import MEMORY_MB, bigger_arena
from afford_sim.validation.protocol import check_pose as run_protocol
from afford_sim.validation.result import PoseValidation
from afford_sim.validation.scan_patch import (
    HeightPatch,
    ScanPatchConfig,
    fit_height_patch,
    patch_pieces,
    patch_samples,
)
from afford_sim.validation.settle import affordance_kind, apply_options, check_sources
from afford_sim.validation.trajectory import Trajectory

__all__ = ["SCAN_ENGINES", "ScanChecker", "ScanCloud"]

log = logging.getLogger(__name__)

SCAN_ENGINES = ("mujoco", "bullet")
"""Engines a :class:`ScanChecker` runs."""


class ScanCloud:
    """A scan's points with an xy search tree, shared by the checkers of several objects.

    Parameters
    ----------
    points_world : (n, 3) float64
        Cloud points or dense surface samples, world frame (z up), metres; rows with NaN are
        dropped.
    """

    def __init__(self, points_world: Points3) -> None:
        from scipy.spatial import cKDTree

        points = np.asarray(points_world, dtype=np.float64)
        if points.ndim == 2 and points.shape[1] == 3:
            points = points[np.all(np.isfinite(points), axis=1)]
        self.points_world = check_points(points, "points_world")
        self.tree = cKDTree(self.points_world[:, :2])


class ScanChecker:
    """Validate poses of one object on a scan, each against its own local patch.

    Parameters
    ----------
    points_world : (n, 3) float64 or ScanCloud
        The scan: cloud points or dense surface samples, world frame (z up), metres; rows
        with NaN are dropped. A :class:`ScanCloud` shares its search tree.
    object_mesh : TriangleMesh
        Closed query object, object frame, metres.
    config : ValidationConfig, optional
        Tolerances and physics settings.
    patch_config : ScanPatchConfig, optional
        How patches are fitted.
    engine : {"mujoco", "bullet"}
        Physics engine (``"bullet"`` needs the ``bullet`` extra).
    density_kg_m3 : float, optional
        Object density; ``config.density_kg_m3`` by default.
    cache_dir : str or Path, optional
        Cache of convex decompositions and compiled scan-patch models.

    Notes
    -----
    One checker runs one pose at a time (it rewrites its model per pose); use one per thread.
    Call :meth:`close` (or use it as a context manager) to free a PyBullet client. With
    MuJoCo, a pose whose contacts overflow the model's arena (constraints dropped: the verdict
    would be ``"invalid"``) is checked again on a model with four times the arena, up to
    :data:`~afford_sim.validation.mujoco_scene.MAX_MEMORY_MB`; the checker keeps the bigger arena
    for its later poses.
    """

    def __init__(
        self,
        points_world: Points3 | ScanCloud,
        object_mesh: TriangleMesh,
        config: ValidationConfig | None = None,
        patch_config: ScanPatchConfig | None = None,
        *,
        engine: str = "mujoco",
        density_kg_m3: float | None = None,
        cache_dir: str | Path | None = None,
    ) -> None:
        if engine not in SCAN_ENGINES:
            raise ConfigError(f"engine: expected one of {SCAN_ENGINES}, found {engine!r}")
        cloud = points_world if isinstance(points_world, ScanCloud) else ScanCloud(points_world)
        self.points_world = cloud.points_world
        self._tree = cloud.tree
        self.config = config or ValidationConfig()
        self.patch_config = patch_config or ScanPatchConfig()
        self.engine = engine
        self._centroid, self._radius = object_radius(object_mesh)
        self._n = patch_samples(self._radius, self.patch_config)
        self._span = (self.patch_config.depth_below_m + 2.0 * self._radius
                      + self.patch_config.clear_above_m)  # fmt: skip
        self._mujoco_config = replace(
            self.config, noslip_iterations=self.patch_config.noslip_iterations
        )
        self._mujoco: Any = None
        self._bullet: Any = None
        self._patch_bodies: list[int] = []
        self._build = (object_mesh, density_kg_m3, cache_dir)
        self._memory_mb = MEMORY_MB
        if engine == "mujoco":
            self._mujoco = build_scan_physics(object_mesh, self.config, self.patch_config,
                                              density_kg_m3=density_kg_m3, cache_dir=cache_dir,
                                              memory_mb=self._memory_mb)  # fmt: skip
            self.points_object = self._mujoco.physics.points_object
            self.symmetry_axes = self._mujoco.physics.symmetry_axes
        else:
            from afford_sim.validation.bullet_scene import build_bullet_scene

            self._bullet = build_bullet_scene({}, object_mesh, self.config,
                                              density_kg_m3=density_kg_m3,
                                              cache_dir=cache_dir)  # fmt: skip
            self.points_object = self._bullet.points_object
            self.symmetry_axes = self._bullet.symmetry_axes

    def __enter__(self) -> ScanChecker:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Free the PyBullet client, if any (idempotent)."""
        if self._bullet is not None:
            self._bullet.close()

    def patch_for(self, T_world_object: Pose) -> HeightPatch:
        """Fit the patch of the scan around a pose of the object.

        Parameters
        ----------
        T_world_object : (4, 4) float64
            The pose, maps object-frame points to the world frame.

        Returns
        -------
        patch : HeightPatch
            Centred under the object's centroid, its floor ``depth_below_m`` under the
            object's lowest point.
        """
        T = check_pose(T_world_object, "T_world_object")
        z = self.points_object @ T[2, :3] + T[2, 3]
        centre = (T[:3, :3] @ self._centroid + T[:3, 3])[:2]
        half = 0.5 * self.patch_config.cell_m * self._n  # the cells' outer edge
        near = self._tree.query_ball_point(centre, half * np.sqrt(2.0) + 1e-9)
        points = self.points_world[np.asarray(near, dtype=np.intp)]
        return fit_height_patch(points, centre, self._n, float(z.min()), float(z.max()),
                                self._span, self.patch_config)  # fmt: skip

    def check(
        self,
        T_world_object: Pose,
        affordance: str,
        *,
        sources_world: Points3 | None = None,
        fill_opening: FillOpening | None = None,
        trajectory: Trajectory | None = None,
    ) -> PoseValidation:
        """Validate one pose on its local patch.

        Parameters
        ----------
        T_world_object : (4, 4) float64
            Predicted pose.
        affordance : str
            ``"Place"``, ``"Hang"`` or ``"Fill"`` (``"Place-bowl"`` style names work too).
        sources_world : (k, 3) float64, optional
            Tap outlets a Fill must lie under, world frame, metres.
        fill_opening : FillOpening, optional
            The container's opening (object frame); estimated from its rim when not given.
        trajectory : Trajectory, optional
            Filled with the object's motion (see :func:`~afford_sim.validation.validate_pose_in`).

        Returns
        -------
        result : PoseValidation
            Its support is ``"scene"`` (the scan).

        Raises
        ------
        ShapeError, FrameError, ConfigError
            Bad pose, sources or affordance.
        """
        T = check_pose(T_world_object, "T_world_object")
        kind = affordance_kind(affordance)
        sources = check_sources(sources_world)
        if kind == "hang":
            if trajectory is not None:
                trajectory.clear()
            return PoseValidation(
                "not_checkable",
                "hang: not checkable on a scan: its height-field patch has no overhangs, so "
                "no hook can be modelled",
                support=SCAN_PART,
            )
        patch = self.patch_for(T)
        if self._mujoco is None:
            from afford_sim.validation.bullet import _BulletEngine

            self._load_bullet_patch(patch)
            return run_protocol(_BulletEngine(self._bullet), T, kind, SCAN_PART, self.config,
                                sources_world=sources, fill_opening=fill_opening,
                                trajectory=trajectory)  # fmt: skip
        while True:
            result = self._check_mujoco(patch, T, kind, sources, fill_opening, trajectory)
            bigger = bigger_arena(result.reason, self._memory_mb)
            if bigger is None:
                return result
            # the arena ran out (constraints were dropped): the same pose on a bigger arena
            self._memory_mb = bigger
            mesh, density, cache_dir = self._build
            log.info("scan check: MuJoCo's arena overflowed; again with %d MiB", self._memory_mb)
            self._mujoco = build_scan_physics(mesh, self.config, self.patch_config,
                                              density_kg_m3=density, cache_dir=cache_dir,
                                              memory_mb=self._memory_mb)  # fmt: skip

    def _check_mujoco(self, patch: HeightPatch, T: Pose, kind: Any, sources: Points3 | None,
                      fill_opening: FillOpening | None,
                      trajectory: Trajectory | None) -> PoseValidation:  # fmt: skip
        from afford_sim.validation.settle import _MujocoEngine

        self._mujoco.load_patch(patch)
        model = self._mujoco.physics.model
        apply_options(model, self._mujoco_config)
        model.opt.impratio = self.patch_config.impratio
        engine = _MujocoEngine(self._mujoco.physics, self._mujoco_config)
        return run_protocol(engine, T, kind, SCAN_PART, self.config, sources_world=sources,
                            fill_opening=fill_opening, trajectory=trajectory)  # fmt: skip

    def _load_bullet_patch(self, patch: HeightPatch) -> None:
        from afford_sim.validation.bullet_scene import _COLLISION_MARGIN_M

        scene = self._bullet
        p, client = scene.p, scene.client
        for body in self._patch_bodies:
            p.removeBody(body, physicsClientId=client)
            scene.scene_bodies.pop(body, None)
        self._patch_bodies = []
        lateral, spinning, rolling = self.config.friction
        reach = self._radius + self.patch_config.margin_m
        for k, piece in enumerate(patch_pieces(patch, self.patch_config, reach)):
            shape = p.createCollisionShape(p.GEOM_MESH, vertices=piece.tolist(),
                                           physicsClientId=client)  # fmt: skip
            body = p.createMultiBody(0.0, shape, -1, physicsClientId=client)
            p.changeDynamics(body, -1, lateralFriction=lateral, spinningFriction=spinning,
                             rollingFriction=rolling, collisionMargin=_COLLISION_MARGIN_M,
                             physicsClientId=client)  # fmt: skip
            scene.scene_bodies[body] = f"{SCAN_PART}/{k}"
            self._patch_bodies.append(body)
        scene.surface_names = frozenset(scene.scene_bodies.values())
        p.setPhysicsEngineParameter(fixedTimeStep=self.config.timestep_s,
                                    physicsClientId=client)  # fmt: skip
