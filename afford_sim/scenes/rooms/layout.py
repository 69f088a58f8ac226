"""Placing parts in a room without overlaps: walls as placement lines, an occupancy register.

The room's interior is ``[0, W] x [0, D]`` with the floor at ``z = 0``. A :class:`Wall` maps a
distance along it to a pose whose local -y (the part's front) faces into the room, so a part
built with its back at +y stands against the wall. :class:`Layout` keeps the placed parts and
accepts a new one only if its footprint lies inside the room and clears every placed part whose
height range meets its own (so a wall shelf may hang above a counter, but not cross a
bookshelf).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from afford_sim._typing import Array, Pose
from afford_sim.scenes.modelling.polygons import convex_polygons_overlap
from afford_sim.scenes.rooms.assembly import Assembly, Furnishing, planar_pose

__all__ = ["Layout", "LayoutTolerance", "Wall", "place_chairs_around", "room_walls"]


@dataclass(frozen=True)
class LayoutTolerance:
    """Clearances used when placing parts.

    Attributes
    ----------
    wall_gap_m : float
        Gap left between a standing part's back and its wall, metres.
    touch_m : float
        Interpenetration tolerated between parts meant to touch (cabinets in a run), metres.
    inside_m : float
        How far a footprint may poke out of the interior (rounding), metres.
    """

    wall_gap_m: float = 0.005
    touch_m: float = 1e-6
    inside_m: float = 1e-6


TOLERANCE = LayoutTolerance()


@dataclass(frozen=True)
class Wall:
    """A wall seen as a placement line along its inner face.

    Attributes
    ----------
    name : str
        ``"back"``, ``"left"``, ``"right"`` or ``"front"``.
    start_xy : (2,) float64
        Point of the inner face where the distance along the wall is 0, metres.
    along_xy : (2,) float64
        Unit direction of increasing distance; a part's local +x maps onto it.
    normal_xy : (2,) float64
        Unit normal pointing into the room; a part's local -y maps onto it.
    length_m : float
        Length of the inner face, metres.
    yaw_rad : float
        Yaw of a part standing against the wall, radians.
    """

    name: str
    start_xy: Array
    along_xy: Array
    normal_xy: Array
    length_m: float
    yaw_rad: float

    def pose_at(self, s_m: float, depth_m: float, gap_m: float = TOLERANCE.wall_gap_m) -> Pose:
        """Pose of a part of depth ``depth_m`` centred at ``s_m`` along the wall, back to it.

        Parameters
        ----------
        s_m : float
            Distance of the part's centre along the wall, metres.
        depth_m : float
            Depth of the part's footprint (local y extent), metres.
        gap_m : float
            Gap between the part's back and the wall, metres.

        Returns
        -------
        T_world_part : (4, 4) float64
            Pose of the part's local frame (footprint centre on the floor).
        """
        c = self.start_xy + s_m * self.along_xy + (gap_m + depth_m / 2) * self.normal_xy
        return planar_pose(float(c[0]), float(c[1]), self.yaw_rad)


def room_walls(width_m: float, depth_m: float) -> dict[str, Wall]:
    """Return the four wall placement lines of a ``width_m`` x ``depth_m`` room.

    Parameters
    ----------
    width_m, depth_m : float
        Interior extents along x and y, metres.

    Returns
    -------
    walls : dict of str to Wall
        ``back`` (y = D), ``left`` (x = 0), ``right`` (x = W) and ``front`` (y = 0).
    """
    w, d = width_m, depth_m
    half = np.pi / 2
    return {
        "back": Wall("back", np.array([0.0, d]), np.array([1.0, 0.0]), np.array([0.0, -1.0]), w,
                     0.0),
        "left": Wall("left", np.array([0.0, 0.0]), np.array([0.0, 1.0]), np.array([1.0, 0.0]), d,
                     half),
        "right": Wall("right", np.array([w, d]), np.array([0.0, -1.0]), np.array([-1.0, 0.0]), d,
                      -half),
        "front": Wall("front", np.array([w, 0.0]), np.array([-1.0, 0.0]), np.array([0.0, 1.0]), w,
                      np.pi),
    }  # fmt: skip


class Layout:
    """Register of the parts placed in a room so far.

    Parameters
    ----------
    width_m, depth_m : float
        Interior extents, metres.
    rng : numpy.random.Generator
        Source of randomness for :meth:`place_free`.
    """

    def __init__(self, width_m: float, depth_m: float, rng: np.random.Generator) -> None:
        self.width_m = width_m
        self.depth_m = depth_m
        self.rng = rng
        self.placed: list[Furnishing] = []

    def fits(self, item: Furnishing, margin_m: float) -> bool:
        """Return whether ``item`` lies in the room and clears every placed part by ``margin_m``.

        Parameters
        ----------
        item : Furnishing
            A placed candidate.
        margin_m : float
            Gap required to every part whose height range meets the candidate's, metres
            (negative: that much interpenetration is tolerated).

        Returns
        -------
        fits : bool
            True when it can be added.
        """
        fp = item.part.footprint_xy
        tol = TOLERANCE.inside_m
        if fp.min() < -tol or fp[:, 0].max() > self.width_m + tol or fp[:, 1].max() > (
            self.depth_m + tol
        ):
            return False
        z0, z1 = item.part.z_range_m
        for other in self.placed:
            o0, o1 = other.part.z_range_m
            if z1 <= o0 or o1 <= z0:
                continue
            if convex_polygons_overlap(fp, other.part.footprint_xy, margin_m):
                return False
        return True

    def add(self, item: Furnishing, margin_m: float = 0.0) -> bool:
        """Add ``item`` if it :meth:`fits`; return whether it was added."""
        if not self.fits(item, margin_m):
            return False
        self.placed.append(item)
        return True

    def place_on_wall(
        self,
        build: Callable[[], Assembly],
        wall: Wall,
        s_m: float,
        margin_m: float,
        mount: str = "floor",
        gap_m: float = TOLERANCE.wall_gap_m,
    ) -> Furnishing | None:
        """Build a part and stand it against ``wall`` at ``s_m``; None if it does not fit."""
        assembly = build()
        lo, hi = assembly.local_bounds()
        item = assembly.place(wall.pose_at(s_m, float(hi[1] - lo[1]), gap_m), mount)
        return item if self.add(item, margin_m) else None

    def place_along_walls(
        self,
        build: Callable[[], Assembly],
        walls: list[Wall],
        margin_m: float,
        mount: str = "floor",
        gap_m: float = TOLERANCE.wall_gap_m,
        tries: int = 30,
    ) -> Furnishing | None:
        """Stand a part against one of ``walls`` (tried in order) at random distances along it.

        Parameters
        ----------
        build : callable
            Returns the part's :class:`Assembly`.
        walls : list of Wall
            Walls to try, in order.
        margin_m : float
            Clearance to other parts, metres.
        mount : str
            ``"floor"`` or ``"wall"``.
        gap_m : float
            Gap between the part's back and the wall, metres.
        tries : int
            Random positions tried per wall.

        Returns
        -------
        item : Furnishing or None
            The placed part, already registered, or None if it fits nowhere.
        """
        assembly = build()
        lo, hi = assembly.local_bounds()
        width, depth = float(hi[0] - lo[0]), float(hi[1] - lo[1])
        for wall in walls:
            if wall.length_m < width + 2 * gap_m:
                continue
            for _ in range(tries):
                s = float(self.rng.uniform(width / 2 + gap_m, wall.length_m - width / 2 - gap_m))
                item = assembly.place(wall.pose_at(s, depth, gap_m), mount)
                if self.add(item, margin_m):
                    return item
        return None

    def place_free(
        self,
        build: Callable[[], Assembly],
        margin_m: float,
        yaws_rad: tuple[float, ...] = (0.0, np.pi / 2, np.pi, -np.pi / 2),
        tries: int = 200,
        region: tuple[float, float, float, float] | None = None,
    ) -> Furnishing | None:
        """Drop a part at random positions until it fits; None after ``tries`` failures.

        Parameters
        ----------
        build : callable
            Returns the part's :class:`Assembly` (called once).
        margin_m : float
            Clearance to other parts, metres.
        yaws_rad : tuple of float
            Yaws to choose from, radians.
        tries : int
            Attempts before giving up.
        region : (x0, y0, x1, y1), optional
            Box the footprint centre is drawn from, metres; the whole interior by default.

        Returns
        -------
        item : Furnishing or None
            The placed part, already registered.
        """
        assembly = build()
        x0, y0, x1, y1 = region or (0.0, 0.0, self.width_m, self.depth_m)
        for _ in range(tries):
            x, y = self.rng.uniform(x0, x1), self.rng.uniform(y0, y1)
            yaw = float(yaws_rad[int(self.rng.integers(len(yaws_rad)))])
            item = assembly.place(planar_pose(float(x), float(y), yaw))
            if self.add(item, margin_m):
                return item
        return None

    def place_at(
        self, build: Callable[[], Assembly], pose: Pose, margin_m: float
    ) -> Furnishing | None:
        """Build a part at a given pose; None (and nothing registered) if it does not fit."""
        item = build().place(pose)
        return item if self.add(item, margin_m) else None


def place_chairs_around(
    layout: Layout,
    table: Furnishing,
    table_width_m: float,
    table_depth_m: float,
    build: Callable[[str], Assembly],
    n_chairs: int,
    gap_m: float = 0.08,
) -> list[Furnishing]:
    """Pull chairs (or stools) up to a table's sides, each facing the table.

    Sides are tried in the order -y, +y, -x, +x of the table's frame; a chair that does not fit
    (a wall, another part) is skipped.

    Parameters
    ----------
    layout : Layout
        Register to add the chairs to.
    table : Furnishing
        The placed table.
    table_width_m, table_depth_m : float
        Extents of its top along its local x and y, metres.
    build : callable
        ``build(name)`` returns a chair's :class:`Assembly` (backrest at its +y).
    n_chairs : int
        How many chairs to try to place.
    gap_m : float
        Gap between the table's edge and the chair's footprint, metres.

    Returns
    -------
    chairs : list of Furnishing
        The chairs placed.
    """
    placed: list[Furnishing] = []
    sides = ((0.0, -1.0, 0.0), (0.0, 1.0, np.pi), (-1.0, 0.0, -np.pi / 2), (1.0, 0.0, np.pi / 2))
    for k, (ux, uy, yaw) in enumerate(sides[:n_chairs]):
        name = f"{table.part.name}_chair_{k}"
        assembly = build(name)
        lo, hi = assembly.local_bounds()
        half = float(hi[1] - lo[1]) / 2
        reach = (table_width_m if ux else table_depth_m) / 2 + gap_m + half
        # A chair faces -y in its own frame; yaw it so it faces the table's centre.
        T_table_chair = planar_pose(ux * reach, uy * reach, yaw + np.pi)
        item = assembly.place(table.part.T_world_part @ T_table_chair)
        if layout.add(item, 0.02):
            placed.append(item)
    return placed
