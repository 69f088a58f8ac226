"""The three file types of the legacy multi-affordance descriptor, each read and formatted exactly.

Spec: ``shared/docs/it-method.md`` §6.

- ASCII PCD tables: the header of the published files, byte for byte (``VERSION 0.7``, no leading
  comment line, fields ``x y z`` float32, ``VIEWPOINT 0.0 0.0 0.0 1.0 0.0 0.0 0.0``,
  ``DATA ascii``), then one row of three numbers with 10 decimals per line. The reader reports
  the file, the row and the line of every fault.
- ``point_count<id>.dat``: little-endian ``uint32 8``, ``uint32 n_aff``, then ``8 n_aff`` float32
  of the row-major ``8 x n_aff`` matrix of entry counts.
- ``tmp<id>.csv``: header ``Directory,Affordance,Object``, one row per affordance.

Every fault raises :class:`~afford_sim.errors.FileFormatError` naming the file.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from afford_sim._typing import Array
from afford_sim.errors import ConfigError, FileFormatError
from afford_sim.io.formats._pcd_header import parse_header
from afford_sim.io.formats.pcd import read_pcd

__all__ = [
    "CSV_HEADER",
    "LegacyTable",
    "directory_name",
    "format_affordance_csv",
    "format_point_count",
    "format_table",
    "read_affordance_csv",
    "read_point_count",
    "read_table",
]

CSV_HEADER = "Directory,Affordance,Object"
"""First line of ``tmp<id>.csv``."""

_DIRECTORIES = {"Place": "Placing", "Fill": "Filling", "Hang": "Hanging", "Sit": "Sitting"}
"""The published Directory column of the four affordances of the paper."""

_REEXPORT = "the legacy descriptor is corrupt or incomplete: export or download it again"


@dataclass(frozen=True)
class LegacyTable:
    """The rows of one legacy ASCII PCD file.

    Attributes
    ----------
    path : pathlib.Path
        The file, for messages.
    values : (n, 3) float64
        The ``x y z`` of each row, rounded to float32 as the header declares.
    lines : (n,) int64
        1-based line number of each row in the file (for messages).
    """

    path: Path
    values: Array
    lines: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.values)

    def where(self, row: int) -> str:
        """Return ``"row R (line L)"`` for a message."""
        if len(self.lines) == 0:
            return f"row {row}"
        return f"row {row} (line {int(self.lines[row])})"

    def fail(self, row: int, what: str) -> FileFormatError:
        """Return a :class:`FileFormatError` naming this file and ``row``."""
        return FileFormatError(
            f"{self.path}: {self.where(row)}: {what}; {_REEXPORT}", path=str(self.path)
        )


def format_table(values: Array) -> bytes:
    """Format rows as a legacy ASCII PCD file (the published header, 10 decimals).

    Parameters
    ----------
    values : (n, 3) float64
        Rows to write; rounded to float32 first, as the header declares.

    Returns
    -------
    data : bytes
        The whole file.
    """
    rows = np.asarray(values, dtype=np.float32).astype(np.float64)
    n = len(rows)
    header = (
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0.0 0.0 0.0 1.0 0.0 0.0 0.0\nPOINTS {n}\nDATA ascii\n"
    )
    # "+ 0.0" turns -0.0 into 0.0, so no "-0.0000000000" appears
    body = "".join(f"{x + 0.0:.10f} {y + 0.0:.10f} {z + 0.0:.10f}\n" for x, y, z in rows.tolist())
    return (header + body).encode("ascii")


def _bad_word(table: list[list[bytes]]) -> tuple[int, bytes]:
    """Return (row, word) of the first word that is not a number."""
    for k, row in enumerate(table):
        for word in row:
            try:
                float(word)
            except ValueError:
                return k, word
    return len(table), b""


def read_table(path: Path) -> LegacyTable:
    """Read a legacy ASCII PCD file (binary PCDs of PCL are read through :func:`read_pcd`).

    Parameters
    ----------
    path : pathlib.Path
        An existing ``.pcd`` file with fields ``x y z``.

    Returns
    -------
    table : LegacyTable
        Its rows.

    Raises
    ------
    FileFormatError
        A bad header, fields other than ``x y z``, fewer or more rows than ``POINTS``, a row
        without exactly three numbers, or a value that is not a finite number.
    """
    data = path.read_bytes()
    header = parse_header(data, path)
    if header.fields != ("x", "y", "z"):
        raise FileFormatError(
            f"{path}: expected FIELDS x y z, found FIELDS {' '.join(header.fields)}; {_REEXPORT}",
            path=str(path),
        )
    if header.data != "ascii":
        points = read_pcd(path).points
        return LegacyTable(path, points, np.zeros(0, dtype=np.int64))
    raw = data[header.body_offset :].splitlines()
    kept = [(i, r.split()) for i, r in enumerate(raw) if r.strip()]
    lines = np.array([header.n_lines + i + 1 for i, _ in kept], dtype=np.int64)
    words = [w for _, w in kept]
    if len(words) != header.points:
        state = "fewer" if len(words) < header.points else "more"
        raise FileFormatError(
            f"{path}: truncated or padded body: the header gives POINTS {header.points}, found "
            f"{len(words)} rows ({state}); {_REEXPORT}",
            path=str(path),
        )
    table = LegacyTable(path, np.zeros((0, 3)), lines)
    for k, w in enumerate(words):
        if len(w) != 3:
            raise table.fail(k, f"expected 3 numbers (x y z), found {len(w)}")
    try:
        values = np.array([x for w in words for x in w], dtype=np.float64).reshape(-1, 3)
    except ValueError as err:
        row, word = _bad_word(words)
        text = word.decode("ascii", "replace")
        raise table.fail(row, f"expected a number, found {text!r}") from err
    finite = np.isfinite(values).all(axis=1)
    if not finite.all():
        row = int(np.flatnonzero(~finite)[0])
        raise table.fail(row, f"expected finite numbers, found {values[row].tolist()}")
    values = values.astype(np.float32).astype(np.float64)
    return LegacyTable(path, values, lines)


def format_point_count(counts: NDArray[np.int64]) -> bytes:
    """Format ``point_count<id>.dat``.

    Parameters
    ----------
    counts : (8, n_aff) int64
        Entries of each (orientation, affordance).

    Returns
    -------
    data : bytes
        ``uint32 8, uint32 n_aff`` then the matrix as row-major little-endian float32.
    """
    m = np.asarray(counts)
    return struct.pack("<II", *m.shape) + np.ascontiguousarray(m, dtype="<f4").tobytes()


def read_point_count(path: Path, n_orientations: int = 8) -> NDArray[np.int64]:
    """Read ``point_count<id>.dat``.

    Parameters
    ----------
    path : pathlib.Path
        The existing file.
    n_orientations : int
        Rows the file must declare (8).

    Returns
    -------
    counts : (n_orientations, n_aff) int64
        Entries of each (orientation, affordance).

    Raises
    ------
    FileFormatError
        A wrong row count in the header, a size that disagrees with it, or a count that is not a
        non-negative whole number.
    """
    data = path.read_bytes()
    if len(data) < 8:
        raise FileFormatError(
            f"{path}: {len(data)} bytes, expected at least the 8-byte header (uint32 rows, uint32 "
            f"affordances); {_REEXPORT}",
            path=str(path),
        )
    rows, cols = struct.unpack_from("<II", data)
    if rows != n_orientations:
        raise FileFormatError(
            f"{path}: header gives {rows} rows, expected {n_orientations} (one per orientation; "
            f"the file must be the 8 x n_aff point-count matrix); {_REEXPORT}",
            path=str(path),
        )
    need = 8 + 4 * rows * cols
    if len(data) != need:
        raise FileFormatError(
            f"{path}: {len(data)} bytes, expected 8 + 4 * {rows} * {cols} = {need} for a "
            f"{rows} x {cols} float32 matrix; {_REEXPORT}",
            path=str(path),
        )
    m = np.frombuffer(data, dtype="<f4", count=rows * cols, offset=8).astype(np.float64)
    m = m.reshape(rows, cols)
    bad = ~np.isfinite(m) | (m < 0) | (m != np.round(m))
    if bad.any():
        o, a = (int(i) for i in np.argwhere(bad)[0])
        raise FileFormatError(
            f"{path}: row {o} (orientation), column {a} (affordance {a + 1}): count {m[o, a]} is "
            f"not a non-negative whole number; {_REEXPORT}",
            path=str(path),
        )
    return m.astype(np.int64)


def directory_name(affordance: str) -> str:
    """Return the legacy ``Directory`` column of an affordance (``Place`` -> ``Placing``).

    The four affordances of the paper use the published spelling; others get a gerund by the
    plain rule (drop a final ``e``, add ``ing``). The column is never read back (§4).
    """
    if affordance in _DIRECTORIES:
        return _DIRECTORIES[affordance]
    stem = affordance
    if affordance.endswith("e") and not affordance.endswith("ee"):
        stem = affordance[:-1]
    return f"{stem}ing"


def format_affordance_csv(names: list[tuple[str, str]]) -> bytes:
    """Format ``tmp<id>.csv``.

    Parameters
    ----------
    names : list of (str, str)
        ``(affordance, object)`` in affordance-id order.

    Returns
    -------
    data : bytes
        Header and one ``Directory,Affordance,Object`` row per affordance.

    Raises
    ------
    ConfigError
        If a name is empty or holds a comma, a quote or a line break (the format has no quoting).
    """
    rows = [CSV_HEADER]
    for a, (aff, obj) in enumerate(names):
        for text in (aff, obj):
            if not text or any(c in text for c in ',"\r\n'):
                raise ConfigError(
                    f"affordance {a} ({aff}-{obj}): name {text!r} is empty or holds a comma, "
                    "quote or line break, which the legacy csv cannot store; rename it"
                )
        rows.append(f"{directory_name(aff)},{aff},{obj}")
    return ("\n".join(rows) + "\n").encode("utf-8")


def read_affordance_csv(path: Path) -> list[tuple[str, str]]:
    """Read ``tmp<id>.csv``.

    Parameters
    ----------
    path : pathlib.Path
        The existing file.

    Returns
    -------
    names : list of (str, str)
        ``(affordance, object)`` of each data row, in file order (affordance ids 1, 2, ...).

    Raises
    ------
    FileFormatError
        Not UTF-8 text, a wrong header, or a row without three non-empty columns.
    """
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as err:
        raise FileFormatError(
            f"{path}: not UTF-8 text ({err}); {_REEXPORT}", path=str(path)
        ) from err
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines or [c.strip() for c in lines[0].split(",")] != CSV_HEADER.split(","):
        found = lines[0] if lines else "an empty file"
        raise FileFormatError(
            f"{path}: line 1: expected the header {CSV_HEADER!r}, found {found!r}; {_REEXPORT}",
            path=str(path),
        )
    names = []
    for k, line in enumerate(lines[1:]):
        cols = [c.strip() for c in line.split(",")]
        if len(cols) != 3 or not cols[1] or not cols[2]:
            raise FileFormatError(
                f"{path}: row {k} (line {k + 2}): expected 'Directory,Affordance,Object', found "
                f"{line!r}; {_REEXPORT}",
                path=str(path),
            )
        names.append((cols[1], cols[2]))
    return names
