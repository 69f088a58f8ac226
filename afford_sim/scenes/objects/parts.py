"""Named functional parts of library objects, and the object frame they are expressed in.

A :class:`Part` marks where an interaction happens: the opening of a cavity a tap fills, the
hole of a mug handle a hook passes through, the underside of a hat brim that rests on a peg.
Builders describe parts in their own construction frame; :func:`finalize` moves mesh and parts
together into the **object frame**: z up, the lowest point at ``z = 0``, the bounding box centred
on ``x = y = 0``, metres.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from afford_sim._typing import Vector3
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.scenes.modelling.solids import Solid, to_triangle_mesh

__all__ = [
    "ObjectGeometry",
    "Part",
    "PartKind",
    "box_part",
    "finalize",
    "opening_part",
    "point_part",
]

PartKind = Literal["point", "box", "opening"]
"""``point``: a contact point; ``box``: an axis-aligned region; ``opening``: a circular hole."""

Triple = tuple[float, float, float]


def _triple(value: ArrayLike) -> Triple:
    x, y, z = (float(v) for v in np.asarray(value, dtype=np.float64).reshape(3))
    return (x, y, z)


@dataclass(frozen=True)
class Part:
    """A named functional region of an object, in the object frame.

    Attributes
    ----------
    kind : {"point", "box", "opening"}
        What the part is (see :data:`PartKind`).
    center : tuple of 3 float
        The point, the box centre, or the centre of the opening, metres.
    half_extents : tuple of 3 float
        Half edge lengths of a ``box`` part along x, y, z, metres; zeros otherwise.
    axis : tuple of 3 float
        Unit direction through an ``opening`` (out of a cavity: up; through a handle: the
        direction a hook passes); for a ``point``, the outward surface normal there.
    radius : float
        Clear radius of an ``opening`` (a sphere of this radius at ``center`` touches
        nothing), metres; 0 otherwise.
    """

    kind: PartKind
    center: Triple
    half_extents: Triple = (0.0, 0.0, 0.0)
    axis: Triple = (0.0, 0.0, 1.0)
    radius: float = 0.0

    @property
    def point(self) -> Vector3:
        """(3,) float64 ``center`` as an array, metres."""
        return np.asarray(self.center, dtype=np.float64)

    @property
    def lo(self) -> Vector3:
        """(3,) float64 minimum corner of the part's box, metres."""
        return self.point - np.asarray(self.half_extents)

    @property
    def hi(self) -> Vector3:
        """(3,) float64 maximum corner of the part's box, metres."""
        return self.point + np.asarray(self.half_extents)

    def translated(self, offset: ArrayLike) -> Part:
        """Return the part moved by ``offset`` ((3,) float64, metres)."""
        moved = _triple(self.point + np.asarray(offset, dtype=np.float64).reshape(3))
        return Part(self.kind, moved, self.half_extents, self.axis, self.radius)


def point_part(point: ArrayLike, normal: ArrayLike = (0.0, 0.0, 1.0)) -> Part:
    """Make a ``point`` part.

    Parameters
    ----------
    point : (3,) float64
        The point, metres.
    normal : (3,) float64
        Outward surface normal there (normalised here).

    Returns
    -------
    part : Part
        The part.
    """
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    return Part("point", _triple(point), axis=_triple(n / np.linalg.norm(n)))


def box_part(lo: ArrayLike, hi: ArrayLike) -> Part:
    """Make an axis-aligned ``box`` part from its corners.

    Parameters
    ----------
    lo, hi : (3,) float64
        Minimum and maximum corners, metres.

    Returns
    -------
    part : Part
        The part.
    """
    a = np.asarray(lo, dtype=np.float64).reshape(3)
    b = np.asarray(hi, dtype=np.float64).reshape(3)
    return Part("box", _triple((a + b) / 2), half_extents=_triple(np.abs(b - a) / 2))


def opening_part(center: ArrayLike, axis: ArrayLike, radius: float) -> Part:
    """Make a circular ``opening`` part.

    Parameters
    ----------
    center : (3,) float64
        Centre of the opening, metres.
    axis : (3,) float64
        Direction through the opening (normalised here).
    radius : float
        Clear radius, metres.

    Returns
    -------
    part : Part
        The part.
    """
    n = np.asarray(axis, dtype=np.float64).reshape(3)
    return Part("opening", _triple(center), axis=_triple(n / np.linalg.norm(n)), radius=radius)


@dataclass(frozen=True)
class ObjectGeometry:
    """A built object: its mesh and named parts, both in the object frame.

    Attributes
    ----------
    mesh : TriangleMesh
        Watertight surface, metres.
    parts : Mapping[str, Part]
        Read-only map from part name to part.
    """

    mesh: TriangleMesh
    parts: Mapping[str, Part] = field(default_factory=lambda: MappingProxyType({}), hash=False)


def finalize(solid: Solid, parts: Mapping[str, Part] | None = None) -> ObjectGeometry:
    """Move a built solid and its parts into the object frame.

    The object frame puts the lowest point at ``z = 0`` and the centre of the bounding box at
    ``x = y = 0``.

    Parameters
    ----------
    solid : Solid
        The solid in its construction frame, metres.
    parts : Mapping[str, Part], optional
        Parts in the same construction frame.

    Returns
    -------
    geometry : ObjectGeometry
        Mesh and parts, translated together.
    """
    x0, y0, z0, x1, y1, _ = solid.bounding_box()
    offset = np.array([-(x0 + x1) / 2, -(y0 + y1) / 2, -z0])
    mesh = to_triangle_mesh(solid, offset)
    # Snap the base exactly onto z = 0 (the bounding box is float64 already; this removes
    # any last-ulp difference between the box and the vertex array).
    vertices = mesh.vertices.copy()
    vertices[:, 2] -= vertices[:, 2].min()
    moved = {name: part.translated(offset) for name, part in (parts or {}).items()}
    return ObjectGeometry(TriangleMesh(vertices, mesh.faces), MappingProxyType(moved))
