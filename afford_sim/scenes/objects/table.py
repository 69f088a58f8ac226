"""The object table: each library object's builder, material, and plausible real-world extents.

Not to be confused with the *affordance catalogue* (``descriptors/catalogue.toml``,
:mod:`afford_sim.descriptors.catalogue`), which lists example interactions.

One row per object. ``extent`` is the ``(3, 2)`` range ``[(x_min, x_max), (y_min, y_max),
(z_min, z_max)]`` of bounding-box sizes a real item of that kind has in the object frame
(metres); the tests check every build falls inside it. Give ``density`` (kg/m^3) for things
that are solid through (fruit, bricks, cutlery, ceramic walls) and ``mass`` (kg) for things that
are hollow or mixed (electronics, a full bottle, a cap): the effective density then follows
from the built volume. Sources: the YCB object set (Calli et al. 2015) for its items, product
sheets for the rest; materials at usual densities (ceramic 2400, glass 2500, aluminium 2700,
cast iron 7200, steel 7850, wood 600-700, polypropylene 900-950, fruit 850-1000).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from afford_sim.scenes.objects import body as objects_body
from afford_sim.scenes.objects import electronics as objects_electronics
from afford_sim.scenes.objects import food as objects_food
from afford_sim.scenes.objects import hanging as objects_hanging
from afford_sim.scenes.objects import household as objects_household
from afford_sim.scenes.objects import kitchen as objects_kitchen
from afford_sim.scenes.objects import tools as objects_tools
from afford_sim.scenes.objects import vessels as objects_vessels
from afford_sim.scenes.objects.parts import ObjectGeometry

__all__ = ["OBJECT_TABLE", "Entry", "Extent"]

Extent = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class Entry:
    """One row of the object table (see the module docstring for the fields' meaning and units)."""

    name: str
    builder: Callable[[], ObjectGeometry]
    category: str
    extent: Extent
    density: float | None = None
    mass: float | None = None
    solid: bool = True


def _e(
    name: str,
    builder: Callable[[], ObjectGeometry],
    category: str,
    x: tuple[float, float],
    y: tuple[float, float],
    z: tuple[float, float],
    *,
    density: float | None = None,
    mass: float | None = None,
) -> Entry:
    return Entry(name, builder, category, (x, y, z), density, mass)


_food, _kit, _ves = objects_food, objects_kitchen, objects_vessels
_home, _elec, _hang, _tool = objects_household, objects_electronics, objects_hanging, objects_tools

# The table reads better one row per object than as formatter blocks.
# fmt: off
OBJECT_TABLE: tuple[Entry, ...] = (
    # Fruit and groceries.
    _e("apple", _food.build_apple, "food", (0.06, 0.1), (0.06, 0.1), (0.05, 0.1), density=850),
    _e("banana", _food.build_banana, "food", (0.15, 0.25), (0.03, 0.05), (0.03, 0.08), density=950),
    _e("lemon", _food.build_lemon, "food", (0.05, 0.09), (0.04, 0.07), (0.04, 0.07), density=950),
    _e("orange", _food.build_orange, "food", (0.06, 0.1), (0.06, 0.1), (0.06, 0.1), density=950),
    _e("pear", _food.build_pear, "food", (0.055, 0.09), (0.055, 0.09), (0.08, 0.14), density=1000),
    _e("crackers-box", _food.build_crackers_box, "food",
       (0.14, 0.2), (0.05, 0.08), (0.18, 0.26), mass=0.411),
    _e("pudding-box", _food.build_pudding_box, "food",
       (0.09, 0.13), (0.07, 0.1), (0.025, 0.05), mass=0.187),
    _e("spam-can", _food.build_spam_can, "food",
       (0.09, 0.11), (0.05, 0.065), (0.07, 0.095), mass=0.37),
    _e("coffee-can", _food.build_coffee_can, "food",
       (0.08, 0.16), (0.08, 0.16), (0.1, 0.2), mass=0.414),
    _e("mustard-bottle", _food.build_mustard_bottle, "food",
       (0.08, 0.11), (0.04, 0.07), (0.15, 0.22), mass=0.603),
    _e("wine-bottle", _food.build_wine_bottle, "food",
       (0.06, 0.09), (0.06, 0.09), (0.27, 0.35), mass=1.25),
    _e("bleach", _food.build_bleach, "household",
       (0.08, 0.12), (0.05, 0.08), (0.2, 0.3), mass=1.131),
    _e("detergent", _food.build_detergent, "household",
       (0.12, 0.25), (0.08, 0.15), (0.2, 0.35), mass=3),
    # Vessels (open, hollow).
    _e("bowl", _ves.build_bowl, "vessel", (0.12, 0.2), (0.12, 0.2), (0.04, 0.09), density=2400),
    _e("plate", _ves.build_plate, "vessel", (0.2, 0.3), (0.2, 0.3), (0.015, 0.04), density=2400),
    _e("cup", _ves.build_cup, "vessel", (0.06, 0.1), (0.06, 0.1), (0.07, 0.13), density=900),
    _e("glass", _ves.build_glass, "vessel", (0.05, 0.1), (0.05, 0.1), (0.08, 0.16), density=2500),
    _e("mug", _ves.build_mug, "vessel", (0.09, 0.15), (0.065, 0.1), (0.08, 0.12), density=2400),
    _e("pitcher", _ves.build_pitcher, "vessel",
       (0.18, 0.28), (0.1, 0.18), (0.18, 0.3), density=2400),
    _e("tea-pot", _ves.build_tea_pot, "vessel",
       (0.2, 0.35), (0.12, 0.22), (0.1, 0.25), density=2400),
    _e("saucepan", _ves.build_saucepan, "vessel",
       (0.28, 0.45), (0.14, 0.24), (0.07, 0.16), density=3500),
    _e("frying-pan", _ves.build_frying_pan, "vessel",
       (0.35, 0.55), (0.2, 0.32), (0.04, 0.12), density=2700),
    _e("casserole", _ves.build_casserole, "vessel",
       (0.25, 0.4), (0.2, 0.32), (0.08, 0.18), density=7200),
    _e("pot", _ves.build_pot, "vessel", (0.25, 0.4), (0.18, 0.32), (0.15, 0.3), density=2700),
    _e("bucket", _ves.build_bucket, "vessel", (0.25, 0.4), (0.25, 0.4), (0.2, 0.4), density=950),
    _e("bin", _ves.build_bin, "vessel", (0.2, 0.4), (0.2, 0.4), (0.25, 0.5), mass=0.6),
    # Kitchen utensils and appliances.
    _e("fork", _kit.build_fork, "kitchen",
       (0.15, 0.23), (0.015, 0.035), (0.002, 0.03), density=7900),
    _e("knife", _kit.build_knife, "kitchen", (0.18, 0.35), (0.015, 0.05), (0.002, 0.03), mass=0.1),
    _e("spoon", _kit.build_spoon, "kitchen",
       (0.14, 0.22), (0.03, 0.06), (0.005, 0.03), density=7900),
    _e("spatula", _kit.build_spatula, "kitchen",
       (0.25, 0.38), (0.05, 0.12), (0.005, 0.03), density=1150),
    _e("sponge", _kit.build_sponge, "kitchen",
       (0.08, 0.15), (0.05, 0.1), (0.015, 0.05), density=60),
    _e("toaster", _kit.build_toaster, "kitchen", (0.22, 0.4), (0.12, 0.25), (0.15, 0.25), mass=1.8),
    _e("coffee-maker", _kit.build_coffee_maker, "kitchen",
       (0.15, 0.3), (0.18, 0.35), (0.28, 0.45), mass=2.5),
    # Household.
    _e("big-box", _home.build_big_box, "household", (0.4, 0.8), (0.3, 0.6), (0.3, 0.6), mass=1.5),
    _e("book", _home.build_book, "household", (0.15, 0.3), (0.1, 0.25), (0.01, 0.06), density=750),
    _e("notebook", _home.build_notebook, "household",
       (0.2, 0.33), (0.14, 0.25), (0.005, 0.03), density=700),
    _e("brick", _home.build_brick, "household",
       (0.19, 0.23), (0.09, 0.11), (0.05, 0.08), density=1900),
    _e("flower", _home.build_flower, "household", (0.05, 0.2), (0.05, 0.2), (0.25, 0.6), mass=0.35),
    _e("plant", _home.build_plant, "household", (0.2, 0.5), (0.2, 0.5), (0.35, 0.8), mass=3),
    _e("lamp", _home.build_lamp, "household", (0.15, 0.45), (0.1, 0.3), (0.3, 0.7), mass=1.2),
    _e("football", _home.build_football, "household",
       (0.2, 0.24), (0.2, 0.24), (0.2, 0.24), mass=0.43),
    _e("marker", _home.build_marker, "household",
       (0.1, 0.16), (0.01, 0.03), (0.01, 0.03), mass=0.018),
    _e("pencil", _home.build_pencil, "household",
       (0.15, 0.2), (0.005, 0.01), (0.005, 0.01), density=700),
    _e("chair", _home.build_chair, "household", (0.4, 0.6), (0.4, 0.6), (0.75, 1.05), density=600),
    _e("stool", _home.build_stool, "household", (0.3, 0.5), (0.3, 0.5), (0.4, 0.8), density=650),
    # Electronics.
    _e("laptop", _elec.build_laptop, "electronics",
       (0.28, 0.4), (0.2, 0.35), (0.15, 0.3), mass=1.4),
    _e("pc-case", _elec.build_pc_case, "electronics",
       (0.15, 0.25), (0.35, 0.55), (0.35, 0.55), mass=8),
    _e("pc-monitor", _elec.build_pc_monitor, "electronics",
       (0.45, 0.7), (0.15, 0.3), (0.35, 0.6), mass=4.5),
    _e("pc-mouse", _elec.build_pc_mouse, "electronics",
       (0.09, 0.13), (0.05, 0.08), (0.03, 0.05), mass=0.09),
    _e("printer", _elec.build_printer, "electronics",
       (0.35, 0.55), (0.3, 0.5), (0.15, 0.35), mass=6),
    _e("tv-remote", _elec.build_tv_remote, "electronics",
       (0.12, 0.25), (0.035, 0.07), (0.012, 0.035), mass=0.12),
    # Things that hang.
    _e("cap", _hang.build_cap, "hanging", (0.22, 0.32), (0.16, 0.22), (0.08, 0.14), mass=0.1),
    _e("hat", _hang.build_hat, "hanging", (0.25, 0.45), (0.25, 0.45), (0.08, 0.2), mass=0.15),
    _e("coat-hanger", _hang.build_coat_hanger, "hanging",
       (0.35, 0.5), (0.005, 0.05), (0.12, 0.26), mass=0.15),
    _e("handbag", _hang.build_handbag, "hanging", (0.2, 0.45), (0.08, 0.2), (0.2, 0.45), mass=0.8),
    _e("headphones", _hang.build_headphones, "hanging",
       (0.14, 0.25), (0.05, 0.12), (0.15, 0.25), mass=0.3),
    _e("umbrella", _hang.build_umbrella, "hanging", (0.08, 0.2), (0.03, 0.1), (0.7, 1.0), mass=0.5),
    # Tools and hardware.
    _e("clamps", _tool.build_clamps, "tool",
       (0.06, 0.15), (0.15, 0.35), (0.015, 0.05), density=4500),
    _e("drill", _tool.build_drill, "tool", (0.15, 0.3), (0.05, 0.1), (0.15, 0.28), mass=1.2),
    _e("hammer", _tool.build_hammer, "tool", (0.25, 0.4), (0.08, 0.16), (0.02, 0.04), mass=0.6),
    _e("nail", _tool.build_nail, "tool",
       (0.04, 0.12), (0.005, 0.015), (0.005, 0.015), density=7850),
    _e("padlock", _tool.build_padlock, "tool",
       (0.03, 0.07), (0.015, 0.035), (0.05, 0.11), density=6000),
    _e("scissors", _tool.build_scissors, "tool",
       (0.15, 0.25), (0.05, 0.1), (0.004, 0.015), density=6500),
    _e("screwdriver", _tool.build_screwdriver, "tool",
       (0.15, 0.3), (0.02, 0.04), (0.02, 0.04), mass=0.08),
    _e("tape", _tool.build_tape, "tool", (0.08, 0.14), (0.08, 0.14), (0.02, 0.06), density=1400),
    _e("tool-box", _tool.build_tool_box, "tool", (0.3, 0.6), (0.15, 0.3), (0.15, 0.35), mass=2),
    _e("wrench", _tool.build_wrench, "tool",
       (0.12, 0.3), (0.02, 0.06), (0.004, 0.015), density=7850),
    # People.
    _e("human-sitting", objects_body.build_human_sitting, "body",
       (0.6, 0.9), (0.4, 0.65), (1.15, 1.45), mass=75),
)
# fmt: on
"""Every library object, one :class:`Entry` each."""
