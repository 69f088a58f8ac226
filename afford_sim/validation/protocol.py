"""The drop-settle-hold protocol and the affordance criteria, shared by every physics engine.

An engine (MuJoCo in :mod:`afford_sim.validation.settle`, PyBullet in
:mod:`afford_sim.validation.bullet`) only steps, reports the object's pose, speeds and contacts,
and says whether its state diverged. The judgement, with every threshold of
:class:`~afford_sim.validation.config.ValidationConfig`, is written once here so that the two
engines apply exactly the same criteria.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Literal, Protocol

import numpy as np

from afford_sim._typing import Points3, Pose
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.result import PoseValidation
from afford_sim.validation.support import SceneHulls, in_part, infer_support, part_of
from afford_sim.validation.trajectory import RecordingEngine, Trajectory

__all__ = [
    "AffordanceKind",
    "Engine",
    "affordance_failure",
    "drop_and_hold",
    "motion",
    "penetration_verdict",
    "resolve_support",
    "settle",
]

AffordanceKind = Literal["place", "hang", "fill"]


class Engine(Protocol):
    """What the protocol needs from a physics engine holding one free object."""

    def step(self, n: int) -> None:
        """Advance the simulation by ``n`` timesteps."""

    def object_pose(self) -> Pose:
        """Return ``T_world_object`` of the free object now."""

    def velocities(self) -> tuple[float, float]:
        """Return the object's linear (m/s) and angular (rad/s) speeds."""

    def divergence(self, config: ValidationConfig) -> str:
        """Return why the state is invalid ('' when it is fine)."""

    def touching(self) -> tuple[str, ...]:
        """Return the sorted names of the scene geoms the object touches."""

    def standing_on(self, T_world_object: Pose, config: ValidationConfig) -> str:
        """Return the name of a scene geom that carries the object from below ('' if none)."""


def motion(T_a: Pose, T_b: Pose) -> tuple[float, float]:
    """Return the translation (m) and rotation angle (rad) between two poses (NaN if not finite)."""
    if not np.all(np.isfinite(T_b)):
        return float("nan"), float("nan")
    dt = float(np.linalg.norm(T_b[:3, 3] - T_a[:3, 3]))
    r = T_a[:3, :3].T @ T_b[:3, :3]
    sin = 0.5 * float(np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]))
    return dt, float(np.arctan2(sin, 0.5 * (np.trace(r) - 1.0)))  # exact near 0, unlike arccos


def penetration_verdict(
    depth_m: float, contacts: tuple[str, ...], config: ValidationConfig
) -> PoseValidation | None:
    """Return the ``"penetrating"`` verdict when the start is too deep, else ``None``."""
    if depth_m <= config.max_penetration_m:
        return None
    return PoseValidation(
        "penetrating",
        f"the predicted pose interpenetrates the scene by {depth_m * 1e3:.2f} mm "
        f"(limit {config.max_penetration_m * 1e3:.2f} mm)",
        translation_m=depth_m, contacts=contacts, max_penetration_m=depth_m,
    )  # fmt: skip


def settle(engine: Engine, config: ValidationConfig) -> tuple[bool, float, str]:
    """Step until at rest; return (at rest, simulated time in s, divergence message or '')."""
    n_max = config.steps(config.settle_time_s)
    n_min = config.steps(config.settle_min_time_s)
    n_window = config.steps(config.settle_window_s)
    chunk = min(config.steps(config.settle_check_interval_s), n_window)
    quiet = step = 0
    while step < n_max:
        n = min(chunk, n_max - step)
        engine.step(n)
        step += n
        lin, ang = engine.velocities()
        if lin <= config.settle_qvel_tol_lin_m_s and ang <= config.settle_qvel_tol_ang_rad_s:
            quiet += n
        else:
            quiet = 0
            if not (lin < config.max_speed_m_s and np.isfinite(ang)):  # NaN-safe
                break
        if step >= n_min and quiet >= n_window:
            bad = engine.divergence(config)
            return not bad, step * config.timestep_s, bad
    return False, step * config.timestep_s, engine.divergence(config)


def resolve_support(
    hulls: SceneHulls,
    points_object: Points3,
    T_world_object: Pose,
    kind: AffordanceKind,
    support: str | None,
    config: ValidationConfig,
) -> tuple[str, bool]:
    """Return (support, inferred): the given support, or the one inferred at the predicted pose.

    ``support=None`` infers it (:func:`~afford_sim.validation.support.infer_support`); the
    result is ``""`` when nothing could be inferred (any scene geom may then carry the object).
    """
    if support is not None:
        return support, False
    return infer_support(hulls, points_object, T_world_object, kind, config), True


def _carries(geom: str, support: str, inferred: bool) -> bool:
    """Whether a touching scene geom belongs to the support (any geom when ``support`` is '')."""
    if not support:
        return True
    return part_of(geom) == support if inferred else in_part(geom, support)


def affordance_failure(
    engine: Engine,
    kind: AffordanceKind,
    T_world_object: Pose,
    support: str | None,
    config: ValidationConfig,
    *,
    inferred: bool = False,
) -> str:
    """Return why the affordance's own criterion fails ('' when it holds).

    ``support`` is a part or geom name given by the caller (a geom carries it when it is that
    name or lies under it, ``"<support>/..."``; ``table_1`` does not match ``table_10/0``), or a
    part name when ``inferred`` (the geom's part must equal it); ``None`` or ``""``: any scene
    geom. Place and Fill must not
    touch the floor unless the support is the floor; Hang must not touch it at all.
    """
    support = support or ""
    contacts = engine.touching()
    carriers = [c for c in contacts if _carries(c, support, inferred)]
    what = f"its support {support!r}" if support else "any scene geom"
    if not carriers:
        return f"{kind}: not touching {what} after the hold (touching {list(contacts)})"
    floor = [c for c in contacts if in_part(c, config.floor_prefix)]
    if kind == "hang" and floor:
        return f"hang: lying on the floor ({floor[0]}), not hanging"
    if floor and support and not in_part(support, config.floor_prefix):
        return f"{kind}: resting on the floor ({floor[0]}), not only on its support {support!r}"
    if kind == "fill":
        tilt = float(np.arccos(np.clip(T_world_object[2, 2], -1.0, 1.0)))
        if tilt > config.max_fill_tilt_rad:
            return (f"fill: the opening axis is {np.degrees(tilt):.1f} deg from up "
                    f"(limit {np.degrees(config.max_fill_tilt_rad):.0f} deg)")  # fmt: skip
    if kind == "hang":
        standing = engine.standing_on(T_world_object, config)
        if standing:
            return f"hang: standing on {standing!r} below it, not hanging"
    return ""


def drop_and_hold(
    engine: Engine,
    T_world_object: Pose,
    kind: AffordanceKind,
    support: str | None,
    depth_m: float,
    config: ValidationConfig,
    *,
    inferred: bool = False,
    trajectory: Trajectory | None = None,
) -> PoseValidation:
    """Settle and hold an object already lifted above its predicted pose, and judge it.

    Parameters
    ----------
    engine : Engine
        The simulation, with the object released at rest ``clearance_m`` above the pose.
    T_world_object : (4, 4) float64
        The predicted pose (not the lifted one).
    kind : {"place", "hang", "fill"}
        Affordance criterion.
    support : str or None
        Part or geom name that must carry the object (matched by path segment, see
        :func:`~afford_sim.validation.support.in_part`), or with ``inferred`` a part name
        (:func:`resolve_support`); ``None`` or ``""``: any scene geom.
    depth_m : float
        Penetration measured at the predicted pose, metres (reported).
    config : ValidationConfig
        Thresholds.
    inferred : bool
        Whether ``support`` was inferred (reported, and matched by part).
    trajectory : Trajectory, optional
        Filled with the object's pose every ``trajectory.every_s`` from the release (the lifted
        start) to the final pose; the verdict does not depend on it.

    Returns
    -------
    verdict : PoseValidation
        ``"stable"``, ``"unstable"`` or ``"invalid"``, with ``support`` and
        ``support_inferred`` filled in.
    """
    recorder = RecordingEngine(engine, trajectory, config) if trajectory is not None else None
    result = _drop_and_hold(recorder or engine, T_world_object, kind, support or "", depth_m,
                            config, inferred)  # fmt: skip
    if recorder is not None:
        recorder.finish()
    return replace(result, support=support or "", support_inferred=inferred)


def _drop_and_hold(
    engine: Engine,
    T_world_object: Pose,
    kind: AffordanceKind,
    support: str,
    depth_m: float,
    config: ValidationConfig,
    inferred: bool,
) -> PoseValidation:
    settled, t_settle, bad = settle(engine, config)
    if bad:
        return PoseValidation("invalid", bad, float("nan"), float("nan"), t_settle,
                              max_penetration_m=depth_m)  # fmt: skip
    T_settled = engine.object_pose()
    dt, dr = motion(T_world_object, T_settled)
    moved = PoseValidation("unstable", "", dt, dr, t_settle, contacts=engine.touching(),
                           max_penetration_m=depth_m)  # fmt: skip
    if not settled:
        return replace(moved, reason=f"did not come to rest within {config.settle_time_s} s")
    if dt > config.max_settle_translation_m or dr > config.max_settle_rotation_rad:
        return replace(
            moved,
            reason=f"settled {dt * 1e3:.1f} mm and {np.degrees(dr):.1f} deg from the predicted "
            f"pose (limits {config.max_settle_translation_m * 1e3:.1f} mm, "
            f"{np.degrees(config.max_settle_rotation_rad):.1f} deg)",
        )
    engine.step(config.steps(config.hold_time_s))
    if bad := engine.divergence(config):
        return PoseValidation("invalid", bad, float("nan"), float("nan"), t_settle,
                              max_penetration_m=depth_m)  # fmt: skip
    T_held = engine.object_pose()
    ht, hr = motion(T_settled, T_held)
    dt, dr = motion(T_world_object, T_held)
    held = PoseValidation("unstable", "", dt, dr, t_settle, ht, hr, engine.touching(), depth_m)
    if ht > config.max_hold_translation_m or hr > config.max_hold_rotation_rad:
        return replace(
            held,
            reason=f"drifted {ht * 1e3:.2f} mm and {np.degrees(hr):.2f} deg during the "
            f"{config.hold_time_s} s hold (limits {config.max_hold_translation_m * 1e3:.2f} mm, "
            f"{np.degrees(config.max_hold_rotation_rad):.1f} deg)",
        )
    if failure := affordance_failure(engine, kind, T_held, support, config, inferred=inferred):
        return replace(held, reason=failure)
    return replace(held, verdict="stable", reason=f"{kind}: at rest and held as predicted")
