"""Hand tools and hardware.

Clamp, drill, hammer, nail, padlock, scissors, screwdriver, tape, tool box, wrench.

Long tools lie flat on the table as they come to rest, along +x from handle to working end.
Steel tools with wooden or plastic handles get an effective density in the object table.
"""

from __future__ import annotations

import numpy as np

from afford_sim.scenes.modelling.sections import arc_tube, extrude, rounded_rectangle
from afford_sim.scenes.modelling.solids import (
    box,
    convex_hull,
    cylinder,
    difference,
    sphere,
    tube,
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
    "build_clamps",
    "build_drill",
    "build_hammer",
    "build_nail",
    "build_padlock",
    "build_scissors",
    "build_screwdriver",
    "build_tape",
    "build_tool_box",
    "build_wrench",
]


def _circle(radius: float, centre: tuple[float, float] = (0.0, 0.0), n: int = 24) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)])


def build_clamps() -> ObjectGeometry:
    """F-clamp lying flat: 0.25 m steel bar, 0.09 m jaws, screw with a 0.026 m handle."""
    zc = 0.011  # the sliding jaw and the handle both touch the table
    bar = box((0.02, 0.25, 0.008), (0.0, 0.125, zc))
    fixed_jaw = box((0.09, 0.02, 0.022), (0.045, 0.24, zc))
    sliding_jaw = box((0.09, 0.022, 0.022), (0.045, 0.12, zc))
    screw = cylinder(0.005, (0.08, 0.05, zc), (0.08, 0.225, zc), segments=12)
    pad = cylinder(0.009, (0.08, 0.222, zc), (0.08, 0.23, zc), segments=12)
    handle = cylinder(0.011, (0.08, 0.0, zc), (0.08, 0.07, zc), segments=16)
    solid = union([bar, fixed_jaw, sliding_jaw, screw, pad, handle])
    parts = {
        "jaws": box_part((0.0, 0.131, 0.002), (0.09, 0.23, 0.02)),
        "handle": box_part((0.069, 0.0, 0.0), (0.091, 0.07, 0.022)),
    }
    return finalize(solid, parts)


def build_drill() -> ObjectGeometry:
    """Cordless drill standing on its battery: 0.19 x 0.075 x 0.2 m."""
    battery = box((0.085, 0.075, 0.05), (0.0, 0.0, 0.025))
    outline = rounded_rectangle((0.05, 0.036), 0.012)
    grip = convex_hull(
        np.concatenate(
            [
                np.column_stack([outline[:, 0] + x, outline[:, 1], np.full(len(outline), z)])
                for x, z in ((0.0, 0.045), (0.015, 0.145))
            ]
        )
    )
    motor = cylinder(0.032, (-0.05, 0.0, 0.165), (0.085, 0.0, 0.165), segments=24)
    chuck = cylinder(0.02, (0.085, 0.0, 0.165), (0.115, 0.0, 0.165), radius_end=0.015, segments=16)
    bit = cylinder(0.004, (0.115, 0.0, 0.165), (0.14, 0.0, 0.165), segments=8)
    trigger = box((0.012, 0.014, 0.025), (0.035, 0.0, 0.115))
    solid = union([battery, grip, motor, chuck, bit, trigger])
    parts = {
        "grip": box_part((-0.025, -0.018, 0.05), (0.04, 0.018, 0.135)),
        "bit_tip": point_part((0.14, 0.0, 0.165), (1.0, 0.0, 0.0)),
    }
    return finalize(solid, parts)


def build_hammer() -> ObjectGeometry:
    """Claw hammer lying on its side: 0.33 m handle, 0.12 m steel head (along y)."""
    zc = 0.014
    handle = cylinder(1.0, (0.0, 0.0, 0.0), (0.31, 0.0, 0.0), segments=16).scale(
        (1.0, 0.015, 0.011)
    )
    handle = handle.translate((0.0, 0.0, 0.011))  # rests on the table with the head
    cheek = box((0.03, 0.04, 0.028), (0.31, 0.0, zc))
    face = cylinder(0.014, (0.31, 0.0, zc), (0.31, 0.05, zc), segments=16)
    claw = convex_hull(
        np.array(
            [
                [0.295, -0.02, zc - 0.014],
                [0.325, -0.02, zc - 0.014],
                [0.295, -0.02, zc + 0.014],
                [0.325, -0.02, zc + 0.014],
                [0.3, -0.075, zc - 0.004],
                [0.32, -0.075, zc - 0.004],
                [0.3, -0.075, zc + 0.004],
                [0.32, -0.075, zc + 0.004],
            ]
        )
    )
    split = box((0.006, 0.04, 0.04), (0.31, -0.065, zc))
    solid = union([handle, cheek, face, difference(claw, [split])])
    parts = {
        "handle": box_part((0.0, -0.015, 0.0), (0.25, 0.015, 0.022)),
        "face": point_part((0.31, 0.05, zc), (0.0, 1.0, 0.0)),
    }
    return finalize(solid, parts)


def build_nail() -> ObjectGeometry:
    """75 mm common nail lying down: 3.4 mm shank, 9 mm head."""
    zc = 0.0045
    head = cylinder(0.0045, (0.0, 0.0, zc), (0.0013, 0.0, zc), segments=16)
    shank = cylinder(0.0017, (0.001, 0.0, zc), (0.066, 0.0, zc), segments=10)
    point = cylinder(0.0017, (0.066, 0.0, zc), (0.075, 0.0, zc), radius_end=0.0002, segments=10)
    return finalize(union([head, shank, point]), {"head": point_part((0.0, 0.0, zc), (-1, 0, 0))})


def build_padlock() -> ObjectGeometry:
    """40 mm padlock: 0.05 x 0.022 x 0.045 m body, steel shackle loop 0.03 m above it."""
    body = extrude([rounded_rectangle((0.05, 0.045), 0.006)], 0.022, plane="xz")
    body = body.translate((0.0, 0.0, 0.0225))
    wire, span, leg_top = 0.0035, 0.016, 0.06
    legs = [cylinder(wire, (s * span, 0.0, 0.04), (s * span, 0.0, leg_top)) for s in (-1, 1)]
    bow = arc_tube((0.0, 0.0, leg_top), span, wire, 0.0, 180.0, plane="xz", segments=32)
    keyhole = box((0.003, 0.004, 0.01), (0.0, -0.011, 0.015))
    solid = union([difference(body, [keyhole]), *legs, bow])
    inner_top = leg_top + span - wire
    hole_z = (0.045 + inner_top) / 2
    parts = {
        "shackle": box_part(
            (-span - wire, -wire, 0.045), (span + wire, wire, leg_top + span + wire)
        ),
        "shackle_hole": opening_part(
            (0.0, 0.0, hole_z), (0.0, 1.0, 0.0), 0.85 * min(span - wire, (inner_top - 0.045) / 2)
        ),
    }
    return finalize(solid, parts)


def build_scissors() -> ObjectGeometry:
    """Scissors, closed, lying flat: 0.2 m long, two finger loops."""
    blade_a = extrude(
        [np.array([[-0.012, 0.004], [0.11, 0.0015], [0.11, -0.0005], [-0.012, -0.006]])],
        0.002,
        offset=0.005,
    )
    blade_b = extrude(
        [np.array([[-0.012, -0.004], [0.108, -0.0015], [0.108, 0.0005], [-0.012, 0.006]])],
        0.002,
        offset=0.003,
    )
    loops = []
    for y, z in ((0.02, 0.005), (-0.02, 0.003)):
        ring = extrude(
            [_circle(0.017, (-0.06, y)), _circle(0.0105, (-0.06, y))], 0.006, offset=0.003
        )
        shank = convex_hull(
            np.array(
                [[-0.045, y * 0.55 + s * 0.004, zz] for s in (-1, 1) for zz in (0.0, 0.006)]
                + [[-0.005, s * 0.005, zz] for s in (-1, 1) for zz in (z - 0.001, z + 0.001)]
            )
        )
        loops += [ring, shank]
    pivot = cylinder(0.004, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0065), segments=12)
    solid = union([blade_a, blade_b, *loops, pivot])
    parts = {
        "finger_hole_top": opening_part((-0.06, 0.02, 0.003), (0.0, 0.0, 1.0), 0.85 * 0.0105),
        "finger_hole_bottom": opening_part((-0.06, -0.02, 0.003), (0.0, 0.0, 1.0), 0.85 * 0.0105),
        "blades": box_part((0.0, -0.006, 0.002), (0.11, 0.006, 0.006)),
    }
    return finalize(solid, parts)


def build_screwdriver() -> ObjectGeometry:
    """Flat screwdriver lying down: 0.2 m long, 0.028 m handle, 6 mm blade."""
    zc = 0.014
    # Octagonal grip with a flat underneath, so the screwdriver does not roll.
    octagon = [(0.014 * np.cos(a), 0.014 * np.sin(a)) for a in (np.arange(8) + 0.5) * np.pi / 4]
    handle = extrude([octagon], 0.09, plane="yz", offset=0.045).translate((0.0, 0.0, zc))
    cap = sphere(0.012, (0.005, 0.0, zc), 12)
    ferrule = cylinder(0.007, (0.085, 0.0, zc), (0.1, 0.0, zc), radius_end=0.004, segments=12)
    shaft = cylinder(0.003, (0.095, 0.0, zc), (0.19, 0.0, zc), segments=10)
    blade = box((0.012, 0.006, 0.0012), (0.194, 0.0, zc))
    solid = union([handle, cap, ferrule, shaft, blade])
    parts = {
        "handle": box_part((0.0, -0.014, 0.0), (0.09, 0.014, 0.028)),
        "tip": point_part((0.2, 0.0, zc), (1.0, 0.0, 0.0)),
    }
    return finalize(solid, parts)


def build_tape() -> ObjectGeometry:
    """Roll of duct tape lying flat: 0.1 m across, 0.075 m core hole, 0.048 m wide."""
    roll = extrude([_circle(0.05, n=48), _circle(0.0375, n=48)], 0.048, offset=0.024)
    parts = {"hole": opening_part((0.0, 0.0, 0.024), (0.0, 0.0, 1.0), 0.85 * 0.0375)}
    return finalize(roll, parts)


def build_tool_box() -> ObjectGeometry:
    """Plastic tool box: 0.42 x 0.21 x 0.18 m with a carry handle loop on top."""
    body = box((0.42, 0.21, 0.16), (0.0, 0.0, 0.08))
    lid = box((0.43, 0.22, 0.02), (0.0, 0.0, 0.17))
    handle = tube(
        [(-0.08, 0.0, 0.17), (-0.07, 0.0, 0.23), (0.07, 0.0, 0.23), (0.08, 0.0, 0.17)], 0.01
    )
    latches = [box((0.03, 0.012, 0.04), (s * 0.15, -0.11, 0.15)) for s in (-1, 1)]
    solid = union([body, lid, handle, *latches])
    parts = {
        "handle": box_part((-0.09, -0.01, 0.18), (0.09, 0.01, 0.24)),
        "handle_hole": opening_part((0.0, 0.0, 0.2), (0.0, 1.0, 0.0), 0.85 * 0.02),
    }
    return finalize(solid, parts)


def build_wrench() -> ObjectGeometry:
    """13 mm combination wrench lying flat: 0.2 m long, ring end and open end."""
    t = 0.006
    shaft = extrude([rounded_rectangle((0.15, 0.016), 0.007)], t, offset=t / 2)
    hexagon = [(0.085 + 0.0075 * np.cos(a), 0.0075 * np.sin(a)) for a in np.arange(6) * np.pi / 3]
    ring = extrude([_circle(0.016, (0.085, 0.0)), hexagon], 0.008, offset=0.004)
    jaw = difference(
        extrude([_circle(0.018, (-0.085, 0.0))], t, offset=t / 2),
        [box((0.03, 0.013, 0.02)).rotate((0.0, 0.0, 15.0)).translate((-0.1, 0.0, 0.0))],
    )
    solid = union([shaft, ring, jaw])
    parts = {
        "ring_hole": opening_part((0.085, 0.0, 0.004), (0.0, 0.0, 1.0), 0.85 * 0.0065),
        "handle": box_part((-0.06, -0.008, 0.0), (0.06, 0.008, t)),
    }
    return finalize(solid, parts)
