"""Validate a predicted pose by settling it in MuJoCo (dm_control's settle loop, named tolerances).

The protocol and its verdict rules are those of :mod:`afford_sim.validation.protocol` (shared
with PyBullet), each tolerance in :class:`~afford_sim.validation.config.ValidationConfig`:

1. **Release.** ``mj_forward`` at the predicted pose; a contact with a closed solid deeper than
   ``max_penetration_m`` makes the verdict ``"penetrating"`` (nothing is simulated). A pose in
   a scanned surface (geoms built as surfaces, such as height-field patches) is lifted along
   +z until free, by at most ``max_release_lift_m`` (reported as ``release_lift_m``). The
   object is released at rest ``clearance_m`` above the freed pose.
2. **Settle.** Step until the object's linear and angular speeds stay under
   ``settle_qvel_tol_*`` for ``settle_window_s`` (after ``settle_min_time_s``), at most
   ``settle_time_s``. The settled pose must lie within ``max_settle_translation_m`` (in the
   support plane; vertically between ``max_settle_drop_m`` below the predicted height and the
   lifted height) and
   ``max_settle_rotation_rad`` of the *predicted* pose, the rotation taken modulo the
   object's continuous symmetry (a nail rolled about its shank, a can turned about its axis
   or a ball turned any way lies as predicted: BOP's symmetry-aware pose error; this is a
   deviation from a plain angle, :func:`~afford_sim.validation.rigid_body.object_symmetry`).
3. **Hold.** Step ``hold_time_s`` more; the drift must stay under ``max_hold_*``.
4. **Judge.** Place: touching its support, and not the floor unless the support is the
   floor. Hang: touching the hook (the support), not the floor, and not standing on anything
   below. Fill: as Place, the opening axis (object +z) within ``max_fill_tilt_rad`` of world
   up, and a source (a tap outlet) above the opening (``sources_world``; none known:
   ``"not_checkable"``). All: slower than ``max_final_speed_m_s``, carried by the support
   (upward normal force about the weight) and the centre of mass over the support's contact
   footprint (:mod:`afford_sim.validation.criteria`). Without a given support, it is inferred
   from the predicted pose before the release (:mod:`afford_sim.validation.support`) and
   reported in the verdict.

An unstable pose is a value (``PoseValidation``); so is a diverged simulation (NaN state, a speed
over ``max_speed_m_s`` or any MuJoCo warning counter above 0): its verdict is ``"invalid"`` and
it is never stable, except that a contact-buffer overflow at the predicted pose, before
anything moves, is ``"penetrating"`` (the pose overlaps the scene massively). Bad input raises
(``ShapeError``, ``FrameError``, ``ConfigError``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from afford_sim._checks import check_points, check_pose
from afford_sim._typing import Array, Points3, Pose, Vector3
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.kinds import CHECKABLE_KINDS, checkable_kind
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.criteria import ContactForce, FillOpening
from afford_sim.validation.mujoco_scene import (
    PhysicsScene,
    bigger_arena,
    build_physics_scene,
    scene_pieces,
)
from afford_sim.validation.protocol import OVERFLOW, AffordanceKind, resolve_support
from afford_sim.validation.protocol import check_pose as run_protocol
from afford_sim.validation.result import PoseValidation
from afford_sim.validation.trajectory import Trajectory

if TYPE_CHECKING:
    from afford_sim.scenes.rooms.generate import Scene

__all__ = [
    "AFFORDANCE_KINDS",
    "affordance_kind",
    "apply_options",
    "check_sources",
    "validate_pose",
    "validate_pose_in",
]

log = logging.getLogger(__name__)

AFFORDANCE_KINDS: tuple[str, ...] = tuple(k.lower() for k in CHECKABLE_KINDS)
"""Affordances with a physical criterion."""


def affordance_kind(affordance: str) -> AffordanceKind:
    """Normalise ``"Place"``, ``"place"`` or ``"Place-bowl"`` to ``"place"``.

    Raises
    ------
    ConfigError
        If the affordance has no physical criterion here (:data:`afford_sim.kinds.KINDS`).
    """
    return checkable_kind(affordance).key


def validate_pose(
    scene: Mapping[str, Points3] | Scene,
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
    """Settle a predicted object pose in MuJoCo and judge it.

    Parameters
    ----------
    scene : mapping of str to (n, 3) float64, or Scene
        Static convex scene pieces by geom name (world frame, metres), or a procedural scene
        (:func:`~afford_sim.validation.mujoco_scene.scene_pieces` names its pieces).
    object_mesh : TriangleMesh
        Closed query object in its object frame, metres.
    T_world_object : (4, 4) float64
        Predicted pose, maps object-frame points to the world frame.
    affordance : str
        ``"Place"``, ``"Hang"`` or ``"Fill"`` (``"Place-bowl"`` style names work too).
    config : ValidationConfig, optional
        Tolerances and physics settings.
    support : str, optional
        Part (or geom) name of what must carry the object (``"table_0"``, ``"hook"``): geoms
        named it or ``"<support>/..."`` carry it (``"table_1"`` does not match ``"table_10/0"``).
        By default it is inferred from the predicted pose
        (:func:`~afford_sim.validation.support.infer_support`: for Place and Fill the part
        straight below the object's lowest points, for Hang the nearest part that is not the
        floor) and reported in the verdict's ``support``; the object must touch that part
        after the hold, and Place and Fill must not touch the floor unless it is the support.
    sources_world : (k, 3) float64, optional
        Where a Fill's liquid comes from (tap outlets), world frame, metres: the settled
        container's opening must lie under one of them. Without any, a Fill is
        ``"not_checkable"``. Ignored for Place and Hang.
    fill_opening : FillOpening, optional
        The container's opening in its object frame; estimated from its rim when not given
        (see :func:`~afford_sim.validation.protocol.check_pose`).
    density_kg_m3 : float, optional
        Object density; ``config.density_kg_m3`` by default.
    cache_dir : str or Path, optional
        Cache of convex decompositions.

    Returns
    -------
    result : PoseValidation
        Verdict, reason and the measured motion.

    Raises
    ------
    ShapeError
        Non-finite pose, bad piece arrays or an object mesh with no volume.
    FrameError
        A pose that is not a rigid motion.
    ConfigError
        An unknown affordance.
    SimulationError
        If MuJoCo cannot compile the model.
    """
    config = config or ValidationConfig()
    T = check_pose(T_world_object, "T_world_object")
    kind = affordance_kind(affordance)
    pieces = scene if isinstance(scene, Mapping) else scene_pieces(scene)
    physics = build_physics_scene(
        pieces, object_mesh, config, density_kg_m3=density_kg_m3, cache_dir=cache_dir
    )
    return validate_pose_in(physics, T, kind, config, support=support,
                            sources_world=sources_world, fill_opening=fill_opening)  # fmt: skip


def validate_pose_in(
    physics: PhysicsScene,
    T_world_object: Pose,
    affordance: str,
    config: ValidationConfig | None = None,
    *,
    support: str | None = None,
    sources_world: Points3 | None = None,
    fill_opening: FillOpening | None = None,
    trajectory: Trajectory | None = None,
) -> PoseValidation:
    """Validate a pose in an already compiled model (reuse one model for many poses).

    Parameters are those of :func:`validate_pose`; ``config`` overrides the model's timestep,
    cone and no-slip settings (friction stays as compiled).

    Other Parameters
    ----------------
    trajectory : Trajectory, optional
        Filled (after clearing) with the object's pose every ``trajectory.every_s`` of
        simulated time, from the release of the lifted start (``t = 0``) through settle and
        hold to the final pose; left empty when nothing is simulated. ``None`` (default)
        records nothing and costs nothing.
    """
    config = config or ValidationConfig()
    T = check_pose(T_world_object, "T_world_object")
    kind = affordance_kind(affordance)
    sources = check_sources(sources_world)
    apply_options(physics.model, config)
    found, inferred = resolve_support(physics.hulls, physics.points_object, T, kind, support,
                                      config)  # fmt: skip
    while True:
        result = run_protocol(_MujocoEngine(physics, config), T, kind, found, config,
                              inferred=inferred, sources_world=sources,
                              fill_opening=fill_opening, trajectory=trajectory)  # fmt: skip
        memory_mb = bigger_arena(result.reason, physics.memory_mb)
        if memory_mb is None or not physics.xml:
            return result
        # the arena ran out (constraints were dropped): the same pose on a bigger arena, in a
        # model of this check's own (the caller's, shared with other threads, is left as is)
        log.info("validate_pose_in: MuJoCo's arena overflowed; again with %d MiB", memory_mb)
        physics = physics.with_arena(memory_mb)
        apply_options(physics.model, config)


def check_sources(sources_world: object) -> Points3 | None:
    """Check Fill sources: ``None`` stays ``None``; else a (k, 3) array of finite points.

    Raises
    ------
    ShapeError
        If the sources are not (k, 3) finite numbers (a single ``[x, y, z]`` is one source).
    """
    if sources_world is None:
        return None
    arr = np.asarray(sources_world, dtype=np.float64)
    return check_points(arr.reshape(1, 3) if arr.shape == (3,) else arr, "sources_world")


def apply_options(model: object, config: ValidationConfig) -> None:
    """Set the model's timestep, cone and no-slip iterations from ``config`` where they differ.

    Writing only what differs keeps threads that share one model (see
    :func:`~afford_sim.validation.batch.validate_poses_in`) from writing to it at all.
    """
    import mujoco

    opt = model.opt  # type: ignore[attr-defined]
    cone = (mujoco.mjtCone.mjCONE_ELLIPTIC if config.elliptic_cones
            else mujoco.mjtCone.mjCONE_PYRAMIDAL)  # fmt: skip
    if opt.timestep != config.timestep_s:
        opt.timestep = config.timestep_s
    if opt.noslip_iterations != config.noslip_iterations:
        opt.noslip_iterations = config.noslip_iterations
    if opt.cone != cone:
        opt.cone = cone


_CONTACT_CHUNK = 10  # steps between decisions on the no-slip solver (20 ms at 2 ms steps)


class _MujocoEngine:
    """:class:`~afford_sim.validation.protocol.Simulation` over a compiled MuJoCo scene."""

    def __init__(self, physics: PhysicsScene, config: ValidationConfig | None = None) -> None:
        config = config or ValidationConfig()
        self.physics = physics
        self._noslip = config.noslip_iterations
        self._noslip_max_contacts = config.noslip_max_contacts
        self.mass_kg = physics.mass_kg
        self.points_object = physics.points_object
        self.symmetry_axes = physics.symmetry_axes
        self._posed: Pose | None = None
        self._quat = np.zeros(4)

    def set_pose(self, T_world_object: Pose) -> None:
        import mujoco

        posed = self._posed
        if posed is not None and np.array_equal(posed[:3, :3], T_world_object[:3, :3]):
            # a lift of the last pose (the release): the same orientation, one fresh start
            mujoco.mj_resetData(self.physics.model, self.physics.data)
            self.physics.data.qpos[:7] = np.r_[T_world_object[:3, 3], self._quat]
        else:
            self.physics.set_pose(T_world_object)
            self._quat = np.array(self.physics.data.qpos[3:7])
        self._posed = T_world_object
        mujoco.mj_forward(self.physics.model, self.physics.data)

    def step(self, n: int) -> None:
        """Step ``n`` times; the no-slip solver only while few contacts need it.

        Every ``_CONTACT_CHUNK`` steps the no-slip iterations are set from the contacts of the
        last step (``ValidationConfig.noslip_max_contacts``; the scene is static, so every
        contact involves the object) and restored afterwards. This writes the model's options:
        threads each step their own copy (:meth:`PhysicsScene.with_new_data`).
        """
        import mujoco

        model, data = self.physics.model, self.physics.data
        if self._noslip <= 0:
            mujoco.mj_step(model, data, nstep=n)
            return
        opt = model.opt
        try:
            done = 0
            while done < n:
                k = min(_CONTACT_CHUNK, n - done)
                want = self._noslip if data.ncon <= self._noslip_max_contacts else 0
                if opt.noslip_iterations != want:
                    opt.noslip_iterations = want
                mujoco.mj_step(model, data, nstep=k)
                done += k
        finally:
            if opt.noslip_iterations != self._noslip:
                opt.noslip_iterations = self._noslip

    def object_pose(self) -> Pose:
        return self.physics.object_pose()

    def centre_of_mass(self) -> Vector3:
        T = self.physics.object_pose()
        return T[:3, :3] @ self.physics.com_object + T[:3, 3]

    def penetration(self) -> tuple[float, float]:
        physics = self.physics
        solid = surface = 0.0
        for i, g in _object_contacts(physics):
            depth = -float(physics.data.contact.dist[i])
            if g in physics.surface_geoms:
                surface = max(surface, depth)
            else:
                solid = max(solid, depth)
        return solid, surface

    def contact_forces(self) -> list[ContactForce]:
        import mujoco

        physics = self.physics
        model, data, n = physics.model, physics.data, physics.n_scene_geoms
        f6 = np.zeros(6)
        out = []
        for i, g in _object_contacts(physics):
            mujoco.mj_contactForce(model, data, i, f6)  # normal, then friction, contact frame
            frame = np.asarray(data.contact.frame[i]).reshape(3, 3)  # rows: normal (1 to 2), ...
            sign = 1.0 if int(data.contact.geom2[i]) >= n else -1.0  # on geom2 if the object
            out.append(ContactForce(physics.scene_geom_names[g], np.array(data.contact.pos[i]),
                                    sign * (frame.T @ f6[:3])))  # fmt: skip
        return out

    def velocities(self) -> tuple[float, float]:
        v = self.physics.data.qvel
        return (math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]),
                math.sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5]))  # fmt: skip

    def divergence(self, config: ValidationConfig) -> str:
        return _divergence(self.physics, config)

    def touching(self) -> tuple[str, ...]:
        return _touching(self.physics)

    def standing_on(self, T_world_object: Pose, config: ValidationConfig) -> str:
        return _standing_on(self.physics, T_world_object, config)

    def scene_below(self, origins_world: Points3, max_distance_m: float) -> Array:
        import mujoco

        physics = self.physics
        model, data = physics.model, physics.data
        body = int(model.geom_bodyid[physics.n_scene_geoms])  # the object's free body
        down = np.array([0.0, 0.0, -1.0])
        geom = np.zeros(1, dtype=np.int32)
        out = np.full(len(origins_world), np.inf)
        for i, origin in enumerate(np.asarray(origins_world, dtype=np.float64)):
            d = mujoco.mj_ray(model, data, origin, down, None, True, body, geom)
            if 0.0 <= d <= max_distance_m:
                out[i] = d
        return out


_BUFFER_WARNINGS = frozenset({"mjWARN_CONTACTFULL", "mjWARN_CNSTRFULL"})
"""MuJoCo's warnings of full contact or constraint buffers (the arena)."""


def _divergence(physics: PhysicsScene, config: ValidationConfig) -> str:
    """Why the state is invalid ('' when it is fine): warnings, NaN or runaway speed."""
    import mujoco

    data = physics.data
    warned = [mujoco.mjtWarning(i).name for i in range(int(mujoco.mjtWarning.mjNWARNING))
              if data.warning[i].number > 0]  # fmt: skip
    if warned and set(warned) <= _BUFFER_WARNINGS:
        return f"MuJoCo raised {', '.join(warned)}: its {OVERFLOW}"
    if warned:
        return f"MuJoCo raised {', '.join(warned)}; the simulation diverged or overflowed"
    if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
        return "the simulation state became NaN or infinite"
    speed = float(np.linalg.norm(data.qvel[:3]))
    if speed > config.max_speed_m_s:
        return f"the object reached {speed:.3g} m/s (limit {config.max_speed_m_s} m/s): diverged"
    return ""


def _object_contacts(physics: PhysicsScene) -> list[tuple[int, int]]:
    """(contact index, scene geom id) of every object-scene contact."""
    data, n = physics.data, physics.n_scene_geoms
    out = []
    for i in range(data.ncon):
        g1, g2 = int(data.contact.geom1[i]), int(data.contact.geom2[i])
        if (g1 < n) != (g2 < n):
            out.append((i, g1 if g1 < n else g2))
    return out


def _touching(physics: PhysicsScene) -> tuple[str, ...]:
    return tuple(sorted({physics.scene_geom_names[g] for _, g in _object_contacts(physics)}))


def _standing_on(physics: PhysicsScene, T_world_object: Pose, config: ValidationConfig) -> str:
    """Name of a scene geom the object stands on from below ('' when none)."""
    data, n = physics.data, physics.n_scene_geoms
    points_world = physics.points_object @ T_world_object[:3, :3].T + T_world_object[:3, 3]
    z_low = float(points_world[:, 2].min())
    for i, g in _object_contacts(physics):
        normal_z = float(data.contact.frame[i][2])  # from geom1 to geom2
        push_up = normal_z if int(data.contact.geom2[i]) >= n else -normal_z
        low = float(data.contact.pos[i][2]) <= z_low + config.rest_contact_band_m
        if low and push_up >= config.rest_normal_min_z:
            return physics.scene_geom_names[g]
    return ""
