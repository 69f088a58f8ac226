"""Scene objects for the training interactions: tables, shelves, counters, hooks, seats.

Each builder returns the scene object's mesh and its anchors
(:mod:`afford_sim.scenes.furniture.anchors`),
both in the scene object's frame: z up, the floor at ``z = 0`` (everything here stands on the
floor), metres. Sizes are those of ordinary furniture: a 0.75 m dining table, a 0.9 m kitchen
worktop, a 0.45 m seat, a coat hook at 1.6 m.

Frames: ``table_top``, ``kitchen_counter``, ``sink_with_tap``, ``stool``, ``chair``, ``rack`` and
``coat_stand`` are centred on their footprint in x, y. The front of the shelf, counter and sink
faces -y; the chair's backrest is at +y. ``wall_hook`` is a wall panel whose face is the plane
``y = 0`` (the panel fills ``0 <= y <= 0.1``), with the hook sticking out along -y.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.scenes.furniture.anchors import (
    Anchors,
    ChairAnchors,
    CoatStandAnchors,
    CounterAnchors,
    RackAnchors,
    ShelfAnchors,
    SinkAnchors,
    StoolAnchors,
    TableAnchors,
    WallHookAnchors,
)
from afford_sim.scenes.modelling.sections import arc_tube
from afford_sim.scenes.modelling.solids import (
    Solid,
    box,
    cylinder,
    difference,
    sphere,
    to_triangle_mesh,
    union,
)

__all__ = [
    "build_chair",
    "build_coat_stand",
    "build_furniture",
    "build_kitchen_counter",
    "build_rack",
    "build_shelf",
    "build_sink_with_tap",
    "build_stool",
    "build_table_top",
    "build_wall_hook",
    "chair_solid",
    "furniture_names",
    "stool_solid",
]

_COUNTER_HEIGHT = 0.9
"""Worktop surface height, metres (European standard kitchen)."""
_SEAT_HEIGHT = 0.45
"""Seat surface height of the stool and the chair, metres."""


def _lo_hi_box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> Solid:
    a, b = np.asarray(lo), np.asarray(hi)
    return box(b - a, (a + b) / 2)


def _j_hook(
    root: np.ndarray, direction: np.ndarray, length: float, wire: float, curl: float
) -> tuple[Solid, np.ndarray]:
    """Build a J hook: a horizontal arm from ``root`` along ``direction``, then a curl up.

    Returns the solid and the top of its saddle (where the arm meets the curl).
    """
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    end = root + length * d
    arm = cylinder(wire, root, end, segments=16)
    # The curl is a 120 degree arc in the vertical plane holding d, from the bottom point up
    # to the outside; built in the xz-plane along +x and then turned about z onto d.
    curl_arc = arc_tube((0.0, 0.0, curl), curl, wire, -90.0, 120.0, plane="xz", segments=36)
    tip_angle = np.deg2rad(30.0)
    tip = np.array([curl * np.cos(tip_angle), 0.0, curl + curl * np.sin(tip_angle)])
    knob = sphere(wire * 1.3, tip, 12)
    yaw = np.degrees(np.arctan2(d[1], d[0]))
    curl_solid = union([curl_arc, knob]).rotate((0.0, 0.0, yaw)).translate(tuple(end))
    ball = sphere(wire, end, 12)
    saddle = end + np.array([0.0, 0.0, wire])
    return union([arm, ball, curl_solid]), saddle


def _finish(solid: Solid) -> tuple[TriangleMesh, np.ndarray]:
    """Convert, putting the lowest point on the floor; returns mesh and the z shift used."""
    shift = np.array([0.0, 0.0, -solid.bounding_box()[2]])
    mesh = to_triangle_mesh(solid, shift)
    return mesh, shift


def build_table_top() -> tuple[TriangleMesh, TableAnchors]:
    """Dining table: 1.2 x 0.8 m top, 0.03 m thick, surface at 0.75 m, four legs."""
    height, thick = 0.75, 0.03
    top = box((1.2, 0.8, thick), (0.0, 0.0, height - thick / 2))
    legs = [
        box((0.05, 0.05, height - thick), (sx * 0.54, sy * 0.34, (height - thick) / 2))
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    apron = [box((1.0, 0.02, 0.08), (0.0, s * 0.34, height - thick - 0.04)) for s in (-1, 1)]
    mesh, shift = _finish(union([top, *legs, *apron]))
    return mesh, TableAnchors(table_top=np.array([0.0, 0.0, height]) + shift)


def build_shelf() -> tuple[TriangleMesh, ShelfAnchors]:
    """Bookshelf: 0.8 m wide, 0.3 m deep, 1.8 m tall, five boards (0.018 m) open to -y."""
    width, depth, height, board = 0.8, 0.3, 1.8, 0.018
    sides = [
        box((board, depth, height), (s * (width - board) / 2, 0.0, height / 2)) for s in (-1, 1)
    ]
    back = box((width, 0.006, height), (0.0, depth / 2 - 0.003, height / 2))
    plinth = box((width, 0.02, 0.06), (0.0, -depth / 2 + 0.03, 0.03))
    levels = [0.06, 0.41, 0.76, 1.11, 1.46, height - board]
    boards = [
        box((width - 2 * board + 0.002, depth - 0.006, board), (0.0, -0.003, z + board / 2))
        for z in levels
    ]
    mesh, shift = _finish(union([*sides, back, plinth, *boards]))
    return mesh, ShelfAnchors(shelf=np.array([0.0, -0.003, levels[1] + board]) + shift)


def _counter_block(width: float) -> Solid:
    """Build a base cabinet with a toe-kick under a 0.04 m worktop (surface at 0.9 m)."""
    top_t = 0.04
    body_h = _COUNTER_HEIGHT - top_t
    cabinet = box((width, 0.58, body_h), (0.0, 0.01, body_h / 2))
    toe_kick = box((width + 0.01, 0.07, 0.1), (0.0, -0.28 + 0.035 - 0.001, 0.05 - 0.001))
    worktop = box((width, 0.62, top_t), (0.0, 0.0, _COUNTER_HEIGHT - top_t / 2))
    return union([difference(cabinet, [toe_kick]), worktop])


def build_kitchen_counter() -> tuple[TriangleMesh, CounterAnchors]:
    """Kitchen counter: 1.2 x 0.62 m worktop at 0.9 m on a base cabinet (front -y)."""
    mesh, shift = _finish(_counter_block(1.2))
    return mesh, CounterAnchors(counter_top=np.array([0.0, 0.0, _COUNTER_HEIGHT]) + shift)


def build_sink_with_tap() -> tuple[TriangleMesh, SinkAnchors]:
    """Counter with a 0.5 x 0.4 x 0.2 m basin and a tap whose outlet points down at its centre."""
    basin_y, basin_depth = -0.02, 0.2
    floor_z = _COUNTER_HEIGHT - basin_depth
    basin = box((0.5, 0.4, basin_depth + 0.1), (0.0, basin_y, floor_z + (basin_depth + 0.1) / 2))
    pillar_y, spout_z, outlet_z = 0.24, 1.14, 1.1
    pillar = cylinder(
        0.024, (0.0, pillar_y, _COUNTER_HEIGHT - 0.01), (0.0, pillar_y, spout_z), segments=20
    )
    spout = cylinder(0.012, (0.0, pillar_y, spout_z), (0.0, basin_y, spout_z), segments=16)
    elbow = sphere(0.012, (0.0, basin_y, spout_z), 16)
    nozzle = cylinder(0.012, (0.0, basin_y, spout_z), (0.0, basin_y, outlet_z), segments=16)
    lever = cylinder(
        0.008, (0.0, pillar_y, spout_z - 0.05), (0.07, pillar_y + 0.02, spout_z - 0.03)
    )
    solid = union([difference(_counter_block(1.2), [basin]), pillar, spout, elbow, nozzle, lever])
    mesh, shift = _finish(solid)
    anchors = SinkAnchors(
        tap_outlet=np.array([0.0, basin_y, outlet_z]) + shift,
        basin_bottom=np.array([0.0, basin_y, floor_z]) + shift,
        counter_top=np.array([0.42, -0.05, _COUNTER_HEIGHT]) + shift,
    )
    return mesh, anchors


def build_wall_hook() -> tuple[TriangleMesh, WallHookAnchors]:
    """Wall panel (0.6 m wide, 2 m tall, face at y = 0) with a J hook at 1.6 m."""
    panel = box((0.6, 0.1, 2.0), (0.0, 0.05, 1.0))
    plate = box((0.03, 0.012, 0.07), (0.0, -0.005, 1.6))
    root, out = np.array([0.0, 0.0, 1.6]), np.array([0.0, -1.0, 0.0])
    hook, saddle = _j_hook(root, out, 0.06, 0.006, 0.02)
    mesh, shift = _finish(union([panel, plate, hook]))
    return mesh, WallHookAnchors(hook=saddle + shift)


def build_rack() -> tuple[TriangleMesh, RackAnchors]:
    """Clothes rail: 1.2 m long, 25 mm rail whose top is at 1.6125 m, on two posts with feet."""
    rail_z, rail_r, half = 1.6, 0.0125, 0.6
    rail = cylinder(rail_r, (-half - 0.015, 0.0, rail_z), (half + 0.015, 0.0, rail_z), segments=24)
    posts = [
        cylinder(0.015, (s * half, 0.0, 0.02), (s * half, 0.0, rail_z), segments=16)
        for s in (-1, 1)
    ]
    feet = [box((0.04, 0.5, 0.03), (s * half, 0.0, 0.015)) for s in (-1, 1)]
    mesh, shift = _finish(union([rail, *posts, *feet]))
    return mesh, RackAnchors(rail_top=np.array([0.0, 0.0, rail_z + rail_r]) + shift)


def build_coat_stand() -> tuple[TriangleMesh, CoatStandAnchors]:
    """Coat stand: 1.8 m pole on a 0.44 m round base, four J hooks at 1.65 m."""
    base = cylinder(0.22, (0.0, 0.0, 0.0), (0.0, 0.0, 0.03), segments=40)
    pole = cylinder(0.02, (0.0, 0.0, 0.02), (0.0, 0.0, 1.78), segments=20)
    knob = sphere(0.03, (0.0, 0.0, 1.78), 16)
    hooks, saddles = [], []
    for direction in ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0)):
        d = np.asarray(direction)
        hook, saddle = _j_hook(0.015 * d + np.array([0.0, 0.0, 1.65]), d, 0.09, 0.008, 0.025)
        hooks.append(hook)
        saddles.append(saddle)
    mesh, shift = _finish(union([base, pole, knob, *hooks]))
    return mesh, CoatStandAnchors(hook=saddles[0] + shift)


def stool_solid() -> tuple[Solid, np.ndarray]:
    """Bar-less stool: 0.36 m round seat at 0.45 m, four splayed legs, a rung ring.

    Returns the solid (floor at ``z = 0``) and the seat centre ((3,) float64, metres).
    """
    thick = 0.03
    seat = cylinder(0.18, (0.0, 0.0, _SEAT_HEIGHT - thick), (0.0, 0.0, _SEAT_HEIGHT), segments=40)
    legs = []
    for k in range(4):
        a = np.pi / 4 + k * np.pi / 2
        top = np.array([0.11 * np.cos(a), 0.11 * np.sin(a), _SEAT_HEIGHT - thick + 0.005])
        foot = np.array([0.16 * np.cos(a), 0.16 * np.sin(a), 0.0])
        legs.append(cylinder(0.015, foot, top, segments=12))
    ring = arc_tube((0.0, 0.0, 0.2), 0.1465, 0.009, segments=32, minor_segments=8)
    solid = union([seat, *legs, ring])
    solid = solid.translate((0.0, 0.0, -solid.bounding_box()[2]))
    return solid, np.array([0.0, 0.0, solid.bounding_box()[5]])


def build_stool() -> tuple[TriangleMesh, StoolAnchors]:
    """Stool of :func:`stool_solid`; anchor = seat centre (0.45 m)."""
    solid, seat = stool_solid()
    return to_triangle_mesh(solid), StoolAnchors(seat=seat)


def chair_solid() -> tuple[Solid, np.ndarray]:
    """Dining chair: 0.45 x 0.45 m seat at 0.45 m, backrest to 0.9 m on the +y side.

    Returns the solid (floor at ``z = 0``) and the seat centre ((3,) float64, metres).
    """
    seat_t, leg = 0.04, 0.035
    seat = box((0.45, 0.45, seat_t), (0.0, 0.0, _SEAT_HEIGHT - seat_t / 2))
    legs = [
        box((leg, leg, _SEAT_HEIGHT - seat_t), (sx * 0.2, sy * 0.2, (_SEAT_HEIGHT - seat_t) / 2))
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    posts = [box((leg, leg, 0.46), (sx * 0.2, 0.2, _SEAT_HEIGHT + 0.22)) for sx in (-1, 1)]
    back = box((0.4, 0.02, 0.22), (0.0, 0.205, 0.76))
    rails = [box((0.4, 0.02, 0.04), (0.0, sy * 0.2, 0.15)) for sy in (-1, 1)]
    solid = union([seat, *legs, *posts, back, *rails])
    return solid, np.array([0.0, 0.0, _SEAT_HEIGHT])


def build_chair() -> tuple[TriangleMesh, ChairAnchors]:
    """Chair of :func:`chair_solid`; anchor = seat centre (0.45 m)."""
    solid, seat = chair_solid()
    return to_triangle_mesh(solid), ChairAnchors(seat=seat)


_FURNITURE: dict[str, Callable[[], tuple[TriangleMesh, Anchors]]] = {
    "table_top": build_table_top,
    "shelf": build_shelf,
    "kitchen_counter": build_kitchen_counter,
    "sink_with_tap": build_sink_with_tap,
    "wall_hook": build_wall_hook,
    "rack": build_rack,
    "coat_stand": build_coat_stand,
    "stool": build_stool,
    "chair": build_chair,
}


def furniture_names() -> list[str]:
    """Return the names of every scene object, sorted."""
    return sorted(_FURNITURE)


def build_furniture(name: str) -> tuple[TriangleMesh, Anchors]:
    """Build a scene object by name.

    Parameters
    ----------
    name : str
        One of :func:`furniture_names`.

    Returns
    -------
    mesh : TriangleMesh
        The scene object, floor at ``z = 0``, metres.
    anchors : Anchors
        Its anchor points in the same frame.

    Raises
    ------
    ConfigError
        If ``name`` is unknown (the message lists close matches).
    """
    from afford_sim.scenes.objects.library import unknown_name_error

    try:
        builder = _FURNITURE[name]
    except KeyError as err:
        raise unknown_name_error("scene object", name, furniture_names()) from err
    return builder()
