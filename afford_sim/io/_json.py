"""Checked parsing of every JSON input: detections, verdicts, descriptor metadata, sidecars.

:func:`parse_json` and :func:`read_json` turn each way the standard parser can fail into a
:class:`~afford_sim.errors.FileFormatError` that names the file: invalid syntax
(:class:`json.JSONDecodeError`), bytes that are not UTF-8, nesting deep enough to exhaust the
interpreter's stack (:class:`RecursionError`, e.g. 50,000 nested lists), and integers beyond
CPython's digit limit. They also refuse numbers no afford-sim file holds, so that readers can
convert any number with ``float`` and get a finite value:

- integers whose magnitude exceeds the float64 range (a 401-digit integer makes ``float(x)``
  raise :class:`OverflowError`);
- decimals that overflow to infinity (``1e400``);
- the non-standard literals ``NaN``, ``Infinity`` and ``-Infinity`` (every afford-sim writer
  passes ``allow_nan=False``), unless ``allow_nan`` is true.

Files larger than :data:`MAX_JSON_BYTES` are refused before they are read.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from afford_sim.errors import FileFormatError, InputFileError
from afford_sim.io._files import PathLike, require_file

__all__ = ["MAX_JSON_BYTES", "parse_json", "read_json"]

MAX_JSON_BYTES = 512 * 1024**2
"""Largest JSON file read, bytes (512 MiB; parsing takes several times that in memory)."""


_FLOAT_DIGITS = len(str(int(sys.float_info.max)))
"""Digits of the largest float64 (309): longer integers cannot be converted with float()."""


class _BadNumber(ValueError):
    """A number no afford-sim file holds; turned into a FileFormatError by the caller."""


def _parse_int(text: str) -> int:
    digits = len(text.lstrip("-"))
    # checked before int(): CPython refuses over 4300 digits, and float() over ~1.8e308
    if digits > _FLOAT_DIGITS or abs(value := int(text)) > sys.float_info.max:
        raise _BadNumber(
            f"an integer of {digits} digits, beyond the float64 range "
            f"(+-{sys.float_info.max:.3g})"
        )
    return value


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _BadNumber(f"the number {text[:40]}, which overflows float64")
    return value


def _refuse_constant(text: str) -> float:
    raise _BadNumber(f"the non-standard literal {text} (JSON has no NaN or infinity)")


def _allow_constant(text: str) -> float:
    return float(text)  # "NaN", "Infinity", "-Infinity"


def parse_json(
    text: str | bytes, path: PathLike, *, what: str, remedy: str, allow_nan: bool = False
) -> Any:
    """Parse JSON text read from ``path``; every failure is a FileFormatError naming the file.

    Parameters
    ----------
    text : str or bytes
        The document; bytes must be UTF-8.
    path : str or os.PathLike
        Where the text comes from (a file, or ``"file.npz (meta)"``), for messages.
    what : str
        What the document should be, e.g. ``"a JSON detections file"``; messages read
        ``"<path>: not <what>: expected ..., found ...; <remedy>"``.
    remedy : str
        How to get a good file, e.g. ``"pass the output of `afford-sim detect`"``.
    allow_nan : bool
        Accept ``NaN``, ``Infinity`` and ``-Infinity`` (as Python's parser does by default).

    Returns
    -------
    doc : object
        The parsed document (dict, list, str, int, float, bool or None).

    Raises
    ------
    FileFormatError
        Invalid JSON or UTF-8, nesting too deep to parse, or a number outside float64 (or a
        non-finite literal when ``allow_nan`` is false).
    """
    p = str(path)
    try:
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        return json.loads(
            text,
            parse_int=_parse_int,
            parse_float=_parse_float,
            parse_constant=_allow_constant if allow_nan else _refuse_constant,
        )
    except RecursionError as err:
        raise FileFormatError(
            f"{p}: not {what}: expected JSON of ordinary depth, found nesting too deep to parse "
            f"(thousands of levels); the file is corrupt or hostile: {remedy}",
            path=p,
        ) from err
    except _BadNumber as err:
        raise FileFormatError(
            f"{p}: not {what}: expected finite float64 numbers, found {err}; {remedy}", path=p
        ) from err
    except UnicodeDecodeError as err:
        raise FileFormatError(
            f"{p}: not {what}: expected UTF-8 text, found bytes that are not UTF-8 ({err}); "
            f"{remedy}",
            path=p,
        ) from err
    except ValueError as err:  # JSONDecodeError, or an integer beyond CPython's digit limit
        raise FileFormatError(
            f"{p}: not {what}: expected valid JSON, found a syntax error ({err}); {remedy}",
            path=p,
        ) from err


def read_json(path: PathLike, *, what: str, remedy: str, allow_nan: bool = False) -> Any:
    """Read and parse a JSON file with the checks of :func:`parse_json`.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what, remedy : str
        For messages (see :func:`parse_json`).
    allow_nan : bool
        Accept the non-standard ``NaN`` and infinity literals.

    Returns
    -------
    doc : object
        The parsed document.

    Raises
    ------
    InputFileError
        Missing file, or one that cannot be read.
    FileFormatError
        Larger than :data:`MAX_JSON_BYTES`, or any fault of :func:`parse_json`.
    """
    p: Path = require_file(path)
    size = p.stat().st_size
    if size > MAX_JSON_BYTES:
        raise FileFormatError(
            f"{p}: not {what}: expected at most {MAX_JSON_BYTES // 1024**2} MiB, found "
            f"{size / 1024**2:.0f} MiB (nothing was read); {remedy}",
            path=str(p),
        )
    try:
        data = p.read_bytes()
    except OSError as err:
        raise InputFileError(
            f"{p}: cannot read the file ({err}); check its permissions", path=str(p)
        ) from err
    return parse_json(data, p, what=what, remedy=remedy, allow_nan=allow_nan)
