"""The demo's embedded example: one Place interaction trained and detected on built-in scenes.

Everything is generated in code (no data files): a procedural bowl (the size of the authors'
``bowl.ply``), a table top to train on, and a small room to detect in with a floor, a table, a
wall, a shelf and a low overhang. The room's ground truth is known: Place should be found on
the free horizontal surfaces and not on the wall or under the overhang.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afford_sim._typing import Vector3
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import bowl_mesh, box_mesh, merge_meshes

__all__ = ["DemoRoom", "demo_query_object", "demo_room", "demo_training_table"]


@dataclass(frozen=True)
class DemoRoom:
    """The demo room and its ground-truth regions.

    Attributes
    ----------
    mesh : TriangleMesh
        Room geometry, world frame, z up, metres.
    free_surface_heights_m : tuple of float
        Heights of the free horizontal support surfaces (floor, table top, shelf top).
    wall_x_m : float
        x of the wall's inner face, metres.
    overhang_lo_m, overhang_hi_m : (3,) float64
        Box under the overhang (free space too low for the bowl), metres.
    """

    mesh: TriangleMesh
    free_surface_heights_m: tuple[float, ...]
    wall_x_m: float
    overhang_lo_m: Vector3
    overhang_hi_m: Vector3


def demo_query_object() -> TriangleMesh:
    """Return the demo's query object: a bowl 14.6 cm across and 4.7 cm tall, base at z = 0."""
    return bowl_mesh()


def demo_training_table() -> TriangleMesh:
    """Return the training scene object: a 1.2 x 0.8 m table top, top face at z = 0."""
    return box_mesh([-0.6, -0.4, -0.04], [0.6, 0.4, 0.0])


def demo_room() -> DemoRoom:
    """Build the demo room (3 x 2.5 m floor, wall at x = 1.5 m, table, shelf and overhang)."""
    floor = box_mesh([-1.5, -1.25, -0.05], [1.5, 1.25, 0.0])
    wall = box_mesh([1.5, -1.25, 0.0], [1.6, 1.25, 2.0])
    table = box_mesh([-0.9, 0.2, 0.70], [0.1, 0.9, 0.74])
    legs = [
        box_mesh([x, y, 0.0], [x + 0.04, y + 0.04, 0.70])
        for x in (-0.9, 0.06)
        for y in (0.2, 0.86)
    ]
    shelf = box_mesh([1.1, -1.0, 0.40], [1.5, 0.2, 0.42])
    overhang = box_mesh([-1.2, -1.1, 0.025], [-0.5, -0.5, 0.06])
    overhang_posts = [
        box_mesh([x, y, 0.0], [x + 0.02, y + 0.02, 0.025])
        for x in (-1.2, -0.52)
        for y in (-1.1, -0.52)
    ]
    mesh = merge_meshes(floor, wall, table, *legs, shelf, overhang, *overhang_posts)
    return DemoRoom(
        mesh=mesh,
        free_surface_heights_m=(0.0, 0.74, 0.42),
        wall_x_m=1.5,
        overhang_lo_m=np.array([-1.2, -1.1, -0.01]),
        overhang_hi_m=np.array([-0.5, -0.5, 0.025]),
    )
