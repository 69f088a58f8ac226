"""Tolerances and physics settings of pose validation, in one frozen dataclass (house rule 10).

Every threshold the validation layer uses lives in :class:`ValidationConfig`; nothing in
:mod:`afford_sim.validation` has a bare tolerance of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from afford_sim.errors import ConfigError

__all__ = ["ValidationConfig"]


@dataclass(frozen=True)
class ValidationConfig:
    """Physics settings and tolerances of :func:`~afford_sim.validation.settle.validate_pose`.

    Attributes
    ----------
    timestep_s : float
        MuJoCo integration step, seconds.
    elliptic_cones : bool
        Use elliptic friction cones (``True``) rather than pyramidal ones.
    noslip_iterations : int
        Iterations of MuJoCo's no-slip solver, which removes the creep of soft contacts.
    noslip_max_contacts : int
        The no-slip solver runs only while the model has at most this many contacts; above it
        MuJoCo's own friction holds the object. The solver works on a dense square matrix of
        every constraint row (6 per contact here), so its cost grows with the square of the
        contacts: the library's hat rests on a table on 431 contacts (115 of its 339 pieces,
        4 each) and took 50-78 ms a step with it against 1.1-1.8 ms without, 34 s of the
        demo's 55. The creep it removes shrinks as the load spreads over more contacts:
        held 2 s on a table tilted 5 (15) deg without the solver, a box on 4 contacts drifts
        0.45 (1.32) mm, the laptop on 20 0.093 (0.28) mm, the book on 122 0.015 (0.044) mm,
        the hat on 431 0.004 (0.013) mm: about ``20 mm * tan(tilt) / contacts``
        (``validation/physics_creep.py``). Above 64 contacts that is at most 0.16 mm
        on the steepest slope friction 0.5 holds, a sixth of ``max_hold_translation_m``.
        0 turns the solver off everywhere; a large number keeps it everywhere.
    friction : tuple of 3 float
        Sliding (dimensionless), torsional (m) and rolling (m) friction of every geom; MuJoCo
        takes the larger of the two geoms in contact. 0.5 is wood or ceramic on wood. Contacts
        use ``condim=6`` so the torsional and rolling terms act: without rolling friction a mug
        swings on its hook for ever.
    density_kg_m3 : float
        Object density used when the caller gives none, kg/m^3 (500: light wood).
    clearance_m : float
        Height above the (freed) predicted pose at which the object is released, metres.
    max_penetration_m : float
        A predicted pose deeper than this inside a closed solid (a convex scene piece) is
        ``"penetrating"`` and is not simulated; a pose deeper than this in a scanned surface is
        lifted out (``max_release_lift_m``). Metres.
    max_release_lift_m : float
        Largest lift along world +z that may free a predicted pose from a scanned surface
        (height-field patches, open scan meshes) before the release; a pose still inside after
        it is ``"penetrating"``. Metres (3 cm: a scan's noise and a detector's error, not a
        pose inside a thing).
    max_solid_lift_m : float
        Largest lift along +z that may free a predicted pose from a *closed solid* (a convex
        scene piece) before the release, metres (6 mm: the scan noise a detector's pose inherits;
        a pose 1 cm inside a table stays ``"penetrating"``). Deviation from the issue's letter
        ("inside a closed solid" is penetrating): a shallow contact is not "inside".
    settle_time_s : float
        Longest settle phase, seconds; the phase ends early once the object is at rest.
    settle_min_time_s : float
        Shortest settle phase, seconds (the drop through ``clearance_m`` takes about 0.03 s).
    settle_window_s : float
        How long the velocities must stay under the tolerances to count as at rest, seconds.
    settle_check_interval_s : float
        The settle phase checks the velocities every this many seconds of simulated time.
    settle_qvel_tol_lin_m_s : float
        Linear speed under which the object is at rest, m/s.
    settle_qvel_tol_ang_rad_s : float
        Angular speed under which the object is at rest, rad/s.
    max_settle_translation_m : float
        Largest distance of the settled pose from the *predicted* pose (not the lifted one),
        metres: in the support plane, plus the vertical offset beyond what the release lift
        and ``max_settle_drop_m`` allow.
    max_settle_drop_m : float
        How far below the predicted height the object may come to rest without it counting as
        an error, metres (1.5 cm: a depth sensor's noise, 2-10 mm, plus the 3 mm a training
        example hovers above its support; the detector's pose is only as high as the scan's
        points). A pose predicted higher than this in mid-air still fails.
    max_settle_rotation_rad : float
        Largest rotation of the settled pose from the predicted pose, radians (5 degrees).
    hang_settle_time_s : float
        Longest settle phase of a Hang, seconds (a bag on a hook swings for a while: a
        handbag's 30 cm pendulum, released a little off its balance, still swung after 4 s,
        which left 4 of 33 right Hang detections of ``validation/room_physics.py`` unstable;
        8 s; the settle ends as soon as the object rests, so it costs only the swinging ones).
    max_hang_settle_translation_m : float
        A Hang's largest settled distance from the predicted pose, metres (3 cm: it slides
        along the hook's arm to the saddle; the ground truth's ``hang_reach_m`` too). It must
        still hang on the same hook (the support) and hold still.
    max_hang_settle_rotation_rad : float
        A Hang's largest settled rotation from the predicted pose, radians (15 degrees: it
        swings into balance under the hook).
    hold_time_s : float
        Length of the hold phase after settling, seconds.
    max_hold_translation_m : float
        Largest drift of the object during the hold phase, metres.
    max_hold_rotation_rad : float
        Largest rotation during the hold phase, radians (2 degrees).
    hold_early_exit : bool
        End the hold before ``hold_time_s`` once the object provably holds still
        (:func:`~afford_sim.validation.protocol.hold`): after ``hold_min_time_s``, at the end of
        a ``hold_window_s`` window in which it moved no faster than in the window before (or
        below the simulator's jitter, 1 nm and 1e-8 rad per window), its speeds are within the
        settle tolerances and its drift so far plus the last window's motion repeated over the
        rest of the hold stays within ``hold_exit_fraction`` of the ``max_hold_*`` limits. Ours
        (2026-12-18): a stable check's hold was 85-91 % of its simulated time (the demos'
        ``settle_time_s``). ``False`` steps the whole hold, as before.
    hold_min_time_s : float
        Shortest hold before an early exit, seconds (0.3).
    hold_window_s : float
        Window over which the hold's motion is measured for an early exit, seconds (0.1).
    hold_exit_fraction : float
        Share of the hold limits the extrapolated drift must stay within for an early exit
        (0.25, dimensionless).
    max_final_speed_m_s : float
        Largest linear speed of the object at the end of the hold, m/s (3 mm/s).
    support_force_ratio_range : tuple of 2 float
        Range of the upward component of the support's summed contact forces (normal and
        friction) at the end of the hold, as a multiple of the object's weight
        (dimensionless): the support must carry the object.
    com_footprint_margin_m : float
        Largest distance of the centre of mass, seen from above, outside the convex hull of the
        support's contact points at the end of the hold, metres.
    support_sample_step_m : float
        Place: spacing of the rays cast down over the object's footprint (its outline and its
        inside) to check that the support lies under all of it, metres
        (:func:`~afford_sim.validation.criteria.footprint_origins`).
    support_inset_m : float
        Place: the outline's rays start this far inside the footprint's outline, metres: an
        object whose edge is flush with a table's edge is on the table.
    max_support_gap_m : float
        Place: a ray counts as supported when it meets the scene at most this far below the
        object's lowest point (and its origin is this far above it), metres.
    max_unsupported_fraction : float
        Place: the largest share of the footprint's rays that may meet nothing (0: the whole
        footprint on a support, the ground truth's rule; dimensionless).
    max_fill_tilt_rad : float
        For Fill, the largest angle between the object's +z (its opening axis) and world +z,
        radians (30 degrees).
    fill_rim_band_m : float
        For Fill, the object's vertices within this distance below its top (object frame) are
        its rim; the opening is the rim's xy box (centre) and half its smaller side (radius),
        metres.
    rest_contact_band_m : float
        For Hang, a contact within this height of the object's lowest point, pushing it up, means
        the object stands on something instead of hanging, metres.
    rest_normal_min_z : float
        For Hang, a contact counts as standing on something when the vertical component of its
        unit normal (pushing on the object) is at least this (0.7: within 45 degrees of up).
    support_band_m : float
        When no support is given, the object's collision vertices within this height of its
        lowest one, at the predicted pose, are the points whose support is looked for straight
        below (Place, Fill), metres.
    support_inside_m : float
        Support inference: a lowest point inside a scene piece counts as resting on it when it
        lies at most this far below the piece's upper surface (a pose sunk into a table is on
        the table); deeper (inside a wall), the piece is not what lies below it. Metres.
    floor_prefix : str
        Part name of the floor: scene geoms named this or ``"<floor_prefix>/..."`` are the floor
        (the procedural scenes name the floor part ``"floor"``, its geoms ``"floor/<k>"``);
        matched by path segment, so a part ``"floorlamp_0"`` is not floor.
    max_speed_m_s : float
        Any body speed above this is a divergence (verdict ``"invalid"``), m/s.
    convex_volume_ratio : float
        An object whose volume is at least this fraction of its convex hull's is treated as
        convex and collides as that one hull; others are decomposed with CoACD.
    decomposition_threshold : float
        CoACD concavity threshold (dimensionless, relative to the object's size); lower gives
        more, tighter pieces.
    collision_tolerance_m : float
        How far a query object's collision hulls may reach outside its mesh, metres (0.001):
        CoACD's pieces are refined until they do not
        (:func:`~afford_sim.validation.rigid_body.collision_pieces`); 0 keeps CoACD's as they
        come.
    """

    timestep_s: float = 0.002
    elliptic_cones: bool = True
    noslip_iterations: int = 5
    noslip_max_contacts: int = 64
    friction: tuple[float, float, float] = (0.5, 0.005, 0.0005)
    density_kg_m3: float = 500.0
    clearance_m: float = 0.005
    max_penetration_m: float = 0.001
    max_release_lift_m: float = 0.03
    max_solid_lift_m: float = 0.006
    settle_time_s: float = 2.0
    settle_min_time_s: float = 0.1
    settle_window_s: float = 0.05
    settle_check_interval_s: float = 0.01
    settle_qvel_tol_lin_m_s: float = 1e-3
    settle_qvel_tol_ang_rad_s: float = 1e-2
    max_settle_translation_m: float = 0.005
    max_settle_drop_m: float = 0.015
    max_settle_rotation_rad: float = math.radians(5.0)
    hang_settle_time_s: float = 8.0
    max_hang_settle_translation_m: float = 0.03
    max_hang_settle_rotation_rad: float = math.radians(15.0)
    hold_time_s: float = 2.0
    max_hold_translation_m: float = 0.001
    max_hold_rotation_rad: float = math.radians(2.0)
    hold_early_exit: bool = True
    hold_min_time_s: float = 0.3
    hold_window_s: float = 0.1
    hold_exit_fraction: float = 0.25
    max_final_speed_m_s: float = 0.003
    support_force_ratio_range: tuple[float, float] = (0.8, 1.25)
    com_footprint_margin_m: float = 0.005
    support_sample_step_m: float = 0.02
    support_inset_m: float = 0.002
    max_support_gap_m: float = 0.01
    max_unsupported_fraction: float = 0.0
    max_fill_tilt_rad: float = math.radians(30.0)
    fill_rim_band_m: float = 0.005
    rest_contact_band_m: float = 0.003
    rest_normal_min_z: float = 0.7
    support_band_m: float = 0.003
    support_inside_m: float = 0.05
    floor_prefix: str = "floor"
    max_speed_m_s: float = 100.0
    convex_volume_ratio: float = 0.98
    decomposition_threshold: float = 0.05
    collision_tolerance_m: float = 0.001

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or isinstance(value, str):
                continue
            values = value if isinstance(value, tuple) else (value,)
            for v in values:
                if not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                    raise ConfigError(
                        f"ValidationConfig.{f.name}: expected a finite number >= 0, found "
                        f"{value!r}; use SI units (metres, seconds, radians)"
                    )
        if self.timestep_s <= 0:
            raise ConfigError(
                f"ValidationConfig.timestep_s: expected > 0 s, found {self.timestep_s}; "
                "0.002 s is a good default"
            )
        if self.settle_min_time_s > self.settle_time_s:
            raise ConfigError(
                f"ValidationConfig.settle_min_time_s ({self.settle_min_time_s} s) exceeds "
                f"settle_time_s ({self.settle_time_s} s); lower the first or raise the second"
            )
        if not (0 < self.hold_window_s <= self.hold_min_time_s <= self.hold_time_s
                and self.hold_exit_fraction <= 1):  # fmt: skip
            raise ConfigError(
                f"ValidationConfig: expected 0 < hold_window_s <= hold_min_time_s <= hold_time_s "
                f"and hold_exit_fraction <= 1, found {self.hold_window_s}, "
                f"{self.hold_min_time_s}, {self.hold_time_s} s and {self.hold_exit_fraction}; "
                "the defaults are 0.1, 0.3, 2.0 s and 0.25"
            )
        force_range = self.support_force_ratio_range
        if len(force_range) != 2 or force_range[0] > force_range[1]:
            raise ConfigError(
                f"ValidationConfig.support_force_ratio_range: expected (low, high) with low <= "
                f"high, found {self.support_force_ratio_range!r}; (0.8, 1.25) is the default"
            )
        if self.density_kg_m3 <= 0:
            raise ConfigError(
                f"ValidationConfig.density_kg_m3: expected > 0 kg/m^3, found "
                f"{self.density_kg_m3}; water is 1000"
            )

    def steps(self, seconds: float) -> int:
        """Return the number of steps nearest to ``seconds`` (at least 1)."""
        return max(1, round(seconds / self.timestep_s))
