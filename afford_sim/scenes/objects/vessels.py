"""Open containers that can be filled or hung: bowls, cups, mugs, pans, pots, buckets.

Every vessel is a thin-walled solid of revolution with an open top (a real cavity a tap's water
runs into), built as ``(outer body + handles) - cavity`` so nothing attached pokes inside. Each
has the parts ``cavity`` (opening at the rim, axis +z, clear radius of the mouth) and
``cavity_floor`` (inner bottom on the axis). Handle loops add ``handle`` (box) and
``handle_hole`` (opening a hook passes through, axis = the through direction).

Sizes are of common real items (metres): a 0.3 l mug, a 1.5 l pitcher, a 10 l bucket.
"""

from __future__ import annotations

import numpy as np

from afford_sim.scenes.modelling.sections import arc_tube, extrude, rounded_rectangle, vessel
from afford_sim.scenes.modelling.solids import (
    Solid,
    box,
    capsule,
    convex_hull,
    cylinder,
    difference,
    union,
)
from afford_sim.scenes.objects.parts import (
    ObjectGeometry,
    Part,
    box_part,
    finalize,
    opening_part,
    point_part,
)

__all__ = [
    "build_bin",
    "build_bowl",
    "build_bucket",
    "build_casserole",
    "build_cup",
    "build_frying_pan",
    "build_glass",
    "build_mug",
    "build_pitcher",
    "build_plate",
    "build_pot",
    "build_saucepan",
    "build_tea_pot",
]

_CLEAR_MARGIN = 0.85
"""Fraction of the analytic clear radius reported for openings (faceting eats the rest)."""


def _bbox_part(solid: Solid) -> Part:
    x0, y0, z0, x1, y1, z1 = solid.bounding_box()
    return box_part((x0, y0, z0), (x1, y1, z1))


def _open_vessel(
    outer: np.ndarray,
    wall: float,
    bottom: float,
    extras: list[Solid] | None = None,
    cutters: list[Solid] | None = None,
) -> tuple[Solid, Solid, dict[str, Part]]:
    """Return ``(body + extras) - cavity - cutters``, the bare body, and the cavity parts."""
    v = vessel(outer, wall, bottom)
    solid = difference(union([v.body, *(extras or [])]), [v.cavity, *(cutters or [])])
    rim = float(np.asarray(outer)[-1, 1])
    parts = {
        "cavity": opening_part((0.0, 0.0, rim), (0.0, 0.0, 1.0), _CLEAR_MARGIN * v.mouth_radius),
        "cavity_floor": point_part((0.0, 0.0, v.floor_height)),
    }
    return solid, v.body, parts


def _side_loop(
    body_radius: float, z: float, offset: float, major: float, minor: float
) -> tuple[Solid, Part]:
    """Vertical D-handle on the +x side: a torus in the xz-plane crossing the body wall.

    Returns the torus and the ``handle_hole`` part (axis +y).
    """
    centre_x = body_radius + offset
    loop = arc_tube((centre_x, 0.0, z), major, minor, plane="xz")
    far_inner = centre_x + major - minor
    hole_x = (body_radius + far_inner) / 2
    clear = min(hole_x - body_radius, (major - minor) - abs(hole_x - centre_x))
    hole = opening_part((hole_x, 0.0, z), (0.0, 1.0, 0.0), _CLEAR_MARGIN * clear)
    return loop, hole


def _flat_handle(
    root_x: float, z: float, length: float, width: float, thickness: float, tilt_deg: float
) -> tuple[Solid, Part]:
    """Flat pan handle along +x with a hanging hole near its end, tilted up by ``tilt_deg``."""
    hole_r = 0.0065
    outline = rounded_rectangle((length, width), width * 0.45)
    hole_u = length / 2 - width * 0.6
    ring = np.stack(
        [hole_u + hole_r * np.cos(a) for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)]
    )
    ring = np.stack(
        [ring, [hole_r * np.sin(a) for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)]],
        axis=1,
    )
    bar = extrude([outline, ring], thickness)
    tilt = np.deg2rad(tilt_deg)
    rot = np.array([[np.cos(tilt), 0, -np.sin(tilt)], [0, 1, 0], [np.sin(tilt), 0, np.cos(tilt)]])
    start = np.array([root_x, 0.0, z])
    centre = start + rot @ np.array([length / 2, 0.0, 0.0])
    matrix = np.zeros((3, 4))
    matrix[:, :3] = rot
    matrix[:, 3] = centre
    solid = bar.transform(matrix)
    hole_centre = centre + rot @ np.array([hole_u, 0.0, 0.0])
    hole = opening_part(hole_centre, rot @ np.array([0.0, 0.0, 1.0]), _CLEAR_MARGIN * hole_r)
    return solid, hole


def build_bowl() -> ObjectGeometry:
    """Cereal bowl: 0.16 m across, 0.055 m tall, 4 mm ceramic wall."""
    theta = np.linspace(0.0, np.pi / 2, 9)
    outer = np.stack([0.04 + 0.04 * np.sin(theta), 0.055 * (1 - np.cos(theta))], axis=1)
    solid, _, parts = _open_vessel(outer, 0.004, 0.005)
    return finalize(solid, parts)


def build_plate() -> ObjectGeometry:
    """Dinner plate: 0.26 m across, 0.022 m tall, shallow well."""
    outer = np.array([[0.085, 0.0], [0.09, 0.006], [0.11, 0.014], [0.13, 0.022]])
    solid, _, parts = _open_vessel(outer, 0.004, 0.005)
    return finalize(solid, parts)


def build_cup() -> ObjectGeometry:
    """Paper/plastic cup: 0.08 m rim, 0.055 m base, 0.095 m tall, 2 mm wall."""
    outer = np.array([[0.0275, 0.0], [0.04, 0.095]])
    solid, _, parts = _open_vessel(outer, 0.002, 0.003)
    return finalize(solid, parts)


def build_glass() -> ObjectGeometry:
    """Tumbler glass: 0.072 m rim, 0.12 m tall, 2.5 mm wall, 10 mm heavy base."""
    outer = np.array([[0.03, 0.0], [0.036, 0.12]])
    solid, _, parts = _open_vessel(outer, 0.0025, 0.01)
    return finalize(solid, parts)


def build_mug() -> ObjectGeometry:
    """Coffee mug: 0.082 m across, 0.095 m tall, D-handle loop with a 3 cm finger hole."""
    radius, height = 0.041, 0.095
    outer = np.array([[radius - 0.003, 0.0], [radius, 0.003], [radius, height]])
    loop, hole = _side_loop(radius, height / 2, 0.012, 0.027, 0.005)
    solid, body, parts = _open_vessel(outer, 0.004, 0.006, [loop])
    parts["handle"] = _bbox_part(loop - body)
    parts["handle_hole"] = hole
    return finalize(solid, parts)


def build_pitcher() -> ObjectGeometry:
    """Water pitcher (1.5 l): 0.13 m body, 0.22 m tall, handle loop and a pouring lip."""
    outer = np.array(
        [[0.055, 0.0], [0.063, 0.01], [0.068, 0.04], [0.068, 0.13], [0.063, 0.19], [0.066, 0.22]]
    )
    loop, hole = _side_loop(0.068, 0.115, 0.015, 0.045, 0.008)
    lip_pts = np.array(
        [
            [-0.05, -0.035, 0.16],
            [-0.05, 0.035, 0.16],
            [-0.05, -0.04, 0.222],
            [-0.05, 0.04, 0.222],
            [-0.098, -0.012, 0.232],
            [-0.098, 0.012, 0.232],
            [-0.08, 0.0, 0.2],
        ]
    )
    lip = convex_hull(lip_pts)
    groove = capsule((-0.03, 0.0, 0.238), (-0.11, 0.0, 0.243), 0.013)
    solid, body, parts = _open_vessel(outer, 0.004, 0.006, [loop, lip], [groove])
    parts["handle"] = _bbox_part(loop - body)
    parts["handle_hole"] = hole
    parts["spout"] = point_part((-0.098, 0.0, 0.226), (-1.0, 0.0, 0.3))
    return finalize(solid, parts)


def build_tea_pot() -> ObjectGeometry:
    """Tea pot (1 l, no lid): squat 0.17 m body, open 7 cm mouth, spout and handle loop."""
    outer = np.array(
        [
            [0.05, 0.0],
            [0.07, 0.015],
            [0.082, 0.04],
            [0.085, 0.065],
            [0.078, 0.095],
            [0.06, 0.118],
            [0.042, 0.13],
        ]
    )
    loop, hole = _side_loop(0.085, 0.065, 0.012, 0.04, 0.007)
    base = np.array([-0.072, 0.0, 0.045])
    tip = np.array([-0.15, 0.0, 0.13])
    spout = cylinder(0.016, base, tip, radius_end=0.008)
    direction = tip - base
    bore = cylinder(0.009, base - 0.15 * direction, tip + 0.1 * direction, radius_end=0.0035)
    solid, body, parts = _open_vessel(outer, 0.004, 0.005, [loop, spout], [bore])
    parts["handle"] = _bbox_part(loop - body)
    parts["handle_hole"] = hole
    parts["spout"] = opening_part(tip, direction, _CLEAR_MARGIN * 0.0035)
    return finalize(solid, parts)


def build_saucepan() -> ObjectGeometry:
    """Saucepan: 0.18 m across, 0.09 m deep, 0.19 m flat handle with a hanging hole."""
    outer = np.array([[0.085, 0.0], [0.09, 0.005], [0.09, 0.09]])
    handle, hole = _flat_handle(0.086, 0.078, 0.19, 0.028, 0.008, 12.0)
    solid, body, parts = _open_vessel(outer, 0.003, 0.004, [handle])
    parts["handle"] = _bbox_part(handle - body)
    parts["handle_hole"] = hole
    return finalize(solid, parts)


def build_frying_pan() -> ObjectGeometry:
    """Frying pan: 0.28 m across, 0.045 m deep, 0.2 m handle with a hanging hole."""
    outer = np.array([[0.1, 0.0], [0.11, 0.004], [0.14, 0.045]])
    handle, hole = _flat_handle(0.132, 0.036, 0.2, 0.03, 0.009, 10.0)
    solid, body, parts = _open_vessel(outer, 0.004, 0.005, [handle])
    parts["handle"] = _bbox_part(handle - body)
    parts["handle_hole"] = hole
    return finalize(solid, parts)


def _side_ears(radius: float, z: float, major: float, minor: float) -> tuple[list[Solid], Part]:
    """Two horizontal loop handles at +-x (casserole/pot); returns them and the +x hole."""
    loops = [arc_tube((s * radius, 0.0, z), major, minor) for s in (1.0, -1.0)]
    hole_x = radius + (major - minor) / 2
    hole = opening_part(
        (hole_x, 0.0, z), (0.0, 0.0, 1.0), _CLEAR_MARGIN * min(major - minor, hole_x - radius)
    )
    return loops, hole


def build_casserole() -> ObjectGeometry:
    """Cast-iron casserole (dutch oven, no lid): 0.26 m across, 0.11 m deep, two loop ears."""
    outer = np.array([[0.12, 0.0], [0.13, 0.01], [0.13, 0.11]])
    ears, hole = _side_ears(0.13, 0.095, 0.028, 0.006)
    solid, body, parts = _open_vessel(outer, 0.005, 0.006, ears)
    parts["handle"] = _bbox_part(ears[0] - body)
    parts["handle_hole"] = hole
    return finalize(solid, parts)


def build_pot() -> ObjectGeometry:
    """Stock pot (9 l, no lid): 0.24 m across, 0.2 m deep, two loop ears."""
    outer = np.array([[0.115, 0.0], [0.12, 0.005], [0.12, 0.2]])
    ears, hole = _side_ears(0.12, 0.18, 0.03, 0.006)
    solid, body, parts = _open_vessel(outer, 0.003, 0.004, ears)
    parts["handle"] = _bbox_part(ears[0] - body)
    parts["handle_hole"] = hole
    return finalize(solid, parts)


def build_bucket() -> ObjectGeometry:
    """10 l bucket: 0.31 m rim, 0.28 m tall, wire bail folded down outside the rim."""
    outer = np.array([[0.13, 0.0], [0.155, 0.28]])
    pivot_z, bail_r = 0.255, 0.166
    bead = arc_tube((0.0, 0.0, 0.276), 0.156, 0.004)
    ears = [box((0.028, 0.022, 0.035), (s * 0.158, 0.0, pivot_z)) for s in (1.0, -1.0)]
    # Bail: a semicircle over the x axis, then folded 95 degrees about that axis so it lies
    # just outside the rim and leaves the mouth clear for filling.
    bail = arc_tube((0.0, 0.0, 0.0), bail_r, 0.003, 0.0, 180.0, plane="xz")
    bail = bail.rotate((95.0, 0.0, 0.0)).translate((0.0, 0.0, pivot_z))
    solid, body, parts = _open_vessel(outer, 0.003, 0.003, [bead, *ears, bail])
    parts["bail"] = _bbox_part(bail - body)
    return finalize(solid, parts)


def build_bin() -> ObjectGeometry:
    """Waste-paper bin: 0.29 m rim, 0.36 m tall, 3 mm wall, rolled rim."""
    outer = np.array([[0.12, 0.0], [0.145, 0.36]])
    bead = arc_tube((0.0, 0.0, 0.356), 0.146, 0.004)
    solid, _, parts = _open_vessel(outer, 0.003, 0.004, [bead])
    return finalize(solid, parts)
