"""PCD files (Point Cloud Library), versions 0.6 and 0.7.

The header lists ``FIELDS`` with their ``SIZE`` (bytes), ``TYPE`` (``I``, ``U`` or ``F``) and
``COUNT`` (elements per field, default 1), then ``WIDTH``, ``HEIGHT``, ``VIEWPOINT``, ``POINTS``
and finally ``DATA``, which is ``ascii``, ``binary`` or ``binary_compressed``:

* ``ascii``: one point per line, ``sum(COUNT)`` numbers each.
* ``binary``: ``POINTS`` packed little-endian records of ``sum(SIZE * COUNT)`` bytes. PCL pads
  the file past the last record; exactly ``POINTS`` records are read and the rest is ignored.
* ``binary_compressed``: ``uint32`` compressed size, ``uint32`` uncompressed size, then one LZF
  stream (:mod:`afford_sim.io.formats.lzf`) that decompresses to the fields one after another
  (structure of arrays: all ``x``, then all ``y``, ...).

Only ``x``, ``y`` and ``z`` are kept; other fields (``rgb``, ``normal_x``, ``_`` padding, ...)
are skipped. The viewpoint is not applied (PCL does not apply it either). Points with a NaN or
infinite coordinate (the pixels without depth of an organised ``WIDTH x HEIGHT`` capture) are
dropped and counted in the log; a cloud with no valid point is refused. Declared sizes are
checked against the file and :data:`~afford_sim.io._files.MEMORY_BUDGET_BYTES` before anything is
allocated or decompressed.
"""

from __future__ import annotations

import logging
import struct
from pathlib import Path
from typing import BinaryIO, Literal

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_points
from afford_sim._typing import Points3
from afford_sim.errors import ConfigError, FileFormatError
from afford_sim.geometry.mesh import PointCloud
from afford_sim.io._files import (
    PathLike,
    check_budget,
    check_not_empty,
    drop_invalid_points,
    require_file,
)
from afford_sim.io.atomic import atomic_write
from afford_sim.io.formats._pcd_header import ENCODINGS, PcdHeader, parse_header
from afford_sim.io.formats.lzf import LZFError, lzf_compress, lzf_decompress

__all__ = ["PcdEncoding", "read_pcd", "write_pcd"]

log = logging.getLogger(__name__)

PcdEncoding = Literal["ascii", "binary", "binary_compressed"]
"""The three ``DATA`` encodings of a PCD body."""


def _xyz_index(header: PcdHeader, path: Path) -> list[int]:
    missing = [a for a in "xyz" if a not in header.fields]
    if missing:
        raise FileFormatError(
            f"{path}: expected fields x, y and z, found FIELDS {' '.join(header.fields)} "
            f"(missing {', '.join(missing)}); this cloud has no positions, re-export it with "
            "x y z",
            path=str(path),
        )
    index = [header.fields.index(a) for a in "xyz"]
    for i in index:
        if header.counts[i] != 1:
            raise FileFormatError(
                f"{path}: field {header.fields[i]} has COUNT {header.counts[i]}; expected 1 "
                "for a coordinate; fix the header",
                path=str(path),
            )
    return index


def _truncated(path: Path, header: PcdHeader, unit: str, need: int, found: int) -> FileFormatError:
    return FileFormatError(
        f"{path}: truncated body: expected {header.points} points ({need} {unit} of DATA "
        f"{header.data}), found {found} {unit}; the file is cut short, re-export or re-download "
        "it",
        path=str(path),
    )


def _read_ascii(
    data: bytes, header: PcdHeader, index: list[int], path: Path
) -> NDArray[np.generic]:
    rows = [(i, r) for i, r in enumerate(data[header.body_offset :].splitlines()) if r.strip()]
    if len(rows) < header.points:
        raise _truncated(path, header, "rows", header.points, len(rows))
    width = sum(header.counts)
    rows = rows[: header.points]
    columns = np.concatenate([[0], np.cumsum(header.counts)[:-1]])
    values: list[bytes] = []
    for i, row in rows:
        words = row.split()
        if len(words) != width:
            raise FileFormatError(
                f"{path}: line {header.n_lines + i + 1}: expected {width} numbers (sum of "
                f"COUNT), found {len(words)}; the body is corrupt, re-export the file",
                path=str(path),
            )
        values.extend(words[columns[j]] for j in index)
    try:
        xyz = np.array(values, dtype=np.float64).reshape(-1, 3)
    except (ValueError, OverflowError) as err:
        raise FileFormatError(
            f"{path}: expected numbers for x y z in the ascii body, found text; the body is "
            "corrupt, re-export the file",
            path=str(path),
        ) from err
    # round to the declared type so ascii and binary files of one cloud read alike
    return np.stack([xyz[:, k].astype(header.dtype(j)) for k, j in enumerate(index)], axis=1)


def _read_binary(data: bytes, header: PcdHeader, index: list[int]) -> NDArray[np.generic]:
    dtype = np.dtype([(f"f{i}", header.dtype(i), (c,)) for i, c in enumerate(header.counts)])
    records = np.frombuffer(data, dtype=dtype, count=header.points, offset=header.body_offset)
    return np.stack([records[f"f{i}"][:, 0] for i in index], axis=1)


def _read_compressed(
    data: bytes, header: PcdHeader, index: list[int], path: Path
) -> NDArray[np.generic]:
    start = header.body_offset
    if len(data) - start < 8:
        raise _truncated(path, header, "bytes", 8, len(data) - start)
    compressed, uncompressed = struct.unpack_from("<II", data, start)
    expected = header.points * header.point_step
    check_budget(
        expected, path, f"DATA binary_compressed of POINTS {header.points} * {header.point_step} "
        "bytes (uncompressed)"
    )  # fmt: skip
    if uncompressed != expected:
        raise FileFormatError(
            f"{path}: binary_compressed header gives {uncompressed} uncompressed bytes, expected "
            f"POINTS * point step = {header.points} * {header.point_step} = {expected}; the file "
            "is corrupt",
            path=str(path),
        )
    stream = data[start + 8 : start + 8 + compressed]
    if len(stream) < compressed:
        raise _truncated(path, header, "compressed bytes", compressed, len(stream))
    try:
        raw = lzf_decompress(stream, uncompressed)
    except LZFError as err:
        raise FileFormatError(
            f"{path}: corrupt binary_compressed body: {err}", path=str(path)
        ) from err
    # structure of arrays: field i starts after POINTS * SIZE * COUNT bytes of each earlier field
    blocks = [header.points * s * c for s, c in zip(header.sizes, header.counts, strict=True)]
    starts = np.concatenate([[0], np.cumsum(blocks)]).astype(int)
    columns = [np.frombuffer(raw, header.dtype(i), header.points, int(starts[i])) for i in index]
    return np.stack(columns, axis=1)


def read_pcd(path: PathLike) -> PointCloud:
    """Read a PCD point cloud.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.pcd`` file (``DATA ascii``, ``binary`` or ``binary_compressed``).

    Returns
    -------
    cloud : PointCloud
        The ``x y z`` fields as ``(n, 3) float64`` points, metres, in file order, without the
        points that have a NaN or infinite coordinate (logged at INFO level with their count).

    Raises
    ------
    InputFileError
        If the file is missing or holds 0 points.
    FileFormatError
        If the header is truncated or corrupt, x/y/z are missing, the body holds fewer points
        than declared, a declared size exceeds the memory budget, or no point is finite.
    """
    p = require_file(path)
    data = p.read_bytes()
    header = parse_header(data, p)
    index = _xyz_index(header, p)
    check_not_empty(header.points, p)
    check_budget(header.points * 3 * 8, p, f"POINTS {header.points} (x y z as float64)")
    xyz: NDArray[np.generic]
    if header.data == "ascii":
        xyz = _read_ascii(data, header, index, p)
    elif header.data == "binary":
        need = header.points * header.point_step
        found = len(data) - header.body_offset
        if found < need:
            raise _truncated(p, header, "bytes", need, found)
        if found > need:
            log.debug("%s: ignoring %d padding bytes after the points", p, found - need)
        xyz = _read_binary(data, header, index)
    else:
        xyz = _read_compressed(data, header, index, p)
    points: Points3 = xyz.astype(np.float64)
    points, _ = drop_invalid_points(points, p)
    return PointCloud(points)


def write_pcd(path: PathLike, cloud: PointCloud, *, encoding: PcdEncoding = "binary") -> None:
    """Write a point cloud as PCD v0.7 with fields ``x y z`` of type float32, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; its folder must exist. An existing file is replaced only when the
        write succeeds.
    cloud : PointCloud
        Points, metres; normals are not written.
    encoding : {"ascii", "binary", "binary_compressed"}
        The ``DATA`` encoding.

    Raises
    ------
    ConfigError
        If ``encoding`` is not one of the three.
    ShapeError
        If the cloud has no point.
    """
    if encoding not in ENCODINGS:
        raise ConfigError(
            f"encoding: expected one of {', '.join(ENCODINGS)}, found {encoding!r}; pick one"
        )
    points = check_points(cloud.points, "points", min_count=1).astype("<f4")
    n = len(points)
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n"
        f"TYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\n"
        f"DATA {encoding}\n"
    ).encode("ascii")

    def write(handle: BinaryIO) -> None:
        handle.write(header)
        if encoding == "ascii":
            np.savetxt(handle, points, fmt="%.9g", delimiter=" ")
        elif encoding == "binary":
            handle.write(points.tobytes())
        else:
            raw = np.ascontiguousarray(points.T).tobytes()
            stream = lzf_compress(raw)
            handle.write(struct.pack("<II", len(stream), len(raw)))
            handle.write(stream)

    atomic_write(path, write)
