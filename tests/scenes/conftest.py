"""Mesh queries for the scene-library tests: rays, inside tests, distances.

They are written here in plain numpy (Moeller-Trumbore rays, generalised winding numbers) so the
tests check the library with code independent of manifold3d, which builds the meshes; trimesh
supplies the watertightness checks and exact point-triangle distances. (trimesh's own ray
queries need ``rtree``, which the project does not install.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import trimesh

from afford_sim.geometry.mesh import TriangleMesh

_EPS = 1e-12


def segment_hits(mesh: TriangleMesh, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Sorted parameters ``t`` in [0, 1] where the segment ``start + t (end - start)`` hits."""
    p0 = np.asarray(start, dtype=np.float64)
    d = np.asarray(end, dtype=np.float64) - p0
    a, b, c = (mesh.vertices[mesh.faces[:, i]] for i in range(3))
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > _EPS
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    u = inv * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = inv * (q @ d)
    t = inv * np.einsum("ij,ij->i", e2, q)
    tol = 1e-9
    hit = ok & (u >= -tol) & (v >= -tol) & (u + v <= 1 + tol) & (t >= 0) & (t <= 1)
    return np.sort(t[hit])


def first_hit(mesh: TriangleMesh, start: np.ndarray, end: np.ndarray) -> np.ndarray | None:
    """First point where the segment from ``start`` to ``end`` meets the mesh, or ``None``."""
    t = segment_hits(mesh, start, end)
    if t.size == 0:
        return None
    return np.asarray(start) + t[0] * (np.asarray(end) - np.asarray(start))


def winding_number(mesh: TriangleMesh, points: np.ndarray) -> np.ndarray:
    """Generalised winding number of each point: 1 inside a closed outward mesh, 0 outside."""
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    out = np.zeros(len(pts))
    for k, p in enumerate(pts):
        a, b, c = (mesh.vertices[mesh.faces[:, i]] - p for i in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("ij,ij->i", a, b) * lc
            + np.einsum("ij,ij->i", b, c) * la
            + np.einsum("ij,ij->i", c, a) * lb
        )
        out[k] = np.sum(2.0 * np.arctan2(num, den)) / (4.0 * np.pi)
    return out


def distance_to_mesh(mesh: TriangleMesh, point: np.ndarray) -> float:
    """Exact distance from a point to the mesh surface, metres."""
    triangles = mesh.vertices[mesh.faces]
    p = np.repeat(np.asarray(point, dtype=np.float64).reshape(1, 3), len(triangles), axis=0)
    closest = trimesh.triangles.closest_point(triangles, p)
    return float(np.linalg.norm(closest - p, axis=1).min())


def to_trimesh(mesh: TriangleMesh) -> trimesh.Trimesh:
    """Wrap without merging or repairing anything (so the checks see the mesh as built)."""
    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False, validate=False)


def genus(mesh: TriangleMesh) -> int:
    """Genus of a closed connected mesh from its Euler characteristic (handles = through-holes)."""
    edges = np.sort(mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    n_edges = len(np.unique(edges, axis=0))
    chi = len(np.unique(mesh.faces)) - n_edges + len(mesh.faces)
    return (2 - chi) // 2


@dataclass(frozen=True)
class MeshQueries:
    """The helpers above, handed to tests as one fixture."""

    segment_hits = staticmethod(segment_hits)
    first_hit = staticmethod(first_hit)
    winding_number = staticmethod(winding_number)
    distance_to_mesh = staticmethod(distance_to_mesh)
    to_trimesh = staticmethod(to_trimesh)
    genus = staticmethod(genus)


@pytest.fixture(scope="session")
def queries() -> MeshQueries:
    return MeshQueries()
