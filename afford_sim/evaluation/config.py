"""Tolerances of the independent ground truth, in one frozen dataclass (house rule 10).

Every threshold :mod:`afford_sim.evaluation` uses to decide a label lives in
:class:`TruthConfig`; nothing in the package has a bare tolerance of its own.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from afford_sim.errors import ConfigError

__all__ = ["TruthConfig"]


@dataclass(frozen=True)
class TruthConfig:
    """Tolerances of the ground-truth labels (metres unless said otherwise).

    Attributes
    ----------
    height_tol_m : float
        A test point lies on a horizontal support when its height is within this of the
        support's (a scan point carries millimetres of depth noise), metres.
    support_lift_m : float
        The free cylinder above a support starts this far above it (so the support itself does
        not block), metres.
    cylinder_step_m : float
        Spacing of the sample points of a free cylinder along its axis and across its radius,
        metres.
    cylinder_angles : int
        Sample points per ring of a free cylinder.
    inside_margin_m : float
        A sample point blocks only when it lies deeper than this inside a scene solid (touching
        is not blocking), metres.
    hang_reach_m : float
        Hang: a test point within this distance of an annotated hook point can carry the loop
        of the object (the descriptor's anchor is the hook's saddle), metres.
    hang_inside_margin_m : float
        Hang: the depth that counts as cutting a solid, metres (0: the object's mesh may touch
        the arm, not cut it). Physics collides the object's pieces, which stand up to 1 mm
        (``ValidationConfig.collision_tolerance_m``) proud of the mesh, and tolerates 1 mm
        (``max_penetration_m``): what the truth lets through, physics does too. Until
        2026-12-17 this was 1 mm, which let through meshes cutting the arm by up to 1 mm,
        whose pieces then cut it by 1.2-2.4 mm ("penetrating").
    hang_lift_m : float
        Hang: an object that cuts a solid where it is placed counts as free when lifting it by
        at most this frees it, metres (6 mm, the physics check's ``max_solid_lift_m``: the
        release lifts it so).
    hang_drop_m : float
        Hang: lowered straight down by at most this, the object must meet the hook's arm before
        anything else (it is on the hook, or just above it with the arm in its loop), metres.
    hang_drop_step_m : float
        Step of that descent, metres (finer than ``inside_margin_m`` would be wasted work).
    fill_height_tol_m : float
        Fill: the object's bottom, put where the descriptor puts it relative to the test point
        (the anchor is the basin floor), lies within this height of the basin floor, metres.
    sit_height_tol_m : float
        Sit: height tolerance of a test point on a seat, metres.
    sit_edge_margin_m : float
        Sit: smallest distance of the seat contact point from the seat's edges, metres.
    sit_clear_radius_m : float
        Sit: radius of the cylinder above the seat that must be free (the torso), metres.
    sit_clear_height_m : float
        Sit: height of that cylinder, metres.
    plane_inlier_m : float
        Real scans: RANSAC inlier distance of the table plane, metres.
    plane_iterations : int
        Real scans: RANSAC hypotheses.
    coverage_cell_m : float
        Real scans: cell edge of the grid that decides whether a footprint disc is covered by
        observed support points, metres.
    min_coverage : float
        Real scans: smallest fraction of a footprint disc's cells holding a support point
        (unobserved cells, e.g. occlusion shadows, count as not supporting), in [0, 1].
    min_blocking_points : int
        Real scans: scene points inside the free cylinder that make it blocked (fewer are
        treated as sensor noise).
    top_band_m : float
        Real scans: points of an object within this of its highest point form its top face,
        metres.
    """

    height_tol_m: float = 0.015
    support_lift_m: float = 0.005
    cylinder_step_m: float = 0.01
    cylinder_angles: int = 16
    inside_margin_m: float = 0.002
    hang_reach_m: float = 0.03
    hang_inside_margin_m: float = 0.0
    hang_lift_m: float = 0.006
    hang_drop_m: float = 0.03
    hang_drop_step_m: float = 0.002
    fill_height_tol_m: float = 0.03
    sit_height_tol_m: float = 0.02
    sit_edge_margin_m: float = 0.10
    sit_clear_radius_m: float = 0.10
    sit_clear_height_m: float = 0.5
    plane_inlier_m: float = 0.01
    plane_iterations: int = 200
    coverage_cell_m: float = 0.01
    min_coverage: float = 0.7
    min_blocking_points: int = 3
    top_band_m: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "min_coverage":
                ok = 0.0 <= value <= 1.0
            elif f.name in ("inside_margin_m", "hang_inside_margin_m"):
                ok = value >= 0.0
            else:
                ok = value > 0
            if not ok:
                raise ConfigError(
                    f"TruthConfig.{f.name}: expected a positive value (min_coverage in [0, 1], "
                    f"inside_margin_m >= 0), found {value!r}"
                )
