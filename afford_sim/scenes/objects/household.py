"""Household things: boxes, books, a brick, plants, a desk lamp, a ball, pens, seats.

``chair`` and ``stool`` are the scene objects of :mod:`afford_sim.scenes.furniture.builders` reused
as
query objects (a chair can itself be placed or carried).
"""

from __future__ import annotations

import numpy as np

from afford_sim.scenes.furniture.builders import chair_solid, stool_solid
from afford_sim.scenes.modelling.sections import arc_tube, extrude, revolve
from afford_sim.scenes.modelling.solids import box, cylinder, difference, ellipsoid, sphere, union
from afford_sim.scenes.objects.parts import ObjectGeometry, box_part, finalize, point_part

__all__ = [
    "build_big_box",
    "build_book",
    "build_brick",
    "build_chair",
    "build_flower",
    "build_football",
    "build_lamp",
    "build_marker",
    "build_notebook",
    "build_pencil",
    "build_plant",
    "build_stool",
]


def build_big_box() -> ObjectGeometry:
    """Cardboard moving box, closed: 0.6 x 0.4 x 0.4 m."""
    return finalize(box((0.6, 0.4, 0.4), (0.0, 0.0, 0.2)), {"top": point_part((0.0, 0.0, 0.4))})


def build_brick() -> ObjectGeometry:
    """Clay brick, standard size: 0.215 x 0.1025 x 0.065 m."""
    return finalize(box((0.215, 0.1025, 0.065), (0.0, 0.0, 0.0325)))


def build_book() -> ObjectGeometry:
    """Hardcover book lying flat: 0.235 x 0.155 x 0.032 m, covers overhang the pages."""
    cover = 0.003
    covers = [box((0.235, 0.155, cover), (0.0, 0.0, z)) for z in (cover / 2, 0.032 - cover / 2)]
    pages = box((0.228, 0.148, 0.032 - 2 * cover + 0.001), (0.0, 0.0, 0.016))
    spine = box((0.004, 0.155, 0.032), (-0.1155, 0.0, 0.016))
    solid = union([*covers, pages, spine])
    return finalize(
        solid,
        {
            "cover": point_part((0.0, 0.0, 0.032)),
            "spine": box_part((-0.1175, -0.0775, 0.0), (-0.1135, 0.0775, 0.032)),
        },
    )


def build_notebook() -> ObjectGeometry:
    """A4 spiral notebook lying flat: 0.297 x 0.21 x 0.012 m, wire rings along the -x edge."""
    block = box((0.297, 0.21, 0.012), (0.0, 0.0, 0.006))
    rings = [
        arc_tube((-0.1445, y, 0.006), 0.005, 0.0008, plane="xz", segments=12, minor_segments=6)
        for y in np.linspace(-0.096, 0.096, 13)
    ]
    solid = union([block, *rings])
    return finalize(solid, {"cover": point_part((0.0, 0.0, 0.012))})


def build_flower() -> ObjectGeometry:
    """Single flower in a bud vase: 0.07 m vase, blossom 0.38 m above the table."""
    vase = revolve(
        np.array(
            [
                [0.0, 0.0],
                [0.03, 0.0],
                [0.035, 0.04],
                [0.028, 0.09],
                [0.013, 0.13],
                [0.015, 0.15],
                [0.0, 0.15],
            ]
        ),
        28,
    )
    stem = cylinder(0.0025, (0.0, 0.0, 0.12), (0.01, 0.0, 0.37), segments=8)
    leaf = ellipsoid((0.03, 0.008, 0.003), (0.028, 0.0, 0.0), 12).rotate((0.0, -35.0, 0.0))
    leaf = leaf.translate((0.005, 0.0, 0.24))
    centre = np.array([0.01, 0.0, 0.375])
    petals = [
        ellipsoid((0.022, 0.011, 0.004), (0.018, 0.0, 0.0), 12)
        .rotate((0.0, 0.0, float(deg)))
        .translate(tuple(centre))
        for deg in range(0, 360, 60)
    ]
    heart = sphere(0.009, centre, 12)
    solid = union([vase, stem, leaf, *petals, heart])
    return finalize(
        solid,
        {
            "blossom": point_part(centre + np.array([0.0, 0.0, 0.009])),
            "vase": box_part((-0.035, -0.035, 0.0), (0.035, 0.035, 0.15)),
        },
    )


def build_plant() -> ObjectGeometry:
    """Potted house plant: 0.2 m pot, bushy foliage to 0.5 m."""
    pot = revolve(
        np.array(
            [[0.0, 0.0], [0.075, 0.0], [0.095, 0.16], [0.102, 0.16], [0.102, 0.18], [0.0, 0.18]]
        ),
        36,
    )
    trunk = cylinder(0.012, (0.0, 0.0, 0.15), (0.0, 0.0, 0.3), segments=10)
    blobs = [
        ellipsoid((0.1, 0.1, 0.08), (0.0, 0.0, 0.38), 16),
        ellipsoid((0.08, 0.07, 0.07), (0.07, 0.03, 0.31), 16),
        ellipsoid((0.07, 0.08, 0.07), (-0.06, -0.05, 0.3), 16),
        ellipsoid((0.07, 0.07, 0.06), (-0.03, 0.07, 0.44), 16),
        ellipsoid((0.06, 0.06, 0.05), (0.04, -0.05, 0.45), 16),
    ]
    solid = union([pot, trunk, *blobs])
    return finalize(solid, {"pot": box_part((-0.102, -0.102, 0.0), (0.102, 0.102, 0.18))})


def build_lamp() -> ObjectGeometry:
    """Desk lamp: 0.15 m round base, 0.35 m pole, arm and a conical shade."""
    base = cylinder(0.075, (0.0, 0.0, 0.0), (0.0, 0.0, 0.025), segments=32)
    pole = cylinder(0.008, (0.0, 0.0, 0.02), (0.0, 0.0, 0.36), segments=12)
    joint = sphere(0.012, (0.0, 0.0, 0.36), 12)
    arm = cylinder(0.007, (0.0, 0.0, 0.36), (0.15, 0.0, 0.43), segments=12)
    # Hollow shade (2 mm shell, open below) so the lamp's centre of mass stays over its base.
    outer = cylinder(0.03, (0.15, 0.0, 0.45), (0.15, 0.0, 0.33), radius_end=0.075, segments=32)
    inner = cylinder(0.0278, (0.15, 0.0, 0.447), (0.15, 0.0, 0.32), radius_end=0.0768, segments=32)
    bulb = sphere(0.022, (0.15, 0.0, 0.41), 12)
    solid = union([base, pole, joint, arm, difference(outer, [inner]), bulb])
    return finalize(
        solid,
        {
            "base": box_part((-0.075, -0.075, 0.0), (0.075, 0.075, 0.025)),
            "shade": box_part((0.075, -0.075, 0.33), (0.225, 0.075, 0.45)),
        },
    )


def build_football() -> ObjectGeometry:
    """Size-5 football (soccer ball): 0.22 m across."""
    return finalize(sphere(0.11, (0.0, 0.0, 0.11), 32))


def build_marker() -> ObjectGeometry:
    """Whiteboard marker lying along x: 0.135 m long, 0.018 m barrel, capped."""
    barrel = cylinder(0.009, (0.0, 0.0, 0.0095), (0.1, 0.0, 0.0095), segments=16)
    cap = cylinder(0.0095, (0.095, 0.0, 0.0095), (0.135, 0.0, 0.0095), segments=16)
    clip = box((0.035, 0.004, 0.004), (0.115, 0.0, 0.0205))
    return finalize(
        union([barrel, cap, clip]), {"cap": box_part((0.095, -0.0095, 0.0), (0.135, 0.0095, 0.019))}
    )


def build_pencil() -> ObjectGeometry:
    """Hexagonal pencil lying on a flat: 0.178 m long, 7.4 mm across the corners, sharpened."""
    r = 0.0037
    hexagon = [(r * np.cos(a), r * np.sin(a)) for a in np.arange(6) * np.pi / 3]
    body = extrude([hexagon], 0.16, plane="yz", offset=0.08)
    cone = cylinder(0.0032, (0.16, 0.0, 0.0), (0.178, 0.0, 0.0), radius_end=0.0004, segments=12)
    eraser = cylinder(0.0031, (-0.009, 0.0, 0.0), (0.001, 0.0, 0.0), segments=12)
    solid = union([body, cone, eraser])
    return finalize(solid, {"tip": point_part((0.178, 0.0, r * np.sqrt(3) / 2), (1.0, 0.0, 0.0))})


def build_chair() -> ObjectGeometry:
    """Dining chair (see :func:`afford_sim.scenes.furniture.builders.chair_solid`)."""
    solid, seat = chair_solid()
    return finalize(
        solid,
        {"seat": point_part(seat), "backrest": box_part((-0.2, 0.195, 0.65), (0.2, 0.215, 0.87))},
    )


def build_stool() -> ObjectGeometry:
    """Stool (see :func:`afford_sim.scenes.furniture.builders.stool_solid`)."""
    solid, seat = stool_solid()
    return finalize(solid, {"seat": point_part(seat)})
