"""PLY files (Stanford polygon format): point clouds and triangle meshes.

Reading accepts ``ascii``, ``binary_little_endian`` and ``binary_big_endian`` bodies. The
``vertex`` element must have scalar ``x``, ``y``, ``z`` properties of any numeric type; a
point cloud's ``nx``, ``ny``, ``nz`` become its (normalised) normals; other properties (colours,
...) may come in any order and are ignored. An optional
``face`` element with a list property ``vertex_indices`` (or ``vertex_index``) of any count and
index types gives the triangles; polygons with more than three vertices are split into fans.
Other elements are decoded only to be skipped. A point cloud drops its points with a NaN or
infinite coordinate (and their normals); a mesh with such a vertex is refused. Declared element
counts are checked against the body and the memory budget before decoding.

Writing produces ``ascii`` or ``binary_little_endian`` files with ``float`` (float32, PCL's
choice, the default) or ``double`` coordinates (and a cloud's normals as ``nx ny nz``) and, for
meshes, ``property list uchar int vertex_indices``.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import BinaryIO, Literal

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points
from afford_sim.errors import ConfigError, FileFormatError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.io._files import (
    PathLike,
    check_finite,
    check_not_empty,
    drop_invalid_points,
    require_file,
)
from afford_sim.io.atomic import atomic_write
from afford_sim.io.formats._ply_ascii import ascii_tokens, read_element_ascii
from afford_sim.io.formats._ply_body import ElementData, read_element_binary
from afford_sim.io.formats._ply_header import ENCODINGS, PlyElement, PlyHeader, parse_header
from afford_sim.io.formats._polygons import fan_triangulate

__all__ = ["read_ply", "write_ply"]

log = logging.getLogger(__name__)

_FACE_LISTS = ("vertex_indices", "vertex_index")
"""Names of the face element's index list, in order of preference."""

_PRECISIONS = {"float32": ("float", "%.9g"), "float64": ("double", "%.17g")}
"""Coordinate precision: PLY type name and the printf format that round-trips it in ASCII."""

_MAX_INT32 = 2**31 - 1


def _decode_elements(data: bytes, header: PlyHeader, path: Path) -> dict[str, ElementData]:
    wanted = {"vertex", "face"}
    out: dict[str, ElementData] = {}
    if header.encoding == "ascii":
        tokens = ascii_tokens(data, header.body_offset, path, header.n_lines + 1)
        cursor = 0
        for element in header.elements:
            decoded, cursor = read_element_ascii(tokens, cursor, element, path)
            if element.name in wanted:
                out.setdefault(element.name, decoded)
        if cursor < len(tokens):
            log.debug("%s: ignoring %d tokens after the last element", path, len(tokens) - cursor)
        return out
    byte_order = ENCODINGS[header.encoding]
    offset = header.body_offset
    for element in header.elements:
        decoded, offset = read_element_binary(data, offset, element, byte_order, path)
        if element.name in wanted:
            out.setdefault(element.name, decoded)
    if offset < len(data):
        log.debug("%s: ignoring %d bytes after the last element", path, len(data) - offset)
    return out


def _vertex_columns(element: PlyElement, path: Path) -> None:
    found = [p.name for p in element.properties]
    missing = [axis for axis in "xyz" if element.find(axis) is None]
    if missing:
        raise FileFormatError(
            f"{path}: element 'vertex' (line {element.line}) lacks properties "
            f"{', '.join(missing)}; expected x, y and z, found {', '.join(found) or 'none'}; "
            "export the file with vertex positions",
            path=str(path),
        )
    lists = [axis for axis in "xyz" if (p := element.find(axis)) is not None and p.is_list]
    if lists:
        raise FileFormatError(
            f"{path}: vertex properties {', '.join(lists)} are lists (line {element.line}); "
            "expected scalar coordinates; fix the header",
            path=str(path),
        )


def _faces(
    element: PlyElement, data: ElementData, n_vertices: int, path: Path
) -> NDArray[np.int64]:
    name = next((n for n in _FACE_LISTS if n in data.lists), None)
    if name is None:
        found = ", ".join(p.name for p in element.properties) or "none"
        raise FileFormatError(
            f"{path}: element 'face' (line {element.line}) has no list property "
            f"'vertex_indices' or 'vertex_index'; found {found}; fix the header or drop the "
            "face element",
            path=str(path),
        )
    counts, flat = data.lists[name]
    if flat.dtype.kind == "f":
        raise FileFormatError(
            f"{path}: face property '{name}' (line {element.line}) has a float item type; "
            "expected integer vertex indices; fix the header",
            path=str(path),
        )
    faces = fan_triangulate(counts, flat.astype(np.int64))
    small = int(np.count_nonzero(counts < 3))
    if small:
        log.warning("%s: dropped %d faces with fewer than 3 vertices", path, small)
    if faces.size and (faces.min() < 0 or faces.max() >= n_vertices):
        bad = int(np.flatnonzero((faces < 0).any(1) | (faces >= n_vertices).any(1))[0])
        raise FileFormatError(
            f"{path}: expected vertex indices in [0, {n_vertices - 1}], found triangle {bad} = "
            f"{faces[bad].tolist()}; the face list refers to missing vertices, the file is "
            "corrupt",
            path=str(path),
        )
    return faces


def read_ply(path: PathLike) -> TriangleMesh | PointCloud:
    """Read a PLY file.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.ply`` file.

    Returns
    -------
    geometry : TriangleMesh or PointCloud
        A :class:`TriangleMesh` (vertices ``(n, 3) float64`` in metres, faces ``(m, 3) int64``)
        when the file has at least one face with three or more vertices, otherwise a
        :class:`PointCloud` of the vertices without those with a NaN or infinite coordinate
        (logged at INFO level with their count).

    Raises
    ------
    InputFileError
        If the file is missing or has no vertices.
    FileFormatError
        If the header is truncated or corrupt, the body is shorter than declared or exceeds the
        memory budget, ``x``/``y``/``z`` are missing, a face index is out of range, a mesh
        vertex or a kept normal is NaN or infinite, or a cloud has no finite point.
    """
    p = require_file(path)
    data = p.read_bytes()
    header = parse_header(data, p)
    vertex = header.element("vertex")
    if vertex is None:
        found = ", ".join(e.name for e in header.elements) or "none"
        raise FileFormatError(
            f"{p}: expected a 'vertex' element, found elements: {found}; this PLY file holds "
            "no points, export it with vertices",
            path=str(p),
        )
    _vertex_columns(vertex, p)
    check_not_empty(vertex.count, p, "vertices")
    decoded = _decode_elements(data, header, p)
    columns = decoded["vertex"].scalars
    points = np.stack([columns[a].astype(np.float64) for a in "xyz"], axis=1)
    face = header.element("face")
    if face is not None and face.count > 0:
        faces = _faces(face, decoded["face"], len(points), p)
        if len(faces):
            check_finite(points, p, "vertices")
            return TriangleMesh(points, faces)
        log.warning("%s: no face has 3 or more vertices; returning the vertices as a cloud", p)
    normals = None
    if all(k in columns for k in ("nx", "ny", "nz")):
        normals = np.stack([columns[k].astype(np.float64) for k in ("nx", "ny", "nz")], axis=1)
    points, (normals,) = drop_invalid_points(points, p, normals)
    return PointCloud(points, None if normals is None else _unit_normals(normals, p))


def _unit_normals(n: NDArray[np.float64], path: Path) -> NDArray[np.float64]:
    """Return the cloud's ``nx ny nz`` as unit normals (zero rows stay zero: unknown)."""
    check_finite(n, path, "normals (nx ny nz)")
    length = np.linalg.norm(n, axis=1)
    return np.asarray(n / np.where(length > 0, length, 1.0)[:, None])


def _header_bytes(
    encoding: str, n_vertices: int, n_faces: int | None, ptype: str, normals: bool = False
) -> bytes:
    lines = ["ply", f"format {encoding} 1.0", "comment written by afford_sim"]
    names = "x y z nx ny nz".split() if normals else list("xyz")
    lines += [f"element vertex {n_vertices}"] + [f"property {ptype} {a}" for a in names]
    if n_faces is not None:
        lines += [f"element face {n_faces}", "property list uchar int vertex_indices"]
    lines.append("end_header")
    return ("\n".join(lines) + "\n").encode("ascii")


def write_ply(
    path: PathLike,
    geometry: PointCloud | TriangleMesh,
    *,
    binary: bool = True,
    precision: Literal["float32", "float64"] = "float32",
) -> None:
    """Write a point cloud or a triangle mesh as PLY, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; its folder must exist. An existing file is replaced only when the
        write succeeds.
    geometry : PointCloud or TriangleMesh
        What to write; coordinates in metres. A cloud's normals are written as ``nx ny nz``.
    binary : bool
        ``binary_little_endian`` when true, ``ascii`` otherwise.
    precision : {"float32", "float64"}
        Coordinate type: ``float`` (PCL's choice, about 7 significant digits) or ``double``.
        Either way the file reads back to exactly the written values cast to that type.

    Raises
    ------
    ConfigError
        If ``precision`` is not one of the two choices or ``geometry`` is neither type.
    ShapeError
        If there is no vertex to write.
    """
    if precision not in _PRECISIONS:
        raise ConfigError(
            f"precision: expected 'float32' or 'float64', found {precision!r}; pick one"
        )
    if isinstance(geometry, TriangleMesh):
        vertices, faces = geometry.vertices, geometry.faces
    elif isinstance(geometry, PointCloud):
        vertices, faces = geometry.points, None
        if geometry.normals is not None:
            vertices = np.concatenate([check_points(geometry.points, "points", min_count=1),
                                       geometry.normals], axis=1)  # fmt: skip
    else:
        raise ConfigError(
            f"geometry: expected a PointCloud or TriangleMesh, found {type(geometry).__name__}; "
            "wrap the arrays in one of the two"
        )
    with_normals = vertices.shape[-1] == 6 if vertices.ndim == 2 else False
    if not with_normals:
        vertices = check_points(vertices, "vertices", min_count=1)
    if len(vertices) > _MAX_INT32:
        raise ConfigError(f"{path}: PLY int indices hold at most {_MAX_INT32} vertices")
    ptype, fmt = _PRECISIONS[precision]
    dtype = np.dtype(precision)
    encoding = "binary_little_endian" if binary else "ascii"
    header = _header_bytes(encoding, len(vertices), None if faces is None else len(faces), ptype,
                           with_normals)  # fmt: skip

    def write(handle: BinaryIO) -> None:
        handle.write(header)
        if binary:
            handle.write(vertices.astype(dtype.newbyteorder("<")).tobytes())
            if faces is not None:
                records = np.zeros(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
                records["n"] = 3
                records["v"] = faces
                handle.write(records.tobytes())
            return
        np.savetxt(handle, vertices.astype(dtype), fmt=fmt, delimiter=" ")
        if faces is not None and len(faces):
            np.savetxt(handle, faces, fmt="3 %d %d %d")

    atomic_write(path, write)
