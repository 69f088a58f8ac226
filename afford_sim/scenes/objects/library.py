"""The object library: look up, describe and build query objects by name.

>>> from afford_sim.scenes.objects.library import build_object, object_spec
>>> mesh = build_object("mug")                 # TriangleMesh, metres, base at z = 0
>>> spec = object_spec("mug")
>>> spec.parts["handle_hole"].center           # where a hook passes through the handle

Every object is built in its **object frame**: z up, lowest point at ``z = 0``, bounding box
centred on ``x = y = 0`` (no object needs a part at the origin), metres, watertight with
outward counter-clockwise faces. Objects are built once per process and cached;
:func:`build_object` returns a fresh copy each call.
"""

from __future__ import annotations

import difflib
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from afford_sim._typing import Array
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.scenes.objects.parts import ObjectGeometry, Part
from afford_sim.scenes.objects.table import OBJECT_TABLE, Entry, Extent

__all__ = [
    "ObjectSpec",
    "build_object",
    "mesh_volume",
    "object_names",
    "object_spec",
    "unknown_name_error",
]

log = logging.getLogger(__name__)

_ENTRIES: dict[str, Entry] = {entry.name: entry for entry in OBJECT_TABLE}


@dataclass(frozen=True)
class ObjectSpec:
    """Everything known about a library object besides its mesh.

    Attributes
    ----------
    name : str
        Registry name (lower case, words joined by ``-``).
    builder : Callable[[], ObjectGeometry]
        Zero-argument function that builds the mesh and parts in the object frame.
    category : str
        Rough kind: ``food``, ``vessel``, ``kitchen``, ``household``, ``electronics``,
        ``hanging``, ``tool`` or ``body``.
    description : str
        One line with the real-world size the object is modelled on.
    density_kg_m3 : float
        Density to give the mesh in a physics engine, kg/m^3: the material's own for solid
        objects, the effective one (``mass_kg / volume_m3``) for hollow or mixed objects.
    mass_kg : float
        Mass, kilograms (``density_kg_m3 * volume_m3``).
    volume_m3 : float
        Volume enclosed by the mesh, cubic metres.
    solid : bool
        True when the mesh is watertight (every library object is).
    extent_range_m : ((float, float), (float, float), (float, float))
        ``(3, 2)`` plausible ``(min, max)`` bounding-box size along x, y, z, metres.
    parts : Mapping[str, Part]
        Named functional parts in the object frame (see :class:`Part`).
    """

    name: str
    builder: Callable[[], ObjectGeometry]
    category: str
    description: str
    density_kg_m3: float
    mass_kg: float
    volume_m3: float
    solid: bool
    extent_range_m: Extent
    parts: Mapping[str, Part] = field(hash=False)

    @property
    def extent_range(self) -> Array:
        """(3, 2) float64 ``extent_range_m`` as an array, metres."""
        return np.asarray(self.extent_range_m, dtype=np.float64)


def unknown_name_error(kind: str, name: str, known: Sequence[str]) -> ConfigError:
    """Make the error for an unknown registry name, suggesting close matches.

    Parameters
    ----------
    kind : str
        What was looked up (``"object"``, ``"scene object"``), for the message.
    name : str
        The name that was not found.
    known : sequence of str
        Every valid name.

    Returns
    -------
    error : ConfigError
        The error to raise.
    """
    close = difflib.get_close_matches(name, list(known), n=3, cutoff=0.5)
    hint = f"did you mean {', '.join(repr(c) for c in close)}? " if close else ""
    return ConfigError(f"unknown {kind} {name!r}: {hint}expected one of {', '.join(sorted(known))}")


def object_names() -> list[str]:
    """Return the names of every library object, sorted."""
    return sorted(_ENTRIES)


def mesh_volume(mesh: TriangleMesh) -> float:
    """Volume enclosed by a closed, outward-oriented triangle mesh (divergence theorem).

    Parameters
    ----------
    mesh : TriangleMesh
        A watertight mesh, metres.

    Returns
    -------
    volume : float
        Enclosed volume, cubic metres (negative if the faces point inwards).
    """
    a, b, c = (mesh.vertices[mesh.faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _entry(name: str) -> Entry:
    try:
        return _ENTRIES[name]
    except KeyError as err:
        raise unknown_name_error("object", name, object_names()) from err


@cache
def _geometry(name: str) -> ObjectGeometry:
    geometry = _entry(name).builder()
    for array in (geometry.mesh.vertices, geometry.mesh.faces):
        array.flags.writeable = False
    log.debug("built %s: %d faces", name, len(geometry.mesh.faces))
    return geometry


@cache
def object_spec(name: str) -> ObjectSpec:
    """Describe a library object (builds it once to measure volume and place its parts).

    Parameters
    ----------
    name : str
        One of :func:`object_names`.

    Returns
    -------
    spec : ObjectSpec
        Name, builder, material, extents and parts.

    Raises
    ------
    ConfigError
        If ``name`` is unknown; the message suggests close matches.
    """
    entry = _entry(name)
    geometry = _geometry(name)
    volume = mesh_volume(geometry.mesh)
    if entry.density is not None and entry.mass is None:
        density, mass = float(entry.density), float(entry.density) * volume
    elif entry.mass is not None and entry.density is None:
        mass = float(entry.mass)
        density = mass / volume
    else:
        raise ConfigError(
            f"object table entry {name!r}: expected exactly one of density or mass, found "
            f"density={entry.density}, mass={entry.mass}; fix afford_sim/scenes/objects/table.py"
        )
    doc = (entry.builder.__doc__ or name).strip().splitlines()[0]
    return ObjectSpec(
        name=name,
        builder=entry.builder,
        category=entry.category,
        description=doc,
        density_kg_m3=density,
        mass_kg=mass,
        volume_m3=volume,
        solid=entry.solid,
        extent_range_m=entry.extent,
        parts=geometry.parts,
    )


def build_object(name: str) -> TriangleMesh:
    """Build a library object's mesh in its object frame.

    Parameters
    ----------
    name : str
        One of :func:`object_names`.

    Returns
    -------
    mesh : TriangleMesh
        A fresh copy: vertices ``(n, 3) float64`` in metres, faces ``(m, 3) int64``
        counter-clockwise seen from outside; base at ``z = 0``.

    Raises
    ------
    ConfigError
        If ``name`` is unknown; the message suggests close matches.
    """
    mesh = _geometry(name).mesh
    return TriangleMesh(mesh.vertices.copy(), mesh.faces.copy())
