"""Interaction-tensor files: a versioned ``.npz`` of arrays plus JSON metadata.

Layout (format version 1; every array float64 unless noted, anchor frame, metres):

=============================  ===========  ==================================================
key                            shape        content
=============================  ===========  ==================================================
``meta``                       () str       JSON: affordance, object, units, parameters, seed,
                                            source-file hashes, timings, ``format_version``
``field_points``               (k, 3)       filtered bisector points
``field_vectors``              (k, 3)       their provenance vectors
``T_anchor_object``            (4, 4)       pose of the query object, orientation 0
``anchor_scene``               (3,)         anchor in the training scene frame
``R_world_descriptor``         (3, 3)       orientation of the descriptor frame (identity: z up)
``query_diagonal_m``           ()           query bbox diagonal
``n_orientations``             () int64     yaw orientations
``blocked_voxels``             (m, 3) int64 free-space voxels of the object (our addition)
``voxel_m``                    ()           their edge
``crop_radius_m``              ()           optional: the crop radius set at training (Fill);
                                            absent: half ``query_diagonal_m``
``<sampler>_points``           (n, 3)       keypoints, sampler in ``weighted``, ``uniform``
``<sampler>_vectors``          (n, 3)       their provenance vectors (unrotated)
``<sampler>_weights``          (n,)         their weights in [0, 1]
``<sampler>_field_index``      (n,) int64   their rows in ``field_points``
=============================  ===========  ==================================================

Files are written atomically and read within a memory budget, never unpickling
(:mod:`afford_sim.io.formats._npz_archive`); what is read is checked semantically
(:mod:`afford_sim.io.project._descriptor_checks`).
"""

from __future__ import annotations

import io as _io
import json
from typing import Any

import numpy as np

from afford_sim.descriptors.keypoints import SAMPLERS
from afford_sim.descriptors.tensor import FORMAT_VERSION, InteractionTensor, KeypointSet
from afford_sim.errors import FileFormatError, InputFileError
from afford_sim.io._files import PathLike
from afford_sim.io.atomic import atomic_open
from afford_sim.io.formats._npz_archive import NpzArchive
from afford_sim.io.project._descriptor_checks import check_n_orientations, check_tensor
from afford_sim.io.project._npz import get_array, open_descriptor_npz

__all__ = ["read_tensor", "write_tensor"]

_SUFFIX = ".npz"


def write_tensor(path: PathLike, tensor: InteractionTensor) -> None:
    """Write an interaction tensor to a ``.npz`` file atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination; must end in ``.npz``.
    tensor : InteractionTensor
        Descriptor to store.

    Raises
    ------
    InputFileError
        If the extension is not ``.npz``.
    """
    if not str(path).lower().endswith(_SUFFIX):
        raise InputFileError(
            f"{path}: descriptor files end in .npz; choose a name like place_bowl.npz",
            path=str(path),
        )
    meta = dict(tensor.meta)
    meta.update(
        {
            "format_version": FORMAT_VERSION,
            "affordance": tensor.affordance,
            "object": tensor.object_name,
        }
    )
    arrays: dict[str, Any] = {
        "meta": np.array(json.dumps(meta, sort_keys=True)),
        "field_points": tensor.field_points,
        "field_vectors": tensor.field_vectors,
        "T_anchor_object": tensor.T_anchor_object,
        "anchor_scene": tensor.anchor_scene,
        "R_world_descriptor": tensor.R_world_descriptor,
        "query_diagonal_m": np.float64(tensor.query_diagonal_m),
        "n_orientations": np.int64(tensor.n_orientations),
        "blocked_voxels": tensor.blocked_voxels.astype(np.int64),
        "voxel_m": np.float64(tensor.voxel_m),
    }
    if tensor.crop_override_m is not None:
        arrays["crop_radius_m"] = np.float64(tensor.crop_override_m)
    for name, ks in tensor.keypoints.items():
        arrays[f"{name}_points"] = ks.points
        arrays[f"{name}_vectors"] = ks.vectors
        arrays[f"{name}_weights"] = ks.weights
        arrays[f"{name}_field_index"] = ks.field_index.astype(np.int64)
    buf = _io.BytesIO()
    np.savez_compressed(buf, **arrays)
    with atomic_open(path) as fh:
        fh.write(buf.getvalue())


_REBUILD = "rebuild it with `afford-sim train`"


def _get(
    data: NpzArchive, key: str, path: PathLike, shape: tuple[int | None, ...], kinds: str = "biuf"
) -> np.ndarray:
    return get_array(data, key, path, shape, remedy=_REBUILD, kinds=kinds)


def _name(meta: dict[str, Any], key: str, path: PathLike) -> str:
    value = meta.get(key, "")
    if not isinstance(value, str):
        raise FileFormatError(
            f"{path}: descriptor metadata '{key}' is {value!r}, expected a string; {_REBUILD}",
            path=str(path),
        )
    return value


def read_tensor(path: PathLike) -> InteractionTensor:
    """Read an interaction tensor written by :func:`write_tensor`.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.npz`` descriptor file.

    Returns
    -------
    tensor : InteractionTensor
        The descriptor.

    Raises
    ------
    InputFileError
        Missing file.
    FileFormatError
        Not a zip/npz, missing or malformed arrays, out-of-range indices, bad metadata, or an
        unsupported version.
    ConfigError, FrameError, ShapeError
        Values that make no sense (:func:`~afford_sim.io.project._descriptor_checks.check_tensor`):
        ``n_orientations`` outside 1..64, non-positive sizes, a non-rigid ``T_anchor_object``,
        weights outside [0, 1], coordinates beyond 1e6 m.
    """
    p, data, meta = open_descriptor_npz(path)
    with data:
        version = meta.get("format_version")
        if version != FORMAT_VERSION:
            raise FileFormatError(
                f"{p}: descriptor format version {version!r}, this afford-sim reads version "
                f"{FORMAT_VERSION}; rebuild it with `afford-sim train`",
                path=str(p),
            )
        keypoints = {}
        for name in SAMPLERS:
            pts = _get(data, f"{name}_points", p, (None, 3))
            n = len(pts)
            keypoints[name] = KeypointSet(
                points=pts.astype(np.float64),
                vectors=_get(data, f"{name}_vectors", p, (n, 3)).astype(np.float64),
                weights=_get(data, f"{name}_weights", p, (n,)).astype(np.float64),
                field_index=_get(data, f"{name}_field_index", p, (n,), "i").astype(np.intp),
            )
        field_points = _get(data, "field_points", p, (None, 3))
        n_orientations = check_n_orientations(
            _get(data, "n_orientations", p, (), "iu")[()], p, _REBUILD
        )
        tensor = InteractionTensor(
            affordance=_name(meta, "affordance", p),
            object_name=_name(meta, "object", p),
            field_points=field_points.astype(np.float64),
            field_vectors=_get(data, "field_vectors", p, (len(field_points), 3)).astype(
                np.float64
            ),
            keypoints=keypoints,
            T_anchor_object=_get(data, "T_anchor_object", p, (4, 4)).astype(np.float64),
            anchor_scene=_get(data, "anchor_scene", p, (3,)).astype(np.float64),
            query_diagonal_m=float(_get(data, "query_diagonal_m", p, ())),
            n_orientations=n_orientations,
            blocked_voxels=_get(data, "blocked_voxels", p, (None, 3), "i").astype(np.int64),
            voxel_m=float(_get(data, "voxel_m", p, ())),
            R_world_descriptor=_get(data, "R_world_descriptor", p, (3, 3)).astype(np.float64),
            crop_override_m=(
                float(_get(data, "crop_radius_m", p, ())) if "crop_radius_m" in data.files else None
            ),
            meta=meta,
        )
    check_tensor(tensor, p, _REBUILD)
    return tensor
