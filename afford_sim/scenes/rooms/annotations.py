"""Ground truth of a procedural scene: support surfaces, hooks, tap outlets and seats.

Everything is in the world frame of the scene: metres, z up, the floor at ``z = 0``, the room's
interior spanning ``[0, W] x [0, D]`` like the real ``kitchen5.ply``. Annotations are frozen
dataclasses; :func:`annotations_to_dict` turns a scene into the JSON document written as
``annotations.json`` by ``afford-sim scene generate``.

``annotations.json`` schema (version ``afford_sim.scene/1``)
------------------------------------------------------------
Top level (an object)::

    schema            "afford_sim.scene/1"
    units             "m"                         every length is metres, angles radians
    up_axis           "+z"                        the floor is the plane z = 0
    frame             text: the room interior is [0, W] x [0, D] x [0, H]
    kind              "kitchen" | "living" | "office"
    room_size_m       [W, D, H]                   interior extents
    meta              object: seed, generator version, anything the writer adds
    parts             list of part objects (below): floor, walls, furniture
    support_surfaces  list of support objects
    hooks             list of hook objects
    tap_outlets       list of tap objects
    seats             list of seat objects

part::

    name          unique, e.g. "counter_1"; MJCF geoms are named "<name>/<k>"
    kind          "floor" | "wall" | "counter" | "sink" | "wall_shelf" | "bookshelf" |
                  "hook_rail" | "table" | "desk" | "coffee_table" | "chair" | "stool" |
                  "sofa" | "coat_stand"
    mount         "structure" (floor, walls) | "floor" (stands on it) | "wall" (hangs on one)
    T_world_part  4x4 row-major pose of the part frame (origin: footprint centre on the floor
                  or on the wall; local -y is the part's front)
    footprint_xy  [[x, y] x 4] counter-clockwise rectangle the part occupies seen from above
    z_range_m     [z_min, z_max]
    n_pieces      number of convex pieces (= MJCF geoms of the part)

support (a free top surface; polygons are counter-clockwise ``[x, y]`` lists)::

    name            "<part>/<label>", e.g. "table_0/top", "floor/free"
    part            owning part name
    kind            "floor" | "table" | "counter" | "shelf" | "seat" | "basin"
    height_m        z of the surface
    polygon_xy      outer boundary
    holes_xy        list of hole polygons (furniture footprints on the floor, the basin
                    opening and the tap in a worktop)
    area_m2         area of the polygon minus its holes
    clear_above_m   free height above the surface: the distance up to the lowest piece of
                    geometry above any part of its region, capped at the wall height

hook::

    name, part
    point       [x, y, z] on the hook's arm where a loop rests (on the mesh surface)
    direction   unit [dx, dy, dz] along the arm, from its root to its tip (a loop slides on
                along it)

tap outlet::

    name, part
    point            [x, y, z] centre of the outlet (on the mesh surface)
    flow_direction   unit vector water leaves along ([0, 0, -1])
    basin            name of the support surface of kind "basin" below it

seat::

    name, part
    point      [x, y, z] centre of the seat's top surface
    height_m   z of the seat surface
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from afford_sim._typing import Array, Vector3
from afford_sim.scenes.modelling.polygons import points_in_region, polygon_area

if TYPE_CHECKING:
    from afford_sim.scenes.rooms.generate import Scene

__all__ = [
    "SCHEMA",
    "Hook",
    "SceneAnnotations",
    "Seat",
    "SupportSurface",
    "TapOutlet",
    "annotations_to_dict",
]

SCHEMA = "afford_sim.scene/1"
"""Identifier and version of the ``annotations.json`` format."""


@dataclass(frozen=True, eq=False)
class SupportSurface:
    """A free, horizontal top surface.

    Attributes
    ----------
    name : str
        ``"<part>/<label>"``.
    part : str
        Name of the owning part.
    kind : str
        ``"floor"``, ``"table"``, ``"counter"``, ``"shelf"``, ``"seat"`` or ``"basin"``.
    height_m : float
        Height of the surface, metres.
    polygon_xy : (k, 2) float64
        Counter-clockwise outer boundary in the world frame, metres.
    holes_xy : tuple of (m, 2) float64
        Holes in the surface, metres.
    clear_above_m : float
        Free height above the surface, metres: up to the lowest geometry above any part of the
        region (so a counter under a wall shelf gets the gap to the shelf), capped at the walls.
    """

    name: str
    part: str
    kind: str
    height_m: float
    polygon_xy: Array
    holes_xy: tuple[Array, ...] = ()
    clear_above_m: float = float("inf")

    @property
    def area_m2(self) -> float:
        """Area of the polygon minus its holes, square metres."""
        return abs(polygon_area(self.polygon_xy)) - sum(abs(polygon_area(h)) for h in self.holes_xy)

    def contains_xy(self, points: Array) -> np.ndarray:
        """Return the ``(n,) bool`` mask of points (``(n, 2+)`` float64, m) over the region."""
        return points_in_region(points, self.polygon_xy, self.holes_xy)


@dataclass(frozen=True, eq=False)
class Hook:
    """A hook a loop (a mug handle, a coat's hanger loop) can rest on.

    Attributes
    ----------
    name, part : str
        Annotation and owning part names.
    point : (3,) float64
        Resting point on top of the arm, on the mesh surface, world frame, metres.
    direction : (3,) float64
        Unit vector along the arm from its root to its tip.
    """

    name: str
    part: str
    point: Vector3
    direction: Vector3


@dataclass(frozen=True, eq=False)
class TapOutlet:
    """A tap outlet.

    Attributes
    ----------
    name, part : str
        Annotation and owning part names.
    point : (3,) float64
        Centre of the outlet, world frame, metres.
    direction : (3,) float64
        Unit flow direction of the water.
    basin : str
        Name of the basin support surface below the outlet.
    """

    name: str
    part: str
    point: Vector3
    direction: Vector3
    basin: str


@dataclass(frozen=True, eq=False)
class Seat:
    """A seat.

    Attributes
    ----------
    name, part : str
        Annotation and owning part names.
    point : (3,) float64
        Centre of the seat's top surface, world frame, metres.
    """

    name: str
    part: str
    point: Vector3

    @property
    def height_m(self) -> float:
        """Height of the seat surface, metres."""
        return float(self.point[2])


@dataclass(frozen=True, eq=False)
class SceneAnnotations:
    """Every annotation of a scene (or of one part while it is assembled).

    Attributes
    ----------
    supports : tuple of SupportSurface
    hooks : tuple of Hook
    taps : tuple of TapOutlet
    seats : tuple of Seat
    """

    supports: tuple[SupportSurface, ...] = ()
    hooks: tuple[Hook, ...] = ()
    taps: tuple[TapOutlet, ...] = ()
    seats: tuple[Seat, ...] = ()

    def support(self, name: str) -> SupportSurface:
        """Return the support surface called ``name`` (KeyError if absent)."""
        for s in self.supports:
            if s.name == name:
                return s
        raise KeyError(name)

    def merged(self, other: SceneAnnotations) -> SceneAnnotations:
        """Return the concatenation of two annotation sets."""
        return SceneAnnotations(
            self.supports + other.supports,
            self.hooks + other.hooks,
            self.taps + other.taps,
            self.seats + other.seats,
        )


def _num(x: float) -> float:
    return round(float(x), 6) + 0.0  # + 0.0 turns -0.0 into 0.0


def _xy(polygon: Array) -> list[list[float]]:
    return [[_num(x), _num(y)] for x, y in np.asarray(polygon)]


def _vec(v: Array) -> list[float]:
    return [_num(x) for x in np.asarray(v)]


def annotations_to_dict(scene: Scene, meta: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Build the ``annotations.json`` document of a scene (schema in the module docstring).

    Parameters
    ----------
    scene : Scene
        A generated scene.
    meta : mapping, optional
        Extra JSON-serialisable facts stored under ``"meta"`` (the seed, for instance).

    Returns
    -------
    doc : dict
        JSON-serialisable document; lengths rounded to micrometres.
    """
    w, d, h = (float(x) for x in scene.room_size_m)
    a = scene.annotations
    return {
        "schema": SCHEMA,
        "units": "m",
        "up_axis": "+z",
        "frame": f"world: room interior [0, {w:g}] x [0, {d:g}] x [0, {h:g}] m, floor z = 0",
        "kind": scene.kind,
        "room_size_m": _vec(scene.room_size_m),
        "meta": dict(meta or {}),
        "parts": [
            {
                "name": p.name,
                "kind": p.kind,
                "mount": p.mount,
                "T_world_part": [_vec(row) for row in p.T_world_part],
                "footprint_xy": _xy(p.footprint_xy),
                "z_range_m": _vec(p.z_range_m),
                "n_pieces": len(p.pieces),
            }
            for p in scene.parts
        ],
        "support_surfaces": [
            {
                "name": s.name,
                "part": s.part,
                "kind": s.kind,
                "height_m": _num(s.height_m),
                "polygon_xy": _xy(s.polygon_xy),
                "holes_xy": [_xy(hole) for hole in s.holes_xy],
                "area_m2": _num(s.area_m2),
                "clear_above_m": _num(s.clear_above_m),
            }
            for s in a.supports
        ],
        "hooks": [
            {"name": k.name, "part": k.part, "point": _vec(k.point), "direction": _vec(k.direction)}
            for k in a.hooks
        ],
        "tap_outlets": [
            {
                "name": t.name,
                "part": t.part,
                "point": _vec(t.point),
                "flow_direction": _vec(t.direction),
                "basin": t.basin,
            }
            for t in a.taps
        ],
        "seats": [
            {
                "name": s.name,
                "part": s.part,
                "point": _vec(s.point),
                "height_m": _num(s.height_m),
            }
            for s in a.seats
        ],
    }
