"""Built-in and wall fittings of procedural rooms: counters, sinks, shelves, hook rails.

Every builder returns an :class:`~afford_sim.scenes.rooms.assembly.Assembly` in the part's local
frame: z up with the floor at ``z = 0`` (wall fittings keep their real height), the front
facing -y and the back (the wall side) at +y, the footprint centred on the origin. Every piece
is a box, a wedge or an n-gon prism, so the MJCF export is exact (see
:mod:`afford_sim.scenes.rooms.assembly`). Dimensions are metres.
"""

from __future__ import annotations

import numpy as np

from afford_sim.scenes.modelling.polygons import rectangle_xy, regular_polygon_xy
from afford_sim.scenes.rooms.assembly import Assembly

__all__ = ["bookshelf", "counter_unit", "hook_rail", "sink_unit", "wall_shelf"]

_TOE_KICK_HEIGHT = 0.1
"""Height of the recessed plinth under base cabinets, metres."""
_TOE_KICK_RECESS = 0.06
"""How far the plinth is set back from the cabinet front, metres."""
_NOSING = 0.02
"""Worktop overhang in front of the cabinet, metres."""


def _base_cabinet(a: Assembly, width: float, depth: float, top_z: float) -> None:
    """Add a plinth and a cabinet body from the floor up to ``top_z``."""
    x, y = width / 2, depth / 2
    front = -y + _NOSING
    a.box((-x, front + _TOE_KICK_RECESS, 0.0), (x, y, _TOE_KICK_HEIGHT))
    a.box((-x, front, _TOE_KICK_HEIGHT), (x, y, top_z))


def counter_unit(
    name: str, width: float = 0.6, depth: float = 0.62, height: float = 0.9, top: float = 0.04
) -> Assembly:
    """Build a base cabinet with a worktop; the worktop is a ``"counter"`` support.

    Parameters
    ----------
    name : str
        Part name.
    width, depth : float
        Worktop extents along x and y, metres.
    height : float
        Height of the worktop surface, metres.
    top : float
        Worktop thickness, metres.

    Returns
    -------
    assembly : Assembly
        The unit in its local frame.
    """
    a = Assembly(name, "counter")
    _base_cabinet(a, width, depth, height - top)
    lo = np.array([-width / 2, -depth / 2, height - top])
    hi = np.array([width / 2, depth / 2, height])
    a.box(tuple(lo), tuple(hi))
    a.support_box_top("top", "counter", lo, hi)
    return a


def sink_unit(
    name: str,
    width: float = 0.8,
    depth: float = 0.62,
    height: float = 0.9,
    basin: tuple[float, float, float] = (0.5, 0.4, 0.2),
    tap_height: float = 0.25,
) -> Assembly:
    """Counter unit with a rectangular basin and a tap whose outlet points down into it.

    The basin is an exact box cavity: the cabinet below it plus four worktop blocks around it,
    all convex. The worktop support has the basin opening and the tap's pillar as holes; the
    basin floor is a ``"basin"`` support; the tap outlet flows along -z onto it.

    Parameters
    ----------
    name : str
        Part name.
    width, depth, height : float
        Worktop extents and surface height, metres.
    basin : (3,) float
        Basin opening width (x), depth (y) and depth below the worktop (z), metres.
    tap_height : float
        Height of the tap's spout axis above the worktop, metres.

    Returns
    -------
    assembly : Assembly
        The unit in its local frame.
    """
    a = Assembly(name, "sink")
    bw, bd, bz = basin
    x, y = width / 2, depth / 2
    floor_z = height - bz
    by = -0.02  # basin centre, a little towards the front
    front = -y + _NOSING
    _base_cabinet(a, width, depth, floor_z)
    a.box((-x, front, floor_z), (-bw / 2, y, height))
    a.box((bw / 2, front, floor_z), (x, y, height))
    a.box((-bw / 2, front, floor_z), (bw / 2, by - bd / 2, height))
    a.box((-bw / 2, by + bd / 2, floor_z), (bw / 2, y, height))
    a.box((-x, -y, height - 0.04), (x, front, height))
    # Tap: pillar on the back strip, a spout towards the basin centre, a nozzle pointing down.
    pillar_y, pillar_r, spout_r = (by + bd / 2 + y) / 2, 0.022, 0.012
    spout_z = height + tap_height
    outlet_z = spout_z - 0.05
    a.prism((0.0, pillar_y, height), (0.0, pillar_y, spout_z + spout_r), pillar_r)
    a.prism((0.0, pillar_y, spout_z), (0.0, by - spout_r, spout_z), spout_r)
    a.prism((0.0, by, spout_z + spout_r), (0.0, by, outlet_z), spout_r)
    opening = rectangle_xy((-bw / 2, by - bd / 2), (bw / 2, by + bd / 2))
    pillar = regular_polygon_xy((0.0, pillar_y), pillar_r, 16)
    a.support("top", "counter", rectangle_xy((-x, -y), (x, y)), height, (opening, pillar))
    a.support("basin", "basin", opening, floor_z)
    a.tap("tap", (0.0, by, outlet_z), (0.0, 0.0, -1.0), "basin")
    return a


def wall_shelf(
    name: str, width: float = 0.8, depth: float = 0.25, height: float = 1.5, board: float = 0.025
) -> Assembly:
    """Floating wall shelf: a board on two wedge brackets; the board top is a ``"shelf"`` support.

    Parameters
    ----------
    name : str
        Part name.
    width, depth : float
        Board extents, metres (the back edge at +y goes against the wall).
    height : float
        Height of the board's top surface, metres.
    board : float
        Board thickness, metres.

    Returns
    -------
    assembly : Assembly
        The shelf in its local frame.
    """
    a = Assembly(name, "wall_shelf")
    x, y = width / 2, depth / 2
    lo, hi = np.array([-x, -y, height - board]), np.array([x, y, height])
    a.box(tuple(lo), tuple(hi))
    under = height - board
    for bx in (-x + 0.08, x - 0.08):
        wedge = [
            (bx + sx, yy, zz)
            for sx in (-0.01, 0.01)
            for yy, zz in ((y, under), (y - 0.8 * depth, under), (y, under - 0.6 * depth))
        ]
        a.hull(np.array(wedge))
    a.support_box_top("board", "shelf", lo, hi)
    return a


def hook_rail(
    name: str, n_hooks: int = 4, spacing: float = 0.12, height: float = 1.6, arm: float = 0.07
) -> Assembly:
    """Wall board with J hooks sticking out along -y; one hook annotation per hook.

    Parameters
    ----------
    name : str
        Part name.
    n_hooks : int
        Number of hooks.
    spacing : float
        Distance between hooks, metres.
    height : float
        Height of the hook arms' axes, metres.
    arm : float
        Arm length from the board's face, metres.

    Returns
    -------
    assembly : Assembly
        The rail in its local frame.
    """
    a = Assembly(name, "hook_rail")
    board_t, wire, tip = 0.02, 0.005, 0.025
    length = spacing * n_hooks
    face = -board_t
    a.box((-length / 2, face, height - 0.04), (length / 2, 0.0, height + 0.04))
    for k in range(n_hooks):
        hx = -length / 2 + spacing * (k + 0.5)
        end = face - arm
        a.prism((hx, face + 0.005, height), (hx, end, height), wire)
        a.prism((hx, end, height - wire), (hx, end, height + tip), wire)
        saddle = (hx, end + 2.5 * wire, height + wire)
        a.hook(f"hook_{k}", saddle, (0.0, -1.0, 0.0))
    a.recentre()
    return a


def bookshelf(
    name: str, width: float = 0.8, depth: float = 0.32, height: float = 1.8, spacing: float = 0.35
) -> Assembly:
    """Open bookshelf: sides, a back, a lid and boards; every board top is a ``"shelf"`` support.

    Parameters
    ----------
    name : str
        Part name.
    width, depth, height : float
        Outer extents, metres.
    spacing : float
        Target distance between boards, metres (adjusted to fit the height evenly).

    Returns
    -------
    assembly : Assembly
        The shelf in its local frame.
    """
    a = Assembly(name, "bookshelf")
    t, back, plinth = 0.02, 0.006, 0.08
    x, y = width / 2, depth / 2
    a.box((-x, -y, 0.0), (-x + t, y, height - t))
    a.box((x - t, -y, 0.0), (x, y, height - t))
    a.box((-x + t, y - back, 0.0), (x - t, y, height - t))
    a.box((-x + t, -y, 0.0), (x - t, y - back, plinth))
    lid_lo, lid_hi = np.array([-x, -y, height - t]), np.array([x, y, height])
    a.box(tuple(lid_lo), tuple(lid_hi))
    a.support_box_top("lid", "shelf", lid_lo, lid_hi)
    n_gaps = max(1, round((height - t - plinth) / spacing))
    levels = np.linspace(plinth, height - t, n_gaps + 1)[:-1]
    for k, z in enumerate(levels):
        top = z if k == 0 else z + t / 2
        if k > 0:
            a.box((-x + t, -y, top - t), (x - t, y - back, top))
        a.support(f"board_{k}", "shelf", rectangle_xy((-x + t, -y), (x - t, y - back)), top)
    return a
