"""Things that hang: cap, hat, coat hanger, handbag, headphones, umbrella.

Each has its hanging part named in ``parts``: the inside top of a crown (rests on a peg), a
brim, the inside of a hook, a strap loop, a headband arch, an umbrella's J crook. A hanging part
that rests on a support has a ``*_inside_top`` point whose ``axis`` is the surface normal there
(pointing down, towards the support it rests on).
"""

from __future__ import annotations

import numpy as np

from afford_sim.scenes.modelling.sections import (
    arc_tube,
    extrude,
    revolve,
    rounded_rectangle,
    vessel,
)
from afford_sim.scenes.modelling.solids import (
    Solid,
    convex_hull,
    cylinder,
    difference,
    ellipsoid,
    sphere,
    surface_point,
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
    "build_cap",
    "build_coat_hanger",
    "build_handbag",
    "build_hat",
    "build_headphones",
    "build_umbrella",
]

_DOWN = (0.0, 0.0, -1.0)


def _bbox(solid: Solid) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    x0, y0, z0, x1, y1, z1 = solid.bounding_box()
    return (x0, y0, z0), (x1, y1, z1)


def build_cap() -> ObjectGeometry:
    """Baseball cap on a table: 0.2 x 0.18 m crown, 0.11 m tall, 3 mm shell, 0.075 m visor."""
    radii = np.array([0.1, 0.09, 0.11])
    outer = ellipsoid(radii, (0.0, 0.0, 0.0), 32).trim_by_plane((0.0, 0.0, 1.0), 0.0)
    inner = ellipsoid(radii - 0.003, (0.0, 0.0, 0.0), 32).trim_by_plane((0.0, 0.0, 1.0), -0.01)
    a = np.linspace(-np.pi / 2, np.pi / 2, 13)
    visor_outline = np.column_stack([0.15 * np.cos(a) + 0.03, 0.088 * np.sin(a)])
    visor = extrude([visor_outline], 0.004, offset=0.002)
    button = sphere(0.007, (0.0, 0.0, 0.11), 12)
    # Subtract the inside last so neither the visor nor the button pokes into the crown.
    solid = difference(union([outer, visor, button]), [inner])
    parts = {
        "crown": box_part((-0.1, -0.09, 0.0), (0.1, 0.09, 0.11)),
        "crown_opening": opening_part((0.0, 0.0, 0.0), _DOWN, 0.08),
        "crown_inside_top": point_part(surface_point(solid, (0, 0, 0.001), (0, 0, 0.2)), _DOWN),
        "brim": box_part((0.1, -0.07, 0.0), (0.18, 0.07, 0.004)),
    }
    return finalize(solid, parts)


def build_hat() -> ObjectGeometry:
    """Brimmed felt hat: 0.36 m brim (curled up at the edge), 0.19 m crown, 0.12 m tall."""
    crown_profile = np.array([[0.07, 0.0], [0.085, 0.012], [0.09, 0.04], [0.095, 0.12]])
    v = vessel(crown_profile, 0.003, 0.003, 48)
    # Built open-top, then turned over so the crown opening faces the table.
    crown = difference(v.body, [v.cavity]).rotate((180.0, 0.0, 0.0)).translate((0.0, 0.0, 0.12))
    brim = revolve(
        np.array(
            [[0.093, 0.0], [0.15, 0.0], [0.18, 0.012], [0.18, 0.016], [0.15, 0.004], [0.093, 0.004]]
        ),
        48,
    )
    band = revolve(np.array([[0.0925, 0.004], [0.098, 0.004], [0.0965, 0.03], [0.0925, 0.03]]), 48)
    solid = union([crown, brim, band])
    parts = {
        "brim": box_part((-0.18, -0.18, 0.0), (0.18, 0.18, 0.016)),
        "crown": box_part((-0.095, -0.095, 0.0), (0.095, 0.095, 0.12)),
        "crown_opening": opening_part((0.0, 0.0, 0.0), _DOWN, 0.085),
        "crown_inside_top": point_part((0.0, 0.0, 0.117), _DOWN),
    }
    return finalize(solid, parts)


def build_coat_hanger() -> ObjectGeometry:
    """Wooden coat hanger, hanging upright: 0.44 m wide, steel J hook on top, 0.22 m tall."""
    shoulders = tube(
        [
            (-0.21, 0.0, 0.01),
            (-0.12, 0.0, 0.045),
            (0.0, 0.0, 0.08),
            (0.12, 0.0, 0.045),
            (0.21, 0.0, 0.01),
        ],
        0.009,
    )
    bar = cylinder(0.005, (-0.205, 0.0, 0.01), (0.205, 0.0, 0.01), segments=12)
    wire, curl = 0.0025, 0.022
    stem = cylinder(wire, (0.0, 0.0, 0.07), (0.0, 0.0, 0.16), segments=10)
    crook = arc_tube(
        (curl, 0.0, 0.16), curl, wire, 0.0, 180.0, plane="xz", segments=40, minor_segments=10
    )
    tail = cylinder(wire, (2 * curl, 0.0, 0.16), (2 * curl, 0.0, 0.145), segments=10)
    tip = sphere(wire * 1.2, (2 * curl, 0.0, 0.145), 10)
    solid = union([shoulders, bar, stem, crook, tail, tip])
    parts = {
        "hook": box_part((-wire, -wire, 0.145), (2 * curl + wire, wire, 0.16 + curl + wire)),
        "hook_inside_top": point_part((curl, 0.0, 0.16 + curl - wire), _DOWN),
        "hook_opening": opening_part((curl, 0.0, 0.16), (0.0, 1.0, 0.0), 0.85 * (curl - wire)),
        "shoulders": box_part((-0.22, -0.009, 0.0), (0.22, 0.009, 0.09)),
    }
    return finalize(solid, parts)


def build_handbag() -> ObjectGeometry:
    """Handbag: 0.3 x 0.12 x 0.22 m body, round strap loop rising 0.09 m above it."""
    rings = []
    for size, z in (((0.3, 0.12), 0.0), ((0.3, 0.12), 0.03), ((0.26, 0.09), 0.22)):
        outline = rounded_rectangle(size, 0.025)
        rings.append(np.column_stack([outline, np.full(len(outline), z)]))
    body = convex_hull(np.concatenate(rings))
    strap_r, strap_t, centre_z = 0.1, 0.006, 0.2
    strap = arc_tube(
        (0.0, 0.0, centre_z), strap_r, strap_t, 0.0, 180.0, plane="xz", segments=40, width=0.02
    )
    clasp = cylinder(0.008, (0.0, -0.04, 0.17), (0.0, -0.054, 0.17), segments=12)
    solid = union([body, strap, clasp])
    inner_top = centre_z + strap_r - strap_t
    hole_z = (0.22 + inner_top) / 2
    parts = {
        "strap": box_part(
            (-strap_r - strap_t, -0.01, 0.22),
            (strap_r + strap_t, 0.01, centre_z + strap_r + strap_t),
        ),
        "strap_inside_top": point_part((0.0, 0.0, inner_top), _DOWN),
        "strap_hole": opening_part(
            (0.0, 0.0, hole_z), (0.0, 1.0, 0.0), 0.85 * (inner_top - 0.22) / 2
        ),
    }
    return finalize(solid, parts)


def build_headphones() -> ObjectGeometry:
    """Over-ear headphones standing on their cups: 0.19 m wide, band arch 0.19 m tall."""
    cup_r, cup_x, cup_z = 0.045, 0.072, 0.045
    # Oval cups with a flat-ish bottom (a stadium outline in the yz-plane) so they stand.
    cup_outline = rounded_rectangle((0.07, 2 * cup_r), 0.025)
    cups = [
        extrude([cup_outline], 0.032, plane="yz", offset=s * cup_x).translate((0.0, 0.0, cup_z))
        for s in (-1, 1)
    ]
    pads = [
        arc_tube(
            (s * (cup_x - 0.018), 0.0, cup_z),
            0.034,
            0.009,
            plane="yz",
            segments=24,
            minor_segments=8,
        )
        for s in (-1, 1)
    ]
    band_r, band_t, band_z = 0.092, 0.004, 0.098
    band = arc_tube(
        (0.0, 0.0, band_z), band_r, band_t, 0.0, 180.0, plane="xz", segments=48, width=0.03
    )
    yokes = [
        cylinder(
            0.006, (s * band_r, 0.0, band_z + 0.005), (s * (cup_x + 0.012), 0.0, cup_z), segments=10
        )
        for s in (-1, 1)
    ]
    solid = union([*cups, *pads, band, *yokes])
    inner_top = band_z + band_r - band_t
    parts = {
        "band": box_part((-0.05, -0.015, inner_top - 0.01), (0.05, 0.015, inner_top + 2 * band_t)),
        "band_inside_top": point_part((0.0, 0.0, inner_top), _DOWN),
        "band_opening": opening_part((0.0, 0.0, 0.13), (0.0, 1.0, 0.0), 0.04),
        "ear_cups": box_part((-cup_x - 0.016, -0.035, 0.0), (cup_x + 0.016, 0.035, 2 * cup_z)),
    }
    return finalize(solid, parts)


def build_umbrella() -> ObjectGeometry:
    """Umbrella, closed, standing on its ferrule: 0.86 m tall, J crook handle at the top."""
    shaft = cylinder(0.0055, (0.0, 0.0, 0.0), (0.0, 0.0, 0.74), segments=12)
    canopy = revolve(
        np.array(
            [[0.0, 0.06], [0.012, 0.08], [0.03, 0.42], [0.032, 0.55], [0.012, 0.64], [0.0, 0.65]]
        ),
        20,
    )
    grip_r, crook_r, top = 0.012, 0.045, 0.78
    grip = cylinder(grip_r, (0.0, 0.0, 0.7), (0.0, 0.0, top), segments=16)
    crook = arc_tube(
        (crook_r, 0.0, top), crook_r, grip_r, 0.0, 180.0, plane="xz", segments=32, minor_segments=16
    )
    end = sphere(grip_r, (2 * crook_r, 0.0, top), 16)
    solid = union([shaft, canopy, grip, crook, end])
    parts = {
        "crook": box_part(
            (-grip_r, -grip_r, top - grip_r), (2 * crook_r + grip_r, grip_r, top + crook_r + grip_r)
        ),
        "crook_inside_top": point_part((crook_r, 0.0, top + crook_r - grip_r), _DOWN),
        "crook_opening": opening_part(
            (crook_r, 0.0, top), (0.0, 1.0, 0.0), 0.85 * (crook_r - grip_r)
        ),
        "tip": point_part((0.0, 0.0, 0.0), _DOWN),
    }
    return finalize(solid, parts)
