"""Detections-file entries parsed into the pipeline's check requests (``afford-sim validate``).

Each entry of a detections file (schema in :mod:`afford_sim.io.project.detections`) names an
affordance, a 4 x 4 row-major ``T_world_object`` and an object: a library name, or an
``"object_mesh": PATH`` (relative to the detections file) with an optional ``"density_kg_m3"``;
a Fill may carry its own ``"source": [x, y, z]``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from afford_sim.errors import AffordSimError, FileFormatError, InputFileError

if TYPE_CHECKING:
    from afford_sim.geometry.mesh import TriangleMesh
    from afford_sim.pipeline.verify import CheckRequest

__all__ = ["MAX_DENSITY_KG_M3", "check_requests", "entry_fields"]

MAX_DENSITY_KG_M3 = 25_000.0
"""Largest density a detection may give its object, kg/m^3 (osmium is 22,600)."""


def _read_mesh(path: Path, what: str) -> TriangleMesh:
    from afford_sim.geometry.mesh import TriangleMesh
    from afford_sim.io import read_geometry

    geometry = read_geometry(path)
    if not isinstance(geometry, TriangleMesh):
        raise InputFileError(
            f"{path}: {what} holds a point cloud; pass a closed triangle mesh",
            path=str(path),
        )
    return geometry


# -- detections --------------------------------------------------------------------------------


def entry_fields(
    entry: object, base: Path
) -> tuple[str, str, np.ndarray, Path | None, float | None]:
    """(affordance, object label, pose, mesh path, density) of one detection; FileFormatError."""
    if not isinstance(entry, dict):
        raise FileFormatError(f"expected a JSON object, found {type(entry).__name__}")
    missing = [k for k in ("affordance", "pose") if k not in entry]
    if "object" not in entry and "object_mesh" not in entry:
        missing.append("object or object_mesh")
    if missing:
        raise FileFormatError(
            f"missing {', '.join(missing)}; each detection needs affordance, pose (4x4 "
            "row-major T_world_object) and object (a library name) or object_mesh (a path)"
        )
    affordance = entry["affordance"]
    if not isinstance(affordance, str):
        raise FileFormatError(f"affordance: expected a string, found {affordance!r}")
    mesh_path: Path | None = None
    if "object_mesh" in entry:
        raw = entry["object_mesh"]
        if not isinstance(raw, str) or not raw:
            raise FileFormatError(f"object_mesh: expected a file path, found {raw!r}")
        mesh_path = Path(raw) if Path(raw).is_absolute() else base / raw
        label = str(entry.get("object", raw))
    else:
        label = entry["object"]
        if not isinstance(label, str):
            raise FileFormatError(f"object: expected a library object name, found {label!r}")
    density = entry.get("density_kg_m3")
    if density is not None and (
        isinstance(density, bool)
        or not isinstance(density, int | float)
        or not 0.0 < float(density) <= MAX_DENSITY_KG_M3
    ):
        raise FileFormatError(
            f"density_kg_m3: expected a number in (0, {MAX_DENSITY_KG_M3:g}] kg/m^3, found "
            f"{density!r}; give the object's density (water is 1000) or leave it out"
        )
    pose = entry["pose"]
    try:
        pose = np.array(pose, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise FileFormatError(
            f"pose: expected a 4x4 list of numbers (row-major T_world_object), found {pose!r}"
        ) from err
    return affordance, label, pose, mesh_path, None if density is None else float(density)


def check_requests(entries: list[Any], base: Path) -> Iterator[CheckRequest]:
    """Yield one check request per entry, in order, reading each object mesh file once.

    Raises
    ------
    AffordSimError
        Of the type of the problem, naming the entry's index, when the entry is reached (so
        the verdicts of the entries before it are computed and kept).
    """
    from afford_sim.pipeline.verify import CheckRequest, retyped

    meshes: dict[Path, TriangleMesh] = {}
    for i, entry in enumerate(entries):
        label = "?"
        try:
            affordance, label, pose, mesh_path, density = entry_fields(entry, base)
            mesh = None
            if mesh_path is not None:
                if mesh_path not in meshes:
                    meshes[mesh_path] = _read_mesh(mesh_path, "object_mesh")
                mesh = meshes[mesh_path]
        except AffordSimError as err:
            raise retyped(err, f"detection {i} ({label}): {err}") from err
        source = entry.get("source") if isinstance(entry, dict) else None
        yield CheckRequest(affordance, label, pose, object_mesh=mesh,
                           mesh_key=None if mesh_path is None else str(mesh_path),
                           density_kg_m3=density, source=source)  # fmt: skip
