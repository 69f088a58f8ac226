"""Where a catalogue entry puts its query object, and whether that placement is sound.

Poses come from the entry's placement (:mod:`afford_sim.descriptors.catalogue`): an anchor
placement puts the bottom-mid of the query's bounding box on the scene object's anchor, lifted
by ``lift_m``; a pose placement gives ``T_scene_object`` itself. A placement must not make the
object interpenetrate the scene object: the exact intersection volume of the two watertight
meshes may be at most ``PlacementTolerance.max_overlap_m3``.

Layering: this module builds meshes with :mod:`afford_sim.scenes`, which depends only on
``geometry`` (it sits beside it), so the descriptors layer still never imports upward.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING

from afford_sim._typing import Pose, Vector3
from afford_sim.descriptors.catalogue_fields import PosePlacement, field_error, unknown_error
from afford_sim.descriptors.tensor import place_on_anchor
from afford_sim.geometry.mesh import TriangleMesh

if TYPE_CHECKING:
    from afford_sim.descriptors.catalogue import CatalogueEntry

__all__ = [
    "PlacementTolerance",
    "check_entry",
    "entry_pose",
    "placement_overlap_m3",
    "scene_anchor",
    "scene_source",
]


@dataclass(frozen=True)
class PlacementTolerance:
    """How much a catalogue placement may interpenetrate its scene object.

    Attributes
    ----------
    max_overlap_m3 : float
        Largest intersection volume of the placed object and the scene object, cubic metres
        (1e-7, i.e. 0.1 cm^3: far below any real contact error, far above round-off).
    """

    max_overlap_m3: float = 1e-7


@cache
def _furniture(name: str) -> tuple[TriangleMesh, dict[str, Vector3]]:
    """Scene mesh and anchors, built once per process (callers must not modify them)."""
    from afford_sim.scenes import build_furniture

    mesh, anchors = build_furniture(name)
    return mesh, anchors.points()


def _scene_point(entry: CatalogueEntry, field: str, name: str) -> Vector3:
    """Return the anchor ``name`` of the entry's scene object (errors name entry and ``field``)."""
    from afford_sim.scenes import furniture_names

    label = repr(entry.name)
    if entry.scene not in furniture_names():
        raise unknown_error(label, "scene", "scene object", entry.scene, furniture_names())
    _, points = _furniture(entry.scene)
    if name not in points:
        raise unknown_error(label, field, f"anchor of {entry.scene}", name, list(points))
    return points[name].copy()


def scene_anchor(entry: CatalogueEntry) -> Vector3:
    """Return the anchor point of an entry's placement.

    Parameters
    ----------
    entry : CatalogueEntry
        The entry.

    Returns
    -------
    anchor : (3,) float64
        The anchor in the scene object's frame, metres (a copy).

    Raises
    ------
    ConfigError
        Unknown scene object or anchor (naming the entry and the field).
    """
    return _scene_point(entry, "placement.anchor", entry.placement.anchor)


def scene_source(entry: CatalogueEntry) -> Vector3 | None:
    """Return the point the entry's ``source`` names (``None`` without one), a copy."""
    return None if entry.source is None else _scene_point(entry, "source", entry.source)


def entry_pose(entry: CatalogueEntry) -> tuple[Pose, Vector3]:
    """Pose of the example interaction and its anchor.

    Parameters
    ----------
    entry : CatalogueEntry
        The entry (its names must be valid).

    Returns
    -------
    T_scene_object : (4, 4) float64
        Pose of the query object in the scene object's frame (maps object to scene). For an
        anchor placement, the bottom-mid of the object mesh's bounding box on the anchor,
        lifted by ``lift_m``.
    anchor : (3,) float64
        The anchor in the scene frame, metres.

    Raises
    ------
    ConfigError
        Unknown object, scene object or anchor (naming the entry and the field).
    """
    from afford_sim.scenes import build_object, object_names

    anchor = scene_anchor(entry)
    if entry.object_name not in object_names():
        raise unknown_error(repr(entry.name), "object", "object", entry.object_name, object_names())
    if isinstance(entry.placement, PosePlacement):
        return entry.placement.T_scene_object(), anchor
    vertices = build_object(entry.object_name).vertices
    return place_on_anchor(vertices, anchor, entry.placement.lift_m), anchor


def placement_overlap_m3(entry: CatalogueEntry) -> float:
    """Volume the placed query object shares with the scene object, cubic metres.

    Parameters
    ----------
    entry : CatalogueEntry
        The entry.

    Returns
    -------
    volume_m3 : float
        Intersection volume of the two watertight meshes (0 when they do not interpenetrate).
    """
    from afford_sim.scenes import build_object
    from afford_sim.scenes.modelling.overlap import intersection_volume

    T_scene_object, _ = entry_pose(entry)
    scene_mesh, _ = _furniture(entry.scene)
    return intersection_volume(scene_mesh, build_object(entry.object_name), T_scene_object)


def check_entry(entry: CatalogueEntry, tolerance: PlacementTolerance | None = None) -> None:
    """Check an entry's names and that its placement does not interpenetrate the scene.

    Parameters
    ----------
    entry : CatalogueEntry
        The entry.
    tolerance : PlacementTolerance, optional
        Allowed intersection volume.

    Raises
    ------
    ConfigError
        Unknown object, scene object or anchor, or an interpenetrating placement; the message
        names the entry and the field.
    """
    tolerance = PlacementTolerance() if tolerance is None else tolerance
    scene_source(entry)
    volume = placement_overlap_m3(entry)
    if volume > tolerance.max_overlap_m3:
        raise field_error(
            repr(entry.name),
            "placement",
            f"the {entry.object_name} interpenetrates the {entry.scene} "
            f"({volume * 1e6:.3g} cm^3 shared, at most {tolerance.max_overlap_m3 * 1e6:.3g} "
            "cm^3 allowed); raise lift_m or move the object clear of the scene object",
        )
