"""Free-standing furniture of procedural rooms: tables, desks, chairs, stools, sofas, coat stands.

Same conventions as :mod:`afford_sim.scenes.rooms.fittings`: an
:class:`~afford_sim.scenes.rooms.assembly.Assembly` in the local frame (floor at ``z = 0``, front
-y,
footprint centred on the origin), made of boxes and n-gon prisms only, dimensions in metres. A
chair's backrest is on its +y side, so a person sitting on it faces -y.
"""

from __future__ import annotations

import numpy as np

from afford_sim.scenes.modelling.polygons import regular_polygon_xy
from afford_sim.scenes.rooms.assembly import Assembly

__all__ = ["chair", "coat_stand", "sofa", "stool", "table"]

_ROUND_SEGMENTS = 20
"""Sides of the prisms of round seats and coat-stand bases."""


def table(
    name: str,
    width: float = 1.2,
    depth: float = 0.8,
    height: float = 0.75,
    top: float = 0.03,
    kind: str = "table",
    pedestal: bool = False,
) -> Assembly:
    """Four-legged table (or desk with a drawer pedestal); the top is a ``"table"`` support.

    Parameters
    ----------
    name : str
        Part name.
    width, depth : float
        Top extents along x and y, metres.
    height : float
        Height of the top surface, metres.
    top : float
        Top thickness, metres.
    kind : str
        Part kind: ``"table"``, ``"desk"`` or ``"coffee_table"``.
    pedestal : bool
        Add a drawer pedestal under the +x end (desks).

    Returns
    -------
    assembly : Assembly
        The table in its local frame.
    """
    a = Assembly(name, kind)
    x, y, leg = width / 2, depth / 2, 0.05
    under = height - top
    lo, hi = np.array([-x, -y, under]), np.array([x, y, height])
    a.box(tuple(lo), tuple(hi))
    inset = 0.04
    for sx in (-1, 1):
        for sy in (-1, 1):
            cx, cy = sx * (x - inset - leg / 2), sy * (y - inset - leg / 2)
            a.box((cx - leg / 2, cy - leg / 2, 0.0), (cx + leg / 2, cy + leg / 2, under))
    if pedestal:
        px = x - inset - leg
        a.box((px - 0.4, -y + inset, 0.0), (px, y - inset, under))
    a.support_box_top("top", "table", lo, hi)
    return a


def chair(
    name: str, seat: float = 0.45, height: float = 0.45, back_height: float = 0.9
) -> Assembly:
    """Chair with a square seat; the back posts stand behind the seat so the seat top is free.

    Parameters
    ----------
    name : str
        Part name.
    seat : float
        Side of the square seat, metres.
    height : float
        Height of the seat surface, metres.
    back_height : float
        Height of the backrest's top, metres.

    Returns
    -------
    assembly : Assembly
        The chair in its local frame (backrest at +y); a ``"seat"`` support and a seat.
    """
    a = Assembly(name, "chair")
    s, t, leg = seat / 2, 0.035, 0.035
    lo, hi = np.array([-s, -s, height - t]), np.array([s, s, height])
    a.box(tuple(lo), tuple(hi))
    for x0 in (-s, s - leg):
        a.box((x0, -s, 0.0), (x0 + leg, -s + leg, height - t))  # front leg
        a.box((x0, s, 0.0), (x0 + leg, s + leg, back_height))  # back post, behind the seat
    a.box((-s + leg, s, height + 0.2), (s - leg, s + 0.02, back_height - 0.02))
    a.support_box_top("seat", "seat", lo, hi)
    a.seat("seat", (0.0, 0.0, height))
    a.recentre()
    return a


def stool(name: str, radius: float = 0.17, height: float = 0.62) -> Assembly:
    """Round stool on four legs; the seat top is a ``"seat"`` support and a seat.

    Parameters
    ----------
    name : str
        Part name.
    radius : float
        Seat circumradius, metres.
    height : float
        Height of the seat surface, metres.

    Returns
    -------
    assembly : Assembly
        The stool in its local frame.
    """
    a = Assembly(name, "stool")
    t = 0.035
    a.prism((0.0, 0.0, height - t), (0.0, 0.0, height), radius, _ROUND_SEGMENTS)
    for k in range(4):
        ang = np.pi / 4 + k * np.pi / 2
        c = 0.7 * radius * np.array([np.cos(ang), np.sin(ang)])
        a.prism((c[0], c[1], 0.0), (c[0], c[1], height - t), 0.016, 12)
    a.support("seat", "seat", regular_polygon_xy((0.0, 0.0), radius, _ROUND_SEGMENTS), height)
    a.seat("seat", (0.0, 0.0, height))
    return a


def sofa(
    name: str,
    width: float = 1.9,
    depth: float = 0.9,
    seat_height: float = 0.44,
    back_height: float = 0.85,
    arm_height: float = 0.62,
    arm_width: float = 0.18,
) -> Assembly:
    """Box sofa: a seat block between two arms, a backrest behind; seats every ~0.6 m.

    Parameters
    ----------
    name : str
        Part name.
    width, depth : float
        Outer extents, metres (the backrest at +y).
    seat_height, back_height, arm_height : float
        Heights of the cushion top, backrest top and armrest tops, metres.
    arm_width : float
        Width of each armrest, metres.

    Returns
    -------
    assembly : Assembly
        The sofa in its local frame.
    """
    a = Assembly(name, "sofa")
    x, y, back = width / 2, depth / 2, 0.2
    inner = x - arm_width
    lo, hi = np.array([-inner, -y, 0.0]), np.array([inner, y - back, seat_height])
    a.box(tuple(lo), tuple(hi))
    a.box((-x, y - back, 0.0), (x, y, back_height))
    a.box((-x, -y, 0.0), (-inner, y - back, arm_height))
    a.box((inner, -y, 0.0), (x, y - back, arm_height))
    a.support_box_top("seat", "seat", lo, hi)
    n_seats = max(1, int((2 * inner) // 0.6))
    for k in range(n_seats):
        sx = -inner + (2 * inner) * (k + 0.5) / n_seats
        a.seat(f"seat_{k}", (sx, (-y + y - back) / 2, seat_height))
    return a


def coat_stand(name: str, height: float = 1.8, base_radius: float = 0.22) -> Assembly:
    """Coat stand: a round base, a pole and four J hooks near the top, one hook annotation each.

    Parameters
    ----------
    name : str
        Part name.
    height : float
        Height of the pole's top, metres.
    base_radius : float
        Circumradius of the base, metres.

    Returns
    -------
    assembly : Assembly
        The stand in its local frame.
    """
    a = Assembly(name, "coat_stand")
    pole_r, wire, arm, tip = 0.02, 0.007, 0.09, 0.03
    a.prism((0.0, 0.0, 0.0), (0.0, 0.0, 0.03), base_radius, _ROUND_SEGMENTS)
    a.prism((0.0, 0.0, 0.02), (0.0, 0.0, height), pole_r)
    hook_z = height - 0.12
    for k in range(4):
        d = np.array([np.cos(k * np.pi / 2), np.sin(k * np.pi / 2), 0.0])
        d = np.round(d)
        root = np.array([0.0, 0.0, hook_z]) + 0.5 * pole_r * d
        end = root + (arm + 0.5 * pole_r) * d
        a.prism(root, end, wire)
        a.prism(end - np.array([0.0, 0.0, wire]), end + np.array([0.0, 0.0, tip]), wire)
        a.hook(f"hook_{k}", end - 2.5 * wire * d + np.array([0.0, 0.0, wire]), d)
    return a
