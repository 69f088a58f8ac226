"""Detections files: JSON ``{"detections": [...], "meta": {...}}`` (schema in the README)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from afford_sim.descriptors.detection import Detection
from afford_sim.errors import FileFormatError
from afford_sim.io._files import PathLike, require_file
from afford_sim.io.atomic import atomic_open

__all__ = ["read_detections", "write_detections"]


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
    doc = {"detections": [d.to_dict() for d in detections], "meta": meta}
    text = json.dumps(doc, indent=1, allow_nan=False)
    with atomic_open(path) as fh:
        fh.write(text.encode("utf-8"))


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
        Not JSON, or lacking the ``detections`` list.
    """
    p = require_file(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FileFormatError(
            f"{p}: not a JSON detections file ({err}); pass the output of `afford-sim detect`",
            path=str(p),
        ) from err
    if not isinstance(doc, dict) or not isinstance(doc.get("detections"), list):
        raise FileFormatError(
            f"{p}: expected an object with a 'detections' list; pass the output of "
            "`afford-sim detect`",
            path=str(p),
        )
    doc.setdefault("meta", {})
    return doc
