"""Fruit and groceries at real sizes (the YCB set where it has the item).

Fruit are solids of revolution with a small flat spot (1 mm) where they rest, so they do not
roll forever in a physics check; groceries are boxes, cans and bottles, closed and watertight.
Dimensions follow the YCB object set (Calli et al. 2015) for the cracker box, pudding box,
potted-meat (spam) can, coffee can, mustard and bleach bottles.
"""

from __future__ import annotations

import numpy as np

from afford_sim.scenes.modelling.sections import extrude, revolve, rounded_rectangle
from afford_sim.scenes.modelling.solids import (
    Solid,
    box,
    capsule,
    convex_hull,
    cylinder,
    difference,
    ellipsoid,
    union,
)
from afford_sim.scenes.objects.parts import (
    ObjectGeometry,
    box_part,
    finalize,
    opening_part,
    point_part,
)

__all__ = [
    "build_apple",
    "build_banana",
    "build_bleach",
    "build_coffee_can",
    "build_crackers_box",
    "build_detergent",
    "build_lemon",
    "build_mustard_bottle",
    "build_orange",
    "build_pear",
    "build_pudding_box",
    "build_spam_can",
    "build_wine_bottle",
]

_REST_FLAT = 0.001
"""Depth of the flat spot cut under round fruit, metres."""


def _flatten(solid: Solid, depth: float = _REST_FLAT) -> Solid:
    """Cut a flat resting spot ``depth`` deep off the bottom of a solid."""
    z_min = solid.bounding_box()[2]
    return solid.trim_by_plane((0.0, 0.0, 1.0), z_min + depth)


def _slab_ring(size_xy: tuple[float, float], radius: float, z: float) -> np.ndarray:
    """Rounded-rectangle outline lifted to height ``z`` ((n, 3) points)."""
    outline = rounded_rectangle(size_xy, radius)
    return np.column_stack([outline, np.full(len(outline), z)])


def build_apple() -> ObjectGeometry:
    """Apple: 0.076 m across, 0.078 m tall with its stem; rests on a ring around the calyx."""
    profile = np.array(
        [
            [0.0, 0.004],
            [0.01, 0.0015],
            [0.02, 0.0],
            [0.03, 0.006],
            [0.036, 0.018],
            [0.038, 0.032],
            [0.037, 0.046],
            [0.032, 0.06],
            [0.022, 0.068],
            [0.01, 0.067],
            [0.0, 0.062],
        ]
    )
    stem = cylinder(0.0022, (0.0, 0.0, 0.058), (0.004, 0.0, 0.078))
    solid = union([revolve(profile, 32), stem])
    return finalize(solid, {"stem": point_part((0.004, 0.0, 0.078))})


def build_orange() -> ObjectGeometry:
    """Orange: 0.075 m across, slightly oblate."""
    return finalize(_flatten(ellipsoid((0.0375, 0.0375, 0.0355))))


def build_lemon() -> ObjectGeometry:
    """Lemon lying on its side: 0.075 m long (x), 0.054 m across, pointed ends."""
    z = np.linspace(-0.0375, 0.0375, 15)
    r = 0.027 * np.clip(1 - (z / 0.0375) ** 2, 0, None) ** 0.65
    profile = np.column_stack([r, z])
    profile[0, 0] = profile[-1, 0] = 0.0
    solid = revolve(profile, 28).rotate((0.0, 90.0, 0.0))
    return finalize(_flatten(solid))


def build_pear() -> ObjectGeometry:
    """Pear: 0.07 m across the bulb, 0.115 m tall with its stem."""
    profile = np.array(
        [
            [0.0, 0.003],
            [0.015, 0.0],
            [0.028, 0.008],
            [0.034, 0.025],
            [0.032, 0.042],
            [0.024, 0.058],
            [0.017, 0.072],
            [0.014, 0.085],
            [0.01, 0.095],
            [0.0, 0.1],
        ]
    )
    stem = cylinder(0.002, (0.0, 0.0, 0.095), (-0.003, 0.0, 0.115))
    return finalize(union([revolve(profile, 32), stem]), {"stem": point_part((-0.003, 0, 0.115))})


def build_banana() -> ObjectGeometry:
    """Banana lying on its back: 0.19 m long (x), curved up at both ends, 0.036 m thick."""
    bend = 0.15
    phi = np.linspace(-0.62, 0.62, 9)
    centres = np.column_stack(
        [bend * np.sin(phi), np.zeros_like(phi), bend * (1 - np.cos(phi)) + 0.018]
    )
    radii = 0.006 + 0.012 * np.sqrt(np.clip(1 - (phi / 0.62) ** 2, 0, None))
    pieces = [
        capsule(centres[i], centres[i + 1], radii[i], radii[i + 1], 14) for i in range(len(phi) - 1)
    ]
    tip = centres[-1] + np.array([0.012, 0.0, 0.012])
    pieces.append(cylinder(0.004, centres[-1], tip, radius_end=0.0035, segments=8))
    solid = _flatten(union(pieces))
    return finalize(solid, {"stem": point_part(tip, (1.0, 0.0, 1.0))})


def build_crackers_box() -> ObjectGeometry:
    """Cracker box (YCB 003) standing up: 0.158 x 0.06 x 0.21 m."""
    return finalize(box((0.158, 0.06, 0.21), (0.0, 0.0, 0.105)))


def build_pudding_box() -> ObjectGeometry:
    """Pudding box (YCB 008) lying flat: 0.11 x 0.089 x 0.035 m."""
    return finalize(box((0.11, 0.089, 0.035), (0.0, 0.0, 0.0175)))


def build_spam_can() -> ObjectGeometry:
    """Potted-meat (spam) can: rounded 0.1 x 0.057 m tin, 0.083 m tall, lid step."""
    body = extrude([rounded_rectangle((0.1, 0.057), 0.014)], 0.076, offset=0.038)
    lid = extrude([rounded_rectangle((0.096, 0.053), 0.012)], 0.008, offset=0.079)
    return finalize(union([body, lid]), {"lid": point_part((0.0, 0.0, 0.083))})


def build_coffee_can() -> ObjectGeometry:
    """Coffee can (YCB 002): 0.102 m across, 0.139 m tall, rolled rims."""
    profile = np.array(
        [
            [0.0, 0.0],
            [0.0505, 0.0],
            [0.0515, 0.003],
            [0.0505, 0.006],
            [0.0505, 0.133],
            [0.0515, 0.136],
            [0.0505, 0.139],
            [0.0, 0.139],
        ]
    )
    return finalize(revolve(profile), {"lid": point_part((0.0, 0.0, 0.139))})


def build_mustard_bottle() -> ObjectGeometry:
    """Mustard squeeze bottle (YCB 006): 0.095 x 0.058 x 0.19 m with a nozzle cap."""
    body = convex_hull(
        np.concatenate(
            [
                _slab_ring((0.088, 0.054), 0.024, 0.0),
                _slab_ring((0.095, 0.058), 0.026, 0.12),
                _slab_ring((0.05, 0.036), 0.016, 0.157),
            ]
        )
    )
    cap = cylinder(0.016, (0.0, 0.0, 0.15), (0.0, 0.0, 0.175), segments=24)
    nozzle = cylinder(0.008, (0.0, 0.0, 0.174), (0.0, 0.0, 0.19), radius_end=0.003, segments=16)
    solid = union([body, cap, nozzle])
    return finalize(solid, {"cap": point_part((0.0, 0.0, 0.19))})


def build_wine_bottle() -> ObjectGeometry:
    """750 ml wine bottle: 0.075 m across, 0.30 m tall, corked (closed)."""
    profile = np.array(
        [
            [0.0, 0.0],
            [0.035, 0.0],
            [0.0375, 0.003],
            [0.0375, 0.2],
            [0.033, 0.225],
            [0.02, 0.245],
            [0.0145, 0.26],
            [0.0145, 0.29],
            [0.0155, 0.292],
            [0.0155, 0.3],
            [0.0, 0.3],
        ]
    )
    solid = revolve(profile, 32)
    return finalize(solid, {"neck": box_part((-0.0155, -0.0155, 0.25), (0.0155, 0.0155, 0.3))})


def build_bleach() -> ObjectGeometry:
    """Bleach cleanser bottle (YCB 021): 0.098 x 0.065 x 0.25 m with a screw cap."""
    body = convex_hull(
        np.concatenate(
            [
                _slab_ring((0.098, 0.065), 0.025, 0.0),
                _slab_ring((0.098, 0.065), 0.025, 0.17),
                _slab_ring((0.05, 0.04), 0.016, 0.208),
            ]
        )
    )
    neck = cylinder(0.016, (0.0, 0.0, 0.2), (0.0, 0.0, 0.226), segments=20)
    cap = cylinder(0.02, (0.0, 0.0, 0.222), (0.0, 0.0, 0.25), segments=24)
    return finalize(union([body, neck, cap]), {"cap": point_part((0.0, 0.0, 0.25))})


def build_detergent() -> ObjectGeometry:
    """Laundry detergent jug: 0.18 x 0.11 x 0.27 m, moulded grip handle, cap to one side."""
    body = convex_hull(
        np.concatenate(
            [
                _slab_ring((0.18, 0.11), 0.03, 0.0),
                _slab_ring((0.18, 0.11), 0.03, 0.2),
                _slab_ring((0.15, 0.08), 0.02, 0.24),
            ]
        )
    )
    slot = box((0.045, 0.2, 0.075), (0.045, 0.0, 0.175))
    neck = cylinder(0.022, (-0.045, 0.0, 0.23), (-0.045, 0.0, 0.27), segments=24)
    solid = union([difference(body, [slot]), neck])
    parts = {
        "handle": box_part((0.0675, -0.04, 0.13), (0.09, 0.04, 0.24)),
        "handle_hole": opening_part((0.045, 0.0, 0.175), (0.0, 1.0, 0.0), 0.019),
        "cap": point_part((-0.045, 0.0, 0.27)),
    }
    return finalize(solid, parts)
