"""Semantic checks of a descriptor read from a file (single iT, agglomerated or legacy).

The readers check that each stored array has its shape, dtype and finite values; these checks
make sure the values make sense before anything is computed from them, because a descriptor
that parses can still make detection allocate without bound, loop for minutes or return poses
that are not rigid motions:

- ``n_orientations`` is an integer in ``1..MAX_ORIENTATIONS`` (``ConfigError``);
- voxel edges and query diagonals are finite, positive and at most
  :data:`~afford_sim._checks.MAX_COORDINATE_M` (``ConfigError``);
- every ``T_anchor_object`` is a rigid motion (:func:`~afford_sim._checks.check_pose`;
  ``FrameError``), ``R_world_descriptor`` a rotation (``FrameError``);
- every coordinate and provenance vector has ``|x| <= MAX_COORDINATE_M`` (``ShapeError``);
  keypoint weights lie in ``[0, 1]`` (``ShapeError``); blocked voxel coordinates fit the
  voxel keys of :mod:`afford_sim.descriptors.free_space` (``ShapeError``);
- every index into another array is in range (``FileFormatError``: the file is corrupt).

Every message starts with the file and ends with the remedy.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import MAX_COORDINATE_M, check_pose
from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import ConfigError, FileFormatError, FrameError, ShapeError

__all__ = [
    "MAX_ORIENTATIONS",
    "MAX_VOXEL_INDEX",
    "check_agglomerated",
    "check_n_orientations",
    "check_tensor",
]

MAX_ORIENTATIONS = 64
"""Most yaw orientations a stored descriptor may declare (the authors use 8; detection does
work proportional to it, and ``10**9`` once took 45 s and 4 GB before a MemoryError)."""
MAX_VOXEL_INDEX = 2**20 - 1
"""Largest ``|i|`` of a blocked voxel coordinate: ``free_space.voxel_keys`` packs each axis
into 21 bits (offset ``2**20``)."""


def check_n_orientations(value: object, path: Path | str, remedy: str) -> int:
    """Return ``value`` as the number of orientations after checking it is an int in range.

    Parameters
    ----------
    value : object
        As stored (a Python or numpy integer; ``bool`` is refused).
    path : pathlib.Path or str
        The file, for messages.
    remedy : str
        How to get a good file.

    Returns
    -------
    n_orientations : int
        In ``1..MAX_ORIENTATIONS``.

    Raises
    ------
    ConfigError
        Not an integer, or out of range.
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(
            f"{path}: n_orientations: expected an integer in 1..{MAX_ORIENTATIONS}, found "
            f"{value!r} ({type(value).__name__}); {remedy}"
        )
    n = int(value)
    if not 1 <= n <= MAX_ORIENTATIONS:
        raise ConfigError(
            f"{path}: n_orientations: expected an integer in 1..{MAX_ORIENTATIONS}, found {n}; "
            f"{remedy}"
        )
    return n


def _lengths(
    values: object, name: str, path: Path | str, remedy: str, *, zero_ok: bool = False
) -> None:
    """Refuse lengths (metres) that are not finite, not positive or absurdly large."""
    arr = np.asarray(values, dtype=np.float64)
    v = arr.reshape(-1)
    low = (v < 0) if zero_ok else (v <= 0)
    bad = ~np.isfinite(v) | low | (np.abs(v) > MAX_COORDINATE_M)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        where = f"{name}[{i}]" if arr.ndim else name
        sign = "non-negative" if zero_ok else "positive"
        raise ConfigError(
            f"{path}: {where}: expected a finite {sign} length of at most {MAX_COORDINATE_M:g} "
            f"m, found {v[i]!r}; {remedy}"
        )


def _coordinates(values: NDArray[np.float64], name: str, path: Path | str, remedy: str) -> None:
    """Refuse coordinates (metres) beyond +-MAX_COORDINATE_M."""
    v = np.asarray(values, dtype=np.float64)
    if v.size and not np.all(np.abs(v) <= MAX_COORDINATE_M):
        row = int(np.flatnonzero(~np.all(np.abs(v.reshape(len(v), -1)) <= MAX_COORDINATE_M, 1))[0])
        raise ShapeError(
            f"{path}: {name}: expected coordinates within +-{MAX_COORDINATE_M:g} m, found "
            f"{np.asarray(v[row]).tolist()} at row {row}; {remedy}",
            name=name,
            actual=v.shape,
        )


def _weights(values: NDArray[np.float64], name: str, path: Path | str, remedy: str) -> None:
    w = np.asarray(values, dtype=np.float64)
    bad = ~((w >= 0.0) & (w <= 1.0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ShapeError(
            f"{path}: {name}: expected keypoint weights in [0, 1], found {w[i]!r} at row {i}; "
            f"{remedy}",
            name=name,
            actual=w.shape,
        )


def _indices(
    values: NDArray[np.integer],
    name: str,
    n: int | None,
    target: str,
    path: Path | str,
    remedy: str,
) -> None:
    """Refuse indices outside ``[0, n)`` (``n`` None: only negative ones)."""
    idx = np.asarray(values)
    bad = idx < 0 if n is None else (idx < 0) | (idx >= n)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        span = ">= 0" if n is None else f"in 0..{n - 1}"
        raise FileFormatError(
            f"{path}: {name}: expected indices {span} (rows of {target}), found {int(idx[i])} at "
            f"row {i}; the file is corrupt: {remedy}",
            path=str(path),
        )


def _voxels(cells: NDArray[np.integer], name: str, path: Path | str, remedy: str) -> None:
    c = np.asarray(cells)
    if c.size and int(np.abs(c).max()) > MAX_VOXEL_INDEX:
        row = int(np.flatnonzero((np.abs(c) > MAX_VOXEL_INDEX).any(axis=1))[0])
        raise ShapeError(
            f"{path}: {name}: expected voxel coordinates within +-{MAX_VOXEL_INDEX}, found "
            f"{c[row].tolist()} at row {row}; {remedy}",
            name=name,
            actual=c.shape,
        )


def _rigid(T: object, name: str, path: Path | str, remedy: str) -> None:
    try:
        check_pose(T, name)
    except (FrameError, ShapeError) as err:
        raise type(err)(f"{path}: {err}; {remedy}") from err


def check_tensor(tensor: InteractionTensor, path: Path | str, remedy: str) -> None:
    """Check the values of a single iT read from ``path`` (see the module doc).

    Parameters
    ----------
    tensor : InteractionTensor
        The descriptor as read.
    path : pathlib.Path or str
        Its file, for messages.
    remedy : str
        How to get a good file, e.g. "rebuild it with `afford-sim train`".

    Raises
    ------
    ConfigError, FrameError, ShapeError, FileFormatError
        The first value that makes no sense, named with its file and field.
    """
    check_n_orientations(tensor.n_orientations, path, remedy)
    _lengths(tensor.query_diagonal_m, "query_diagonal_m", path, remedy)
    if tensor.crop_override_m is not None:
        _lengths(tensor.crop_override_m, "crop_radius_m", path, remedy)
    _lengths(tensor.voxel_m, "voxel_m", path, remedy)
    _rigid(tensor.T_anchor_object, "T_anchor_object", path, remedy)
    R = np.eye(4)
    R[:3, :3] = tensor.R_world_descriptor
    _rigid(R, "R_world_descriptor", path, remedy)
    _coordinates(tensor.anchor_scene[None], "anchor_scene", path, remedy)
    _coordinates(tensor.field_points, "field_points", path, remedy)
    _coordinates(tensor.field_vectors, "field_vectors", path, remedy)
    for name, ks in tensor.keypoints.items():
        _coordinates(ks.points, f"{name}_points", path, remedy)
        _coordinates(ks.vectors, f"{name}_vectors", path, remedy)
        _weights(ks.weights, f"{name}_weights", path, remedy)
        _indices(
            ks.field_index, f"{name}_field_index", len(tensor.field_points), "field_points",
            path, remedy,
        )  # fmt: skip
    _voxels(tensor.blocked_voxels, "blocked_voxels", path, remedy)


def check_agglomerated(desc: AgglomeratedDescriptor, path: Path | str, remedy: str) -> None:
    """Check the values of an agglomerated (or legacy) descriptor read from ``path``.

    The cell layout (counts, starts, affordance ids, orientations) is checked by the reader;
    this checks the values. ``voxel_m`` may be 0 for an affordance without blocked voxels (a
    legacy import without our sidecar stores no free-space data).

    Parameters
    ----------
    desc : AgglomeratedDescriptor
        The descriptor as read.
    path : pathlib.Path or str
        Its file, for messages.
    remedy : str
        How to get a good file.

    Raises
    ------
    ConfigError, FrameError, ShapeError, FileFormatError
        The first value that makes no sense, named with its file, field and affordance.
    """
    check_n_orientations(desc.n_orientations, path, remedy)
    _names(desc.names, path, remedy)
    _lengths(desc.query_diagonal_m, "query_diagonal_m", path, remedy)
    _lengths(desc.voxel_m, "voxel_m", path, remedy, zero_ok=True)
    for a, cells in enumerate(desc.blocked_voxels):
        aff = f"blocked_voxels of affordance {a} ({'-'.join(desc.names[a])})"
        _voxels(cells, aff, path, remedy)
        if len(cells):
            _lengths(desc.voxel_m[a], f"voxel_m[{a}]", path, remedy)
    for a, T in enumerate(desc.T_anchor_object):
        _rigid(T, f"T_anchor_object[{a}] ({'-'.join(desc.names[a])})", path, remedy)
    _coordinates(desc.centroids, "centroids", path, remedy)
    _coordinates(desc.points, "points", path, remedy)
    _coordinates(desc.vectors, "vectors", path, remedy)
    _weights(desc.weights, "weights", path, remedy)
    _indices(desc.keypoint_ids, "keypoint_ids", None, "their iT's keypoints", path, remedy)


def _names(names: Sequence[tuple[str, str]], path: Path | str, remedy: str) -> None:
    for a, pair in enumerate(names):
        if not all(isinstance(s, str) and s for s in pair):
            raise ConfigError(
                f"{path}: names[{a}]: expected [affordance, object] as two non-empty strings, "
                f"found {list(pair)!r}; {remedy}"
            )
