"""Living-room recipe: a sofa with a coffee table, a bookshelf, a coat stand, a dining corner.

Sizes are those of ordinary furniture: sofas 1.6-2.2 m wide with the cushion at 0.42-0.46 m,
coffee tables 0.40-0.46 m high, dining tables 0.73-0.76 m high with 0.45 m chairs, bookshelves
1.2-2.0 m tall, coat stands 1.7-1.85 m. The sofa always fits; the other pieces are drawn by
chance and left out when they do not fit.
"""

from __future__ import annotations

import numpy as np

from afford_sim.scenes.rooms.assembly import planar_pose
from afford_sim.scenes.rooms.fittings import bookshelf
from afford_sim.scenes.rooms.furnishings import chair, coat_stand, sofa, table
from afford_sim.scenes.rooms.generate import Scene, assemble_scene, draw_room_size
from afford_sim.scenes.rooms.layout import Layout, place_chairs_around, room_walls

__all__ = ["build_living_room"]

_WALKWAY_M = 0.6
"""Free space kept around free-standing tables, metres."""


def build_living_room(rng: np.random.Generator) -> Scene:
    """Build a living room from ``rng`` (see the module docstring for what goes in).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of every random choice.

    Returns
    -------
    scene : Scene
        The living room with its annotations.
    """
    width, depth, height = draw_room_size(rng)
    layout = Layout(width, depth, rng)
    walls = room_walls(width, depth)
    order = [walls[n] for n in rng.permutation(["back", "left", "right"])]
    sw, sd = float(rng.uniform(1.6, 2.2)), float(rng.uniform(0.85, 0.95))
    seat_h = float(rng.uniform(0.42, 0.46))
    back_h, arm_h = float(rng.uniform(0.8, 0.9)), float(rng.uniform(0.58, 0.65))
    couch = layout.place_along_walls(
        lambda: sofa("sofa_0", sw, sd, seat_h, back_h, arm_h), order, 0.1
    )
    if couch is not None:
        cw, cd = float(rng.uniform(0.9, min(1.2, sw - 0.4))), float(rng.uniform(0.5, 0.65))
        ch = float(rng.uniform(0.4, 0.46))
        gap = float(rng.uniform(0.35, 0.5))
        T_sofa_table = planar_pose(0.0, -(sd / 2 + gap + cd / 2), 0.0)
        layout.place_at(
            lambda: table("coffee_table_0", cw, cd, ch, kind="coffee_table"),
            couch.part.T_world_part @ T_sofa_table, 0.1,
        )  # fmt: skip
    if rng.random() < 0.8:
        bw, bh = float(rng.uniform(0.6, 1.0)), float(rng.uniform(1.2, 2.0))
        bd = float(rng.uniform(0.28, 0.4))
        layout.place_along_walls(lambda: bookshelf("bookshelf_0", bw, bd, bh), order[1:], 0.1)
    if rng.random() < 0.7:
        tw, td = float(rng.uniform(0.9, 1.4)), float(rng.uniform(0.7, 0.9))
        th = float(rng.uniform(0.73, 0.76))
        dining = layout.place_free(lambda: table("table_0", tw, td, th), _WALKWAY_M,
                                   region=(0.8, 0.8, width - 0.8, depth - 0.8))  # fmt: skip
        if dining is not None:
            chair_seat, chair_h = float(rng.uniform(0.42, 0.48)), float(rng.uniform(0.43, 0.47))
            place_chairs_around(layout, dining, tw, td,
                                lambda name: chair(name, chair_seat, chair_h),
                                int(rng.integers(2, 5)))  # fmt: skip
    else:
        chair_seat, chair_h = float(rng.uniform(0.44, 0.5)), float(rng.uniform(0.42, 0.46))
        layout.place_free(lambda: chair("chair_0", chair_seat, chair_h), 0.3,
                          yaws_rad=tuple(np.linspace(-np.pi, np.pi, 12, endpoint=False)))
    stand_h, stand_r = float(rng.uniform(1.7, 1.85)), float(rng.uniform(0.2, 0.25))
    layout.place_free(lambda: coat_stand("coat_stand_0", stand_h, stand_r), 0.15,
                      yaws_rad=tuple(np.linspace(0.0, np.pi / 2, 6, endpoint=False)))
    return assemble_scene("living", (width, depth, height), layout.placed)
