"""Small numpy mesh primitives: boxes and surfaces of revolution.

These keep tests, examples and the default demo free of heavy dependencies. The object library
(``afford_sim.scenes``) builds richer shapes on top of trimesh.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import ArrayLike

from afford_sim._checks import check_shape
from afford_sim._typing import Array
from afford_sim.errors import ShapeError
from afford_sim.geometry.mesh import TriangleMesh

__all__ = ["bowl_mesh", "box_mesh", "merge_meshes", "revolve_profile"]

_BOX_FACES = np.array(
    [
        [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
        [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],
    ],
    dtype=np.int64,
)  # fmt: skip


def box_mesh(lo: ArrayLike, hi: ArrayLike) -> TriangleMesh:
    """Axis-aligned closed box with outward winding.

    Parameters
    ----------
    lo, hi : (3,) float64
        Opposite corners, metres; ``hi > lo`` on every axis.

    Returns
    -------
    mesh : TriangleMesh
        8 vertices, 12 triangles.
    """
    lo_ = check_shape(lo, (3,), "lo")
    hi_ = check_shape(hi, (3,), "hi")
    if np.any(hi_ <= lo_):
        raise ShapeError(f"box_mesh: expected hi > lo on every axis, found lo={lo_}, hi={hi_}")
    v = np.array(
        [[x, y, z] for x in (lo_[0], hi_[0]) for y in (lo_[1], hi_[1]) for z in (lo_[2], hi_[2])]
    )
    return TriangleMesh(v, _BOX_FACES.copy())


def merge_meshes(*meshes: TriangleMesh) -> TriangleMesh:
    """Concatenate meshes into one (no welding or booleans).

    Parameters
    ----------
    *meshes : TriangleMesh
        Meshes in the same frame.

    Returns
    -------
    mesh : TriangleMesh
        All vertices and faces, face indices offset.
    """
    verts, faces, offset = [], [], 0
    for m in meshes:
        verts.append(m.vertices)
        faces.append(m.faces + offset)
        offset += len(m.vertices)
    return TriangleMesh(np.concatenate(verts), np.concatenate(faces))


def revolve_profile(profile_rz: Array, n_segments: int = 48) -> TriangleMesh:
    """Surface of revolution of an (r, z) polyline about the z axis.

    Parameters
    ----------
    profile_rz : (k, 2) float64
        Profile points ``(radius, height)`` in metres, in order; points with radius 0 become
        single pole vertices.
    n_segments : int
        Segments around the axis.

    Returns
    -------
    mesh : TriangleMesh
        The revolved surface. Winding is outward when the profile runs counter-clockwise in the
        (r, z) half-plane seen with r to the right (e.g. bottom centre, outer wall up, rim, inner
        wall down).
    """
    prof = check_shape(profile_rz, (None, 2), "profile_rz")
    theta = np.arange(n_segments) * 2.0 * np.pi / n_segments
    verts: list[Array] = []
    rings: list[list[int]] = []
    for r, z in prof:
        if r <= 0.0:
            rings.append([len(verts)] * n_segments)
            verts.append(np.array([0.0, 0.0, z]))
        else:
            start = len(verts)
            for t in theta:
                verts.append(np.array([r * np.cos(t), r * np.sin(t), z]))
            rings.append(list(range(start, start + n_segments)))
    faces: list[list[int]] = []
    for ring_a, ring_b in itertools.pairwise(rings):
        for j in range(n_segments):
            k = (j + 1) % n_segments
            a0, a1, b0, b1 = ring_a[j], ring_a[k], ring_b[j], ring_b[k]
            if a0 != a1:
                faces.append([a0, a1, b1] if b0 == b1 else [a0, a1, b0])
            if b0 != b1:
                faces.append([a1, b1, b0])
    return TriangleMesh(np.array(verts), np.array(faces, dtype=np.int64))


def bowl_mesh(
    radius_m: float = 0.073, height_m: float = 0.047, wall_m: float = 0.004, n_segments: int = 48
) -> TriangleMesh:
    """Build a closed, thick-walled bowl with a flat foot, base at z = 0, on the z axis.

    Parameters
    ----------
    radius_m : float
        Outer rim radius, metres (default like the authors' ``bowl.ply``: 0.073 m).
    height_m : float
        Height, metres (0.047 m).
    wall_m : float
        Wall thickness, metres.
    n_segments : int
        Segments around the axis.

    Returns
    -------
    mesh : TriangleMesh
        The bowl, watertight, outward winding.
    """
    foot = 0.45 * radius_m
    k = 8
    s = np.linspace(0.0, 1.0, k)
    outer = np.stack([foot + (radius_m - foot) * np.sin(s * np.pi / 2), height_m * s**1.6], 1)
    inner_r = np.maximum(outer[::-1, 0] - wall_m, 0.0)
    inner_z = np.maximum(outer[::-1, 1], wall_m)
    inner = np.stack([inner_r, inner_z], 1)
    inner[-1, 0] = 0.0
    inner[0, 1] = height_m
    profile = np.concatenate([[[0.0, 0.0]], outer, inner])
    return revolve_profile(profile, n_segments)
