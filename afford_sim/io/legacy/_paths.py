"""File names of one legacy descriptor (``shared/docs/it-method.md`` §6), and finding them.

A descriptor with id ``N`` is eight files in one folder, plus our optional sidecar; the table
of what each holds is in :mod:`afford_sim.io.legacy.descriptor`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, fields
from pathlib import Path

from afford_sim.errors import ConfigError
from afford_sim.io._files import PathLike

__all__ = ["LegacyPaths", "find_legacy_ids", "legacy_paths"]

_NAME = re.compile(r"^New(\d+)_Approx_descriptor_8\.pcd$")


@dataclass(frozen=True)
class LegacyPaths:
    """The files of one legacy descriptor.

    Attributes
    ----------
    centroids, members, extra, points, vectors, vdata : pathlib.Path
        The six ASCII PCD tables.
    point_count : pathlib.Path
        ``point_count<id>.dat``.
    csv : pathlib.Path
        ``tmp<id>.csv``.
    sidecar : pathlib.Path
        Our ``_poses.json`` (optional on import).
    """

    centroids: Path
    members: Path
    extra: Path
    points: Path
    vectors: Path
    vdata: Path
    point_count: Path
    csv: Path
    sidecar: Path

    def required(self) -> tuple[Path, ...]:
        """Return the eight files of the published format (all but the sidecar)."""
        return self.all()[:-1]

    def all(self) -> tuple[Path, ...]:
        """Return every file, the sidecar last."""
        return tuple(getattr(self, f.name) for f in fields(self))


def legacy_paths(folder: PathLike, descriptor_id: int) -> LegacyPaths:
    """Return the file names of legacy descriptor ``descriptor_id`` in ``folder``.

    Parameters
    ----------
    folder : str or os.PathLike
        Folder of the descriptor files.
    descriptor_id : int
        Non-negative descriptor id (the authors publish 992).

    Returns
    -------
    paths : LegacyPaths
        The nine paths (they need not exist).

    Raises
    ------
    ConfigError
        If the id is not a non-negative integer.
    """
    try:
        ok = int(descriptor_id) == descriptor_id and descriptor_id >= 0
    except (TypeError, ValueError, OverflowError):  # None, "abc", nan, inf
        ok = False
    if not ok:
        raise ConfigError(
            f"descriptor id: expected a non-negative integer, found {descriptor_id!r}; pass the "
            "N of New<N>_Approx_descriptor_8.pcd"
        )
    d = Path(folder)
    base = f"New{int(descriptor_id)}_Approx_descriptor_8"
    return LegacyPaths(
        centroids=d / f"{base}.pcd",
        members=d / f"{base}_members.pcd",
        extra=d / f"{base}_extra.pcd",
        points=d / f"{base}_points.pcd",
        vectors=d / f"{base}_vectors.pcd",
        vdata=d / f"{base}_vdata.pcd",
        point_count=d / f"point_count{int(descriptor_id)}.dat",
        csv=d / f"tmp{int(descriptor_id)}.csv",
        sidecar=d / f"{base}_poses.json",
    )


def find_legacy_ids(folder: PathLike) -> list[int]:
    """Return the ids of the legacy descriptors in ``folder`` (by their centroid file), sorted."""
    d = Path(folder)
    if not d.is_dir():
        return []
    ids = (_NAME.match(p.name) for p in d.iterdir())
    return sorted(int(m.group(1)) for m in ids if m)
