"""A sitting adult, the query object of the Sit affordance.

The body is a union of capsules and ellipsoids sized like a 1.75 m adult (about 75 kg) in a
relaxed sitting pose: lower legs vertical, thighs horizontal, torso upright, hands on the thighs.
It faces +x. The **feet** rest on the floor at ``z = 0``, so the body stands on its own; the
underside of the buttocks is at the seat height ``SEAT_HEIGHT_M`` (0.45 m, a knee height), and
``parts["seat_contact"]`` is that point, the one that must meet a seat.
"""

from __future__ import annotations

from afford_sim.scenes.modelling.solids import (
    Solid,
    box,
    capsule,
    cylinder,
    ellipsoid,
    surface_point,
    union,
)
from afford_sim.scenes.objects.parts import ObjectGeometry, box_part, finalize, point_part

__all__ = ["SEAT_HEIGHT_M", "build_human_sitting"]

SEAT_HEIGHT_M = 0.45
"""Height of the buttocks' underside above the soles of the feet, metres."""

_HIP_X = -0.44
"""Forward position (x) of the hip joints and the buttocks, metres; the knees are at x = 0."""


def _hull(solids: list[Solid]) -> Solid:
    return Solid.batch_hull(solids)


def build_human_sitting() -> ObjectGeometry:
    """Sitting adult: 0.76 m deep, 0.52 m wide, 1.32 m tall (bbox diagonal ~1.6 m), feet at z=0."""
    seg = 16
    limbs: list[Solid] = []
    for s in (-1.0, 1.0):
        y = 0.1 * s
        limbs += [
            box((0.25, 0.1, 0.07), (0.06, y, 0.035)),
            capsule((0.0, y, 0.09), (0.0, y, 0.47), 0.045, 0.055, seg),
            capsule((0.0, y, 0.5), (_HIP_X + 0.02, y, SEAT_HEIGHT_M + 0.075), 0.06, 0.075, seg),
            capsule((_HIP_X, 0.2 * s, 0.97), (-0.36, 0.22 * s, 0.7), 0.045, 0.04, seg),
            capsule((-0.36, 0.22 * s, 0.7), (-0.15, 0.17 * s, 0.625), 0.035, 0.03, seg),
            ellipsoid((0.055, 0.028, 0.025), (-0.09, 0.16 * s, 0.605), seg),
        ]
    pelvis = ellipsoid((0.13, 0.18, 0.1), (_HIP_X, 0.0, SEAT_HEIGHT_M + 0.1), seg)
    torso = _hull(
        [
            ellipsoid((0.11, 0.16, 0.08), (_HIP_X - 0.01, 0.0, 0.66), seg),
            ellipsoid((0.12, 0.2, 0.09), (_HIP_X - 0.01, 0.0, 0.95), seg),
        ]
    )
    neck = cylinder(0.05, (_HIP_X, 0.0, 1.0), (_HIP_X + 0.01, 0.0, 1.12), segments=seg)
    head = ellipsoid((0.1, 0.085, 0.115), (_HIP_X + 0.02, 0.0, 1.2), seg)
    solid = union([*limbs, pelvis, torso, neck, head])
    parts = {
        "seat_contact": point_part((_HIP_X, 0.0, SEAT_HEIGHT_M), (0.0, 0.0, -1.0)),
        "feet": box_part((-0.065, -0.15, 0.0), (0.185, 0.15, 0.07)),
        "lap": point_part(surface_point(solid, (-0.2, 0.1, 1.0), (-0.2, 0.1, 0.3))),
        "back": point_part(
            surface_point(solid, (-1.0, 0.0, 0.85), (0.0, 0.0, 0.85)), (-1.0, 0.0, 0.0)
        ),
        "head_top": point_part(surface_point(solid, (-0.42, 0.0, 2.0), (-0.42, 0.0, 1.0))),
    }
    return finalize(solid, parts)
