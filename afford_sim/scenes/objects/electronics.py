"""Electronics: laptop, computer tower, monitor, mouse, printer, TV remote.

Electronics are mostly air inside a shell, so their object-table entries give an explicit mass
rather than a material density.
"""

from __future__ import annotations

import numpy as np

from afford_sim.scenes.modelling.sections import extrude, rounded_rectangle
from afford_sim.scenes.modelling.solids import box, cylinder, difference, ellipsoid, union
from afford_sim.scenes.objects.parts import ObjectGeometry, box_part, finalize, point_part

__all__ = [
    "build_laptop",
    "build_pc_case",
    "build_pc_monitor",
    "build_pc_mouse",
    "build_printer",
    "build_tv_remote",
]


def build_laptop() -> ObjectGeometry:
    """13-inch laptop, open at 110 degrees: 0.33 x 0.23 x 0.018 m base, 0.22 m screen."""
    base = extrude([rounded_rectangle((0.33, 0.23), 0.01)], 0.018, offset=0.009)
    lid = box((0.33, 0.006, 0.22), (0.0, 0.003, 0.11)).rotate((-20.0, 0.0, 0.0))
    lid = lid.translate((0.0, 0.108, 0.013))
    keys = box((0.28, 0.11, 0.002), (0.0, 0.02, 0.0185))
    solid = union([base, lid, keys])
    parts = {
        "keyboard": box_part((-0.14, -0.035, 0.018), (0.14, 0.075, 0.0195)),
        "palm_rest": point_part((0.0, -0.08, 0.018)),
        "screen_top": point_part((0.0, 0.108 + 0.22 * np.sin(np.deg2rad(20)), 0.013 + 0.207)),
    }
    return finalize(solid, parts)


def build_pc_case() -> ObjectGeometry:
    """Mid-tower computer case: 0.2 x 0.45 x 0.45 m on four feet."""
    body = box((0.2, 0.45, 0.44), (0.0, 0.0, 0.23))
    feet = [
        cylinder(0.015, (sx * 0.075, sy * 0.19, 0.0), (sx * 0.075, sy * 0.19, 0.011))
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    front_panel = box((0.19, 0.006, 0.42), (0.0, -0.227, 0.23))
    return finalize(union([body, *feet, front_panel]), {"top": point_part((0.0, 0.0, 0.45))})


def build_pc_monitor() -> ObjectGeometry:
    """24-inch monitor on a stand: 0.54 x 0.045 x 0.32 m panel, 0.45 m tall, 0.22 m base."""
    foot = extrude([rounded_rectangle((0.24, 0.18), 0.03)], 0.015, offset=0.0075)
    neck = box((0.05, 0.025, 0.29), (0.0, 0.042, 0.155))
    panel = box((0.54, 0.025, 0.32), (0.0, 0.0, 0.29))
    back = box((0.3, 0.02, 0.2), (0.0, 0.022, 0.28))
    solid = union([foot, neck, panel, back])
    parts = {
        "screen": box_part((-0.27, -0.0125, 0.13), (0.27, -0.0125, 0.45)),
        "foot": point_part((0.0, -0.06, 0.015)),
    }
    return finalize(solid, parts)


def build_pc_mouse() -> ObjectGeometry:
    """PC mouse: 0.115 x 0.062 x 0.038 m dome, flat bottom."""
    shell = ellipsoid((0.0575, 0.031, 0.045), (0.0, 0.0, -0.007), 24)
    solid = shell.trim_by_plane((0.0, 0.0, 1.0), 0.0)
    wheel = cylinder(0.009, (0.035, -0.002, 0.03), (0.035, 0.002, 0.03), segments=12)
    return finalize(union([solid, wheel]), {"top": point_part((0.0, 0.0, 0.038))})


def build_printer() -> ObjectGeometry:
    """Desktop inkjet/laser printer: 0.42 x 0.36 x 0.2 m, paper slot and output tray recess."""
    body = box((0.42, 0.36, 0.2), (0.0, 0.0, 0.1))
    output = box((0.32, 0.12, 0.05), (0.0, -0.13, 0.11))
    paper_slot = box((0.3, 0.02, 0.06), (0.0, 0.12, 0.19))
    solid = difference(body, [output, paper_slot])
    parts = {
        "top": point_part((0.0, -0.05, 0.2)),
        "output_tray": box_part((-0.16, -0.19, 0.085), (0.16, -0.07, 0.135)),
    }
    return finalize(solid, parts)


def build_tv_remote() -> ObjectGeometry:
    """TV remote control: 0.18 x 0.045 x 0.018 m with a few raised buttons."""
    body = extrude([rounded_rectangle((0.18, 0.045), 0.015)], 0.018, offset=0.009)
    buttons = [
        cylinder(0.005, (x, y, 0.017), (x, y, 0.021), segments=10)
        for x in (-0.04, -0.015, 0.01, 0.035)
        for y in (-0.011, 0.011)
    ]
    power = cylinder(0.006, (0.065, 0.0, 0.017), (0.065, 0.0, 0.021), segments=10)
    return finalize(union([body, *buttons, power]), {"top": point_part((0.0, 0.0, 0.018))})
