"""Watertight solid primitives and booleans for the procedural object library.

A thin layer over `manifold3d <https://github.com/elalish/manifold>`_, whose booleans always
return oriented 2-manifolds (watertight, outward counter-clockwise winding). Every builder in
:mod:`afford_sim.scenes` composes these functions and those of
:mod:`afford_sim.scenes.modelling.sections` (extrusions, solids of revolution) and converts the
result
once, at the end, with :func:`to_triangle_mesh`. Metres, z up, right-handed.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from afford_sim.errors import AffordSimError, DependencyNotInstalled
from afford_sim.geometry.mesh import TriangleMesh

try:
    import manifold3d as m3
except ImportError as err:  # pragma: no cover - exercised only without the dependency
    raise DependencyNotInstalled(
        "afford_sim.scenes needs manifold3d for watertight booleans; "
        'install it with `pip install "manifold3d>=3.5"`'
    ) from err

__all__ = [
    "RESOLUTION",
    "Resolution",
    "Solid",
    "box",
    "capsule",
    "convex_hull",
    "cylinder",
    "difference",
    "ellipsoid",
    "sphere",
    "surface_point",
    "to_triangle_mesh",
    "transform",
    "tube",
    "union",
]

log = logging.getLogger(__name__)

Solid: TypeAlias = m3.Manifold
"""A watertight solid (``manifold3d.Manifold``), metres."""


@dataclass(frozen=True)
class Resolution:
    """How finely curved surfaces are faceted (keeps meshes at a few thousand faces).

    Attributes
    ----------
    round : int
        Segments around large surfaces of revolution (bodies of cups, pans, bottles).
    small : int
        Segments around small round things (handles, wires, legs, fruit stems).
    sphere : int
        Segments along the diameter of stand-alone spheres and ellipsoids.
    """

    round: int = 40
    small: int = 12
    sphere: int = 24


RESOLUTION = Resolution()
"""The resolution every builder uses."""


def _vec3(value: ArrayLike) -> np.ndarray:
    return np.asarray(value, dtype=np.float64).reshape(3)


def _affine(rotation: np.ndarray, translation: ArrayLike) -> np.ndarray:
    """Return the (3, 4) matrix ``[R | t]`` that manifold3d expects."""
    out = np.zeros((3, 4))
    out[:, :3] = rotation
    out[:, 3] = _vec3(translation)
    return out


def _rotation_z_to(direction: np.ndarray) -> np.ndarray:
    """Return a rotation whose third column is the unit ``direction``."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def transform(solid: Solid, pose: ArrayLike) -> Solid:
    """Move a solid by a rigid (or any affine) transform.

    Parameters
    ----------
    solid : Solid
        The solid to move.
    pose : (4, 4) float64
        ``T_new_old``, column-vector convention, metres.

    Returns
    -------
    moved : Solid
        The moved solid.
    """
    matrix = np.asarray(pose, dtype=np.float64)
    return solid.transform(matrix[:3, :4].copy())


def box(size: ArrayLike, center: ArrayLike = (0.0, 0.0, 0.0)) -> Solid:
    """Axis-aligned box.

    Parameters
    ----------
    size : (3,) float64
        Edge lengths along x, y, z, metres.
    center : (3,) float64
        Centre of the box, metres.

    Returns
    -------
    solid : Solid
        The box.
    """
    return m3.Manifold.cube(tuple(_vec3(size)), True).translate(tuple(_vec3(center)))


def sphere(radius: float, center: ArrayLike = (0.0, 0.0, 0.0), segments: int = 0) -> Solid:
    """Geodesic sphere.

    Parameters
    ----------
    radius : float
        Radius, metres.
    center : (3,) float64
        Centre, metres.
    segments : int
        Segments along the diameter; 0 means ``RESOLUTION.sphere``.

    Returns
    -------
    solid : Solid
        The sphere.
    """
    n = segments or RESOLUTION.sphere
    return m3.Manifold.sphere(radius, n).translate(tuple(_vec3(center)))


def ellipsoid(radii: ArrayLike, center: ArrayLike = (0.0, 0.0, 0.0), segments: int = 0) -> Solid:
    """Axis-aligned ellipsoid (a scaled sphere).

    Parameters
    ----------
    radii : (3,) float64
        Semi-axes along x, y, z, metres.
    center : (3,) float64
        Centre, metres.
    segments : int
        Segments along the diameter; 0 means ``RESOLUTION.sphere``.

    Returns
    -------
    solid : Solid
        The ellipsoid.
    """
    n = segments or RESOLUTION.sphere
    return m3.Manifold.sphere(1.0, n).scale(tuple(_vec3(radii))).translate(tuple(_vec3(center)))


def cylinder(
    radius: float,
    start: ArrayLike,
    end: ArrayLike,
    radius_end: float | None = None,
    segments: int = 0,
) -> Solid:
    """Cylinder or truncated cone between two points.

    Parameters
    ----------
    radius : float
        Radius at ``start``, metres.
    start, end : (3,) float64
        Centres of the two end caps, metres.
    radius_end : float, optional
        Radius at ``end`` (a cone when it differs); ``None`` means ``radius``.
    segments : int
        Segments around the axis; 0 means ``RESOLUTION.small``.

    Returns
    -------
    solid : Solid
        The cylinder.
    """
    p0, p1 = _vec3(start), _vec3(end)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    r1 = radius if radius_end is None else radius_end
    n = segments or RESOLUTION.small
    local = m3.Manifold.cylinder(length, radius, r1, n)
    return local.transform(_affine(_rotation_z_to(axis), p0))


def capsule(
    start: ArrayLike,
    end: ArrayLike,
    radius: float,
    radius_end: float | None = None,
    segments: int = 0,
) -> Solid:
    """Capsule (convex hull of two spheres), optionally tapered.

    Parameters
    ----------
    start, end : (3,) float64
        Centres of the two end spheres, metres.
    radius : float
        Radius at ``start``, metres.
    radius_end : float, optional
        Radius at ``end``; ``None`` means ``radius``.
    segments : int
        Segments along each sphere's diameter; 0 means ``RESOLUTION.small``.

    Returns
    -------
    solid : Solid
        The capsule.
    """
    n = segments or RESOLUTION.small
    r1 = radius if radius_end is None else radius_end
    a = m3.Manifold.sphere(radius, n).translate(tuple(_vec3(start)))
    b = m3.Manifold.sphere(r1, n).translate(tuple(_vec3(end)))
    return m3.Manifold.batch_hull([a, b])


def convex_hull(points: ArrayLike) -> Solid:
    """Convex hull of points.

    Parameters
    ----------
    points : (n, 3) float64
        At least four points, not all coplanar, metres.

    Returns
    -------
    solid : Solid
        The hull.
    """
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    return m3.Manifold.hull_points(pts)


def tube(points: ArrayLike, radius: float, segments: int = 0) -> Solid:
    """Round wire along a polyline (union of capsules, so joints are smooth).

    Parameters
    ----------
    points : (n, 3) float64
        Polyline vertices, metres; ``n >= 2``.
    radius : float
        Wire radius, metres.
    segments : int
        Segments along each joint sphere; 0 means ``RESOLUTION.small``.

    Returns
    -------
    solid : Solid
        The wire.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pieces = [capsule(a, b, radius, segments=segments) for a, b in itertools.pairwise(pts)]
    return union(pieces)


def surface_point(solid: Solid, start: ArrayLike, end: ArrayLike) -> np.ndarray:
    """First point where a segment meets a solid's surface (to put parts exactly on it).

    Parameters
    ----------
    solid : Solid
        The solid.
    start, end : (3,) float64
        Ends of the segment, metres; ``start`` should be outside the solid.

    Returns
    -------
    point : (3,) float64
        The first crossing, metres.

    Raises
    ------
    AffordSimError
        If the segment misses the solid (a bug in the caller's geometry).
    """
    p0, p1 = _vec3(start), _vec3(end)
    hits = solid.ray_cast(tuple(p0), tuple(p1))
    if not hits:
        raise AffordSimError(
            f"segment {p0.tolist()} -> {p1.tolist()} misses the solid; expected it to cross the "
            "surface; aim the segment at the part it should find"
        )
    return np.asarray(hits[0].position, dtype=np.float64)


def union(solids: Sequence[Solid]) -> Solid:
    """Boolean union of solids.

    Parameters
    ----------
    solids : sequence of Solid
        Solids to merge.

    Returns
    -------
    solid : Solid
        Their union.
    """
    return m3.Manifold.batch_boolean(list(solids), m3.OpType.Add)


def difference(solid: Solid, cutters: Sequence[Solid]) -> Solid:
    """Boolean difference: ``solid`` minus every cutter.

    Parameters
    ----------
    solid : Solid
        The solid to cut.
    cutters : sequence of Solid
        Solids removed from it.

    Returns
    -------
    solid : Solid
        What is left.
    """
    return m3.Manifold.batch_boolean([solid, *cutters], m3.OpType.Subtract)


def to_triangle_mesh(solid: Solid, offset: ArrayLike = (0.0, 0.0, 0.0)) -> TriangleMesh:
    """Convert a solid to a :class:`TriangleMesh`, translating it by ``offset``.

    Parameters
    ----------
    solid : Solid
        A non-empty solid.
    offset : (3,) float64
        Translation added to every vertex, metres.

    Returns
    -------
    mesh : TriangleMesh
        Watertight mesh with outward, counter-clockwise faces.

    Raises
    ------
    AffordSimError
        If the solid is empty or manifold3d reports an error (a bug in a builder).
    """
    status = solid.status()
    if solid.is_empty() or status != m3.Error.NoError:
        raise AffordSimError(
            f"solid construction failed: expected a non-empty manifold, found status {status} "
            f"with {solid.num_tri()} triangles; check the builder's dimensions (parts must overlap)"
        )
    mesh = solid.to_mesh64()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3] + _vec3(offset)
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    return TriangleMesh(vertices, faces)
