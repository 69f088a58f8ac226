"""Saliency data set (``.npz``) and m-PointNet++ model (``.pt``) files.

Data set, format version 1 (``np.savez_compressed``, read with ``allow_pickle=False``):
``meta`` () str JSON (``kind`` = ``"saliency-dataset"``, ``format_version``, ``names``, the
provenance), ``points`` (N, P, 3) float32, ``labels`` (N, A + 1) uint8, ``orientations``
(N, A) int8, ``test_points`` (N, 3) float64, ``scene_ids`` (N,) int64.

Model / checkpoint files are ``torch.save`` dictionaries of tensors and plain values, loaded
with ``torch.load(weights_only=True)`` (no arbitrary pickles): ``kind`` =
``"saliency-model"``, ``format_version``, ``network`` (``NetworkConfig.to_dict()``),
``names``, ``state_dict``, and for checkpoints ``epoch``, ``optimizer``, ``train_state``.
On load the stored architecture is rebuilt and the state dict must match it key by key and
shape by shape. Every write is atomic (:mod:`afford_sim.io.atomic`).
"""

from __future__ import annotations

import io as _io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.errors import ConfigError, FileFormatError, InputFileError
from afford_sim.io._files import PathLike
from afford_sim.io.atomic import atomic_open
from afford_sim.saliency.dataset import SaliencyDataset

__all__ = [
    "DATASET_KIND",
    "MODEL_KIND",
    "read_dataset",
    "read_model_file",
    "write_dataset",
    "write_model_file",
]

DATASET_KIND = "saliency-dataset"
"""``kind`` in a data set file's metadata."""
MODEL_KIND = "saliency-model"
"""``kind`` in a model or checkpoint file."""
FORMAT_VERSION = 1
"""Version of both layouts."""
_REBUILD_DATA = "rebuild it with `afford-sim saliency dataset`"
_RETRAIN = "retrain it with `afford-sim saliency train`"


def write_dataset(path: PathLike, data: SaliencyDataset) -> None:
    """Write a saliency data set atomically to ``path`` (``.npz``)."""
    if not str(path).lower().endswith(".npz"):
        raise InputFileError(f"{path}: data set files end in .npz", path=str(path))
    meta = {**data.meta, "kind": DATASET_KIND, "format_version": FORMAT_VERSION,
            "names": [list(n) for n in data.names]}  # fmt: skip
    buf = _io.BytesIO()
    np.savez_compressed(
        buf, meta=np.array(json.dumps(meta, sort_keys=True)),
        points=data.points.astype(np.float32), labels=data.labels.astype(np.uint8),
        orientations=data.orientations.astype(np.int8),
        test_points=data.test_points.astype(np.float64),
        scene_ids=data.scene_ids.astype(np.int64),
    )  # fmt: skip
    with atomic_open(path) as fh:
        fh.write(buf.getvalue())


def _bad(path: Path, what: str, remedy: str = _REBUILD_DATA) -> FileFormatError:
    return FileFormatError(f"{path}: {what}; {remedy}", path=str(path))


def read_dataset(path: PathLike) -> SaliencyDataset:
    """Read and check a saliency data set written by :func:`write_dataset`.

    Raises
    ------
    InputFileError
        The file does not exist.
    FileFormatError
        Not a data set (a pickle, another ``.npz``), a newer format, or inconsistent arrays.
    """
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"{p}: no such data set file; {_REBUILD_DATA}", path=str(p))
    try:
        with np.load(p, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as err:
        raise _bad(p, f"not a saliency data set .npz (pickles are refused) ({err})") from err
    if "meta" not in arrays:
        raise _bad(p, "no 'meta' entry: not a saliency data set")
    try:
        meta = json.loads(str(arrays["meta"]))
    except json.JSONDecodeError as err:
        raise _bad(p, "metadata is not JSON") from err
    if not isinstance(meta, dict) or meta.get("kind") != DATASET_KIND:
        kind = meta.get("kind") if isinstance(meta, dict) else None
        raise _bad(p, f"kind is {kind!r}, expected {DATASET_KIND!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise _bad(p, f"format_version {meta.get('format_version')!r}, this afford-sim reads "
                   f"{FORMAT_VERSION}")  # fmt: skip
    for key in ("points", "labels", "orientations", "test_points", "scene_ids"):
        if key not in arrays:
            raise _bad(p, f"missing array {key!r}")
    names = [tuple(n) for n in meta.get("names", [])]
    n, a = len(arrays["labels"]), len(names)
    pts = arrays["points"]
    expected = {
        "points": (n, pts.shape[1] if pts.ndim == 3 else -1, 3), "labels": (n, a + 1),
        "orientations": (n, a), "test_points": (n, 3), "scene_ids": (n,),
    }  # fmt: skip
    for key, shape in expected.items():
        if arrays[key].shape != shape:
            raise _bad(p, f"{key} has shape {arrays[key].shape}, expected {shape}")
    if not np.all(np.isfinite(pts)):
        raise _bad(p, "points hold NaN or infinite values")
    if arrays["labels"].size and arrays["labels"].max() > 1:
        raise _bad(p, "labels are not multi-hot (values above 1)")
    body = {k: v for k, v in meta.items() if k not in ("kind", "format_version", "names")}
    return SaliencyDataset(
        points=pts.astype(np.float32), labels=arrays["labels"].astype(np.uint8),
        orientations=arrays["orientations"].astype(np.int8),
        test_points=arrays["test_points"].astype(np.float64),
        scene_ids=arrays["scene_ids"].astype(np.int64),
        names=[(str(x), str(y)) for x, y in names], meta=body,
    )  # fmt: skip


def write_model_file(path: PathLike, payload: dict[str, Any]) -> None:
    """Write a model or checkpoint dictionary atomically (``torch.save``)."""
    from afford_sim.saliency._torch import require_torch

    torch = require_torch()
    buf = _io.BytesIO()
    torch.save({**payload, "kind": MODEL_KIND, "format_version": FORMAT_VERSION}, buf)
    with atomic_open(path) as fh:
        fh.write(buf.getvalue())


def read_model_file(path: PathLike) -> tuple[Any, dict[str, Any]]:
    """Load a model file and rebuild its network.

    Returns
    -------
    network : MPointNet2
        In eval mode, with the stored weights.
    payload : dict
        The whole file (``names``, ``network``, training metadata, checkpoint state).

    Raises
    ------
    InputFileError
        The file does not exist.
    FileFormatError
        Not a saliency model (a pickle with code, another kind), or weights that do not fit
        the stored architecture.
    """
    from afford_sim.saliency._torch import require_torch
    from afford_sim.saliency.network import NetworkConfig, build_network

    torch = require_torch()
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"{p}: no such model file; {_RETRAIN}", path=str(p))
    try:
        payload = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises UnpicklingError, RuntimeError, EOFError, ...
        raise _bad(p, f"not a saliency model file, or one that needs arbitrary pickles, which "
                   f"are refused ({type(err).__name__})", _RETRAIN) from err
    if not isinstance(payload, dict) or payload.get("kind") != MODEL_KIND:
        raise _bad(p, f"kind is {payload.get('kind') if isinstance(payload, dict) else None!r},"
                   f" expected {MODEL_KIND!r}", _RETRAIN)  # fmt: skip
    if payload.get("format_version") != FORMAT_VERSION:
        raise _bad(p, f"format_version {payload.get('format_version')!r}, expected "
                   f"{FORMAT_VERSION}", _RETRAIN)  # fmt: skip
    try:
        config = NetworkConfig.from_dict(payload["network"])
    except (KeyError, ConfigError) as err:
        raise _bad(p, f"no valid architecture ({err})", _RETRAIN) from err
    names = payload.get("names")
    if not isinstance(names, list) or len(names) + 1 != config.n_outputs:
        raise _bad(p, f"{len(names) if isinstance(names, list) else 'no'} affordance names "
                   f"for {config.n_outputs} outputs (expected outputs = names + 1)", _RETRAIN)
    network = build_network(config)
    state = payload.get("state_dict")
    own = network.state_dict()
    if not isinstance(state, dict) or set(state) != set(own):
        missing = sorted(set(own) - set(state or {}))[:3]
        extra = sorted(set(state or {}) - set(own))[:3]
        raise _bad(p, f"weights are for another architecture (missing {missing}, unexpected "
                   f"{extra})", _RETRAIN)  # fmt: skip
    for key, value in own.items():
        if tuple(state[key].shape) != tuple(value.shape):
            raise _bad(p, f"weight {key} has shape {tuple(state[key].shape)}, the stored "
                       f"architecture needs {tuple(value.shape)}", _RETRAIN)  # fmt: skip
    network.load_state_dict(state)
    network.eval()
    return network, payload
