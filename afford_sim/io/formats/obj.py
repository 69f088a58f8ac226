"""Wavefront OBJ files: vertex positions and polygon faces.

Only ``v`` and ``f`` lines are read. ``v x y z [w]`` keeps ``x y z`` (extra numbers such as
vertex colours are ignored). Face corners may be written ``v``, ``v/vt``, ``v//vn`` or
``v/vt/vn``; indices are 1-based, and negative ones count back from the last vertex defined so
far. Polygons are split into triangle fans. Every other statement (``vt``, ``vn``, ``g``, ``o``,
``usemtl``, ``mtllib``, ``s``, ``l``, comments, ...) is ignored. A file without faces is a point
cloud and drops its vertices with a NaN or infinite coordinate; a mesh refuses them.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import BinaryIO

import numpy as np

from afford_sim._checks import check_points
from afford_sim.errors import FileFormatError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.io._files import (
    PathLike,
    check_finite,
    check_not_empty,
    drop_invalid_points,
    require_file,
)
from afford_sim.io.atomic import atomic_write
from afford_sim.io.formats._polygons import fan_triangulate

__all__ = ["read_obj", "write_obj"]

log = logging.getLogger(__name__)

_MAX_INDEX = 2**62
"""Largest vertex index accepted while parsing (any valid one is far smaller); larger ones would
overflow the int64 index array."""


def _bad(path: Path, lineno: int, line: str, what: str) -> FileFormatError:
    return FileFormatError(
        f"{path}: line {lineno} ({line!r}): {what}; fix the line or re-export the file",
        path=str(path),
    )


def _corner(word: str, n_vertices: int, path: Path, lineno: int, line: str) -> int:
    try:
        i = int(word.split("/", 1)[0])
    except ValueError as err:
        raise _bad(path, lineno, line, f"expected an integer vertex index, found {word!r}") from err
    if i == 0:
        raise _bad(path, lineno, line, "expected a 1-based vertex index, found 0")
    if i > _MAX_INDEX:
        raise _bad(
            path, lineno, line,
            f"expected a vertex index in 1..(vertex count), found {word!r}, larger than any file "
            "can hold",
        )  # fmt: skip
    if i > 0:
        return i - 1  # checked against the final vertex count at the end
    if -i > n_vertices:
        raise _bad(
            path,
            lineno,
            line,
            f"relative index {i} reaches before the first vertex ({n_vertices} defined so far)",
        )
    return n_vertices + i


def read_obj(path: PathLike) -> TriangleMesh | PointCloud:
    """Read a Wavefront OBJ file.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.obj`` file.

    Returns
    -------
    geometry : TriangleMesh or PointCloud
        A :class:`TriangleMesh` (vertices ``(n, 3) float64`` in metres, faces ``(m, 3) int64``)
        when the file has faces, otherwise a :class:`PointCloud` of its vertices without those
        with a NaN or infinite coordinate (logged at INFO level with their count).

    Raises
    ------
    InputFileError
        If the file is missing or has no vertices.
    FileFormatError
        If a ``v`` or ``f`` line is malformed, a face index is 0 or out of range, a mesh vertex
        is NaN or infinite, or a cloud has no finite vertex.
    """
    p = require_file(path)
    text = p.read_bytes().decode("utf-8", errors="replace")
    vertices: list[tuple[float, float, float]] = []
    counts: list[int] = []
    corners: list[int] = []
    face_lines: list[int] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        words = raw.split()
        if not words:
            continue
        tag = words[0]
        if tag == "v":
            if len(words) < 4:
                raise _bad(p, lineno, raw, f"expected 'v x y z', found {len(words) - 1} numbers")
            try:
                vertices.append((float(words[1]), float(words[2]), float(words[3])))
            except ValueError as err:
                raise _bad(p, lineno, raw, "expected numbers after 'v', found text") from err
        elif tag == "f":
            if len(words) < 4:
                raise _bad(p, lineno, raw, f"expected at least 3 corners, found {len(words) - 1}")
            corners.extend(_corner(w, len(vertices), p, lineno, raw) for w in words[1:])
            counts.append(len(words) - 1)
            face_lines.append(lineno)
    check_not_empty(len(vertices), p, "vertices")
    points = np.array(vertices, dtype=np.float64)
    if not counts:
        points, _ = drop_invalid_points(points, p)
        return PointCloud(points)
    check_finite(points, p, "vertices")
    flat = np.array(corners, dtype=np.int64)
    counts_arr = np.array(counts, dtype=np.int64)
    if flat.max() >= len(points):
        polygon = np.repeat(np.arange(len(counts)), counts_arr)
        bad = int(polygon[np.argmax(flat >= len(points))])
        raise FileFormatError(
            f"{p}: line {face_lines[bad]}: expected vertex indices in 1..{len(points)}, found "
            f"{int(flat.max()) + 1}; the face refers to a missing vertex, re-export the file",
            path=str(p),
        )
    return TriangleMesh(points, fan_triangulate(counts_arr, flat))


def write_obj(path: PathLike, mesh: TriangleMesh) -> None:
    """Write a triangle mesh as Wavefront OBJ, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; its folder must exist. An existing file is replaced only when the
        write succeeds.
    mesh : TriangleMesh
        Mesh to write; vertices in metres are printed with 17 significant digits, so they read
        back exactly as float64.

    Raises
    ------
    ShapeError
        If the mesh has no vertex.
    """
    vertices = check_points(mesh.vertices, "vertices", min_count=1)
    faces = mesh.faces

    def write(handle: BinaryIO) -> None:
        handle.write(b"# written by afford_sim\n")
        np.savetxt(handle, vertices, fmt="v %.17g %.17g %.17g")
        if len(faces):
            np.savetxt(handle, faces + 1, fmt="f %d %d %d")

    atomic_write(path, write)
