"""Office recipe: desks with chairs, bookshelves, a coat stand or a hook rail, a meeting table.

Sizes are those of ordinary office furniture: desks 1.2-1.6 x 0.6-0.8 m with the top at
0.72-0.76 m (some with a drawer pedestal), office chairs with the seat at 0.44-0.5 m,
bookshelves 1.2-2.0 m tall, hooks at 1.5-1.7 m. One desk always fits; the other pieces are
drawn by chance and left out when they do not fit.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from afford_sim.scenes.rooms.assembly import planar_pose
from afford_sim.scenes.rooms.fittings import bookshelf, hook_rail
from afford_sim.scenes.rooms.furnishings import chair, coat_stand, table
from afford_sim.scenes.rooms.generate import Scene, assemble_scene, draw_room_size
from afford_sim.scenes.rooms.layout import Layout, place_chairs_around, room_walls

__all__ = ["build_office"]

_CHAIR_GAP_M = (0.1, 0.3)
"""Range of the gap between a desk's front edge and its chair, metres."""


def build_office(rng: np.random.Generator) -> Scene:
    """Build an office from ``rng`` (see the module docstring for what goes in).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of every random choice.

    Returns
    -------
    scene : Scene
        The office with its annotations.
    """
    width, depth, height = draw_room_size(rng)
    layout = Layout(width, depth, rng)
    walls = room_walls(width, depth)
    order = [walls[n] for n in rng.permutation(["back", "left", "right"])]
    for k in range(int(rng.integers(1, 3))):
        dw, dd = float(rng.uniform(1.2, 1.6)), float(rng.uniform(0.6, 0.8))
        dh, ped = float(rng.uniform(0.72, 0.76)), bool(rng.random() < 0.5)
        desk = layout.place_along_walls(
            partial(table, f"desk_{k}", dw, dd, dh, kind="desk", pedestal=ped), order, 0.3
        )
        if desk is None:
            continue
        seat, seat_h = float(rng.uniform(0.44, 0.5)), float(rng.uniform(0.44, 0.5))
        gap = float(rng.uniform(*_CHAIR_GAP_M))
        office_chair = chair(f"desk_{k}_chair", seat, seat_h, float(rng.uniform(0.9, 1.05)))
        lo, hi = office_chair.local_bounds()
        reach = dd / 2 + gap + float(hi[1] - lo[1]) / 2
        T_desk_chair = planar_pose(0.0, -reach, np.pi)
        layout.add(office_chair.place(desk.part.T_world_part @ T_desk_chair), 0.02)
    for k in range(int(rng.integers(1, 3))):
        bw, bh = float(rng.uniform(0.6, 1.0)), float(rng.uniform(1.2, 2.0))
        bd = float(rng.uniform(0.28, 0.4))
        layout.place_along_walls(partial(bookshelf, f"bookshelf_{k}", bw, bd, bh), order[::-1], 0.1)
    if rng.random() < 0.5:
        stand_h, stand_r = float(rng.uniform(1.7, 1.85)), float(rng.uniform(0.2, 0.25))
        layout.place_free(lambda: coat_stand("coat_stand_0", stand_h, stand_r), 0.15)
    else:
        n_hooks, spacing = int(rng.integers(3, 6)), float(rng.uniform(0.1, 0.15))
        hook_z = float(rng.uniform(1.5, 1.7))
        layout.place_along_walls(lambda: hook_rail("hook_rail_0", n_hooks, spacing, hook_z),
                                 order, 0.05, mount="wall", gap_m=0.0)
    if rng.random() < 0.4:
        tw, td = float(rng.uniform(0.8, 1.2)), float(rng.uniform(0.8, 1.0))
        meeting = layout.place_free(lambda: table("table_0", tw, td, 0.74), 0.6,
                                    region=(0.8, 0.8, width - 0.8, depth - 0.8))
        if meeting is not None:
            place_chairs_around(layout, meeting, tw, td, lambda name: chair(name), 2)
    return assemble_scene("office", (width, depth, height), layout.placed)
