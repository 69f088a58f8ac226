"""Procedural query objects and scene objects at real-world sizes.

The object library (:mod:`afford_sim.scenes.library`) builds 68 query objects by name, each with
its material, plausible real extents and named functional parts; the furniture
(:mod:`afford_sim.scenes.furniture`) builds the scene objects of the training interactions with
their anchor points. Everything is metres, z up, watertight.

Importing this package imports ``manifold3d`` (the boolean engine); ``import afford_sim`` does
not import this package.
"""

from afford_sim.scenes.anchors import Anchors
from afford_sim.scenes.furniture import build_furniture
from afford_sim.scenes.furniture import furniture_names
from afford_sim.scenes.library import ObjectSpec
from afford_sim.scenes.library import build_object
from afford_sim.scenes.library import object_names
from afford_sim.scenes.library import object_spec
from afford_sim.scenes.parts import ObjectGeometry
from afford_sim.scenes.parts import Part

__all__ = [
    "Anchors",
    "ObjectGeometry",
    "ObjectSpec",
    "Part",
    "build_furniture",
    "build_object",
    "furniture_names",
    "object_names",
    "object_spec",
]
