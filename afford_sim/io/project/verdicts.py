"""Verdicts files: the physics checks of ``afford-sim validate`` and of the demo (JSON).

Schema (README, "verdicts"): an object with a ``verdicts`` list, one object per checked
detection with at least ``verdict`` (a string: stable, unstable, penetrating, invalid, ...) and
``stable`` (a boolean), and the run's ``summary`` and metadata beside it. Written atomically
(:func:`afford_sim.io.atomic.atomic_open`); read with the checked JSON reader, so a corrupt file
is a :class:`~afford_sim.errors.FileFormatError` naming it.
"""

from __future__ import annotations

import json
import math
from typing import Any

from afford_sim.errors import FileFormatError
from afford_sim.io._files import PathLike, require_file
from afford_sim.io._json import read_json
from afford_sim.io.atomic import atomic_open

__all__ = [
    "SCHEMA","read_verdicts", "write_verdicts"]

_REMEDY = "write it with `afford-sim validate` (or the demo), or fix the JSON by hand"


SCHEMA = "afford_sim.verdicts/1"
"""Schema tag of a verdicts file."""

def write_verdicts(path: PathLike, doc: dict[str, Any]) -> None:
    """Write a verdicts document as indented JSON, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination ``.json`` file.
    doc : dict
        ``{"verdicts": [...], "summary": ..., ...}``, JSON-serialisable without NaN.
    """
    text = json.dumps(doc, indent=1, allow_nan=False) + "\n"
    with atomic_open(path) as fh:
        fh.write(text.encode("utf-8"))


def read_verdicts(path: PathLike) -> dict[str, Any]:
    """Read a verdicts file and check each verdict's fields.

    Parameters
    ----------
    path : str or os.PathLike
        A file written by :func:`write_verdicts`.

    Returns
    -------
    doc : dict
        The document; ``doc["verdicts"]`` is a list of dicts with a string ``verdict``, a
        boolean ``stable`` and, where present, a non-negative integer ``index`` and finite
        numbers.

    Raises
    ------
    FileFormatError
        Not JSON, no ``verdicts`` list, or a verdict of the wrong shape (the message names the
        file and the verdict's position).
    """
    p = require_file(path)
    doc = read_json(p, what="a JSON verdicts file", remedy=_REMEDY)
    if not isinstance(doc, dict) or not isinstance(doc.get("verdicts"), list):
        found = type(doc).__name__ if not isinstance(doc, dict) else "no 'verdicts' list"
        raise FileFormatError(
            f"{p}: expected an object with a 'verdicts' list, found {found}; {_REMEDY}",
            path=str(p),
        )
    for k, v in enumerate(doc["verdicts"]):
        problem = _problem(v)
        if problem:
            raise FileFormatError(f"{p}: verdicts[{k}]: {problem}; {_REMEDY}", path=str(p))
    return doc


def _problem(v: object) -> str:
    """Return what is wrong with one verdict ('' when nothing)."""
    if not isinstance(v, dict):
        return f"expected a JSON object, found a JSON {type(v).__name__}"
    if not isinstance(v.get("verdict"), str):
        return f"expected a string 'verdict', found {v.get('verdict')!r}"
    if not isinstance(v.get("stable"), bool):
        return f"expected a boolean 'stable', found {v.get('stable')!r}"
    index = v.get("index", 0)
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        return f"expected a non-negative integer 'index', found {index!r}"
    for key, value in v.items():
        if isinstance(value, float) and not math.isfinite(value):
            return f"'{key}' is {value}, expected a finite number"
    return ""
