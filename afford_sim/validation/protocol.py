"""The release-settle-hold protocol and its verdict rules, shared by every physics engine.

An engine (MuJoCo in :mod:`afford_sim.validation.settle`, PyBullet in
:mod:`afford_sim.validation.bullet`) only poses and steps the object and reports its pose,
speeds, penetration and contacts. The judgement, with every threshold of
:class:`~afford_sim.validation.config.ValidationConfig`, is written once here (and in
:mod:`afford_sim.validation.criteria`) so that both engines apply the same rules:

1. **Release, as a robot would.** At the predicted pose, a contact deeper than
   ``max_penetration_m`` with a *closed solid* (a convex scene piece: a table, a wall) makes the
   pose ``"penetrating"``, unless lifting it along +z by at most ``max_solid_lift_m`` (6 mm)
   frees it: a detector's pose built on a scan's points sits that much inside the true surface
   (1-5 mm measured on generated rooms), which is noise, not a pose inside a thing. A scan
   *surface* (a height-field patch of a point cloud, an open scan mesh) has no trustworthy
   inside: a pose that starts in it is lifted along +z until it is free, by at most
   ``max_release_lift_m`` (``"penetrating"`` when that does not free it, or when the lift runs
   it into a closed solid). The lift is reported as ``release_lift_m``. The object is then
   released at rest ``clearance_m`` above the freed pose.
2. **Settle** until at rest (:func:`settle`). The settled pose is judged against the predicted
   one in the support plane (x, y) and in rotation (a Hang within the looser
   ``max_hang_settle_*`` and ``hang_settle_time_s``: a bag released 2 cm from a hook's saddle
   slides there and swings before it rests, and is hung); vertically, a pose may end anywhere
   between ``max_settle_drop_m`` below the predicted height and the lifted one (the lift is no
   error), and the offset outside that range counts (a pose predicted 5 cm in the air is 3.5 cm
   off).
3. **Hold** ``hold_time_s``; the drift must stay under ``max_hold_*`` (:func:`hold`, which ends
   early once the object provably holds still: ``hold_early_exit``).
4. **Judge** (:mod:`afford_sim.validation.criteria`): touching the support as the affordance
   requires; at rest, carried and balanced on the support; Place also with the support under
   its whole footprint (rays cast down by the engine, :meth:`Simulation.scene_below`); Fill
   also under a known source. A
   Fill with no source known is ``"not_checkable"`` (never stable; nothing is simulated).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Protocol

import numpy as np

from afford_sim._typing import Array, Points3, Pose, Vector3
from afford_sim.geometry.symmetry import symmetric_angle
from afford_sim.kinds import CheckableKind
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.criteria import (
    ContactForce,
    FillOpening,
    affordance_failure,
    fill_opening,
    fill_source_failure,
    footprint_origins,
    measure_stability,
    stability_failure,
    support_plane,
    unsupported_fraction,
)
from afford_sim.validation.result import PoseValidation
from afford_sim.validation.support import SceneHulls, infer_support
from afford_sim.validation.trajectory import RecordingSimulation, Trajectory

__all__ = [
    "AffordanceKind",
    "Simulation",
    "check_pose",
    "motion",
    "release_lift",
    "resolve_support",
    "settle",
    "settled_error",
]

AffordanceKind = CheckableKind

OVERFLOW = "contact buffers overflowed"
"""Marks a divergence message of an engine whose contact or constraint buffers filled up.

At a pose set and not yet stepped this means the object overlaps the scene massively (MuJoCo
met a chair 23.5 cm inside a scanned kitchen so; PyBullet, which has no such buffer, measured it
"penetrating"): the pose is judged ``"penetrating"``, not ``"invalid"``."""
_MIN_LIFT_STEP_M = 5e-4
"""Smallest step of the release lift, metres: bounds the loop when ``max_penetration_m`` is 0
(numerical, not a validation tolerance)."""


class Simulation(Protocol):
    """What the protocol needs from a physics engine holding one free object."""

    @property
    def mass_kg(self) -> float:
        """Object mass, kilograms."""

    @property
    def points_object(self) -> Points3:
        """(n, 3) float64 collision vertices of the object, object frame, metres."""

    @property
    def symmetry_axes(self) -> Points3:
        """(k, 3) float64 the object's axes of continuous rotational symmetry, object frame."""

    def set_pose(self, T_world_object: Pose) -> None:
        """Put the object at ``T_world_object`` at rest (time and warnings cleared)."""

    def step(self, n: int) -> None:
        """Advance the simulation by ``n`` timesteps."""

    def object_pose(self) -> Pose:
        """Return ``T_world_object`` of the free object now."""

    def centre_of_mass(self) -> Vector3:
        """Return the object's centre of mass now, world frame, metres."""

    def velocities(self) -> tuple[float, float]:
        """Return the object's linear (m/s) and angular (rad/s) speeds."""

    def divergence(self, config: ValidationConfig) -> str:
        """Return why the state is invalid ('' when it is fine)."""

    def penetration(self) -> tuple[float, float]:
        """Return the deepest penetration (m, >= 0) into closed solids and into scan surfaces."""

    def touching(self) -> tuple[str, ...]:
        """Return the sorted names of the scene geoms the object touches."""

    def contact_forces(self) -> list[ContactForce]:
        """Return every object-scene contact with its force on the object (world, N)."""

    def standing_on(self, T_world_object: Pose, config: ValidationConfig) -> str:
        """Return the name of a scene geom that carries the object from below ('' if none)."""

    def scene_below(self, origins_world: Points3, max_distance_m: float) -> Array:
        """Distance straight down (world -z) from each origin to the scene, the object ignored.

        ``origins_world`` is (m, 3) float64, world frame, metres; returns (m,) float64 metres,
        ``inf`` where no scene geometry lies within ``max_distance_m`` below.
        """


def motion(T_a: Pose, T_b: Pose) -> tuple[float, float]:
    """Return the translation (m) and rotation angle (rad) between two poses (NaN if not finite)."""
    if not np.all(np.isfinite(T_b)):
        return float("nan"), float("nan")
    dt = float(np.linalg.norm(T_b[:3, 3] - T_a[:3, 3]))
    return dt, symmetric_angle(T_a, T_b)  # the full angle: no symmetry axes given


def settled_error(
    T_predicted: Pose, T_settled: Pose, lift_m: float, drop_m: float = 0.0,
    symmetry_axes: Points3 | None = None,
) -> tuple[float, float]:
    """Return how far a settled pose is from the predicted one (m, rad; NaN if not finite).

    The translation is the distance in the support plane (x, y) combined with the vertical
    offset outside ``[-drop_m, lift_m]`` about the predicted height: ending up to the release
    lift higher, or up to ``drop_m`` lower, than predicted is no error (a scan's noise puts a
    detector's pose a few millimetres above the real surface); farther is.

    The rotation is taken modulo the object's continuous symmetry (``symmetry_axes``, object
    frame: :func:`~afford_sim.geometry.symmetry.symmetric_angle`), as pose benchmarks do (BOP's
    MSSD): a nail rolled about its shank or a can turned about its axis lies as predicted.
    (A deviation from the plain angle of the earlier protocol.)
    """
    if not np.all(np.isfinite(T_settled)):
        return float("nan"), float("nan")
    d = T_settled[:3, 3] - T_predicted[:3, 3]
    dz = float(d[2]) - float(np.clip(d[2], -drop_m, lift_m))
    return (float(np.hypot(np.hypot(d[0], d[1]), dz)),
            symmetric_angle(T_predicted, T_settled, symmetry_axes))  # fmt: skip


def settle(engine: Simulation, config: ValidationConfig) -> tuple[bool, float, str]:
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


_JITTER_M = 1e-9
"""Per-window motion below which a held object counts as still, metres. A resting object moves
little after its first windows of the hold: over the demo's 24 checks the whole-hold drift with
and without the early exit differs by at most 26 nm (the umbrella; the others under 1 nm).
Growing from 1 nm, a tipping mode would have to grow a millionfold in the 1.7 s left to fail."""
_JITTER_RAD = 1e-8
"""The same for rotation, radians."""


def hold(engine: Simulation, config: ValidationConfig, T_settled: Pose) -> float:
    """Step the hold phase; return its simulated length in seconds.

    With ``config.hold_early_exit`` the hold ends before ``hold_time_s`` once the object
    provably holds still. The object is stepped in windows of ``hold_window_s``; after
    ``hold_min_time_s``, at the end of a window, the hold ends when

    - the object's speeds are within the settle tolerances (``settle_qvel_tol_*``),
    - the window's motion is no larger than 1.5 times the previous window's, or below the
      simulator's jitter (1 nm, 1e-8 rad): nothing is accelerating away (a tipping object's
      motion grows geometrically from window to window), and
    - the drift from ``T_settled`` so far plus the window's motion repeated over every window
      left (a steady creep, the way soft contacts move) stays within ``hold_exit_fraction``
      of ``max_hold_translation_m`` and ``max_hold_rotation_rad``.

    The verdict's measurements (drift, contacts, forces, final speed) are then taken at that
    moment instead of at ``hold_time_s``. :func:`check_pose` turns the early exit off for an
    engine whose ``early_hold_exit`` attribute is false (PyBullet's).
    """
    n_total = config.steps(config.hold_time_s)
    if not config.hold_early_exit:
        engine.step(n_total)
        return n_total * config.timestep_s
    n_window = config.steps(config.hold_window_s)
    n_min = config.steps(config.hold_min_time_s)
    lim_t = config.hold_exit_fraction * config.max_hold_translation_m
    lim_r = config.hold_exit_fraction * config.max_hold_rotation_rad
    step = 0
    T_prev = T_settled
    last: tuple[float, float] | None = None
    while step < n_total:
        n = min(n_window, n_total - step)
        engine.step(n)
        step += n
        T_now = engine.object_pose()
        d_t, d_r = motion(T_prev, T_now)
        if not (np.isfinite(d_t) and np.isfinite(d_r)):
            break  # diverged: the caller's divergence check says so
        if n_min <= step < n_total and last is not None:
            windows_left = (n_total - step) / n
            so_far_t, so_far_r = motion(T_settled, T_now)
            steady = (d_t <= max(1.5 * last[0], _JITTER_M)
                      and d_r <= max(1.5 * last[1], _JITTER_RAD))  # fmt: skip
            lin, ang = engine.velocities()
            if (steady and lin <= config.settle_qvel_tol_lin_m_s
                    and ang <= config.settle_qvel_tol_ang_rad_s
                    and so_far_t + windows_left * d_t <= lim_t
                    and so_far_r + windows_left * d_r <= lim_r):  # fmt: skip
                break
        T_prev, last = T_now, (d_t, d_r)
    return step * config.timestep_s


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


def release_lift(
    engine: Simulation, T_world_object: Pose, config: ValidationConfig
) -> tuple[float, float, PoseValidation | None]:
    """Free the predicted pose by lifting it (step 1 of the protocol).

    Out of scan surfaces by up to ``max_release_lift_m``; out of a closed solid it only touches
    by up to ``max_solid_lift_m``.

    Parameters
    ----------
    engine : Simulation
        The simulation, with the object already at ``T_world_object`` (:meth:`Simulation.set_pose`).
    T_world_object : (4, 4) float64
        The predicted pose.
    config : ValidationConfig
        Supplies ``max_penetration_m``, ``max_solid_lift_m`` and ``max_release_lift_m``.

    Returns
    -------
    lift_m : float
        Lift along +z that frees the pose, metres (0 when it starts free).
    depth_m : float
        Deepest penetration at the predicted pose, metres.
    verdict : PoseValidation or None
        The ``"penetrating"`` verdict, or ``None`` when the pose is free after ``lift_m``; the
        engine is left at the last pose tried.
    """
    tol = config.max_penetration_m
    solid, surface = engine.penetration()
    depth = max(solid, surface)
    lift = 0.0

    def penetrating(why: str) -> PoseValidation:
        return PoseValidation("penetrating", why, translation_m=depth, contacts=engine.touching(),
                              max_penetration_m=depth, release_lift_m=lift)  # fmt: skip

    def lifted_by(step: float, bound: float) -> tuple[float, float, float]:
        """Lift the pose by ``step`` more (at most ``bound`` in all); the new lift, penetrations."""
        new = min(lift + max(step, _MIN_LIFT_STEP_M), bound)
        T_lift = T_world_object.copy()
        T_lift[2, 3] += new
        engine.set_pose(T_lift)
        return new, *engine.penetration()

    # a contact this shallow with a closed solid is a scan's noise under a detector's pose, not
    # a pose inside a thing: lifted out like a surface, within the smaller bound
    in_solid = solid > tol
    bound = min(config.max_solid_lift_m, config.max_release_lift_m) if in_solid \
        else config.max_release_lift_m  # fmt: skip
    if solid > tol + bound:
        return lift, depth, penetrating(
            f"the predicted pose is {solid * 1e3:.2f} mm inside a closed solid of the scene "
            f"(limit {tol * 1e3:.2f} mm, or {(tol + bound) * 1e3:.0f} mm when a lift frees it)"
        )
    while in_solid and solid > tol:
        if lift >= bound:
            return lift, depth, penetrating(
                f"the predicted pose is {solid * 1e3:.2f} mm inside a closed solid of the scene "
                f"and a {bound * 1e3:.0f} mm lift does not free it"
            )
        lift, solid, surface = lifted_by(solid, bound)
    while surface > tol:
        if lift >= config.max_release_lift_m:
            return lift, depth, penetrating(
                f"the predicted pose is {depth * 1e3:.2f} mm inside the scanned surface and a "
                f"{config.max_release_lift_m * 1e3:.0f} mm lift does not free it "
                f"({surface * 1e3:.2f} mm still inside)"
            )
        lift, solid, surface = lifted_by(surface, config.max_release_lift_m)
        if solid > tol:
            return lift, depth, penetrating(
                f"lifting the pose {lift * 1e3:.1f} mm out of the scanned surface runs it "
                f"{solid * 1e3:.2f} mm into a closed solid above"
            )
    return lift, depth, None


def check_pose(
    engine: Simulation,
    T_world_object: Pose,
    kind: AffordanceKind,
    support: str,
    config: ValidationConfig,
    *,
    inferred: bool = False,
    sources_world: Points3 | None = None,
    fill_opening: FillOpening | None = None,
    trajectory: Trajectory | None = None,
) -> PoseValidation:
    """Release, settle, hold and judge one predicted pose (the whole protocol).

    Parameters
    ----------
    engine : Simulation
        The simulation holding the object (its state is overwritten).
    T_world_object : (4, 4) float64
        The predicted pose.
    kind : {"place", "hang", "fill"}
        Affordance criterion.
    support : str
        Part or geom name that must carry the object (matched by path segment, see
        :func:`~afford_sim.validation.support.in_part`), or with ``inferred`` a part name
        (:func:`resolve_support`); ``""``: any scene geom.
    config : ValidationConfig
        Thresholds.
    inferred : bool
        Whether ``support`` was inferred (reported, and matched by part).
    sources_world : (k, 3) float64, optional
        Where a Fill's liquid comes from (tap outlets), world frame, metres; without one a
        Fill is ``"not_checkable"``. Ignored for Place and Hang.
    fill_opening : FillOpening, optional
        The container's opening (object frame); estimated from the object's rim
        (:func:`~afford_sim.validation.criteria.fill_opening`) when not given. Library objects
        know theirs (their ``"cavity"`` part), which a handle higher than the rim hides.
    trajectory : Trajectory, optional
        Filled with the object's pose every ``trajectory.every_s`` from the release to the
        final pose; left empty when nothing is simulated. The verdict does not depend on it.

    Returns
    -------
    verdict : PoseValidation
        With ``support``, ``support_inferred`` and ``release_lift_m`` filled in.
    """
    if trajectory is not None:
        trajectory.clear()
    if not getattr(engine, "early_hold_exit", True):  # PyBullet's engines: the whole hold
        config = replace(config, hold_early_exit=False)
    result = _check_pose(engine, T_world_object, kind, support, config, inferred,
                         sources_world, fill_opening, trajectory)  # fmt: skip
    return replace(result, support=support, support_inferred=inferred)


def _check_pose(
    engine: Simulation,
    T: Pose,
    kind: AffordanceKind,
    support: str,
    config: ValidationConfig,
    inferred: bool,
    sources: Points3 | None,
    opening: FillOpening | None,
    trajectory: Trajectory | None,
) -> PoseValidation:
    if kind == "fill" and (sources is None or len(sources) == 0):
        return PoseValidation(
            "not_checkable",
            "fill: not checkable: no source (tap outlet) is known; give the scene's annotations "
            'or a "source": [x, y, z] in the detection',
        )
    engine.set_pose(T)
    if bad := engine.divergence(config):
        if OVERFLOW in bad:  # nothing has moved yet: the start overlaps the scene massively
            return PoseValidation(
                "penetrating",
                f"the predicted pose overlaps the scene so much that the engine's {bad}: it "
                "starts deep inside the scene",
                float("nan"), float("nan"), contacts=engine.touching(),
            )  # fmt: skip
        return PoseValidation("invalid", bad, float("nan"), float("nan"))
    lift, depth, verdict = release_lift(engine, T, config)
    if verdict is not None:
        return verdict
    T_release = T.copy()
    T_release[2, 3] += lift + config.clearance_m
    engine.set_pose(T_release)
    recorder = RecordingSimulation(engine, trajectory, config) if trajectory is not None else None
    result = _settle_and_judge(recorder or engine, T, kind, support, depth, lift, config,
                               inferred, sources, opening)  # fmt: skip
    if recorder is not None:
        recorder.finish()
    return result


def _settle_and_judge(
    engine: Simulation,
    T_world_object: Pose,
    kind: AffordanceKind,
    support: str,
    depth_m: float,
    lift_m: float,
    config: ValidationConfig,
    inferred: bool,
    sources: Points3 | None,
    opening: FillOpening | None,
) -> PoseValidation:
    nan = float("nan")
    if kind == "hang":  # a hung object slides to the saddle and swings there
        config = replace(config, settle_time_s=config.hang_settle_time_s,
                         max_settle_translation_m=config.max_hang_settle_translation_m,
                         max_settle_rotation_rad=config.max_hang_settle_rotation_rad)  # fmt: skip
    settled, t_settle, bad = settle(engine, config)
    if bad:
        return PoseValidation("invalid", bad, nan, nan, t_settle, max_penetration_m=depth_m,
                              release_lift_m=lift_m)  # fmt: skip
    T_settled = engine.object_pose()
    axes = engine.symmetry_axes
    dt, dr = settled_error(T_world_object, T_settled, lift_m, config.max_settle_drop_m, axes)
    moved = PoseValidation("unstable", "", dt, dr, t_settle, contacts=engine.touching(),
                           max_penetration_m=depth_m, release_lift_m=lift_m)  # fmt: skip
    if not settled:
        return replace(moved, reason=f"did not come to rest within {config.settle_time_s} s")
    if dt > config.max_settle_translation_m or dr > config.max_settle_rotation_rad:
        return replace(
            moved,
            reason=f"settled {dt * 1e3:.1f} mm and {np.degrees(dr):.1f} deg from the predicted "
            f"pose (limits {config.max_settle_translation_m * 1e3:.1f} mm, "
            f"{np.degrees(config.max_settle_rotation_rad):.1f} deg)",
        )
    hold(engine, config, T_settled)
    if bad := engine.divergence(config):
        return PoseValidation("invalid", bad, nan, nan, t_settle, max_penetration_m=depth_m,
                              release_lift_m=lift_m)  # fmt: skip
    T_held = engine.object_pose()
    ht, hr = motion(T_settled, T_held)
    dt, dr = settled_error(T_world_object, T_held, lift_m, config.max_settle_drop_m, axes)
    contacts = engine.touching()
    points_held = engine.points_object @ T_held[:3, :3].T + T_held[:3, 3]
    forces = engine.contact_forces()
    stability = measure_stability(forces, engine.centre_of_mass(),
                                  engine.mass_kg, engine.velocities()[0], support,
                                  inferred, hanging=kind == "hang",
                                  base_z_m=float(points_held[:, 2].min()),
                                  base_band_m=config.rest_contact_band_m)  # fmt: skip
    held = PoseValidation(
        "unstable", "", dt, dr, t_settle, ht, hr, contacts, depth_m, release_lift_m=lift_m,
        final_speed_m_s=stability.final_speed_m_s,
        support_force_ratio=stability.support_force_ratio,
        footprint_distance_m=stability.footprint_distance_m,
    )  # fmt: skip
    if ht > config.max_hold_translation_m or hr > config.max_hold_rotation_rad:
        return replace(
            held,
            reason=f"drifted {ht * 1e3:.2f} mm and {np.degrees(hr):.2f} deg during the "
            f"{config.hold_time_s} s hold (limits {config.max_hold_translation_m * 1e3:.2f} mm, "
            f"{np.degrees(config.max_hold_rotation_rad):.1f} deg)",
        )
    standing = engine.standing_on(T_held, config) if kind == "hang" else ""
    failure = affordance_failure(kind, contacts, T_held, support, config, inferred=inferred,
                                 standing_on=standing)  # fmt: skip
    if failure:
        return replace(held, reason=failure)
    if failure := stability_failure(stability, config):
        return replace(held, reason=f"{kind}: {failure}")
    if kind == "place":
        pushing = np.array([c.position for c in forces if c.force[2] > 0.0]).reshape(-1, 3)
        origins = footprint_origins(points_held, config, support_plane(pushing))
        off = unsupported_fraction(engine.scene_below(origins, 2.0 * config.max_support_gap_m),
                                   config)  # fmt: skip
        held = replace(held, unsupported_fraction=off)
        if off > config.max_unsupported_fraction:
            return replace(held, reason=(
                f"place: {off:.0%} of its footprint has no support within "
                f"{config.max_support_gap_m * 1e3:.0f} mm under it (limit "
                f"{config.max_unsupported_fraction:.0%}): it overhangs its support's edge"))
    if kind == "fill" and sources is not None:
        opening = opening or fill_opening(engine.points_object, config)
        if failure := fill_source_failure(opening, T_held, sources):
            return replace(held, reason=failure)
        return replace(held, verdict="stable",
                       reason="fill: upright, at rest and under a source")  # fmt: skip
    return replace(held, verdict="stable", reason=f"{kind}: at rest and held as predicted")
