"""Kitchen recipe: a counter run with a sink along the back wall, shelves, hooks, a table.

Sizes follow ordinary fitted kitchens: worktops 0.86-0.92 m high and 0.60-0.65 m deep, base
units 0.4-1.2 m wide, a 0.5 x 0.4 m basin 0.18-0.22 m deep, wall shelves 1.4-1.6 m up, a hook
rail at 1.5-1.7 m. Optional pieces (an L-shaped run on the left wall, a pantry shelf, a small
table with chairs or stools) are drawn by chance and left out when they do not fit.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from afford_sim.scenes.rooms.assembly import Furnishing
from afford_sim.scenes.rooms.fittings import (
    bookshelf,
    counter_unit,
    hook_rail,
    sink_unit,
    wall_shelf,
)
from afford_sim.scenes.rooms.furnishings import chair, stool, table
from afford_sim.scenes.rooms.generate import Scene, assemble_scene, draw_room_size
from afford_sim.scenes.rooms.layout import TOLERANCE, Layout, place_chairs_around, room_walls

__all__ = ["build_kitchen"]

_UNIT_WIDTHS_M = (0.4, 0.5, 0.6, 0.8, 1.0, 1.2)
"""Widths of base units, metres."""
_SINK_WIDTHS_M = (0.8, 0.9, 1.0)
"""Widths of sink units, metres."""
_WALKWAY_M = 0.6
"""Free space kept around the free-standing table, metres."""


def _counter_run(
    layout: Layout, rng: np.random.Generator, wall_name: str, start: float, length: float,
    height: float, depth: float, with_sink: bool, first_index: int,
) -> list[Furnishing]:  # fmt: skip
    """Fill ``length`` metres of a wall with touching base units, one of them the sink."""
    widths: list[float] = []
    sink_width = float(rng.choice(_SINK_WIDTHS_M)) if with_sink else 0.0
    remaining = length - sink_width
    while remaining >= min(_UNIT_WIDTHS_M):
        w = float(rng.choice([w for w in _UNIT_WIDTHS_M if w <= remaining]))
        widths.append(w)
        remaining -= w
    sink_at = int(rng.integers(len(widths) + 1)) if with_sink else -1
    if with_sink:
        widths.insert(sink_at, sink_width)
    wall = room_walls(layout.width_m, layout.depth_m)[wall_name]
    basin = (0.5, float(rng.uniform(0.38, 0.42)), float(rng.uniform(0.18, 0.22)))
    tap_height = float(rng.uniform(0.22, 0.3))
    placed, edge = [], start
    for k, w in enumerate(widths):
        name = f"{'sink' if k == sink_at else 'counter'}_{first_index + k}"
        if k == sink_at:
            unit = sink_unit(name, w, depth, height, basin, tap_height)
        else:
            unit = counter_unit(name, w, depth, height)
        item = unit.place(wall.pose_at(edge + w / 2, depth))
        if not layout.add(item, -TOLERANCE.touch_m):
            break
        placed.append(item)
        edge += w
    return placed


def build_kitchen(rng: np.random.Generator) -> Scene:
    """Build a kitchen from ``rng`` (see the module docstring for what goes in).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of every random choice.

    Returns
    -------
    scene : Scene
        The kitchen with its annotations.
    """
    width, depth, height = draw_room_size(rng)
    layout = Layout(width, depth, rng)
    walls = room_walls(width, depth)
    top_h, top_d = float(rng.uniform(0.86, 0.92)), float(rng.uniform(0.6, 0.65))
    start = float(rng.uniform(0.0, 0.4))
    length = float(rng.uniform(1.8, min(3.6, width - start - 0.2)))
    run = _counter_run(layout, rng, "back", start, length, top_h, top_d, True, 0)
    if rng.random() < 0.5:
        left_len = float(rng.uniform(0.8, min(1.8, depth - top_d - 0.8)))
        left_start = depth - top_d - 0.02 - left_len
        run += _counter_run(layout, rng, "left", left_start, left_len, top_h, top_d, False,
                            len(run))  # fmt: skip
    for k in range(int(rng.integers(1, 3))):
        shelf_top = top_h + float(rng.uniform(0.5, 0.7))
        w, d = float(rng.uniform(0.6, 1.2)), float(rng.uniform(0.2, 0.3))
        layout.place_along_walls(partial(wall_shelf, f"wall_shelf_{k}", w, d, shelf_top),
                                 [walls["back"]], 0.05, mount="wall", gap_m=0.0)  # fmt: skip
    n_hooks, spacing = int(rng.integers(3, 6)), float(rng.uniform(0.1, 0.15))
    hook_z = float(rng.uniform(1.5, 1.7))
    layout.place_along_walls(
        lambda: hook_rail("hook_rail_0", n_hooks, spacing, hook_z),
        [walls["right"], walls["left"]], 0.05, mount="wall", gap_m=0.0,
    )  # fmt: skip
    if rng.random() < 0.5:
        w, h = float(rng.uniform(0.6, 0.9)), float(rng.uniform(1.6, 2.0))
        layout.place_along_walls(
            lambda: bookshelf("bookshelf_0", w, float(rng.uniform(0.3, 0.4)), h),
            [walls["right"], walls["left"]], 0.05,
        )  # fmt: skip
    if rng.random() < 0.8:
        tw, td = float(rng.uniform(0.8, 1.2)), float(rng.uniform(0.6, 0.8))
        th = float(rng.uniform(0.72, 0.76))
        region = (0.5, 0.5, width - 0.5, depth - top_d - 0.8)
        placed = layout.place_free(
            lambda: table("table_0", tw, td, th), _WALKWAY_M, region=region
        )
        if placed is not None:
            if rng.random() < 0.5:
                seat_h = float(rng.uniform(0.43, 0.47))
                build = lambda name: chair(name, float(rng.uniform(0.42, 0.46)), seat_h)  # noqa: E731
            else:
                seat_h = float(rng.uniform(0.45, 0.5))
                build = lambda name: stool(name, float(rng.uniform(0.15, 0.18)), seat_h)  # noqa: E731
            place_chairs_around(layout, placed, tw, td, build, int(rng.integers(1, 4)))
    return assemble_scene("kitchen", (width, depth, height), layout.placed)
