"""Kitchen utensils and appliances: cutlery, spatula, sponge, toaster, coffee maker.

Cutlery lies flat (as it rests on a table), along +x from handle to head. Thin parts are at
least 2 mm thick so collision and convex decomposition stay well posed.
"""

from __future__ import annotations

import numpy as np

from afford_sim.scenes.modelling.sections import extrude, revolve, rounded_rectangle
from afford_sim.scenes.modelling.solids import (
    box,
    convex_hull,
    cylinder,
    difference,
    ellipsoid,
    union,
)
from afford_sim.scenes.objects.parts import ObjectGeometry, box_part, finalize, point_part

__all__ = [
    "build_coffee_maker",
    "build_fork",
    "build_knife",
    "build_spatula",
    "build_sponge",
    "build_spoon",
    "build_toaster",
]


def _slab(x0: float, x1: float, w0: float, w1: float, z0: float, z1: float) -> np.ndarray:
    """Return the corners of a bar from ``x0`` (width ``w0``, base ``z0``) to ``x1``."""
    t = 0.0025
    return np.array(
        [
            [x, s * w / 2, z + dz]
            for x, w, z in ((x0, w0, z0), (x1, w1, z1))
            for s in (-1, 1)
            for dz in (0.0, t)
        ]
    )


def _rounded_end(x: float, w: float, z: float) -> np.ndarray:
    """Points of a rounded handle end centred at ``x`` (semicircle of diameter ``w``)."""
    a = np.linspace(np.pi / 2, 3 * np.pi / 2, 7)
    ring = np.column_stack([x + w / 2 * np.cos(a), w / 2 * np.sin(a)])
    return np.concatenate(
        [np.column_stack([ring, np.full(7, z)]), np.column_stack([ring, np.full(7, z + 0.0025)])]
    )


def build_fork() -> ObjectGeometry:
    """Table fork: 0.19 m long, 0.025 m wide head with four tines, 2.5 mm stock."""
    handle = convex_hull(
        np.concatenate(
            [_rounded_end(0.007, 0.014, 0.0), _slab(0.007, 0.125, 0.014, 0.007, 0.0, 0.0)]
        )
    )
    neck = convex_hull(_slab(0.12, 0.145, 0.007, 0.024, 0.0, 0.0))
    head = box((0.047, 0.025, 0.0025), (0.1665, 0.0, 0.00125))
    slots = [box((0.04, 0.0026, 0.01), (0.176, y, 0.0)) for y in (-0.0065, 0.0, 0.0065)]
    solid = difference(union([handle, neck, head]), slots)
    parts = {
        "handle": box_part((0.0, -0.007, 0.0), (0.12, 0.007, 0.0025)),
        "tines": box_part((0.156, -0.0125, 0.0), (0.19, 0.0125, 0.0025)),
    }
    return finalize(solid, parts)


def build_knife() -> ObjectGeometry:
    """Table/kitchen knife: 0.24 m long, 0.1 m handle (0.014 m thick), 2 mm blade."""
    handle = extrude([rounded_rectangle((0.1, 0.02), 0.009)], 0.014, offset=0.007)
    handle = handle.translate((0.05, 0.0, 0.0))
    edge_x = np.linspace(0.1, 0.24, 8)
    edge_y = -0.011 + 0.011 * ((edge_x - 0.1) / 0.14) ** 2
    blade_outline = np.concatenate(
        [[[0.095, 0.008], [0.095, -0.011]], np.column_stack([edge_x, edge_y]), [[0.2, 0.008]]]
    )
    blade = extrude([blade_outline], 0.002, offset=0.007)
    parts = {
        "handle": box_part((0.0, -0.01, 0.0), (0.1, 0.01, 0.014)),
        "blade": box_part((0.1, -0.011, 0.006), (0.24, 0.008, 0.008)),
    }
    return finalize(union([handle, blade]), parts)


def build_spoon() -> ObjectGeometry:
    """Table spoon: 0.18 m long, 0.04 m bowl 9 mm deep; rests on bowl and handle end."""
    handle = convex_hull(
        np.concatenate(
            [_rounded_end(0.006, 0.012, 0.0), _slab(0.006, 0.128, 0.012, 0.006, 0.0, 0.009)]
        )
    )
    outer = ellipsoid((0.028, 0.02, 0.012), (0.152, 0.0, 0.012), 24)
    inner = ellipsoid((0.0255, 0.0175, 0.0105), (0.152, 0.0, 0.0135), 24)
    bowl = difference(outer, [inner]).trim_by_plane((0.0, 0.0, -1.0), -0.0115)
    solid = union([handle, bowl])
    parts = {
        "handle": box_part((0.0, -0.006, 0.0), (0.125, 0.006, 0.0115)),
        "bowl": point_part((0.152, 0.0, 0.0015 + 0.0015)),
    }
    return finalize(solid, parts)


def build_spatula() -> ObjectGeometry:
    """Slotted kitchen turner: 0.32 m long, 0.1 x 0.075 m blade, 0.012 m thick handle."""
    handle = extrude([rounded_rectangle((0.17, 0.025), 0.011)], 0.012, offset=0.006)
    handle = handle.translate((0.085, 0.0, 0.0))
    neck = convex_hull(np.concatenate([_slab(0.16, 0.23, 0.016, 0.03, 0.0095, 0.0)]))
    blade = extrude([rounded_rectangle((0.1, 0.075), 0.008)], 0.003, offset=0.0015)
    blade = blade.translate((0.27, 0.0, 0.0))
    slots = [box((0.06, 0.007, 0.02), (0.275, y, 0.0)) for y in (-0.02, 0.0, 0.02)]
    solid = union([handle, neck, difference(blade, slots)])
    parts = {
        "handle": box_part((0.0, -0.0125, 0.0), (0.17, 0.0125, 0.012)),
        "blade": box_part((0.22, -0.0375, 0.0), (0.32, 0.0375, 0.003)),
    }
    return finalize(solid, parts)


def build_sponge() -> ObjectGeometry:
    """Kitchen sponge: 0.11 x 0.072 x 0.03 m with a 7 mm scouring pad on top."""
    foam = box((0.11, 0.072, 0.023), (0.0, 0.0, 0.0115))
    pad = box((0.108, 0.07, 0.0075), (0.0, 0.0, 0.02625))
    return finalize(union([foam, pad]), {"pad": point_part((0.0, 0.0, 0.03))})


def build_toaster() -> ObjectGeometry:
    """Two-slot toaster: 0.28 x 0.17 x 0.19 m, slots 0.13 m deep, lever on the +x end."""
    body = extrude([rounded_rectangle((0.28, 0.17), 0.035)], 0.19, offset=0.095)
    slots = [box((0.22, 0.032, 0.14), (0.0, y, 0.19 - 0.065)) for y in (-0.037, 0.037)]
    lever = box((0.025, 0.03, 0.015), (0.15, 0.0, 0.14))
    knob = cylinder(0.012, (0.14, 0.0, 0.06), (0.152, 0.0, 0.06))
    solid = union([difference(body, slots), lever, knob])
    parts = {
        "slot": box_part((-0.11, -0.053, 0.06), (0.11, -0.021, 0.19)),
        "lever": box_part((0.14, -0.015, 0.1325), (0.1625, 0.015, 0.1475)),
    }
    return finalize(solid, parts)


def build_coffee_maker() -> ObjectGeometry:
    """Drip coffee maker: 0.21 x 0.26 x 0.36 m, water tower at the back, carafe on the plate."""
    plate = box((0.21, 0.26, 0.03), (0.0, 0.0, 0.015))
    tower = box((0.21, 0.1, 0.32), (0.0, 0.08, 0.19))
    hood = box((0.21, 0.24, 0.08), (0.0, 0.01, 0.32))
    basket = cylinder(0.06, (0.0, -0.04, 0.31), (0.0, -0.04, 0.23), radius_end=0.04, segments=24)
    jug = np.array(
        [
            [0.0, 0.025],
            [0.06, 0.025],
            [0.068, 0.09],
            [0.06, 0.15],
            [0.045, 0.17],
            [0.045, 0.185],
            [0.0, 0.185],
        ]
    )
    carafe = revolve(jug, 32).translate((0.0, -0.045, 0.0))
    carafe_handle = box((0.03, 0.02, 0.11), (0.0, -0.118, 0.1))
    hood = hood.translate((0.0, 0.0, 0.02))
    solid = union([plate, tower, hood, basket, carafe, carafe_handle])
    parts = {
        "carafe": box_part((-0.068, -0.113, 0.03), (0.068, 0.023, 0.185)),
        "top": point_part((0.0, 0.01, 0.38)),
    }
    return finalize(solid, parts)
