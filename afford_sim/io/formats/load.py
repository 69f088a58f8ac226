"""The front door of the file edge: read any supported geometry file, write clouds and meshes.

The extension (case-insensitive) picks the format:

=========  ===============================  ===================================
extension  reads                            writes
=========  ===============================  ===================================
``.ply``   cloud or mesh (:mod:`.ply`)      cloud or mesh
``.pcd``   cloud (:mod:`.pcd`)              cloud
``.obj``   mesh, or cloud without faces     mesh (ASCII only)
``.stl``   mesh (:mod:`.stl`)               mesh
``.npz``   cloud with optional normals      cloud
=========  ===============================  ===================================

Reading refuses coordinates beyond :data:`~afford_sim.io._files.MAX_COORDINATE_M` (1e6 m) unless
``allow_huge=True``: they are corrupt files or wrong units, and they break the nearest-neighbour
trees of detection later, far from the file.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from afford_sim.errors import ConfigError, InputFileError, ShapeError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io._files import MAX_COORDINATE_M, PathLike, check_magnitude, require_file
from afford_sim.io.formats.npz import read_npz, write_npz
from afford_sim.io.formats.obj import read_obj, write_obj
from afford_sim.io.formats.pcd import read_pcd, write_pcd
from afford_sim.io.formats.ply import read_ply, write_ply
from afford_sim.io.formats.stl import read_stl, write_stl

__all__ = [
    "MAX_COORDINATE_M",
    "SUPPORTED_EXTENSIONS",
    "file_sha256",
    "files_sha256",
    "load_points",
    "read_geometry",
    "write_mesh",
    "write_points",
]

log = logging.getLogger(__name__)

_READERS: dict[str, Callable[[PathLike], TriangleMesh | PointCloud]] = {
    ".npz": read_npz,
    ".obj": read_obj,
    ".pcd": read_pcd,
    ".ply": read_ply,
    ".stl": read_stl,
}
SUPPORTED_EXTENSIONS: tuple[str, ...] = tuple(sorted(_READERS))
"""Extensions :func:`read_geometry` understands (lower case; matching ignores case)."""
_POINT_WRITERS = (".npz", ".pcd", ".ply")
_MESH_WRITERS = (".obj", ".ply", ".stl")
_HASH_CHUNK = 1 << 20
"""Bytes read at a time by :func:`file_sha256`."""


def _extension(path: PathLike, supported: tuple[str, ...], what: str) -> str:
    ext = Path(path).suffix.lower()
    if ext not in supported:
        raise InputFileError(
            f"{path}: unknown extension {ext or '(none)'!r} for {what}; supported extensions "
            f"are {', '.join(supported)}; rename the file or convert it to one of them",
            path=str(path),
        )
    return ext


def read_geometry(path: PathLike, *, allow_huge: bool = False) -> TriangleMesh | PointCloud:
    """Read a mesh or point cloud, choosing the reader by extension.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.ply``, ``.pcd``, ``.obj``, ``.stl`` or ``.npz`` file (any letter case).
    allow_huge : bool
        Accept coordinates beyond ``MAX_COORDINATE_M`` (1e6 m); ``--allow-huge`` on the CLI.

    Returns
    -------
    geometry : TriangleMesh or PointCloud
        What the file holds, coordinates ``(n, 3) float64`` in metres; never empty. A point
        cloud comes without its points that have a NaN or infinite coordinate (PLY, PCD and
        OBJ; the count is logged).

    Raises
    ------
    InputFileError
        If the extension is not supported, the file is missing, it holds no points, or (without
        ``allow_huge``) a coordinate exceeds ``MAX_COORDINATE_M``.
    FileFormatError
        If the file is truncated or corrupt, declares more than the readers' memory budget,
        lacks coordinates, has a non-finite mesh vertex, or has no finite point.
    """
    ext = _extension(path, SUPPORTED_EXTENSIONS, "reading")
    geometry = _READERS[ext](path)
    if isinstance(geometry, TriangleMesh):
        check_magnitude(geometry.vertices, path, "vertices", allow_huge=allow_huge)
    else:
        check_magnitude(geometry.points, path, "points", allow_huge=allow_huge)
    log.debug("read %s: %s", path, type(geometry).__name__)
    return geometry


def load_points(
    path: PathLike,
    *,
    n_samples: int,
    rng: np.random.Generator | None,
    min_points: int = 1,
    allow_huge: bool = False,
) -> PointCloud:
    """Load a file as a point cloud, sampling meshes by area.

    Parameters
    ----------
    path : str or os.PathLike
        Any file :func:`read_geometry` reads.
    n_samples : int
        Points to draw on a mesh surface (>= 1); a cloud file is returned as it is and this
        is not used.
    rng : numpy.random.Generator or None
        Randomness for mesh sampling; ``None`` means ``default_rng()``. The same seed gives
        the same points.
    min_points : int
        Fewest points acceptable (>= 1).
    allow_huge : bool
        Accept coordinates beyond ``MAX_COORDINATE_M`` (1e6 m), as :func:`read_geometry`.

    Returns
    -------
    cloud : PointCloud
        Points ``(n, 3) float64`` in the file's frame, metres, with ``n >= min_points``.

    Raises
    ------
    ConfigError
        If ``n_samples`` or ``min_points`` is below 1, or a mesh is asked for fewer samples
        than ``min_points``.
    InputFileError
        If the file is missing or unsupported, holds fewer than ``min_points`` points, is a
        mesh with zero surface area, or (without ``allow_huge``) has a coordinate beyond
        ``MAX_COORDINATE_M``.
    FileFormatError
        If the file is truncated or corrupt.
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 1:
        raise ConfigError(f"n_samples: expected a positive integer, found {n_samples!r}")
    if (
        isinstance(min_points, bool)
        or not isinstance(min_points, int | np.integer)
        or min_points < 1
    ):
        raise ConfigError(f"min_points: expected a positive integer, found {min_points!r}")
    geometry = read_geometry(path, allow_huge=allow_huge)
    if isinstance(geometry, TriangleMesh):
        if n_samples < min_points:
            raise ConfigError(
                f"n_samples: {path} is a mesh and n_samples={n_samples} is below "
                f"min_points={min_points}; ask for at least {min_points} samples"
            )
        try:
            cloud = PointCloud(sample_surface(geometry, int(n_samples), rng).points)
        except ShapeError as err:
            raise InputFileError(
                f"{path}: cannot sample the mesh ({err}); check the file's faces and units",
                path=str(path),
            ) from err
    else:
        cloud = geometry
    if len(cloud) < min_points:
        raise InputFileError(
            f"{path}: expected at least {min_points} points, found {len(cloud)}; pass a denser "
            "cloud, a mesh to sample, or a lower min_points",
            path=str(path),
        )
    return cloud


def write_points(path: PathLike, cloud: PointCloud, *, binary: bool = True) -> None:
    """Write a point cloud, choosing the format by extension, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.ply``, ``.pcd`` or ``.npz`` destination; its folder must exist.
    cloud : PointCloud
        Points, metres. PLY and PCD store float32 ``x y z`` only; NPZ stores float64 points and
        normals.
    binary : bool
        Binary PLY/PCD bodies when true, ASCII otherwise (NPZ is always binary).

    Raises
    ------
    InputFileError
        If the extension is not one of the three, or the folder does not exist.
    ShapeError
        If the cloud has no point.
    """
    ext = _extension(path, _POINT_WRITERS, "writing point clouds")
    if ext == ".ply":
        write_ply(path, cloud, binary=binary)
    elif ext == ".pcd":
        write_pcd(path, cloud, encoding="binary" if binary else "ascii")
    else:
        write_npz(path, cloud)


def write_mesh(path: PathLike, mesh: TriangleMesh, *, binary: bool = True) -> None:
    """Write a triangle mesh, choosing the format by extension, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.ply``, ``.stl`` or ``.obj`` destination; its folder must exist.
    mesh : TriangleMesh
        Vertices in metres and triangles. PLY stores float32 vertices, binary STL float32,
        ASCII STL and OBJ exact float64.
    binary : bool
        Binary PLY/STL when true, ASCII otherwise (OBJ is always ASCII).

    Raises
    ------
    InputFileError
        If the extension is not one of the three, or the folder does not exist.
    ShapeError
        If the mesh has no vertex (or, for STL, no triangle).
    """
    ext = _extension(path, _MESH_WRITERS, "writing meshes")
    if ext == ".ply":
        write_ply(path, mesh, binary=binary)
    elif ext == ".stl":
        write_stl(path, mesh, binary=binary)
    else:
        write_obj(path, mesh)


def file_sha256(path: PathLike) -> str:
    """Return the SHA-256 digest of a file's bytes.

    Parameters
    ----------
    path : str or os.PathLike
        Any file.

    Returns
    -------
    digest : str
        64 lower-case hexadecimal characters.

    Raises
    ------
    InputFileError
        If the file is missing.
    """
    return files_sha256([path])


def files_sha256(paths: Sequence[PathLike]) -> str:
    """Return the SHA-256 digest of several files' bytes, concatenated in the given order.

    One file gives :func:`file_sha256`'s digest. Used as the content key of inputs made of
    several files (a generated scene folder, a descriptor library).

    Raises
    ------
    InputFileError
        If a file is missing.
    """
    digest = hashlib.sha256()
    for path in paths:
        with require_file(path).open("rb") as handle:
            for chunk in iter(lambda: handle.read(_HASH_CHUNK), b""):
                digest.update(chunk)
    return digest.hexdigest()
