"""STL files (stereolithography): triangle soups, ASCII or binary.

A file is binary when its size is exactly ``84 + 50 n`` bytes, ``n`` being the ``uint32`` at
byte 80; the ``solid`` prefix is not trusted, since many binary writers put it in their 80-byte
header. Otherwise a file starting with ``solid`` is read as ASCII. Facet normals are ignored
(they are recomputed from the winding when needed) and identical vertices are welded with
:func:`numpy.unique`, so shared corners become shared vertex indices.
"""

from __future__ import annotations

import logging
import struct
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points
from afford_sim.errors import FileFormatError, ShapeError
from afford_sim.geometry.mesh import TriangleMesh, triangle_normals
from afford_sim.io._files import PathLike, check_finite, check_not_empty, require_file
from afford_sim.io.atomic import atomic_write

__all__ = ["read_stl", "write_stl"]

log = logging.getLogger(__name__)

_HEADER_BYTES = 80
_RECORD = np.dtype([("normal", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])
"""One binary facet: normal, three vertices (float32, little-endian) and a 2-byte attribute."""


def _read_binary(data: bytes, n: int) -> NDArray[np.float64]:
    records = np.frombuffer(data, dtype=_RECORD, count=n, offset=_HEADER_BYTES + 4)
    return records["v"].reshape(-1, 3).astype(np.float64)


def _looks_binary(data: bytes, n_binary: int | None) -> bool:
    """Whether a file starting with ``solid`` is a binary STL whose length does not match.

    Many binary writers start their 80-byte header with ``solid``; ASCII STL has no NUL bytes.
    """
    return n_binary is not None and b"\x00" in data[_HEADER_BYTES:]


def _read_ascii(data: bytes, path: Path) -> NDArray[np.float64]:
    corners: list[tuple[float, float, float]] = []
    facet: int | None = None  # line of the open facet
    in_facet = 0
    ended = False
    lines = data.decode("ascii", errors="replace").splitlines()
    for lineno, raw in enumerate(lines, start=1):
        words = raw.split()
        if not words:
            continue
        key = words[0].lower()
        if key == "facet":
            if facet is not None:
                raise FileFormatError(
                    f"{path}: line {lineno}: expected 'endfacet' for the facet opened on line "
                    f"{facet}, found a new 'facet'; the file is corrupt, re-export it",
                    path=str(path),
                )
            facet, in_facet = lineno, 0
        elif key == "vertex":
            if facet is None or len(words) != 4:
                raise FileFormatError(
                    f"{path}: line {lineno} ({raw.strip()!r}): expected 'vertex x y z' inside "
                    "a facet; the file is corrupt, re-export it",
                    path=str(path),
                )
            try:
                corners.append((float(words[1]), float(words[2]), float(words[3])))
            except ValueError as err:
                raise FileFormatError(
                    f"{path}: line {lineno} ({raw.strip()!r}): expected numbers after 'vertex'; "
                    "the file is corrupt, re-export it",
                    path=str(path),
                ) from err
            in_facet += 1
        elif key == "endfacet":
            if facet is None or in_facet != 3:
                raise FileFormatError(
                    f"{path}: line {lineno}: expected 3 vertices in the facet opened on line "
                    f"{facet}, found {in_facet}; only triangles are valid STL, re-export it",
                    path=str(path),
                )
            facet = None
        elif key == "endsolid":
            ended = True
    if facet is not None:
        raise FileFormatError(
            f"{path}: truncated body: the facet opened on line {facet} has no 'endfacet' "
            f"(found {in_facet} of 3 vertices before end of file); the file is cut short, "
            "re-export or re-download it",
            path=str(path),
        )
    if not ended:
        log.warning("%s: ASCII STL has no 'endsolid' line; it may be truncated", path)
    return np.array(corners, dtype=np.float64).reshape(-1, 3)


def read_stl(path: PathLike) -> TriangleMesh:
    """Read an STL file, ASCII or binary, and weld identical vertices.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.stl`` file.

    Returns
    -------
    mesh : TriangleMesh
        Welded vertices ``(n, 3) float64`` in metres (sorted lexicographically) and faces
        ``(m, 3) int64`` in file order, each keeping its file winding.

    Raises
    ------
    InputFileError
        If the file is missing or has no triangles.
    FileFormatError
        If the file is neither a complete binary STL nor an ASCII one, a facet is malformed
        or truncated, or a coordinate is NaN or infinite.
    """
    p = require_file(path)
    data = p.read_bytes()
    n_binary = struct.unpack_from("<I", data, _HEADER_BYTES)[0] if len(data) >= 84 else None
    if n_binary is not None and len(data) == _HEADER_BYTES + 4 + _RECORD.itemsize * n_binary:
        corners = _read_binary(data, n_binary)
    elif data.lstrip()[:5].lower() == b"solid" and not _looks_binary(data, n_binary):
        corners = _read_ascii(data, p)
    elif n_binary is None:
        raise FileFormatError(
            f"{p}: expected a binary STL (at least 84 bytes) or an ASCII STL starting with "
            f"'solid', found {len(data)} bytes of neither; the file is truncated or not STL",
            path=str(p),
        )
    else:
        expected = _HEADER_BYTES + 4 + _RECORD.itemsize * n_binary
        raise FileFormatError(
            f"{p}: binary STL header declares {n_binary} triangles, expected 84 + 50 * "
            f"{n_binary} = {expected} bytes, found {len(data)} bytes "
            f"({(len(data) - 84) // 50} complete triangles); the file is truncated or corrupt, "
            "re-export or re-download it",
            path=str(p),
        )
    check_not_empty(len(corners) // 3, p, "triangles")
    check_finite(corners, p, "vertices")
    vertices, inverse = np.unique(corners, axis=0, return_inverse=True)
    return TriangleMesh(vertices, inverse.reshape(-1, 3).astype(np.int64))


def write_stl(path: PathLike, mesh: TriangleMesh, *, binary: bool = True) -> None:
    """Write a triangle mesh as STL, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; its folder must exist. An existing file is replaced only when the
        write succeeds.
    mesh : TriangleMesh
        Mesh to write, metres; facet normals are computed from the winding.
    binary : bool
        Binary STL (float32 coordinates) when true; ASCII with 17 significant digits (exact
        float64) otherwise.

    Raises
    ------
    ShapeError
        If the mesh has no triangle.
    """
    tri = check_points(mesh.vertices, "vertices")[mesh.faces]
    if len(tri) == 0:
        raise ShapeError(
            f"{path}: expected a mesh with at least one triangle, found 0 faces; STL stores "
            "only triangles, write a point cloud as PLY or PCD instead",
            name="mesh",
            expected=(None, 3),
            actual=mesh.faces.shape,
        )
    normals = triangle_normals(mesh.vertices, mesh.faces)

    def write(handle: BinaryIO) -> None:
        if binary:
            records = np.zeros(len(tri), dtype=_RECORD)
            records["normal"] = normals
            records["v"] = tri
            # the header must not start with "solid", or naive readers take it for ASCII
            handle.write(b"binary STL written by afford_sim".ljust(_HEADER_BYTES, b" "))
            handle.write(struct.pack("<I", len(tri)))
            handle.write(records.tobytes())
            return
        out = ["solid afford_sim"]
        for n, (a, b, c) in zip(normals, tri, strict=True):
            out.append(f"  facet normal {n[0]:.9g} {n[1]:.9g} {n[2]:.9g}\n    outer loop")
            out.extend(f"      vertex {v[0]:.17g} {v[1]:.17g} {v[2]:.17g}" for v in (a, b, c))
            out.append("    endloop\n  endfacet")
        out.append("endsolid afford_sim\n")
        handle.write("\n".join(out).encode("ascii"))

    atomic_write(path, write)
