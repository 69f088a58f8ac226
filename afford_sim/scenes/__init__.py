"""Procedural query objects and scene objects at real-world sizes.

The object library (:mod:`afford_sim.scenes.objects.library`) builds 68 query objects by name, each
with
its material, plausible real extents and named functional parts; the furniture
(:mod:`afford_sim.scenes.furniture.builders`) builds the scene objects of the training interactions
with
their anchor points. Everything is metres, z up, watertight.

Importing this package imports ``manifold3d`` (the boolean engine); ``import afford_sim`` does
not import this package.
"""

from afford_sim.scenes.furniture.anchors import Anchors
from afford_sim.scenes.furniture.builders import build_furniture
from afford_sim.scenes.furniture.builders import furniture_names
from afford_sim.scenes.objects.library import ObjectSpec
from afford_sim.scenes.objects.library import build_object
from afford_sim.scenes.objects.library import object_names
from afford_sim.scenes.objects.library import object_spec
from afford_sim.scenes.objects.parts import ObjectGeometry
from afford_sim.scenes.objects.parts import Part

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
