"""Plain geometry containers: triangle meshes and point clouds.

Both are frozen dataclasses over numpy arrays; algorithms live in free functions
(:mod:`afford_sim.geometry.sampling`, :mod:`afford_sim.geometry.transforms`) and the methods
here only call them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points
from afford_sim._typing import Array, Points3, Pose
from afford_sim.errors import ShapeError

__all__ = ["PointCloud", "TriangleMesh", "triangle_areas", "triangle_normals", "vertex_normals"]


@dataclass(frozen=True)
class PointCloud:
    """A point cloud.

    Attributes
    ----------
    points : (n, 3) float64
        Points in the cloud's frame, metres.
    normals : (n, 3) float64 or None
        Optional unit normals.
    """

    points: Points3
    normals: Points3 | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", check_points(self.points, "points"))
        if self.normals is not None:
            normals = check_points(self.normals, "normals")
            if normals.shape != self.points.shape:
                raise ShapeError(
                    f"normals: expected shape {self.points.shape} like points, found "
                    f"{normals.shape}; pass one normal per point or none",
                    name="normals",
                    expected=self.points.shape,
                    actual=normals.shape,
                )
            object.__setattr__(self, "normals", normals)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def transformed(self, pose: Pose) -> PointCloud:
        """Return the cloud moved by ``pose`` (``T_new_old``)."""
        from afford_sim.geometry.transforms import transform_points, transform_vectors

        normals = None if self.normals is None else transform_vectors(pose, self.normals)
        return PointCloud(transform_points(pose, self.points), normals)


@dataclass(frozen=True)
class TriangleMesh:
    """A triangle mesh.

    Attributes
    ----------
    vertices : (n, 3) float64
        Vertex positions in the mesh frame, metres.
    faces : (m, 3) int64
        Vertex indices of each triangle, counter-clockwise seen from outside.
    """

    vertices: Points3
    faces: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))

    def __post_init__(self) -> None:
        vertices = check_points(self.vertices, "vertices")
        faces = np.asarray(self.faces)
        if faces.size == 0:
            faces = np.zeros((0, 3), dtype=np.int64)
        if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
            raise ShapeError(
                f"faces: expected an (m, 3) integer array, found {faces.dtype} {faces.shape}; "
                "triangulate polygons before building a TriangleMesh",
                name="faces",
                expected=(None, 3),
                actual=faces.shape,
            )
        faces = faces.astype(np.int64)
        if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
            raise ShapeError(
                f"faces: vertex indices must lie in [0, {len(vertices) - 1}], found "
                f"[{faces.min()}, {faces.max()}]; the face list refers to missing vertices",
                name="faces",
                expected=(None, 3),
                actual=faces.shape,
            )
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "faces", faces)

    @property
    def area(self) -> float:
        """Total surface area, square metres."""
        return float(triangle_areas(self.vertices, self.faces).sum())

    @property
    def bounds(self) -> Array:
        """(2, 3) float64 axis-aligned bounding box ``[min, max]`` of the vertices, metres."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def transformed(self, pose: Pose) -> TriangleMesh:
        """Return the mesh moved by ``pose`` (``T_new_old``)."""
        from afford_sim.geometry.transforms import transform_points

        return TriangleMesh(transform_points(pose, self.vertices), self.faces)


def triangle_areas(vertices: Points3, faces: NDArray[np.int64]) -> Array:
    """Areas of triangles.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions, metres.
    faces : (m, 3) int64
        Triangle vertex indices.

    Returns
    -------
    areas : (m,) float64
        Triangle areas, square metres.
    """
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def triangle_normals(vertices: Points3, faces: NDArray[np.int64]) -> Points3:
    """Compute unit normals of triangles by the right-hand rule (zero where degenerate).

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions, metres.
    faces : (m, 3) int64
        Triangle vertex indices.

    Returns
    -------
    normals : (m, 3) float64
        Unit normals.
    """
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def vertex_normals(vertices: Points3, faces: NDArray[np.int64]) -> Points3:
    """Compute area-weighted unit vertex normals (zero where faces cancel or none touch).

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions, metres.
    faces : (m, 3) int64
        Triangle vertex indices, counter-clockwise seen from outside.

    Returns
    -------
    normals : (n, 3) float64
        Unit normals; rows of zeros where the adjacent faces cancel (inconsistent winding) or
        the vertex belongs to no face.
    """
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    face_n = np.cross(b - a, c - a)  # length = 2 * area: area weighting
    out = np.zeros_like(vertices)
    for i in range(3):
        np.add.at(out, faces[:, i], face_n)
    length = np.linalg.norm(out, axis=1, keepdims=True)
    scale = np.linalg.norm(face_n, axis=1).max() if len(face_n) else 0.0
    ok = length > 1e-9 * max(scale, 1e-300)
    return np.divide(out, length, out=np.zeros_like(out), where=ok)


def is_closed(faces: NDArray[np.int64]) -> bool:
    """Return whether every edge of a triangle mesh is shared by exactly two faces.

    Parameters
    ----------
    faces : (m, 3) int
        Triangles.

    Returns
    -------
    closed : bool
        False for an open surface such as a scan mesh (or no faces at all).
    """
    f = np.asarray(faces)
    if len(f) == 0:
        return False
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))
