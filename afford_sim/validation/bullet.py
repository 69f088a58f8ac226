"""The pose check of :mod:`afford_sim.validation.settle` in PyBullet, to cross-check MuJoCo.

The same protocol (:mod:`afford_sim.validation.protocol`) and the same
:class:`~afford_sim.validation.config.ValidationConfig` thresholds: penetration at the predicted
pose (closest points deeper than ``max_penetration_m``; a pose in a scanned surface lifted out
by at most ``max_release_lift_m``), a release ``clearance_m`` above it, a settle phase ending once
the speeds stay under ``settle_qvel_tol_*`` for ``settle_window_s``, the settled-pose limits, the
hold-drift limits, the stability conditions (final speed, the support's upward normal force, the
centre of mass over the contact footprint) and the affordance criteria (touching the support;
Fill: opening axis up and under a source; Hang: not on the floor, nothing pushing up from
below). Friction: the lateral, spinning and rolling coefficients of ``config.friction`` on every
body.

Differences from the MuJoCo model, none of which change the physical facts the tests check:

- a static scene piece is a convex hull (``GEOM_MESH`` of its vertices); a concave static mesh
  can be passed as one piece with ``concave=True`` names (``concave_pieces``), which Bullet
  collides as a triangle mesh (``GEOM_FORCE_CONCAVE_TRIMESH``, allowed for fixed bodies only);
- the free object is a compound of its convex pieces (the same CoACD decomposition as MuJoCo),
  with the mass, centre of mass and principal inertia of its closed mesh;
- Bullet has no warning counters; ``"invalid"`` comes from NaN or runaway speed only.

pybullet is the optional extra ``bullet``; without it :func:`require_pybullet` raises
:class:`~afford_sim.errors.DependencyNotInstalled` with the pip line. Each
:class:`BulletScene` owns one ``p.DIRECT`` physics client; call :meth:`BulletScene.close` (or
use it as a context manager) to free it.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from afford_sim._checks import check_pose
from afford_sim._typing import Array, Points3, Pose, Vector3
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.validation.bullet_scene import (
    CONTACT_MARGIN_M,
    BulletScene,
    build_bullet_scene,
    require_pybullet,
)
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.criteria import ContactForce, FillOpening
from afford_sim.validation.protocol import check_pose as run_protocol
from afford_sim.validation.protocol import resolve_support
from afford_sim.validation.result import PoseValidation
from afford_sim.validation.settle import affordance_kind, check_sources
from afford_sim.validation.trajectory import Trajectory

__all__ = ["BulletScene", "build_bullet_scene", "require_pybullet", "validate_pose_bullet",
           "validate_pose_bullet_in"]  # fmt: skip

log = logging.getLogger(__name__)


def validate_pose_bullet(
    scene: Mapping[str, Points3],
    object_mesh: TriangleMesh,
    T_world_object: Pose,
    affordance: str,
    config: ValidationConfig | None = None,
    *,
    support: str | None = None,
    sources_world: Points3 | None = None,
    fill_opening: FillOpening | None = None,
    density_kg_m3: float | None = None,
    cache_dir: str | Path | None = None,
) -> PoseValidation:
    """:func:`~afford_sim.validation.settle.validate_pose` in PyBullet (same parameters)."""
    config = config or ValidationConfig()
    T = check_pose(T_world_object, "T_world_object")
    kind = affordance_kind(affordance)
    with build_bullet_scene(scene, object_mesh, config, density_kg_m3=density_kg_m3,
                            cache_dir=cache_dir) as world:  # fmt: skip
        return validate_pose_bullet_in(world, T, kind, config, support=support,
                                       sources_world=sources_world,
                                       fill_opening=fill_opening)  # fmt: skip


def validate_pose_bullet_in(
    scene: BulletScene,
    T_world_object: Pose,
    affordance: str,
    config: ValidationConfig | None = None,
    *,
    support: str | None = None,
    sources_world: Points3 | None = None,
    fill_opening: FillOpening | None = None,
    trajectory: Trajectory | None = None,
) -> PoseValidation:
    """:func:`~afford_sim.validation.settle.validate_pose_in` in PyBullet (reuses the world).

    Support inference, Fill sources and trajectory recording work as there, through the same
    protocol, except that the hold always runs its full ``hold_time_s`` (see
    :attr:`_BulletEngine.early_hold_exit`).
    """
    config = config or ValidationConfig()
    T = check_pose(T_world_object, "T_world_object")
    kind = affordance_kind(affordance)
    sources = check_sources(sources_world)
    scene.p.setPhysicsEngineParameter(fixedTimeStep=config.timestep_s,
                                      physicsClientId=scene.client)  # fmt: skip
    found, inferred = resolve_support(scene.hulls, scene.points_object, T, kind, support, config)
    return run_protocol(_BulletEngine(scene), T, kind, found, config, inferred=inferred,
                        sources_world=sources, fill_opening=fill_opening,
                        trajectory=trajectory)  # fmt: skip


class _BulletEngine:
    """:class:`~afford_sim.validation.protocol.Simulation` over a PyBullet world."""

    early_hold_exit = False
    """The protocol ignores ``ValidationConfig.hold_early_exit`` for PyBullet and holds the
    whole ``hold_time_s``: its contact points at rest come and go from step to step, so the
    criteria read from them at one instant (the footprint of the support's contacts) depend on
    the instant. Measured: the learn36 stool of ``validation/scan_detections.py``, stable after
    the full hold, read its centre of mass 6.4 mm outside that footprint (margin 5 mm) at the
    early exit. MuJoCo's verdicts did not change anywhere."""

    def __init__(self, scene: BulletScene) -> None:
        self.scene = scene
        self.mass_kg = scene.mass_kg
        self.points_object = scene.points_object
        self.symmetry_axes = scene.symmetry_axes
        self._speeds = (0.0, 0.0)
        params = scene.p.getPhysicsEngineParameters(physicsClientId=scene.client)
        self._dt = float(params["fixedTimeStep"])

    def set_pose(self, T_world_object: Pose) -> None:
        self.scene.set_pose(T_world_object)
        self._speeds = (0.0, 0.0)

    def step(self, n: int) -> None:
        before = self.scene.object_pose()
        self.scene.step(n)
        after = self.scene.object_pose()
        dt = max(n, 1) * self._dt
        com = self.scene.com_object
        travel = (after[:3, :3] - before[:3, :3]) @ com + after[:3, 3] - before[:3, 3]
        turn = float(np.clip((np.trace(before[:3, :3].T @ after[:3, :3]) - 1.0) / 2.0, -1.0, 1.0))
        self._speeds = (float(np.linalg.norm(travel)) / dt, float(np.arccos(turn)) / dt)

    def object_pose(self) -> Pose:
        return self.scene.object_pose()

    def centre_of_mass(self) -> Vector3:
        T = self.scene.object_pose()
        return T[:3, :3] @ self.scene.com_object + T[:3, 3]

    def penetration(self) -> tuple[float, float]:
        solid = surface = 0.0
        for name, distance, _, _ in self.scene.closest(0.0):
            if name in self.scene.surface_names:
                surface = max(surface, -distance)
            else:
                solid = max(solid, -distance)
        return solid, surface

    def contact_forces(self) -> list[ContactForce]:
        return [ContactForce(name, pos, force) for name, pos, force in self.scene.contacts()]

    def velocities(self) -> tuple[float, float]:
        """Speeds from how far the object moved over the last :meth:`step`, not Bullet's own.

        Bullet reports a resting body's velocity after its contact solve, which the position
        correction then cancels: a 71 g spoon at rest on a scan patch kept "0.12 mm/s and
        0.018 rad/s" for 3 s while its pose moved 0.0001 mm and 0.0001 deg, so it never came
        "to rest" (MuJoCo's velocities are the integrated ones). A diverging body still shows
        its speed.
        """
        lin, ang = self._speeds
        if not (np.isfinite(lin) and np.isfinite(ang)):
            return self.scene.velocities()
        return lin, ang

    def divergence(self, config: ValidationConfig) -> str:
        return _divergence(self.scene, config)

    def touching(self) -> tuple[str, ...]:
        return _touching(self.scene)

    def standing_on(self, T_world_object: Pose, config: ValidationConfig) -> str:
        scene = self.scene
        points_world = scene.points_object @ T_world_object[:3, :3].T + T_world_object[:3, 3]
        z_low = float(points_world[:, 2].min())
        for name, _, z, normal_z in scene.closest(CONTACT_MARGIN_M):
            if z <= z_low + config.rest_contact_band_m and normal_z >= config.rest_normal_min_z:
                return name
        return ""

    def scene_below(self, origins_world: Points3, max_distance_m: float) -> Array:
        return self.scene.scene_below(origins_world, max_distance_m)


def _divergence(scene: BulletScene, config: ValidationConfig) -> str:
    T = scene.object_pose()
    lin, ang = scene.velocities()
    if not (np.all(np.isfinite(T)) and np.isfinite(lin) and np.isfinite(ang)):
        return "the simulation state became NaN or infinite"
    if lin > config.max_speed_m_s:
        return f"the object reached {lin:.3g} m/s (limit {config.max_speed_m_s} m/s): diverged"
    return ""


def _touching(scene: BulletScene) -> tuple[str, ...]:
    return tuple(sorted({name for name, _, _, _ in scene.closest(CONTACT_MARGIN_M)}))
