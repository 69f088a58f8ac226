"""Procedural rooms with ground truth: kitchens, living rooms and offices, drawn from a seed.

:func:`generate_scene` builds a :class:`Scene`: a room 3-5 m on a side and 2.4-2.7 m high
(floor at ``z = 0``, z up, metres, the interior spanning ``[0, W] x [0, D]`` like the real
``kitchen5.ply``), walls on three sides (back, left, right; the front is open like a stage so a
viewer or a scan can look in), furniture of real sizes at positions and sizes drawn from the
injected ``numpy.random.Generator``, no two parts overlapping, and the annotations of
:mod:`afford_sim.scenes.rooms.annotations`. The same generator state gives the same scene, bit for
bit. The recipes live in :mod:`afford_sim.scenes.rooms.kitchen`,
:mod:`afford_sim.scenes.rooms.living` and
:mod:`afford_sim.scenes.rooms.office`; this module builds the shell, derives the free floor and the
free height above every support, and merges the mesh.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from afford_sim._typing import Array
from afford_sim.errors import AffordSimError, ConfigError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.scenes.modelling.polygons import (
    convex_polygons_overlap,
    points_in_polygon,
    rectangle_xy,
)
from afford_sim.scenes.rooms.annotations import SceneAnnotations, SupportSurface
from afford_sim.scenes.rooms.assembly import Assembly, Furnishing, ScenePart, pieces_mesh

__all__ = ["ROOM_SIZE_RANGE_M", "SCENE_KINDS", "Scene", "assemble_scene", "draw_room_size",
           "generate_scene"]

log = logging.getLogger(__name__)

SCENE_KINDS = ("kitchen", "living", "office")
"""Kinds of room :func:`generate_scene` builds."""

WALL_THICKNESS_M = 0.1
"""Thickness of the walls and of the floor slab, metres (both lie outside the interior)."""

ROOM_SIZE_RANGE_M = ((3.0, 5.0), (3.0, 5.0), (2.4, 2.7))
"""Ranges of the interior width, depth and wall height, metres."""

_HEIGHT_TOL_M = 1e-6
"""Two heights closer than this count as equal (surface touching a piece), metres."""


@dataclass(frozen=True, eq=False)
class Scene:
    """A generated room.

    Attributes
    ----------
    kind : str
        ``"kitchen"``, ``"living"`` or ``"office"``.
    room_size_m : (3,) float64
        Interior width (x), depth (y) and wall height (z), metres.
    parts : tuple of ScenePart
        Floor, walls and furniture, each as convex pieces in the world frame.
    mesh : TriangleMesh
        Union of every piece: one watertight surface, world frame, metres.
    annotations : SceneAnnotations
        Support surfaces, hooks, tap outlets and seats, world frame.
    """

    kind: str
    room_size_m: Array
    parts: tuple[ScenePart, ...]
    mesh: TriangleMesh
    annotations: SceneAnnotations

    @property
    def n_pieces(self) -> int:
        """Number of convex pieces (= MJCF geoms)."""
        return sum(len(p.pieces) for p in self.parts)

    def part(self, name: str) -> ScenePart:
        """Return the part called ``name``.

        Raises
        ------
        KeyError
            If there is none.
        """
        for p in self.parts:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def furniture(self) -> tuple[ScenePart, ...]:
        """Every part except the floor and the walls."""
        return tuple(p for p in self.parts if p.mount != "structure")


def draw_room_size(rng: np.random.Generator) -> tuple[float, float, float]:
    """Draw interior width, depth and wall height (metres) from :data:`ROOM_SIZE_RANGE_M`.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    size : (3,) tuple of float
        Width (x), depth (y) and height (z), metres, rounded to centimetres.
    """
    w, d, h = (round(float(rng.uniform(lo, hi)), 2) for lo, hi in ROOM_SIZE_RANGE_M)
    return w, d, h


def _shell(width: float, depth: float, height: float) -> list[Furnishing]:
    """Floor slab and the back, left and right walls, all outside the interior."""
    t = WALL_THICKNESS_M
    floor = Assembly("floor", "floor")
    floor.box((-t, -t, -t), (width + t, depth + t, 0.0))
    walls = {
        "back": ((-t, depth, 0.0), (width + t, depth + t, height)),
        "left": ((-t, -t, 0.0), (0.0, depth, height)),
        "right": ((width, -t, 0.0), (width + t, depth, height)),
    }
    parts = [floor.place(np.eye(4), "structure")]
    for name, (lo, hi) in walls.items():
        wall = Assembly(f"wall_{name}", "wall")
        wall.box(lo, hi)
        parts.append(wall.place(np.eye(4), "structure"))
    return parts


def _piece_footprints(parts: tuple[ScenePart, ...]) -> list[tuple[Array, Array, Array]]:
    """Per piece: xy convex hull (counter-clockwise), xy box [lo, hi] and z range."""
    out = []
    for part in parts:
        for piece in part.pieces:
            xy = piece[:, :2]
            hull = xy[ConvexHull(xy).vertices]
            out.append((hull, np.stack([xy.min(0), xy.max(0)]), np.array([piece[:, 2].min(),
                                                                           piece[:, 2].max()])))
    return out


def _grown(polygon: Array, factor: float = 1e-6) -> Array:
    c = polygon.mean(axis=0)
    return c + (polygon - c) * (1.0 + factor)


def _clearance(
    support: SupportSurface, footprints: list[tuple[Array, Array, Array]], ceiling_m: float
) -> float:
    """Free height above a support: the lowest piece above its region, else the wall top.

    Raises
    ------
    AffordSimError
        If a piece crosses the surface inside its region (a recipe bug).
    """
    h = support.height_m
    poly = support.polygon_xy
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    holes = [_grown(hole) for hole in support.holes_xy]
    clear = ceiling_m - h
    for hull, box, (z0, z1) in footprints:
        if z1 <= h + _HEIGHT_TOL_M or np.any(box[0] >= hi) or np.any(box[1] <= lo):
            continue
        if not convex_polygons_overlap(hull, poly, -_HEIGHT_TOL_M):
            continue
        if any(points_in_polygon(hull, hole).all() for hole in holes):
            continue
        if z0 < h - _HEIGHT_TOL_M:
            raise AffordSimError(
                f"support {support.name} at {h:.3f} m is crossed by a piece spanning "
                f"[{z0:.3f}, {z1:.3f}] m; expected every piece over a free surface to lie above "
                "it or inside one of its holes (a bug in the room recipe)"
            )
        clear = min(clear, z0 - h)
    return float(clear)


def assemble_scene(
    kind: str, room_size_m: tuple[float, float, float], furnishings: list[Furnishing]
) -> Scene:
    """Add the shell and the free floor, compute every clearance and merge the mesh.

    Parameters
    ----------
    kind : str
        Room kind stored in the scene.
    room_size_m : (3,) float
        Interior width, depth and wall height, metres.
    furnishings : list of Furnishing
        Placed, non-overlapping furniture (world frame).

    Returns
    -------
    scene : Scene
        The finished scene.
    """
    width, depth, height = room_size_m
    items = _shell(width, depth, height) + list(furnishings)
    parts = tuple(f.part for f in items)
    floor_holes = tuple(p.footprint_xy for p in parts if p.mount == "floor")
    floor = SupportSurface(
        "floor/free", "floor", "floor", 0.0, rectangle_xy((0.0, 0.0), (width, depth)), floor_holes
    )
    annotations = SceneAnnotations(supports=(floor,))
    for f in items:
        annotations = annotations.merged(f.annotations)
    footprints = _piece_footprints(parts)
    supports = tuple(
        SupportSurface(s.name, s.part, s.kind, s.height_m, s.polygon_xy, s.holes_xy,
                       min(s.clear_above_m, _clearance(s, footprints, height)))
        for s in annotations.supports
    )  # fmt: skip
    annotations = SceneAnnotations(supports, annotations.hooks, annotations.taps, annotations.seats)
    mesh = pieces_mesh([piece for p in parts for piece in p.pieces])
    return Scene(kind, np.array([width, depth, height]), parts, mesh, annotations)


def _recipes() -> dict[str, Callable[[np.random.Generator], Scene]]:
    from afford_sim.scenes.rooms.kitchen import build_kitchen
    from afford_sim.scenes.rooms.living import build_living_room
    from afford_sim.scenes.rooms.office import build_office

    return {"kitchen": build_kitchen, "living": build_living_room, "office": build_office}


def generate_scene(kind: str, rng: np.random.Generator | None = None) -> Scene:
    """Generate a room of the given kind.

    Parameters
    ----------
    kind : str
        One of :data:`SCENE_KINDS`.
    rng : numpy.random.Generator, optional
        Source of every random choice (room size, layout, furniture sizes); ``None`` means
        ``default_rng()``. The same generator state gives the same scene.

    Returns
    -------
    scene : Scene
        The room with its ground truth.

    Raises
    ------
    ConfigError
        If ``kind`` is unknown.
    """
    if kind not in SCENE_KINDS:
        raise ConfigError(
            f"scene kind: expected one of {', '.join(SCENE_KINDS)}, found {kind!r}; pick one of "
            "those"
        )
    rng = np.random.default_rng() if rng is None else rng
    scene = _recipes()[kind](rng)
    log.debug("generated %s: %d parts, %d pieces", kind, len(scene.parts), scene.n_pieces)
    return scene
