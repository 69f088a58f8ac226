"""Our sidecar to the legacy format: what the published files do not hold.

``New<id>_Approx_descriptor_8_poses.json`` is a JSON object (format version 1)::

    {"format": "afford-sim legacy sidecar", "format_version": 1, "id": 992,
     "names": [["Fill", "mug"], ...],              # must equal the csv rows
     "T_anchor_object": [[[4x4]], ...],            # per affordance, orientation 0
     "query_diagonal_m": [0.21, ...],              # per affordance, metres
     "voxel_m": [0.005, ...],                      # free-space voxel edge per affordance (or [])
     "blocked_voxels": [[[i, j, k], ...], ...],    # free-space voxels per affordance (or [])
     "meta": {...},                                # the descriptor's metadata
     "units": "m", "pose_convention": "..."}
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_pose
from afford_sim._typing import Array, Poses
from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.errors import AffordSimError, FileFormatError
from afford_sim.io._json import read_json
from afford_sim.io.project._descriptor_checks import MAX_VOXEL_INDEX

__all__ = ["SIDECAR_FORMAT_VERSION", "Sidecar", "format_sidecar", "read_sidecar"]

log = logging.getLogger(__name__)

SIDECAR_FORMAT_VERSION = 1
"""Version of the sidecar layout."""


@dataclass(frozen=True)
class Sidecar:
    """The fields of a sidecar, checked.

    Attributes
    ----------
    T_anchor_object : (n_aff, 4, 4) float64
        Object pose of each affordance at orientation 0.
    query_diagonal_m : (n_aff,) float64
        Query bounding-box diagonals, metres.
    blocked_voxels : list of (m, 3) int64
        Free-space voxels of each affordance (empty list when none were stored).
    voxel_m : (len(blocked_voxels),) float64
        Their edges, metres.
    meta : dict
        The descriptor's metadata.
    sha256 : dict of str to str
        Hex SHA-256 of each table file of the export (empty for sidecars written before).
    """

    T_anchor_object: Poses
    query_diagonal_m: Array
    blocked_voxels: list[NDArray[np.int64]]
    voxel_m: Array
    meta: dict[str, Any]
    sha256: dict[str, str] = field(default_factory=dict)


def _json_default(value: object) -> Any:
    """Make numpy scalars and arrays in the metadata JSON-serialisable."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"metadata value {value!r} of type {type(value).__name__} is not JSON")


def format_sidecar(
    desc: AgglomeratedDescriptor, descriptor_id: int, tables: dict[str, bytes] | None = None
) -> bytes:
    """Return the sidecar JSON of ``desc`` (UTF-8), with the SHA-256 of each file of ``tables``.

    The hashes (file name -> hex digest) let :func:`check_sidecar_hashes` refuse a folder whose
    files come from two different exports (an export killed while it renamed its files).
    """
    doc = {
        "sha256": {name: hashlib.sha256(data).hexdigest() for name, data in (tables or {}).items()},
        "format": "afford-sim legacy sidecar",
        "format_version": SIDECAR_FORMAT_VERSION,
        "id": int(descriptor_id),
        "names": [[a, o] for a, o in desc.names],
        "T_anchor_object": np.asarray(desc.T_anchor_object, dtype=np.float64).tolist(),
        "query_diagonal_m": np.asarray(desc.query_diagonal_m, dtype=np.float64).tolist(),
        "voxel_m": np.asarray(desc.voxel_m, dtype=np.float64).tolist(),
        "blocked_voxels": [np.asarray(b, dtype=np.int64).tolist() for b in desc.blocked_voxels],
        "meta": desc.meta,
        "units": "m",
        "pose_convention": "T_anchor_object, 4x4 row-major, column vectors",
    }
    return json.dumps(doc, allow_nan=False, default=_json_default).encode("utf-8")


def _stored_names(raw: object) -> list[tuple[str, ...]]:
    """Return the sidecar's ``names`` as tuples ([] unless every item is a list of strings)."""
    if not isinstance(raw, list):
        return []
    pairs = [tuple(n) for n in raw if isinstance(n, list) and all(isinstance(s, str) for s in n)]
    return pairs if len(pairs) == len(raw) else []


def _voxel_cells(raw: object, a: int) -> NDArray[np.int64]:
    """Return one affordance's blocked voxels, (m, 3) whole numbers in the voxel-key range."""
    cells = np.array(raw, dtype=np.float64).reshape(-1, 3)
    ok = np.isfinite(cells) & (cells == np.round(cells)) & (np.abs(cells) <= MAX_VOXEL_INDEX)
    if not ok.all():
        row = int(np.flatnonzero(~ok.all(axis=1))[0])
        raise ValueError(
            f"blocked_voxels[{a}] row {row} is {cells[row].tolist()}, expected whole numbers "
            f"within +-{MAX_VOXEL_INDEX}"
        )
    return cells.astype(np.int64)


def read_sidecar(path: Path, names: list[tuple[str, str]]) -> Sidecar:
    """Read and check a sidecar against the csv's affordance names.

    Parameters
    ----------
    path : pathlib.Path
        The existing sidecar file.
    names : list of (str, str)
        ``(affordance, object)`` rows of ``tmp<id>.csv``.

    Returns
    -------
    sidecar : Sidecar
        Its checked fields.

    Raises
    ------
    FileFormatError
        Not JSON (or nested too deeply, or with numbers beyond float64), another version,
        names that differ from the csv, or malformed poses (not rigid, translations beyond
        1e6 m), diagonals or voxels (not whole numbers within the voxel-key range).
    """

    def bad(what: str) -> FileFormatError:
        return FileFormatError(
            f"{path}: {what}; the sidecar does not belong to these descriptor files: export the "
            "descriptor again, or delete the sidecar to import with identity poses",
            path=str(path),
        )

    doc = read_json(
        path, what="a legacy sidecar (JSON)",
        remedy="export the descriptor again, or delete the sidecar to import with identity poses",
    )  # fmt: skip
    if not isinstance(doc, dict) or doc.get("format_version") != SIDECAR_FORMAT_VERSION:
        raise bad(f"expected a JSON object with format_version {SIDECAR_FORMAT_VERSION}")
    stored = _stored_names(doc.get("names"))
    if stored != names:
        raise bad(f"its names {stored[:3]}... differ from the csv rows {names[:3]}...")
    n = len(names)
    try:
        poses = np.array(doc["T_anchor_object"], dtype=np.float64).reshape(n, 4, 4)
        poses = np.stack([check_pose(T, f"T_anchor_object[{a}]") for a, T in enumerate(poses)])
        diag = np.array(doc["query_diagonal_m"], dtype=np.float64).reshape(n)
        voxel_m = np.array(doc.get("voxel_m", []), dtype=np.float64).reshape(-1)
        raw_blocked = doc.get("blocked_voxels", [])
        if not isinstance(raw_blocked, list):
            raise TypeError(f"blocked_voxels is a JSON {type(raw_blocked).__name__}, not a list")
        blocked = [_voxel_cells(b, a) for a, b in enumerate(raw_blocked)]
    except (KeyError, TypeError, ValueError, OverflowError, AffordSimError) as err:
        raise bad(f"poses, diagonals or voxels are missing or malformed ({err})") from err
    if not np.all(np.isfinite(diag) & (diag > 0)):
        raise bad(f"query_diagonal_m must be positive, found {diag.tolist()[:8]}")
    if len(blocked) not in (0, n) or len(voxel_m) != len(blocked):
        raise bad(
            f"blocked_voxels ({len(blocked)}) and voxel_m ({len(voxel_m)}) must each have one "
            f"item per affordance ({n}) or none"
        )
    sized = np.array([len(b) > 0 for b in blocked], dtype=bool)
    if np.any(~np.isfinite(voxel_m) | (voxel_m < 0) | (sized & ~(voxel_m > 0))):
        raise bad(
            f"voxel_m must be a positive edge in metres for every affordance with blocked "
            f"voxels, found {voxel_m.tolist()[:8]}"
        )
    meta = doc.get("meta", {})
    hashes = doc.get("sha256", {})
    if not isinstance(hashes, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in hashes.items()
    ):
        raise bad("sha256 must map file names to hex digests")
    return Sidecar(poses, diag, blocked, voxel_m, meta if isinstance(meta, dict) else {}, hashes)


def check_sidecar_hashes(path: Path, hashes: dict[str, str]) -> list[str]:
    """Return the files of ``path``'s folder that differ from the hashes its sidecar recorded.

    An export writes every file before it renames any, sidecar last
    (:func:`afford_sim.io.atomic.atomic_write_all`), so only a kill during the renames leaves a
    mix of two exports; a changed file can also be a legitimate re-encoding (binary tables), so
    this logs a warning naming the files rather than refusing them.
    """
    changed = [
        name
        for name, digest in hashes.items()
        if (path.parent / Path(name).name).is_file()
        and hashlib.sha256((path.parent / Path(name).name).read_bytes()).hexdigest() != digest
    ]
    if changed:
        log.warning(
            "%s: %s differ from the export that wrote this sidecar (a folder mixing two exports, "
            "or tables re-encoded since); if the descriptor misbehaves, export it again",
            path, ", ".join(changed),
        )  # fmt: skip
    return changed
