"""The consistency rules of the legacy multi-affordance descriptor (``it-method.md`` §6).

Each check raises :class:`~afford_sim.errors.FileFormatError` naming the file, the row (and its
line) and the rule of the first violation:

- row counts agree across files: ``8 C`` rows in the centroid and members files, ``8 E`` in the
  extra, points, vectors and vdata files;
- ``members`` holds prefix sums: ``s_0 = 0``, ``s_(j+1) = s_j + n_j``, ``s + n`` within ``8 E``, and
  every entry belongs to one cell;
- ``extra`` holds whole numbers: affordance ids in ``1..n_aff``, orientations in ``0..7``;
- every entry of a cell of block ``o`` has ``extra.y = o``;
- ``vdata.x = |vectors|`` (to float32 tolerance);
- entry counts per (affordance, orientation) equal ``point_count<id>.dat``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from afford_sim.errors import FileFormatError
from afford_sim.io.legacy._text import LegacyTable

__all__ = [
    "FLOAT32_WHOLE_MAX",
    "N_BLOCKS",
    "LegacyTolerance",
    "check_blocks",
    "check_members",
    "check_point_count",
    "check_row_counts",
    "check_vdata",
    "rule_error",
    "whole_column",
]

N_BLOCKS = 8
"""Orientation blocks of the format (the ``_8`` of the file names)."""
FLOAT32_WHOLE_MAX = 2**24
"""Largest row index or count the float32 tables store exactly (beyond it whole numbers skip)."""


@dataclass(frozen=True)
class LegacyTolerance:
    """Tolerances of the legacy consistency checks.

    Attributes
    ----------
    norm_rtol : float
        Relative tolerance of ``vdata.x = |vectors|`` (float32 storage gives about 1e-7).
    norm_atol_m : float
        Absolute tolerance of the same rule, metres (10 printed decimals give 1e-10).
    """

    norm_rtol: float = 1e-5
    norm_atol_m: float = 1e-8


def rule_error(path: Path, where: str, what: str, rule: str) -> FileFormatError:
    """Return the error of a broken rule: file, where (row or count), what was found, rule."""
    return FileFormatError(
        f"{path}: {where}: {what} (rule: {rule}); the legacy descriptor files are corrupt or do "
        "not belong together: export or download them again",
        path=str(path),
    )


def whole_column(
    table: LegacyTable, col: int, lo: int, hi: int | None, name: str
) -> NDArray[np.int64]:
    """Return column ``col`` as integers in ``[lo, hi]``, or raise at the first bad row.

    ``hi`` None means :data:`FLOAT32_WHOLE_MAX`, the largest whole number float32 holds exactly,
    so that a value like ``1e30`` is refused instead of wrapping when cast to int64.
    """
    v = table.values[:, col]
    top = FLOAT32_WHOLE_MAX if hi is None else hi
    bad = (v != np.round(v)) | (v < lo) | (v > top)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        span = f"{lo}..{top}"
        raise table.fail(row, f"{name} = {v[row]!r}, expected a whole number in {span}")
    return v.astype(np.int64)


def check_row_counts(tables: dict[str, LegacyTable]) -> tuple[int, int]:
    """Check that row counts agree and split into 8 blocks; return ``(8 C, 8 E)``."""
    for group, ref_name in (
        (("centroids", "members"), "centroids"),
        (("extra", "points", "vectors", "vdata"), "extra"),
    ):
        ref = tables[ref_name]
        for name in group:
            t = tables[name]
            if len(t) != len(ref):
                raise rule_error(
                    t.path,
                    "row count",
                    f"{len(t)} rows, but {ref.path.name} has {len(ref)}",
                    f"the {' / '.join(group)} files have the same number of rows",
                )
            if len(t) % N_BLOCKS:
                raise rule_error(
                    t.path,
                    "row count",
                    f"{len(t)} rows do not split into {N_BLOCKS} orientation blocks",
                    "8 C rows in the cell files, 8 E rows in the entry files",
                )
    return len(tables["centroids"]), len(tables["extra"])


def check_members(
    members: LegacyTable, n_entries: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Check the prefix sums of ``members``; return the cells' ``(counts, starts)``."""
    counts = whole_column(members, 0, 0, None, "n (entries of the cell)")
    starts = whole_column(members, 1, 0, None, "s (first entry row)")
    expected = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    bad = np.flatnonzero(starts != expected)
    if len(bad):
        j = int(bad[0])
        raise rule_error(
            members.path,
            members.where(j),
            f"s = {starts[j]}, expected {expected[j]}",
            "s is the exclusive prefix sum of n: s_0 = 0, s_(j+1) = s_j + n_j",
        )
    over = np.flatnonzero(starts + counts > n_entries)
    if len(over):
        j = int(over[0])
        raise rule_error(
            members.path,
            members.where(j),
            f"entries [{starts[j]}, {starts[j] + counts[j]}) run past the {n_entries} entry rows",
            "s + n within the 8 E rows of the entry files",
        )
    if len(counts) and int(counts.sum()) != n_entries:
        j = len(counts) - 1
        raise rule_error(
            members.path,
            members.where(j),
            f"the cells hold {int(counts.sum())} entries, the entry files have {n_entries} rows",
            "every entry row belongs to exactly one cell",
        )
    return counts, starts


def check_blocks(
    extra: LegacyTable, orientations: NDArray[np.int64], counts: NDArray[np.int64]
) -> None:
    """Check that every entry of a cell of block ``o`` has ``extra.y = o``."""
    n_c = len(counts) // N_BLOCKS
    cells = np.repeat(np.arange(len(counts)), counts)
    block = cells // max(n_c, 1)
    bad = np.flatnonzero(orientations != block)
    if len(bad):
        e = int(bad[0])
        raise rule_error(
            extra.path,
            extra.where(e),
            f"extra.y = {orientations[e]}, but the entry belongs to cell {cells[e]} of block "
            f"{block[e]}",
            "every entry of a cell of block o has extra.y = o",
        )


def check_vdata(vdata: LegacyTable, vectors: LegacyTable, tol: LegacyTolerance) -> None:
    """Check ``vdata.x = |vectors|`` row by row."""
    norms = np.linalg.norm(vectors.values, axis=1)
    stored = vdata.values[:, 0]
    bad = np.flatnonzero(np.abs(stored - norms) > tol.norm_atol_m + tol.norm_rtol * norms)
    if len(bad):
        e = int(bad[0])
        raise rule_error(
            vdata.path,
            vdata.where(e),
            f"vdata.x = {stored[e]:.10f}, but |v| of {vectors.path.name} row {e} is "
            f"{norms[e]:.10f}",
            "vdata.x = |vectors|",
        )


def check_point_count(
    path: Path, stored: NDArray[np.int64], direct: NDArray[np.int64], names: list[tuple[str, str]]
) -> None:
    """Check the stored ``point_count`` matrix against the counts of the entry files."""
    bad = np.argwhere(stored != direct)
    if len(bad):
        o, a = (int(i) for i in bad[0])
        raise rule_error(
            path,
            f"row {o} (orientation {o}), column {a} (affordance {a + 1}, "
            f"{names[a][0]}-{names[a][1]})",
            f"point_count gives {stored[o, a]} entries, the entry files hold {direct[o, a]}",
            "entry counts per (affordance, orientation) equal point_count",
        )
