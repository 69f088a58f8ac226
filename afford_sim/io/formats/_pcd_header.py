"""The PCD header: fields, their sizes, types and counts, the point count and the encoding.

Parsed from the lines up to and including ``DATA``. Every fault raises
:class:`~afford_sim.errors.FileFormatError` naming the file and the 1-based header line.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from afford_sim.errors import FileFormatError

__all__ = ["ENCODINGS", "PcdHeader", "parse_header"]

log = logging.getLogger(__name__)

ENCODINGS = ("ascii", "binary", "binary_compressed")
"""The three ``DATA`` encodings."""

_KEYWORDS = frozenset(
    "VERSION FIELDS COLUMNS SIZE TYPE COUNT WIDTH HEIGHT VIEWPOINT POINTS DATA".split()
)
"""Header keywords; ``COLUMNS`` is the 0.5 spelling of ``FIELDS``."""
_REQUIRED = ("FIELDS", "SIZE", "TYPE", "WIDTH")
_SIZES = {"I": (1, 2, 4, 8), "U": (1, 2, 4, 8), "F": (4, 8)}
"""Allowed SIZE values for each TYPE letter."""
_KIND = {"I": "i", "U": "u", "F": "f"}
_IDENTITY_VIEWPOINT = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PcdHeader:
    """A parsed PCD header.

    Attributes
    ----------
    fields : tuple of str
        Field names in record order.
    sizes : tuple of int
        Bytes per element of each field.
    types : tuple of str
        ``I``, ``U`` or ``F`` for each field.
    counts : tuple of int
        Elements per field.
    points : int
        Number of points (``WIDTH * HEIGHT``).
    data : str
        ``ascii``, ``binary`` or ``binary_compressed``.
    body_offset : int
        Byte offset of the first body byte.
    n_lines : int
        Number of header lines, ``DATA`` included.
    """

    fields: tuple[str, ...]
    sizes: tuple[int, ...]
    types: tuple[str, ...]
    counts: tuple[int, ...]
    points: int
    data: str
    body_offset: int
    n_lines: int

    @property
    def point_step(self) -> int:
        """Bytes per point record, ``sum(SIZE * COUNT)``."""
        return sum(s * c for s, c in zip(self.sizes, self.counts, strict=True))

    def dtype(self, i: int) -> np.dtype[np.generic]:
        """Return the little-endian numpy dtype of one element of field ``i``."""
        return np.dtype(f"<{_KIND[self.types[i]]}{self.sizes[i]}")


@dataclass(frozen=True)
class _Line:
    number: int
    text: str
    words: list[str]

    def fail(self, path: Path, what: str) -> FileFormatError:
        return FileFormatError(
            f"{path}: line {self.number} ({self.text!r}): {what}; fix the header or re-export "
            "the file",
            path=str(path),
        )

    def ints(self, path: Path, n: int) -> tuple[int, ...]:
        if len(self.words) != n:
            raise self.fail(path, f"expected {n} values, found {len(self.words)}")
        try:
            values = tuple(int(w) for w in self.words)
        except ValueError as err:
            raise self.fail(path, "expected non-negative integers, found a bad number") from err
        if any(v < 0 for v in values):
            raise self.fail(path, "expected non-negative integers, found a negative one")
        return values


def _header_lines(data: bytes, path: Path) -> tuple[list[_Line], int]:
    """Return the header lines up to DATA, and the offset just after the DATA line."""
    out: list[_Line] = []
    pos = 0
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            raise FileFormatError(
                f"{path}: truncated header: expected a 'DATA ascii|binary|binary_compressed' "
                f"line, found end of file after {len(out)} lines; the file is cut short or is "
                "not a PCD file, re-export or re-download it",
                path=str(path),
            )
        try:
            text = data[pos:end].decode("ascii").strip()
        except UnicodeDecodeError as err:
            raise FileFormatError(
                f"{path}: line {len(out) + 1}: expected an ASCII header line, found binary "
                "bytes before the DATA line; the header is truncated or corrupt, re-export it",
                path=str(path),
            ) from err
        pos = end + 1
        words = [] if text.startswith("#") else text.split()
        out.append(_Line(len(out) + 1, text, words))
        if words[:1] == ["DATA"]:
            return out, pos


def _check_types(line: _Line, sizes: tuple[int, ...], path: Path) -> tuple[str, ...]:
    if len(line.words) != len(sizes):
        raise line.fail(path, f"expected {len(sizes)} types, found {len(line.words)}")
    for t, s in zip(line.words, sizes, strict=True):
        if s not in _SIZES.get(t, ()):
            raise line.fail(
                path,
                f"unsupported field type {t} of size {s}; expected I or U with SIZE 1/2/4/8, "
                "or F with SIZE 4/8",
            )
    return tuple(line.words)


def _check_viewpoint(line: _Line, path: Path) -> None:
    try:
        viewpoint = tuple(float(w) for w in line.words)
    except ValueError as err:
        raise line.fail(path, "expected 7 numbers, found a bad number") from err
    if len(viewpoint) != 7:
        raise line.fail(path, f"expected 7 numbers (tx ty tz qw qx qy qz), found {len(viewpoint)}")
    if viewpoint != _IDENTITY_VIEWPOINT:
        log.info("%s: VIEWPOINT %s is not applied to the points", path, viewpoint)


def parse_header(data: bytes, path: Path) -> PcdHeader:
    """Parse the header at the start of a PCD file.

    Parameters
    ----------
    data : bytes
        The whole file (or at least its header).
    path : pathlib.Path
        The file, for messages.

    Returns
    -------
    header : PcdHeader
        Fields, point count, encoding and where the body starts.

    Raises
    ------
    FileFormatError
        If a required line is missing, a number or type is bad, the per-field lists differ in
        length, ``POINTS`` differs from ``WIDTH * HEIGHT``, the ``DATA`` encoding is unknown, or
        the file ends before the ``DATA`` line.
    """
    lines, body_offset = _header_lines(data, path)
    keys: dict[str, _Line] = {}
    for line in lines:
        if not line.words:
            continue
        key = line.words[0]
        if key not in _KEYWORDS:
            log.warning("%s: line %d: ignoring unknown header keyword %r", path, line.number, key)
            continue
        keys["FIELDS" if key == "COLUMNS" else key] = _Line(line.number, line.text, line.words[1:])
    data_line = keys["DATA"]
    for key in _REQUIRED:
        if key not in keys:
            raise FileFormatError(
                f"{path}: header has no {key} line before DATA (line {data_line.number}); "
                "expected FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS, DATA; "
                "fix the header or re-export the file",
                path=str(path),
            )
    fields = tuple(keys["FIELDS"].words)
    sizes = keys["SIZE"].ints(path, len(fields))
    counts = keys["COUNT"].ints(path, len(fields)) if "COUNT" in keys else (1,) * len(fields)
    types = _check_types(keys["TYPE"], sizes, path)
    (width,) = keys["WIDTH"].ints(path, 1)
    (height,) = keys["HEIGHT"].ints(path, 1) if "HEIGHT" in keys else (1,)
    points = width * height
    if "POINTS" in keys and keys["POINTS"].ints(path, 1) != (points,):
        raise keys["POINTS"].fail(
            path, f"expected POINTS = WIDTH * HEIGHT = {width} * {height} = {points}"
        )
    if "VIEWPOINT" in keys:
        _check_viewpoint(keys["VIEWPOINT"], path)
    if len(data_line.words) != 1 or data_line.words[0] not in ENCODINGS:
        raise data_line.fail(
            path, "unknown DATA encoding; expected ascii, binary or binary_compressed"
        )
    return PcdHeader(
        fields, sizes, types, counts, points, data_line.words[0], body_offset, len(lines)
    )
