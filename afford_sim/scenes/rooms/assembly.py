"""Scene parts built from convex pieces, and the builder that assembles one part.

A room part (a counter, a chair, a wall) is a union of **convex pieces**: boxes and n-gon
prisms, each stored as its ``(n, 3) float64`` vertices in the world frame, metres. Keeping the
pieces convex is what lets the MJCF export be exact: MuJoCo collides and renders a mesh geom as
the convex hull of its vertices, so one piece is one geom with no approximation beyond the
faceting of round things (prisms of 16 or 20 sides).

:class:`Assembly` collects pieces and annotations in a part's local frame (origin at the centre
of its footprint on the floor or on the wall, z up, the front facing -y) and
:meth:`Assembly.place` moves everything into the world with ``T_world_part``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from afford_sim._typing import Array, Points3, Pose, Vector3
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.transforms import transform_points, transform_vectors
from afford_sim.scenes.modelling.polygons import rectangle_xy, transform_polygon
from afford_sim.scenes.rooms.annotations import (
    Hook,
    SceneAnnotations,
    Seat,
    SupportSurface,
    TapOutlet,
)

__all__ = [
    "Assembly",
    "Furnishing",
    "ScenePart",
    "box_vertices",
    "pieces_mesh",
    "planar_pose",
    "prism_vertices",
]

_PRISM_SEGMENTS = 16
"""Sides of the prisms that stand in for cylinders (legs, poles, hook arms, the tap)."""


def box_vertices(lo: ArrayLike, hi: ArrayLike) -> Points3:
    """Corners of an axis-aligned box.

    Parameters
    ----------
    lo, hi : (3,) float64
        Opposite corners, metres.

    Returns
    -------
    vertices : (8, 3) float64
        The corners.
    """
    lo_, hi_ = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return np.array([[x, y, z] for x in (lo_[0], hi_[0]) for y in (lo_[1], hi_[1])
                     for z in (lo_[2], hi_[2])])  # fmt: skip


def prism_vertices(
    start: ArrayLike, end: ArrayLike, radius: float, segments: int = _PRISM_SEGMENTS
) -> Points3:
    """Vertices of an n-gon prism standing in for a cylinder from ``start`` to ``end``.

    One vertex line runs along the top of a horizontal prism (along +x for a vertical one), so
    a point ``radius`` above the axis of a horizontal prism lies on its surface.

    Parameters
    ----------
    start, end : (3,) float64
        Centres of the end faces, metres.
    radius : float
        Circumradius, metres.
    segments : int
        Number of sides.

    Returns
    -------
    vertices : (2 * segments, 3) float64
        The two rings of vertices.
    """
    p0, p1 = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    ref = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = ref - axis * float(ref @ axis)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    a = 2.0 * np.pi * np.arange(segments) / segments
    ring = radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)
    return np.concatenate([p0 + ring, p1 + ring])


def planar_pose(x: float, y: float, yaw_rad: float, z: float = 0.0) -> Pose:
    """Pose with a yaw about +z and a translation; multiples of 90 degrees are exact.

    Parameters
    ----------
    x, y, z : float
        Translation, metres.
    yaw_rad : float
        Rotation about +z, radians.

    Returns
    -------
    pose : (4, 4) float64
        ``T_world_part``.
    """
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    quarter = yaw_rad / (np.pi / 2)
    if abs(quarter - round(quarter)) < 1e-9:
        c, s = float(np.round(c)), float(np.round(s))
    pose = np.eye(4)
    pose[:2, :2] = [[c, -s], [s, c]]
    pose[:3, 3] = [x, y, z]
    return pose


def pieces_mesh(pieces: tuple[Points3, ...] | list[Points3]) -> TriangleMesh:
    """Union of convex pieces as one watertight mesh (manifold3d booleans).

    Parameters
    ----------
    pieces : sequence of (n, 3) float64
        Vertices of each convex piece, metres.

    Returns
    -------
    mesh : TriangleMesh
        The union's surface, outward counter-clockwise faces.
    """
    from afford_sim.scenes.modelling.solids import convex_hull, to_triangle_mesh, union

    return to_triangle_mesh(union([convex_hull(p) for p in pieces]))


@dataclass(frozen=True, eq=False)
class ScenePart:
    """One named part of a room, as convex pieces in the world frame.

    Attributes
    ----------
    name : str
        Unique name in the scene, e.g. ``"counter_1"``.
    kind : str
        What it is (see the ``annotations.json`` schema in
        :mod:`afford_sim.scenes.rooms.annotations`).
    mount : str
        ``"structure"`` (floor, walls), ``"floor"`` (stands on it) or ``"wall"`` (hangs on one).
    pieces : tuple of (n, 3) float64
        Vertices of each convex piece, world frame, metres.
    T_world_part : (4, 4) float64
        Pose of the part's local frame.
    footprint_xy : (4, 2) float64
        Counter-clockwise rectangle the part covers seen from above, world frame, metres.
    z_range_m : (2,) float64
        Lowest and highest z of the part, metres.
    """

    name: str
    kind: str
    mount: str
    pieces: tuple[Points3, ...]
    T_world_part: Pose
    footprint_xy: Array
    z_range_m: Array

    def mesh(self) -> TriangleMesh:
        """Return the part's surface (union of its pieces), world frame."""
        return pieces_mesh(self.pieces)


@dataclass(frozen=True, eq=False)
class Furnishing:
    """A placed part with its annotations (world frame)."""

    part: ScenePart
    annotations: SceneAnnotations


class Assembly:
    """Collects the convex pieces and annotations of one part in its local frame.

    Parameters
    ----------
    name : str
        Part name; annotation names become ``"<name>/<label>"``.
    kind : str
        Part kind.
    """

    def __init__(self, name: str, kind: str) -> None:
        self.name = name
        self.kind = kind
        self._pieces: list[Points3] = []
        self._supports: list[tuple[str, str, Array, float, tuple[Array, ...], float]] = []
        self._hooks: list[tuple[str, Vector3, Vector3]] = []
        self._taps: list[tuple[str, Vector3, Vector3, str]] = []
        self._seats: list[tuple[str, Vector3]] = []

    def box(self, lo: ArrayLike, hi: ArrayLike) -> None:
        """Add an axis-aligned box between corners ``lo`` and ``hi`` (local frame, metres)."""
        self._pieces.append(box_vertices(lo, hi))

    def prism(
        self, start: ArrayLike, end: ArrayLike, radius: float, segments: int = _PRISM_SEGMENTS
    ) -> None:
        """Add a prism standing in for a cylinder (see :func:`prism_vertices`)."""
        self._pieces.append(prism_vertices(start, end, radius, segments))

    def hull(self, vertices: ArrayLike) -> None:
        """Add the convex hull of ``vertices`` ((n, 3) float64, local frame, metres)."""
        self._pieces.append(np.asarray(vertices, dtype=np.float64).reshape(-1, 3))

    def local_bounds(self) -> Array:
        """Return the ``(2, 3) float64`` box ``[min, max]`` of the pieces, local frame, metres."""
        local = np.concatenate(self._pieces)
        return np.stack([local.min(axis=0), local.max(axis=0)])

    def recentre(self) -> None:
        """Shift everything so the footprint's centre is the local origin (z is kept)."""
        lo, hi = self.local_bounds()
        shift = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])
        self._pieces = [p - shift for p in self._pieces]
        self._supports = [
            (lb, k, poly - shift[:2], h, tuple(x - shift[:2] for x in holes), c)
            for lb, k, poly, h, holes, c in self._supports
        ]
        self._hooks = [(lb, p - shift, d) for lb, p, d in self._hooks]
        self._taps = [(lb, p - shift, d, b) for lb, p, d, b in self._taps]
        self._seats = [(lb, p - shift) for lb, p in self._seats]

    def support(
        self,
        label: str,
        kind: str,
        polygon_xy: ArrayLike,
        height_m: float,
        holes_xy: tuple[Array, ...] = (),
        clear_above_m: float = float("inf"),
    ) -> None:
        """Add a support surface (local polygon, local height, metres)."""
        self._supports.append((label, kind, np.asarray(polygon_xy, dtype=np.float64), height_m,
                               tuple(holes_xy), clear_above_m))  # fmt: skip

    def support_box_top(self, label: str, kind: str, lo: Array, hi: Array) -> None:
        """Add the top face of the box ``lo``-``hi`` as a support surface."""
        self.support(label, kind, rectangle_xy(lo[:2], hi[:2]), float(hi[2]))

    def hook(self, label: str, point: ArrayLike, direction: ArrayLike) -> None:
        """Add a hook (local point and arm direction)."""
        d = np.asarray(direction, dtype=np.float64)
        self._hooks.append((label, np.asarray(point, dtype=np.float64), d / np.linalg.norm(d)))

    def tap(self, label: str, point: ArrayLike, direction: ArrayLike, basin_label: str) -> None:
        """Add a tap outlet above the basin support labelled ``basin_label``."""
        d = np.asarray(direction, dtype=np.float64)
        self._taps.append(
            (label, np.asarray(point, dtype=np.float64), d / np.linalg.norm(d), basin_label)
        )

    def seat(self, label: str, point: ArrayLike) -> None:
        """Add a seat (local centre of the seat's top surface)."""
        self._seats.append((label, np.asarray(point, dtype=np.float64)))

    def place(self, T_world_part: Pose, mount: str = "floor") -> Furnishing:
        """Move the pieces and annotations into the world.

        Parameters
        ----------
        T_world_part : (4, 4) float64
            Pose of the local frame: a yaw about z and a translation.
        mount : str
            ``"floor"``, ``"wall"`` or ``"structure"``.

        Returns
        -------
        furnishing : Furnishing
            The world-frame part and annotations.
        """
        local = np.concatenate(self._pieces)
        lo, hi = local.min(axis=0), local.max(axis=0)
        pieces = tuple(transform_points(T_world_part, p) for p in self._pieces)
        world = np.concatenate(pieces)
        part = ScenePart(
            name=self.name,
            kind=self.kind,
            mount=mount,
            pieces=pieces,
            T_world_part=T_world_part,
            footprint_xy=transform_polygon(T_world_part, rectangle_xy(lo[:2], hi[:2])),
            z_range_m=np.array([world[:, 2].min(), world[:, 2].max()]),
        )
        dz = float(T_world_part[2, 3])
        n = self.name
        supports = tuple(
            SupportSurface(
                name=f"{n}/{label}",
                part=n,
                kind=kind,
                height_m=height + dz,
                polygon_xy=transform_polygon(T_world_part, poly),
                holes_xy=tuple(transform_polygon(T_world_part, h) for h in holes),
                clear_above_m=clear,
            )
            for label, kind, poly, height, holes, clear in self._supports
        )

        def point(p: Vector3) -> Vector3:
            return transform_points(T_world_part, p[None])[0]

        def vector(v: Vector3) -> Vector3:
            return transform_vectors(T_world_part, v[None])[0]

        annotations = SceneAnnotations(
            supports=supports,
            hooks=tuple(Hook(f"{n}/{lb}", n, point(p), vector(d)) for lb, p, d in self._hooks),
            taps=tuple(
                TapOutlet(f"{n}/{lb}", n, point(p), vector(d), f"{n}/{basin}")
                for lb, p, d, basin in self._taps
            ),
            seats=tuple(Seat(f"{n}/{lb}", n, point(p)) for lb, p in self._seats),
        )
        return Furnishing(part, annotations)
