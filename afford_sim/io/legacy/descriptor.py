"""The authors' published multi-affordance descriptor format, read and written.

Spec: ``shared/docs/it-method.md`` §6. A descriptor with id ``N`` is the files, in one folder:

=====================================  =======  ============================================
file                                   rows     row
=====================================  =======  ============================================
``NewN_Approx_descriptor_8.pcd``       8 C      cell centroid, anchor frame, metres
``NewN_Approx_descriptor_8_members``   8 C      ``(n_j, s_j, 0)``: entries ``[s_j, s_j + n_j)``
``NewN_Approx_descriptor_8_extra``     8 E      ``(affordance id + 1, orientation, keypoint id)``
``NewN_Approx_descriptor_8_points``    8 E      the entry's keypoint, rotated with its block
``NewN_Approx_descriptor_8_vectors``   8 E      provenance vector, unrotated
``NewN_Approx_descriptor_8_vdata``     8 E      ``(|v|, weight, 0)``
``point_countN.dat``                   8 x A    entries of each (orientation, affordance)
``tmpN.csv``                           A        ``Directory,Affordance,Object``
=====================================  =======  ============================================

(the six tables are ``.pcd`` files; formats in :mod:`afford_sim.io.legacy._text`). The format
does not hold the object poses ``T_anchor_object``, the query diagonals (crop radius) or the
free-space voxels; :func:`write_legacy` adds them in our sidecar
``NewN_Approx_descriptor_8_poses.json``, and :func:`read_legacy` reads it when present. Without it
(descriptors of the authors' code) poses are the identity, every query diagonal is twice
``crop_radius_m`` (default 0.806884 m, the authors' hard-coded radius) and there is no free-space
check; a warning says so.

:func:`read_legacy` checks every consistency rule of §6 and names the file, the row and the
rule of the first one broken. Values are float32 in the files: a round trip keeps a descriptor to
float32 precision (and to 1e-10 m, the 10 printed decimals).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.errors import ConfigError, InputFileError
from afford_sim.io._files import PathLike
from afford_sim.io.atomic import atomic_write_all
from afford_sim.io.legacy._paths import LegacyPaths, find_legacy_ids, legacy_paths
from afford_sim.io.legacy._rules import (
    FLOAT32_WHOLE_MAX,
    N_BLOCKS,
    LegacyTolerance,
    check_blocks,
    check_members,
    check_point_count,
    check_row_counts,
    check_vdata,
    rule_error,
    whole_column,
)
from afford_sim.io.legacy._sidecar import check_sidecar_hashes, format_sidecar, read_sidecar
from afford_sim.io.legacy._text import (
    format_affordance_csv,
    format_point_count,
    format_table,
    read_affordance_csv,
    read_point_count,
    read_table,
)
from afford_sim.io.project._descriptor_checks import check_agglomerated

__all__ = [
    "AUTHORS_CROP_RADIUS_M",
    "LEGACY_ORIENTATIONS",
    "LegacyPaths",
    "LegacyTolerance",
    "find_legacy_ids",
    "legacy_paths",
    "read_legacy",
    "write_legacy",
]

log = logging.getLogger(__name__)

_REEXPORT = "export or download the legacy descriptor again"

AUTHORS_CROP_RADIUS_M = 0.806884
"""Crop radius hard-coded by the authors (half the human-sitting query diagonal), metres."""
LEGACY_ORIENTATIONS = N_BLOCKS
"""Orientation blocks of the format (the ``_8`` of the file names)."""


# --- export ---------------------------------------------------------------------------------------


def _check_exportable(desc: AgglomeratedDescriptor) -> None:
    if desc.layout == "joint":
        raise ConfigError(
            "the descriptor was agglomerated with layout='joint' (one grid over all "
            "orientations), but the legacy format stores 8 rotated blocks; agglomerate again "
            "with layout='blocks' (the default; `afford-sim agglomerate --layout blocks`)"
        )
    if desc.n_orientations != LEGACY_ORIENTATIONS:
        raise ConfigError(
            f"the legacy format holds {LEGACY_ORIENTATIONS} orientations, the descriptor has "
            f"{desc.n_orientations}; agglomerate tensors trained with n_orientations=8"
        )
    n_rows = len(desc.weights)
    if n_rows >= FLOAT32_WHOLE_MAX or (
        len(desc.keypoint_ids) and int(desc.keypoint_ids.max()) >= FLOAT32_WHOLE_MAX
    ):
        raise ConfigError(
            f"{n_rows} entries: the legacy format stores row indices as float32, exact only "
            f"below {FLOAT32_WHOLE_MAX}; use a larger cell or the .npz format"
        )
    n_c = desc.n_cells
    block = np.repeat(np.arange(len(desc.counts)) // max(n_c, 1), desc.counts)
    if len(desc.counts) != n_c * LEGACY_ORIENTATIONS or not np.array_equal(
        block, desc.orientations
    ):
        raise ConfigError(
            "the descriptor's entries are not stored block by block (entries of the cells of "
            "block o must have orientation o), which the legacy format requires; build it with "
            "afford_sim.descriptors.agglomeration.agglomerate"
        )


def write_legacy(
    folder: PathLike,
    descriptor_id: int,
    desc: AgglomeratedDescriptor,
    *,
    overwrite: bool = False,
) -> list[Path]:
    """Export an agglomerated descriptor in the published legacy format, plus our sidecar.

    Parameters
    ----------
    folder : str or os.PathLike
        Existing destination folder.
    descriptor_id : int
        Id ``N`` in the file names.
    desc : AgglomeratedDescriptor
        Descriptor with 8 orientations, stored block by block (as :func:`agglomerate` builds it).
    overwrite : bool
        Replace existing files of the same id; otherwise refuse.

    Returns
    -------
    paths : list of pathlib.Path
        The nine files written (each atomically).

    Raises
    ------
    ConfigError
        A descriptor the format cannot hold (orientations, names with commas, too many rows).
    InputFileError
        The folder is missing, or files of this id exist and ``overwrite`` is false.
    """
    paths = legacy_paths(folder, descriptor_id)
    _check_exportable(desc)
    folder_path = Path(folder)
    if not folder_path.is_dir():
        raise InputFileError(
            f"{folder_path}: folder not found; create it first (afford-sim export-legacy does)",
            path=str(folder_path),
        )
    existing = [p.name for p in paths.all() if p.exists()]
    if existing and not overwrite:
        raise InputFileError(
            f"{folder_path}: legacy descriptor {descriptor_id} exists ({', '.join(existing)}); "
            "pass --force (overwrite=True) to replace it or choose another id",
            path=str(folder_path),
        )
    v32 = np.asarray(desc.vectors, dtype=np.float32).astype(np.float64)
    zeros_c, zeros_e = np.zeros(len(desc.counts)), np.zeros(len(desc.weights))
    extra = np.column_stack([desc.affordance_ids + 1, desc.orientations, desc.keypoint_ids])
    contents = {
        paths.centroids: format_table(desc.centroids),
        paths.members: format_table(np.column_stack([desc.counts, desc.starts, zeros_c])),
        paths.extra: format_table(extra),
        paths.points: format_table(desc.points),
        paths.vectors: format_table(v32),
        paths.vdata: format_table(
            np.column_stack([np.linalg.norm(v32, axis=1), desc.weights, zeros_e])
        ),
        paths.point_count: format_point_count(desc.entry_counts()),
        paths.csv: format_affordance_csv(list(desc.names)),
    }
    # the sidecar, with the tables' hashes, goes last: a reader can tell a mixed set
    contents[paths.sidecar] = format_sidecar(
        desc, descriptor_id, {p.name: data for p, data in contents.items()}
    )
    atomic_write_all(contents)
    log.info("wrote legacy descriptor %d in %s", descriptor_id, folder_path)
    return list(contents)


# --- import ---------------------------------------------------------------------------------------


def read_legacy(
    folder: PathLike,
    descriptor_id: int,
    *,
    crop_radius_m: float | None = None,
    tolerance: LegacyTolerance | None = None,
) -> AgglomeratedDescriptor:
    """Import a legacy descriptor, checking every consistency rule of the format.

    Parameters
    ----------
    folder : str or os.PathLike
        Folder of the descriptor files.
    descriptor_id : int
        Id ``N`` in the file names.
    crop_radius_m : float, optional
        Crop radius for descriptors without our sidecar, metres (default
        :data:`AUTHORS_CROP_RADIUS_M`); ignored, with a warning, when the sidecar is present.
    tolerance : LegacyTolerance, optional
        Tolerances of the checks.

    Returns
    -------
    desc : AgglomeratedDescriptor
        The descriptor (float32 values widened to float64; keypoint ids from ``extra.z``).

    Raises
    ------
    InputFileError
        The folder or one of the eight files is missing.
    FileFormatError
        A broken rule; the message names the file, the row and the rule.
    ConfigError, FrameError, ShapeError
        Values that make no sense
        (:func:`~afford_sim.io.project._descriptor_checks.check_agglomerated`):
        weights outside [0, 1], coordinates beyond 1e6 m, non-positive sizes.
    """
    tol = LegacyTolerance() if tolerance is None else tolerance
    paths = legacy_paths(folder, descriptor_id)
    d = Path(folder)
    if not d.is_dir():
        raise InputFileError(
            f"{d}: folder not found (looked for {d.absolute()}); pass the folder that holds "
            f"{paths.centroids.name}",
            path=str(d),
        )
    missing = [p.name for p in paths.required() if not p.is_file()]
    if missing:
        ids = find_legacy_ids(d)
        found = f"ids found there: {', '.join(map(str, ids))}" if ids else "no legacy descriptor"
        raise InputFileError(
            f"{d}: legacy descriptor {descriptor_id} is incomplete, missing "
            f"{', '.join(missing)} ({found}); check the folder and --id",
            path=str(d / missing[0]),
        )
    names = read_affordance_csv(paths.csv)
    point_count = read_point_count(paths.point_count, LEGACY_ORIENTATIONS)
    n_aff = point_count.shape[1]
    if len(names) != n_aff:
        raise rule_error(
            paths.csv,
            "row count",
            f"{len(names)} affordance rows, but {paths.point_count.name} has {n_aff} columns",
            "one csv row per affordance, as many as point_count declares",
        )
    keys = ("centroids", "members", "extra", "points", "vectors", "vdata")
    tables = {k: read_table(getattr(paths, k)) for k in keys}
    _, n_entries = check_row_counts(tables)
    counts, starts = check_members(tables["members"], n_entries)
    extra = tables["extra"]
    aff1 = whole_column(extra, 0, 1, n_aff, "extra.x (affordance id, 1-based)")
    orientations = whole_column(extra, 1, 0, LEGACY_ORIENTATIONS - 1, "extra.y (orientation)")
    keypoint_ids = whole_column(extra, 2, 0, None, "extra.z (keypoint id)")
    check_blocks(extra, orientations, counts)
    check_vdata(tables["vdata"], tables["vectors"], tol)
    direct = np.zeros((LEGACY_ORIENTATIONS, n_aff), dtype=np.int64)
    np.add.at(direct, (orientations, aff1 - 1), 1)
    check_point_count(paths.point_count, point_count, direct, names)

    if paths.sidecar.is_file():
        side = read_sidecar(paths.sidecar, names)
        changed = check_sidecar_hashes(paths.sidecar, side.sha256)
        if crop_radius_m is not None:
            log.warning(
                "%s: using its query diagonals; the crop radius %g m given is ignored",
                paths.sidecar,
                crop_radius_m,
            )
        poses, diag, meta = side.T_anchor_object, side.query_diagonal_m, dict(side.meta)
        if changed:
            meta["files_changed_since_export"] = changed
        blocked, voxel_m = side.blocked_voxels, side.voxel_m
    else:
        radius = AUTHORS_CROP_RADIUS_M if crop_radius_m is None else float(crop_radius_m)
        if not np.isfinite(radius) or radius <= 0:
            raise ConfigError(f"crop radius: expected a positive length in metres, found {radius}")
        log.warning(
            "%s not found: importing %s as a descriptor of the authors' code, with identity "
            "poses T_anchor_object (detections give the anchor's pose, not the object's), crop "
            "radius %g m for every affordance and no free-space check",
            paths.sidecar.name,
            paths.centroids.name,
            radius,
        )
        poses = np.tile(np.eye(4), (n_aff, 1, 1))
        diag = np.full(n_aff, 2.0 * radius)
        blocked = [np.zeros((0, 3), dtype=np.int64) for _ in range(n_aff)]
        voxel_m = np.zeros(n_aff)
        meta = {
            "source": "legacy",
            "legacy_id": int(descriptor_id),
            "sidecar": False,
            "crop_radius_m": radius,
            "n_affordances": n_aff,
            "n_cells": len(counts),
            "n_entries": n_entries,
        }
    desc = AgglomeratedDescriptor(
        names=names,
        centroids=tables["centroids"].values,
        counts=counts,
        starts=starts,
        points=tables["points"].values,
        vectors=tables["vectors"].values,
        weights=tables["vdata"].values[:, 1].copy(),
        affordance_ids=aff1 - 1,
        orientations=orientations,
        keypoint_ids=keypoint_ids,
        T_anchor_object=poses,
        query_diagonal_m=diag,
        blocked_voxels=blocked,
        voxel_m=voxel_m,
        n_orientations=LEGACY_ORIENTATIONS,
        meta=meta,
    )
    check_agglomerated(desc, d / paths.centroids.name, _REEXPORT)
    return desc
