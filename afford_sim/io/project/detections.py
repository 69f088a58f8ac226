"""Detections files: JSON ``{"detections": [...], "meta": {...}}`` (schema in the README)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np

from afford_sim.descriptors.detection import Detection
from afford_sim.errors import FileFormatError, ShapeError
from afford_sim.io._files import PathLike, require_file
from afford_sim.io._json import read_json
from afford_sim.io.atomic import atomic_open

__all__ = ["read_detections", "write_detections"]

_REMEDY = "pass the output of `afford-sim detect`"


def write_detections(
    path: PathLike, detections: Sequence[Detection], meta: dict[str, Any]
) -> None:
    """Write detections as JSON, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination ``.json`` file.
    detections : sequence of Detection
        Detections in the order to store.
    meta : dict
        JSON-serialisable run metadata (scene, descriptor, parameters, seed, timings).
    """
    # one compact detection per line: ``json.dumps`` with ``indent`` falls back to its pure
    # Python encoder (the demo's 11,244 detections: 1.3 s under cProfile; the files stage
    # went from 3.3 to 2.8 s). The entries are Detection.to_dict's, built with one encoder and
    # the points and poses turned into lists in one batch (the same bytes; 10k detections
    # 0.26 -> 0.20 s, ad hoc)
    rows = _entry_lines(detections)
    head = json.dumps(meta, indent=1, allow_nan=False)
    text = f'{{"detections": [\n{rows}\n],\n"meta": {head}}}\n' if rows else \
        f'{{"detections": [],\n"meta": {head}}}\n'  # fmt: skip
    with atomic_open(path) as fh:
        fh.write(text.encode("utf-8"))


def _entry_lines(detections: Sequence[Detection]) -> str:
    """Encode the detections' ``to_dict`` entries as JSON, one per line (no NaN allowed)."""
    if not detections:
        return ""
    n = len(detections)
    points = np.array([d.point for d in detections], dtype=np.float64).reshape(n, -1)
    poses = np.array([d.T_world_object for d in detections], dtype=np.float64)
    if points.shape != (n, 3) or poses.shape != (n, 4, 4):
        raise ShapeError(
            f"detections: expected points (3,) and poses (4, 4), found arrays of shape "
            f"{points.shape[1:]} and {poses.shape[1:]}; build them with the detectors"
        )
    encode = json.JSONEncoder(allow_nan=False).encode
    return ",\n".join(
        encode({"affordance": d.affordance, "object": d.object_name, "point": p,
                "orientation": int(d.orientation), "yaw": float(d.yaw_rad),
                "score": float(d.score), "pose": T})
        for d, p, T in zip(detections, points.tolist(), poses.tolist(), strict=True)
    )  # fmt: skip


def read_detections(path: PathLike) -> dict[str, Any]:
    """Read a detections file and check its top-level structure.

    Parameters
    ----------
    path : str or os.PathLike
        A file written by :func:`write_detections`.

    Returns
    -------
    doc : dict
        ``{"detections": list of dict, "meta": dict}``.

    Raises
    ------
    FileFormatError
        Not JSON (or nested too deeply, or holding numbers beyond float64: see
        :func:`~afford_sim.io._json.parse_json`), lacking the ``detections`` list, or with a
        ``meta`` that is not an object. The entries themselves are checked one by one by their
        consumer (``afford-sim validate`` keeps the verdicts before a bad entry).
    """
    p = require_file(path)
    doc = read_json(p, what="a JSON detections file", remedy=_REMEDY)
    if not isinstance(doc, dict) or not isinstance(doc.get("detections"), list):
        found = type(doc).__name__ if not isinstance(doc, dict) else "no 'detections' list"
        raise FileFormatError(
            f"{p}: expected an object with a 'detections' list, found {found}; {_REMEDY}",
            path=str(p),
        )
    meta = doc.setdefault("meta", {})
    if not isinstance(meta, dict):
        raise FileFormatError(
            f"{p}: expected 'meta' to be a JSON object of run metadata, found a JSON "
            f"{type(meta).__name__}; {_REMEDY}",
            path=str(p),
        )
    return doc
