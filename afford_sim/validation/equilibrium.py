"""Where an object comes to rest: damped settling to the equilibrium pose of an example.

A hanging example authored by geometry (the loop's inner top 3 mm above the hook) is not an
equilibrium: released, a mug on a hook swings by ~50 degrees before it hangs still, so its
descriptor predicts a pose the physics check can never confirm (issue 11, item 3). The pose it
settles to does not depend on how fast it gets there, so :func:`rest_pose` adds viscous damping
to the object's six degrees of freedom (air drag, a little friction at the hook), steps until the
object is still, then removes the damping and checks that it stays still without it.

mujoco is imported inside functions only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afford_sim._checks import check_pose
from afford_sim._typing import Pose
from afford_sim.errors import ConfigError
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.mujoco_scene import PhysicsScene

__all__ = ["RestPose", "rest_pose"]


@dataclass(frozen=True)
class RestPose:
    """The outcome of :func:`rest_pose`.

    Attributes
    ----------
    T_world_object : (4, 4) float64
        The pose the object came to rest at (or reached when time ran out), world frame.
    at_rest : bool
        Whether it was still (below the config's settle speeds) with the damping removed.
    time_s : float
        Simulated time, seconds.
    touching : tuple of str
        Scene geoms it touches at the end.
    """

    T_world_object: Pose
    at_rest: bool
    time_s: float
    touching: tuple[str, ...]


def rest_pose(
    physics: PhysicsScene,
    T_world_object: Pose,
    config: ValidationConfig | None = None,
    *,
    damping_per_s: float = 4.0,
    max_time_s: float = 30.0,
    check_time_s: float = 1.0,
) -> RestPose:
    """Release the object at ``T_world_object`` and let it come to rest, damped.

    Parameters
    ----------
    physics : PhysicsScene
        A compiled scene with the object (:func:`~afford_sim.validation.build_physics_scene`);
        its damping is restored on return.
    T_world_object : (4, 4) float64
        Where the object is released, world frame, metres.
    config : ValidationConfig, optional
        Timestep, solver options and the settle speeds that count as still.
    damping_per_s : float
        Damping rate of every degree of freedom, 1/s (the damping coefficient is this times the
        object's mass for translation and times its largest principal inertia for rotation).
    max_time_s : float
        Longest damped simulation, seconds.
    check_time_s : float
        Undamped time it must then stay still, seconds.

    Returns
    -------
    rest : RestPose

    Raises
    ------
    ConfigError
        Non-positive times or damping.
    """
    import mujoco

    from afford_sim.validation.settle import _touching, apply_options

    if not (damping_per_s > 0 and max_time_s > 0 and check_time_s > 0):
        raise ConfigError(
            f"rest_pose: damping_per_s, max_time_s and check_time_s must be > 0, found "
            f"{damping_per_s}, {max_time_s}, {check_time_s}"
        )
    config = ValidationConfig() if config is None else config
    T0 = check_pose(T_world_object, "T_world_object")
    model, data = physics.model, physics.data
    apply_options(model, config)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    adr = int(model.jnt_dofadr[model.body_jntadr[body]])
    saved = np.array(model.dof_damping[adr : adr + 6])
    inertia = float(np.max(model.body_inertia[body]))
    model.dof_damping[adr : adr + 3] = damping_per_s * physics.mass_kg
    model.dof_damping[adr + 3 : adr + 6] = damping_per_s * inertia
    lin, ang = config.settle_qvel_tol_lin_m_s, config.settle_qvel_tol_ang_rad_s
    chunk = config.steps(0.05)

    def still() -> bool:
        v = data.qvel[adr : adr + 6]
        return bool(np.linalg.norm(v[:3]) < lin and np.linalg.norm(v[3:]) < ang)

    try:
        physics.set_pose(T0)
        mujoco.mj_forward(model, data)
        t, calm = 0.0, 0
        while t < max_time_s and calm < 10:  # still for 0.5 s in a row, not passing through
            mujoco.mj_step(model, data, nstep=chunk)
            t += chunk * config.timestep_s
            calm = calm + 1 if still() else 0
        model.dof_damping[adr : adr + 6] = saved
        for _ in range(config.steps(check_time_s) // chunk + 1):
            mujoco.mj_step(model, data, nstep=chunk)
            t += chunk * config.timestep_s
        at_rest = still()
        return RestPose(physics.object_pose(), at_rest, t, _touching(physics))
    finally:
        model.dof_damping[adr : adr + 6] = saved
