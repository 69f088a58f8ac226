"""What "at rest as predicted" and "doing the affordance" mean, in numbers shared by every engine.

After the hold phase of :func:`~afford_sim.validation.protocol.check_pose`, an object is
stable only when the conditions that simulation benchmarks of placement converged on all hold
(each with a named tolerance of :class:`~afford_sim.validation.config.ValidationConfig`):

- **at rest**: its linear speed at the end of the hold is under ``max_final_speed_m_s``;
- **carried**: the contact forces its support exerts on it (and any other piece under its base:
  a book across two counter tops that meet at one height) add up to an upward force of about
  its weight (``support_force_ratio_range`` times ``m g``). The whole contact force counts,
  normal and friction: where cells of a height field or pieces of a scan meet, an object at
  rest also touches their side walls, whose near-horizontal normals carry part of the weight
  through friction (measured: normal forces summing to 0.5-1.7 times the weight of a box at
  rest on a Kinect table patch, in both engines); an object leaning on something else than its
  support, or not at rest, still fails;
- **balanced**: its centre of mass lies over the support's footprint, the convex hull of the
  support's contact points seen from above, within ``com_footprint_margin_m``; a hanging
  object is balanced when its centre of mass hangs below the highest contact that pushes it up
  (it may lean on the wall behind its hook, which then holds it away from the point under the
  hook: a saucepan hung by its handle against a wall);

- **on its support** (Place): the support lies under the object's whole footprint, the convex
  hull of its collision vertices seen from above (those not hanging below the support's
  surface, the plane through its contacts that push up, :func:`support_plane`): the engine
  casts rays down from every ``support_sample_step_m`` of the outline (taken
  ``support_inset_m`` inside it) and of the inside, and each must meet the scene within
  ``max_support_gap_m`` of that surface (:func:`footprint_origins`,
  :func:`unsupported_fraction`). A bowl whose centre of mass
  is on a counter but whose rim hangs 5 cm over the sink is at rest and balanced, yet not
  placed: a nudge puts it in the sink. This is the generated rooms' ground truth rule
  (:mod:`afford_sim.evaluation.truth`: the footprint on the support polygon) measured on the
  simulated scene instead of its annotations, so it holds on scans (height-field patches) as
  on rooms;

and then the affordance's own criterion (:func:`affordance_failure`): touching its support and
not the floor; Hang: not standing on anything below; Fill: the opening within
``max_fill_tilt_rad`` of up, and under a known source (a tap outlet above the opening, within
its radius; :func:`fill_opening`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from afford_sim._typing import Array, Points3, Pose, Vector3
from afford_sim.geometry.convex2d import grid_in_convex, outline_samples
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.support import in_part, part_of

__all__ = [
    "GRAVITY_M_S2",
    "ContactForce",
    "FillOpening",
    "Stability",
    "affordance_failure",
    "carries",
    "fill_opening",
    "fill_source_failure",
    "footprint_distance",
    "footprint_origins",
    "measure_stability",
    "stability_failure",
    "support_plane",
    "unsupported_fraction",
]

GRAVITY_M_S2 = 9.81
"""Gravity of both engines' worlds (``-z``), m/s^2."""

_PLANE_SPAN_M = 1e-3
"""Contacts whose spread across their narrowest direction is under this (RMS, metres) lie on a
line: no plane is fitted through them."""
_COLLINEAR_EPS_M2 = 1e-12
"""Twice a triangle's area under which hull points are collinear, m^2 (numerical only)."""


@dataclass(frozen=True)
class ContactForce:
    """One contact of the object with a scene geom, as an engine reports it.

    Attributes
    ----------
    geom : str
        Scene geom name.
    position : (3,) float64
        Contact point, world frame, metres.
    force : (3,) float64
        Contact force (normal and friction) the scene exerts on the object at that point,
        world frame, newtons.
    """

    geom: str
    position: Vector3
    force: Vector3


@dataclass(frozen=True)
class Stability:
    """The measured stability conditions at the end of the hold.

    Attributes
    ----------
    final_speed_m_s : float
        Linear speed of the object, m/s.
    support_force_ratio : float
        Vertical component of the support's summed contact forces over the object's weight
        (1: it carries the whole weight; dimensionless).
    footprint_distance_m : float
        Distance of the centre of mass (seen from above) outside the convex hull of the
        support's contact points, metres (0 inside; ``inf`` without contacts).
    """

    final_speed_m_s: float
    support_force_ratio: float
    footprint_distance_m: float


def carries(geom: str, support: str, inferred: bool) -> bool:
    """Whether a touching scene geom belongs to the support (any geom when ``support`` is '')."""
    if not support:
        return True
    return part_of(geom) == support if inferred else in_part(geom, support)


def _hull_2d(points: Array) -> list[tuple[float, float]]:
    """Convex hull of (n, 2) points, counter-clockwise, no collinear points (monotone chain).

    Plain Python: a pose check has a handful of contacts, for which numpy's overhead is most
    of the cost.
    """
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return pts

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2:
                a, b = out[-2], out[-1]
                cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
                if cross > _COLLINEAR_EPS_M2:
                    break
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return lower[:-1] + upper[:-1]


def footprint_distance(point_xy: Array, contacts_xy: Array) -> float:
    """Distance of a point outside the convex hull of contact points, in the xy plane.

    Parameters
    ----------
    point_xy : (2,) float64
        The point seen from above (the centre of mass), metres.
    contacts_xy : (n, 2) float64
        Contact points seen from above, metres.

    Returns
    -------
    distance_m : float
        0 when the point is inside the hull (or on it); otherwise the distance to it (to the
        segment or the point when the contacts are collinear or one); ``inf`` when ``n = 0``.
    """
    px, py = (float(v) for v in np.asarray(point_xy, dtype=np.float64)[:2])
    hull = _hull_2d(np.asarray(contacts_xy, dtype=np.float64).reshape(-1, 2))
    if len(hull) == 0:
        return float("inf")
    if len(hull) == 1:
        return math.hypot(px - hull[0][0], py - hull[0][1])
    edges = list(zip(hull, hull[1:] + hull[:1], strict=True))
    if len(hull) >= 3 and all(  # left of every counter-clockwise edge
        (bx - ax) * (py - ay) - (by - ay) * (px - ax) >= 0.0 for (ax, ay), (bx, by) in edges
    ):
        return 0.0
    best = float("inf")
    for (ax, ay), (bx, by) in edges:
        ex, ey = bx - ax, by - ay
        t = min(1.0, max(0.0, ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)))
        best = min(best, math.hypot(px - ax - t * ex, py - ay - t * ey))
    return best


def support_plane(contacts_world: Array) -> tuple[float, float, float]:
    """Plane ``z = a x + b y + c`` of the support under an object, from its contacts.

    Parameters
    ----------
    contacts_world : (k, 3) float64
        The contact points that push the object up, world frame, metres.

    Returns
    -------
    a, b, c : float
        The least-squares plane through them when they span an area (three or more, not on a
        line); through a line of contacts, the plane tilted along it and level across it (a
        box on a slope may rest on two); the level plane at their highest (``a = b = 0``) for
        one spot or a fit steeper than 30 degrees. ``c`` is NaN when ``k = 0``.
    """
    pts = np.asarray(contacts_world, dtype=np.float64).reshape(-1, 3)
    if not len(pts):
        return 0.0, 0.0, float("nan")
    level = (0.0, 0.0, float(pts[:, 2].max()))
    mean = pts[:, :2].mean(axis=0)
    centred = pts[:, :2] - mean
    _, spread, axes = np.linalg.svd(centred, full_matrices=False)
    span = _PLANE_SPAN_M * np.sqrt(len(pts))
    if spread[0] < span:
        return level  # one spot
    if spread[-1] < span:  # on a line (a box on a slope may rest on two contacts): tilted along
        u = axes[0]  # it, level across it
        (c0, slope), *_ = np.linalg.lstsq(np.column_stack([np.ones(len(pts)), centred @ u]),
                                          pts[:, 2], rcond=None)  # fmt: skip
        a, b = slope * u
        c = c0 - a * mean[0] - b * mean[1]
    else:
        design = np.column_stack([pts[:, 0], pts[:, 1], np.ones(len(pts))])
        (a, b, c), *_ = np.linalg.lstsq(design, pts[:, 2], rcond=None)
    if math.hypot(a, b) > math.tan(math.radians(30.0)):
        return level
    return float(a), float(b), float(c)


def footprint_origins(
    points_world: Points3,
    config: ValidationConfig,
    plane: tuple[float, float, float] | None = None,
) -> Points3:
    """Ray origins over an object's footprint, for the "on its support" condition.

    Parameters
    ----------
    points_world : (n, 3) float64
        The object's collision vertices at its final pose, world frame, metres.
    config : ValidationConfig
        Supplies ``support_sample_step_m``, ``support_inset_m`` and ``max_support_gap_m``.
    plane : (a, b, c), optional
        The support's surface ``z = a x + b y + c`` under the object (:func:`support_plane` of
        its contacts), world frame, metres; by default the level plane of its lowest vertex.
        Only the vertices at most ``max_support_gap_m`` below it make the footprint: a part that
        hangs down beside the support (an umbrella's crook hooked over a table's edge) is not
        over it, nor meant to be.

    Returns
    -------
    origins : (k, 3) float64
        Points of the footprint (the xy convex hull of those vertices): its hull vertices and
        its outline every ``support_sample_step_m``, each moved ``support_inset_m`` towards
        the hull's centroid, and a grid of the same step inside; each ``max_support_gap_m``
        above the plane (rays start above the base, so a support that the object sinks into a
        little is still met), world frame, metres.
    """
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    if plane is None or not math.isfinite(plane[2]):
        plane = (0.0, 0.0, float(pts[:, 2].min()))
    a, b, c = plane
    height = pts[:, 2] - (a * pts[:, 0] + b * pts[:, 1] + c)
    above = pts[height >= -config.max_support_gap_m]
    pts = above if len(above) else pts
    xy = pts[:, :2]
    step = max(config.support_sample_step_m, 1e-3)
    try:
        ring = xy[ConvexHull(xy).vertices]
    except QhullError:  # a flat or one-point footprint (a rod seen end-on): its extremes
        ring = xy[[int(np.argmin(xy[:, 0] + xy[:, 1])), int(np.argmax(xy[:, 0] + xy[:, 1]))]]
    centre = ring.mean(axis=0)
    edge = outline_samples(ring, step)
    radial = np.linalg.norm(edge - centre, axis=1)
    shrink = np.clip(1.0 - config.support_inset_m / np.maximum(radial, 1e-12), 0.0, 1.0)
    edge = centre + (edge - centre) * shrink[:, None]
    grid = grid_in_convex(ring, step)
    foot = np.concatenate([edge, grid])
    z = a * foot[:, 0] + b * foot[:, 1] + c + config.max_support_gap_m
    return np.column_stack([foot, z])


def unsupported_fraction(distances_m: Array, config: ValidationConfig) -> float:
    """Share of the footprint's rays that met no scene within ``max_support_gap_m`` of the base.

    Parameters
    ----------
    distances_m : (k,) float64
        Distance down from each origin of :func:`footprint_origins` to the scene, metres
        (``inf``: none within ``2 max_support_gap_m``).
    config : ValidationConfig
        Supplies ``max_support_gap_m``.

    Returns
    -------
    fraction : float
        In [0, 1]; 0 when the support lies under the whole footprint (and for no rays).
    """
    d = np.asarray(distances_m, dtype=np.float64)
    if not len(d):
        return 0.0
    return float(np.mean(~(d <= 2.0 * config.max_support_gap_m)))


def measure_stability(
    contacts: Sequence[ContactForce],
    com_world: Vector3,
    mass_kg: float,
    final_speed_m_s: float,
    support: str,
    inferred: bool,
    *,
    hanging: bool = False,
    base_z_m: float | None = None,
    base_band_m: float = 0.003,
) -> Stability:
    """Measure the stability conditions from the support's contacts (see the module docstring).

    Parameters
    ----------
    contacts : sequence of ContactForce
        Every object-scene contact at the end of the hold.
    com_world : (3,) float64
        Centre of mass of the object, world frame, metres.
    mass_kg : float
        Object mass, kilograms.
    final_speed_m_s : float
        Linear speed of the object, m/s.
    support : str
        Support part or geom name (``""``: any scene geom).
    inferred : bool
        Whether ``support`` is an inferred part name (matched by part).
    hanging : bool
        A Hang: balanced when the centre of mass hangs below the highest contact that pushes
        up (it may lean on a wall behind the hook); otherwise it must lie over the footprint.
    base_z_m : float, optional
        Height of the object's lowest point, world frame, metres. When given (a standing
        object), a contact within ``base_band_m`` above it that pushes the object up carries
        it too, whatever part it belongs to: a book across two counter tops that meet at the
        same height rests on both (the inferred support is the one under its lowest points).
    base_band_m : float
        See ``base_z_m``, metres.

    Returns
    -------
    stability : Stability
    """
    def under_base(c: ContactForce) -> bool:
        return base_z_m is not None and not hanging and c.force[2] > 0.0 \
            and float(c.position[2]) <= base_z_m + base_band_m  # fmt: skip

    carried = [c for c in contacts if carries(c.geom, support, inferred) or under_base(c)]
    pushing = [c for c in carried if float(np.linalg.norm(c.force)) > 0.0]
    force_z = float(sum(c.force[2] for c in pushing))
    xy = np.array([c.position[:2] for c in pushing]).reshape(-1, 2)
    lifting = [float(c.position[2]) for c in pushing if c.force[2] > 0.0]
    hangs = hanging and bool(lifting) and float(com_world[2]) < max(lifting)
    return Stability(
        final_speed_m_s=float(final_speed_m_s),
        support_force_ratio=force_z / (mass_kg * GRAVITY_M_S2),
        footprint_distance_m=0.0 if hangs else footprint_distance(np.asarray(com_world)[:2], xy),
    )


def stability_failure(stability: Stability, config: ValidationConfig) -> str:
    """Return why the object is not at rest on its support ('' when every condition holds)."""
    if not stability.final_speed_m_s <= config.max_final_speed_m_s:
        return (f"still moving at {stability.final_speed_m_s * 1e3:.2f} mm/s after the hold "
                f"(limit {config.max_final_speed_m_s * 1e3:.1f} mm/s)")  # fmt: skip
    lo, hi = config.support_force_ratio_range
    if not lo <= stability.support_force_ratio <= hi:
        return (f"its support pushes up with {stability.support_force_ratio:.2f} times its "
                f"weight (expected {lo:.2f} to {hi:.2f}): it is not carried by its support")
    if not stability.footprint_distance_m <= config.com_footprint_margin_m:
        return (f"its centre of mass is {stability.footprint_distance_m * 1e3:.1f} mm outside "
                f"the footprint of its support's contacts (margin "
                f"{config.com_footprint_margin_m * 1e3:.1f} mm)")  # fmt: skip
    return ""


@dataclass(frozen=True)
class FillOpening:
    """The opening of a container, in its object frame (the opening axis is object +z).

    Attributes
    ----------
    centre_object : (3,) float64
        Centre of the opening: the middle of the top rim's xy box at the top height, object
        frame, metres.
    radius_m : float
        Half the smaller xy extent of the rim, metres.
    """

    centre_object: Vector3
    radius_m: float


def fill_opening(points_object: Points3, config: ValidationConfig) -> FillOpening:
    """Estimate a container's opening from its collision vertices.

    Parameters
    ----------
    points_object : (n, 3) float64
        Vertices of the object, object frame (opening along +z), metres.
    config : ValidationConfig
        Supplies ``fill_rim_band_m``: vertices this close below the top are the rim.

    Returns
    -------
    opening : FillOpening
    """
    z = points_object[:, 2]
    rim = points_object[z >= z.max() - config.fill_rim_band_m]
    lo, hi = rim[:, :2].min(axis=0), rim[:, :2].max(axis=0)
    centre = np.array([*(0.5 * (lo + hi)), float(z.max())])
    return FillOpening(centre, 0.5 * float(np.min(hi - lo)))


def fill_source_failure(
    opening: FillOpening, T_world_object: Pose, sources_world: Points3
) -> str:
    """Return why no source fills the opening at this pose ('' when one is above it).

    A source (a tap outlet) fills the container when it lies above the opening's centre and
    within the opening's radius of it seen from above.

    Parameters
    ----------
    opening : FillOpening
        The container's opening.
    T_world_object : (4, 4) float64
        The container's pose.
    sources_world : (k, 3) float64
        Source points, world frame, metres (``k >= 1``).
    """
    centre = T_world_object[:3, :3] @ opening.centre_object + T_world_object[:3, 3]
    horizontal = np.linalg.norm(sources_world[:, :2] - centre[:2], axis=1)
    above = sources_world[:, 2] > centre[2]
    if np.any(above & (horizontal <= opening.radius_m)):
        return ""
    k = int(np.argmin(np.where(above, horizontal, np.inf))) if np.any(above) else -1
    if k < 0:
        return "fill: no source (tap outlet) lies above the opening"
    return (f"fill: the nearest source above is {horizontal[k] * 1e3:.0f} mm to the side of the "
            f"opening's centre (radius {opening.radius_m * 1e3:.0f} mm): nothing pours in")


def affordance_failure(
    kind: str,
    contacts: tuple[str, ...],
    T_world_object: Pose,
    support: str,
    config: ValidationConfig,
    *,
    inferred: bool = False,
    standing_on: str = "",
) -> str:
    """Return why the affordance's contact criterion fails ('' when it holds).

    ``support`` is a part or geom name given by the caller (a geom carries it when it is that
    name or lies under it, ``"<support>/..."``; ``table_1`` does not match ``table_10/0``), or a
    part name when ``inferred`` (the geom's part must equal it); ``""``: any scene geom. Place
    and Fill must not touch the floor unless the support is the floor; Hang must not touch it
    at all, nor stand on anything (``standing_on``, the geom carrying it from below, or '').
    Fill's opening must be within ``max_fill_tilt_rad`` of up (its source is checked apart,
    :func:`fill_source_failure`).
    """
    carriers = [c for c in contacts if carries(c, support, inferred)]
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
    if kind == "hang" and standing_on:
        return f"hang: standing on {standing_on!r} below it, not hanging"
    return ""
