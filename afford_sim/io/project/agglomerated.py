"""Agglomerated (multi-affordance) descriptor files: a versioned ``.npz`` like a single iT file.

Layout (format version 1; float64 unless noted; anchor frame, metres; ``C`` cells and ``E``
entries per orientation block, ``n_o`` blocks, ``n_aff`` affordances):

==========================  ================  =================================================
key                         shape             content
==========================  ================  =================================================
``meta``                    () str            JSON: ``kind`` = ``"agglomerated"``,
                                              ``format_version``, ``names`` (list of
                                              ``[affordance, object]``), ``n_orientations``,
                                              ``descriptor_meta`` (cell size, rules, reduction)
``centroids``               (n_o C, 3)        cell centroids, rotated with their block
``counts``                  (n_o C,) int64    entries per cell
``starts``                  (n_o C,) int64    first entry row of each cell
``points``                  (n_o E, 3)        entry keypoints, rotated with their block
``vectors``                 (n_o E, 3)        provenance vectors, unrotated
``weights``                 (n_o E,)          entry weights in [0, 1]
``affordance_ids``          (n_o E,) int64    0-based affordance of each entry
``orientations``            (n_o E,) int64    orientation of each entry
``keypoint_ids``            (n_o E,) int64    keypoint of each entry in its iT
``T_anchor_object``         (n_aff, 4, 4)     object pose of each affordance, orientation 0
``query_diagonal_m``        (n_aff,)          query bounding-box diagonals
``blocked_voxels``          (m, 3) int64      every affordance's free-space voxels, concatenated
``blocked_voxel_counts``    (n_aff,) int64    how many rows of ``blocked_voxels`` each owns
                                              (length 0 when the descriptor has none)
``voxel_m``                 (n_aff,)          voxel edge of each affordance (length as above)
==========================  ================  =================================================

A descriptor agglomerated with ``layout="joint"`` (``descriptor_meta["layout"]``) has one grid
over all orientations: ``n_o C`` and ``n_o E`` are then just its numbers of cells and entries,
and a cell's entries may have several orientations. Files without the key have the block layout.

A single iT file (:mod:`afford_sim.io.project.tensor`) has no ``kind`` in its metadata;
:func:`read_any_descriptor` uses that to load either. Files are written atomically and read with
``allow_pickle=False``.
"""

from __future__ import annotations

import io as _io
import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import FileFormatError, InputFileError
from afford_sim.io._files import PathLike
from afford_sim.io.atomic import atomic_open
from afford_sim.io.formats._npz_archive import NpzArchive
from afford_sim.io.project._descriptor_checks import check_agglomerated, check_n_orientations
from afford_sim.io.project._npz import get_array, open_descriptor_npz
from afford_sim.io.project.tensor import read_tensor

__all__ = [
    "AGGLOMERATED_FORMAT_VERSION",
    "AGGLOMERATED_KIND",
    "SINGLE_KIND",
    "descriptor_kind",
    "read_agglomerated",
    "read_any_descriptor",
    "write_agglomerated",
]

AGGLOMERATED_FORMAT_VERSION = 1
"""Version of the agglomerated layout; bumped on any incompatible change of stored arrays."""
AGGLOMERATED_KIND = "agglomerated"
"""The ``kind`` stored in the metadata of an agglomerated descriptor file."""
SINGLE_KIND = "single"
"""What :func:`descriptor_kind` returns for a single iT file (which stores no ``kind``)."""

_SUFFIX = ".npz"
_REBUILD = "rebuild it with `afford-sim agglomerate`"


def _json_default(value: object) -> Any:
    """Make numpy scalars and arrays in the metadata JSON-serialisable."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"metadata value {value!r} of type {type(value).__name__} is not JSON")


def write_agglomerated(path: PathLike, desc: AgglomeratedDescriptor) -> None:
    """Write an agglomerated descriptor to a ``.npz`` file atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination; must end in ``.npz``. Its folder must exist.
    desc : AgglomeratedDescriptor
        Descriptor to store.

    Raises
    ------
    InputFileError
        If the extension is not ``.npz`` or the folder does not exist.
    """
    if not str(path).lower().endswith(_SUFFIX):
        raise InputFileError(
            f"{path}: descriptor files end in .npz; choose a name like multi.npz", path=str(path)
        )
    meta = {
        "kind": AGGLOMERATED_KIND,
        "format_version": AGGLOMERATED_FORMAT_VERSION,
        "names": [[a, o] for a, o in desc.names],
        "n_orientations": int(desc.n_orientations),
        "units": "m",
        "descriptor_meta": desc.meta,
    }
    blocked = [np.asarray(b, dtype=np.int64).reshape(-1, 3) for b in desc.blocked_voxels]
    arrays: dict[str, Any] = {
        "meta": np.array(json.dumps(meta, sort_keys=True, default=_json_default)),
        "centroids": np.asarray(desc.centroids, dtype=np.float64),
        "counts": np.asarray(desc.counts, dtype=np.int64),
        "starts": np.asarray(desc.starts, dtype=np.int64),
        "points": np.asarray(desc.points, dtype=np.float64),
        "vectors": np.asarray(desc.vectors, dtype=np.float64),
        "weights": np.asarray(desc.weights, dtype=np.float64),
        "affordance_ids": np.asarray(desc.affordance_ids, dtype=np.int64),
        "orientations": np.asarray(desc.orientations, dtype=np.int64),
        "keypoint_ids": np.asarray(desc.keypoint_ids, dtype=np.int64),
        "T_anchor_object": np.asarray(desc.T_anchor_object, dtype=np.float64),
        "query_diagonal_m": np.asarray(desc.query_diagonal_m, dtype=np.float64),
        "blocked_voxels": (
            np.concatenate(blocked) if blocked else np.zeros((0, 3), dtype=np.int64)
        ),
        "blocked_voxel_counts": np.array([len(b) for b in blocked], dtype=np.int64),
        "voxel_m": np.asarray(desc.voxel_m, dtype=np.float64),
    }
    buf = _io.BytesIO()
    np.savez_compressed(buf, **arrays)
    with atomic_open(path) as fh:
        fh.write(buf.getvalue())


def _corrupt(path: Path, what: str) -> FileFormatError:
    return FileFormatError(
        f"{path}: {what}; the agglomerated descriptor is corrupt: {_REBUILD}", path=str(path)
    )


def _get(
    data: NpzArchive, key: str, path: Path, shape: tuple[int | None, ...], kind: str
) -> np.ndarray:
    """Return array ``key`` after checking its presence, shape, dtype kind and finiteness."""
    return get_array(data, key, path, shape, remedy=_REBUILD, kinds=kind)


def descriptor_kind(path: PathLike) -> str:
    """Tell a single iT file from an agglomerated one without loading its arrays.

    Parameters
    ----------
    path : str or os.PathLike
        An afford-sim ``.npz`` descriptor.

    Returns
    -------
    kind : {"single", "agglomerated"}
        ``"single"`` when the metadata has no ``kind`` (files of :mod:`tensor_file`).

    Raises
    ------
    InputFileError
        Missing file.
    FileFormatError
        Not an afford-sim descriptor, or an unknown ``kind``.
    """
    p, data, meta = open_descriptor_npz(path)
    data.close()
    kind = meta.get("kind", SINGLE_KIND)
    if kind not in (SINGLE_KIND, AGGLOMERATED_KIND):
        raise FileFormatError(
            f"{p}: unknown descriptor kind {kind!r}, expected {AGGLOMERATED_KIND!r} or none "
            "(a single iT); the file was written by a newer afford-sim, upgrade it",
            path=str(p),
        )
    return str(kind)


def _blocked(data: Any, p: Path, n_aff: int) -> tuple[list[NDArray[np.int64]], NDArray[np.float64]]:
    vox = _get(data, "blocked_voxels", p, (None, 3), "i").astype(np.int64)
    sizes = _get(data, "blocked_voxel_counts", p, (None,), "iu").astype(np.int64)
    voxel_m = _get(data, "voxel_m", p, (len(sizes),), "f").astype(np.float64)
    if (
        len(sizes) not in (0, n_aff)
        or np.any((sizes < 0) | (sizes > len(vox)))  # bounded first, so the sum cannot wrap
        or int(sizes.sum()) != len(vox)
    ):
        raise _corrupt(
            p,
            f"blocked_voxel_counts {sizes.tolist()[:8]} does not split {len(vox)} voxel rows "
            f"among {n_aff} affordances",
        )
    ends = np.cumsum(sizes)
    parts = [vox[e - s : e] for s, e in zip(sizes.tolist(), ends.tolist(), strict=True)]
    return parts, voxel_m


def _check_layout(
    p: Path,
    counts: NDArray[np.int64],
    starts: NDArray[np.int64],
    n_entries: int,
    n_o: int,
    ids: tuple[NDArray[np.int64], NDArray[np.int64]],
    n_aff: int,
    layout: str,
) -> None:
    if layout not in ("blocks", "joint"):
        raise _corrupt(p, f"layout {layout!r}, expected 'blocks' or 'joint'")
    if n_o < 1 or (layout == "blocks" and len(counts) % n_o):
        raise _corrupt(p, f"{len(counts)} cell rows do not split into {n_o} orientation blocks")
    if np.any((counts < 0) | (counts > n_entries)) or int(counts.sum()) != n_entries:
        raise _corrupt(p, f"cell counts sum to {int(counts.sum())}, expected {n_entries} entries")
    expected = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    bad = np.flatnonzero(starts != expected[: len(starts)])
    if len(bad):
        j = int(bad[0])
        raise _corrupt(p, f"cell {j} starts at entry {starts[j]}, expected {expected[j]}")
    aff, ori = ids
    if len(aff) and (aff.min() < 0 or aff.max() >= n_aff):
        raise _corrupt(p, f"affordance ids span {aff.min()}..{aff.max()}, expected 0..{n_aff - 1}")
    if len(ori) and (ori.min() < 0 or ori.max() >= n_o):
        raise _corrupt(p, f"orientations span {ori.min()}..{ori.max()}, expected 0..{n_o - 1}")


def _names(p: Path, raw: object) -> list[tuple[str, str]]:
    if not isinstance(raw, list) or not raw or not all(
        isinstance(n, list) and len(n) == 2 and all(isinstance(s, str) and s for s in n)
        for n in raw
    ):
        raise _corrupt(
            p,
            f"metadata 'names' is {str(raw)[:80]}, expected one or more [affordance, object] "
            "string pairs",
        )
    return [(a, o) for a, o in raw]


def _descriptor_meta(p: Path, meta: dict[str, Any]) -> dict[str, Any]:
    raw = meta.get("descriptor_meta")
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise _corrupt(
            p, f"metadata 'descriptor_meta' is a JSON {type(raw).__name__}, expected an object"
        )
    layout = raw.get("layout", "blocks")
    if not isinstance(layout, str):
        raise _corrupt(p, f"descriptor_meta 'layout' is {layout!r}, expected 'blocks' or 'joint'")
    return dict(raw)


def read_agglomerated(path: PathLike) -> AgglomeratedDescriptor:
    """Read an agglomerated descriptor written by :func:`write_agglomerated`.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.npz`` agglomerated descriptor.

    Returns
    -------
    desc : AgglomeratedDescriptor
        The descriptor, exactly as written.

    Raises
    ------
    InputFileError
        Missing file.
    FileFormatError
        Not an agglomerated descriptor (e.g. a single iT file), an unsupported version,
        metadata fields of the wrong JSON type, or malformed or inconsistent arrays.
    ConfigError, FrameError, ShapeError
        Values that make no sense
        (:func:`~afford_sim.io.project._descriptor_checks.check_agglomerated`):
        ``n_orientations`` outside 1..64, non-positive sizes, a non-rigid ``T_anchor_object``,
        weights outside [0, 1], coordinates beyond 1e6 m.
    """
    p, data, meta = open_descriptor_npz(path)
    with data:
        kind = meta.get("kind")
        if kind != AGGLOMERATED_KIND:
            raise FileFormatError(
                f"{p}: descriptor kind is {kind or 'single'!r}, expected {AGGLOMERATED_KIND!r}; "
                "load a single iT with afford_sim.io.project.tensor.read_tensor or any descriptor "
                "with read_any_descriptor",
                path=str(p),
            )
        version = meta.get("format_version")
        if version != AGGLOMERATED_FORMAT_VERSION:
            raise FileFormatError(
                f"{p}: agglomerated format version {version!r}, this afford-sim reads version "
                f"{AGGLOMERATED_FORMAT_VERSION}; {_REBUILD}",
                path=str(p),
            )
        names = _names(p, meta.get("names"))
        n_o = check_n_orientations(meta.get("n_orientations"), p, _REBUILD)
        n_aff = len(names)
        centroids = _get(data, "centroids", p, (None, 3), "f")
        n_cells = len(centroids)
        points = _get(data, "points", p, (None, 3), "f")
        n_e = len(points)
        counts = _get(data, "counts", p, (n_cells,), "iu").astype(np.int64)
        starts = _get(data, "starts", p, (n_cells,), "iu").astype(np.int64)
        aff = _get(data, "affordance_ids", p, (n_e,), "iu").astype(np.int64)
        ori = _get(data, "orientations", p, (n_e,), "iu").astype(np.int64)
        descriptor_meta = _descriptor_meta(p, meta)
        layout = descriptor_meta.get("layout", "blocks")  # older files: blocks
        _check_layout(p, counts, starts, n_e, n_o, (aff, ori), n_aff, layout)
        blocked, voxel_m = _blocked(data, p, n_aff)
        desc = AgglomeratedDescriptor(
            names=names,
            centroids=centroids.astype(np.float64),
            counts=counts,
            starts=starts,
            points=points.astype(np.float64),
            vectors=_get(data, "vectors", p, (n_e, 3), "f").astype(np.float64),
            weights=_get(data, "weights", p, (n_e,), "f").astype(np.float64),
            affordance_ids=aff,
            orientations=ori,
            keypoint_ids=_get(data, "keypoint_ids", p, (n_e,), "iu").astype(np.int64),
            T_anchor_object=_get(data, "T_anchor_object", p, (n_aff, 4, 4), "f").astype(np.float64),
            query_diagonal_m=_get(data, "query_diagonal_m", p, (n_aff,), "f").astype(np.float64),
            blocked_voxels=blocked,
            voxel_m=voxel_m,
            n_orientations=n_o,
            meta=descriptor_meta,
        )
    check_agglomerated(desc, p, _REBUILD)
    return desc


def read_any_descriptor(path: PathLike) -> InteractionTensor | AgglomeratedDescriptor:
    """Read a single iT or an agglomerated descriptor, whichever the file holds.

    Parameters
    ----------
    path : str or os.PathLike
        An afford-sim ``.npz`` descriptor.

    Returns
    -------
    descriptor : InteractionTensor or AgglomeratedDescriptor
        :class:`InteractionTensor` for files without a stored ``kind`` (written by
        :func:`afford_sim.io.project.tensor.write_tensor`), else the agglomerated descriptor.

    Raises
    ------
    InputFileError
        Missing file.
    FileFormatError
        Not an afford-sim descriptor, an unknown kind or version, or corrupt arrays.
    """
    if descriptor_kind(path) == AGGLOMERATED_KIND:
        return read_agglomerated(path)
    return read_tensor(path)
