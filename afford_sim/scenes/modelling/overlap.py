"""Do two watertight meshes interpenetrate? Their exact intersection volume and clearance.

Used to reject example interactions whose query object cuts into the scene object (an object
sunk into a table, a hook through the wall of a mug handle). Both meshes must be closed and
outward-oriented, as every mesh of :mod:`afford_sim.scenes` is; the boolean is manifold3d's,
which is exact up to floating point for such meshes.
"""

from __future__ import annotations

import numpy as np

from afford_sim._checks import check_pose
from afford_sim._typing import Pose
from afford_sim.errors import ShapeError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.scenes.modelling.solids import Solid, transform

__all__ = ["intersection_volume", "mesh_gap", "to_solid"]


def to_solid(mesh: TriangleMesh) -> Solid:
    """Wrap a closed triangle mesh as a manifold3d solid.

    Parameters
    ----------
    mesh : TriangleMesh
        Watertight, outward-oriented mesh, metres.

    Returns
    -------
    solid : Solid
        The same surface as a ``manifold3d.Manifold``.

    Raises
    ------
    ShapeError
        If manifold3d does not accept the mesh as a closed 2-manifold.
    """
    import manifold3d as m3

    m = m3.Mesh(
        vert_properties=np.ascontiguousarray(mesh.vertices, dtype=np.float32),
        tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint32),
    )
    # manifold3d 3.5 returns a solid with an error status; 4.x raises ManifoldError instead.
    rejected = getattr(m3, "ManifoldError", ())
    try:
        solid = m3.Manifold(m)
        status = solid.status()
    except rejected as err:
        status = err
    if status != m3.Error.NoError:
        raise ShapeError(
            f"mesh: expected a closed, outward-oriented 2-manifold, manifold3d reports "
            f"{status}; repair the mesh (merge duplicate vertices, close holes)",
            name="mesh",
        )
    return solid


def intersection_volume(
    mesh_a: TriangleMesh, mesh_b: TriangleMesh, T_a_b: Pose | None = None
) -> float:
    """Volume shared by two closed meshes.

    Parameters
    ----------
    mesh_a : TriangleMesh
        First mesh, in frame ``a``, metres.
    mesh_b : TriangleMesh
        Second mesh, in frame ``b``, metres.
    T_a_b : (4, 4) float64, optional
        Pose of ``b`` in ``a`` (maps ``b`` coordinates to ``a``); identity if omitted.

    Returns
    -------
    volume_m3 : float
        Volume of the intersection, cubic metres (0 when they only touch or are apart).
    """
    solid_a = to_solid(mesh_a)
    solid_b = to_solid(mesh_b)
    if T_a_b is not None:
        solid_b = transform(solid_b, check_pose(T_a_b, "T_a_b"))
    return max(0.0, float((solid_a ^ solid_b).volume()))


def mesh_gap(
    mesh_a: TriangleMesh,
    mesh_b: TriangleMesh,
    T_a_b: Pose | None = None,
    search_length_m: float = 0.05,
) -> float:
    """Smallest distance between the surfaces of two non-intersecting closed meshes.

    Parameters
    ----------
    mesh_a, mesh_b : TriangleMesh
        The meshes, in frames ``a`` and ``b``, metres.
    T_a_b : (4, 4) float64, optional
        Pose of ``b`` in ``a``; identity if omitted.
    search_length_m : float
        Largest gap looked for, metres; farther meshes report this value.

    Returns
    -------
    gap_m : float
        Clearance between the meshes, metres (0 if they touch or overlap).
    """
    solid_a = to_solid(mesh_a)
    solid_b = to_solid(mesh_b)
    if T_a_b is not None:
        solid_b = transform(solid_b, check_pose(T_a_b, "T_a_b"))
    return float(solid_a.min_gap(solid_b, search_length_m))
