"""Logging detections: coloured labelled points, score plots, the table and object poses.

Entity paths and timelines are listed in :mod:`afford_sim.viz.blueprint`; every function takes an
explicit recording, None making it a no-op that only checks its input.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.viz._rerun import rr
from afford_sim.viz.blueprint import DETECTION_TIMELINE, DETECTIONS, SCORES, SUMMARY, TABLE
from afford_sim.viz.conversions import mesh3d, quat_xyzw
from afford_sim.viz.detection_records import (
    DetectionLike,
    DetectionRecord,
    VerdictsLike,
    affordance_color,
    as_records,
    as_verdicts,
    class_ids,
    verdict_color,
)

__all__ = [
    "DETECTION_RADIUS_M",
    "find_mesh",
    "log_detections",
    "log_object_poses",
    "log_poses",
    "log_records",
]

log = logging.getLogger(__name__)

DETECTION_RADIUS_M = 0.01
"""Radius of a detection point, metres."""


def _log_table(
    recording: rr.RecordingStream, records: Sequence[DetectionRecord], verdicts: list[str | None]
) -> None:
    index = [rr.TimeColumn(DETECTION_TIMELINE, sequence=[r.index for r in records])]
    points = np.array([r.point for r in records])
    columns: dict[str, Any] = {
        "affordance": [r.affordance for r in records],
        "object": [r.object_name for r in records],
        "score": np.array([r.score for r in records]),
        "x_m": points[:, 0], "y_m": points[:, 1], "z_m": points[:, 2],
        "orientation": np.array([r.orientation for r in records], dtype=np.int64),
        "yaw_rad": np.array([r.yaw_rad for r in records]),
    }  # fmt: skip
    if any(v is not None for v in verdicts):
        columns["verdict"] = [v if v is not None else "-" for v in verdicts]
    recording.send_columns(TABLE, indexes=index, columns=rr.AnyValues.columns(**columns))


def _summary_markdown(records: Sequence[DetectionRecord], verdicts: list[str | None]) -> str:
    rows: dict[str, list[float]] = {}
    stable: dict[str, int] = {}
    checked: dict[str, int] = {}
    for r, v in zip(records, verdicts, strict=True):
        rows.setdefault(r.name, []).append(r.score)
        checked[r.name] = checked.get(r.name, 0) + (v is not None)
        stable[r.name] = stable.get(r.name, 0) + (v == "stable")
    lines = [
        f"**{len(records)} detections, {len(rows)} affordances**",
        "",
        "| affordance | detections | best score | validated | stable |",
        "|---|---:|---:|---:|---:|",
    ]
    for name in sorted(rows, key=lambda k: (-max(rows[k]), k)):
        lines.append(
            f"| {name} | {len(rows[name])} | {max(rows[name]):.3f} | {checked[name]} | "
            f"{stable[name]} |"
        )
    return "\n".join(lines) + "\n"


def log_detections(
    recording: rr.RecordingStream | None,
    detections: Sequence[DetectionLike],
    *,
    entity: str = DETECTIONS,
    verdicts: VerdictsLike | None = None,
) -> list[DetectionRecord]:
    """Log detection points, labels, per-affordance score plots, the table and a summary.

    Points are coloured by affordance (a colour fixed by the name, see
    :func:`~afford_sim.viz.detection_records.affordance_color`) and carry class ids of an
    ``AnnotationContext`` logged on ``entity``, so the viewer shows affordance names; labels
    read ``"Place-bowl 0.83"``. Each score also goes to ``scores/<affordance>`` and each
    detection is a row of ``detections_table``, both on the ``detection`` sequence timeline
    (the detection's index); ``detections_summary`` holds a markdown table per affordance.

    Parameters
    ----------
    recording : rerun.RecordingStream or None
        Target recording; None only checks the input.
    detections : sequence of Detection or dict
        Detections, or the ``"detections"`` list of a detections file.
    entity : str
        Entity path of the detection points.
    verdicts : sequence or mapping, optional
        Physics verdicts (see :data:`~afford_sim.viz.detection_records.VerdictsLike`); adds
        a ``verdict`` column and the validated / stable counts.

    Returns
    -------
    records : list of DetectionRecord
        The checked detections.

    Raises
    ------
    ConfigError
        A detection lacks a key, or the verdicts do not match; the message names the index.
    ShapeError
        A point is not (3,) or a pose not (4, 4).
    """
    records = as_records(detections)
    verdict_list = as_verdicts(verdicts, len(records))
    if recording is not None and records:
        log_records(recording, records, verdict_list, entity)
    return records


def log_records(
    recording: rr.RecordingStream,
    records: Sequence[DetectionRecord],
    verdicts: list[str | None],
    entity: str,
) -> None:
    """Log checked records (see :func:`log_detections`); ``verdicts`` has one entry per record."""
    names = [r.name for r in records]
    classes, ids = class_ids(names)
    colour = {c: affordance_color(c) for c in classes}
    by_class: dict[str, list[DetectionRecord]] = {c: [] for c in classes}
    for r in records:
        by_class[r.name].append(r)
    recording.log(
        entity,
        rr.AnnotationContext(
            [
                rr.ClassDescription(
                    info=rr.AnnotationInfo(id=j + 1, label=c, color=affordance_color(c))
                )
                for j, c in enumerate(classes)
            ]
        ),
        static=True,
    )
    recording.log(
        entity,
        rr.Points3D(
            np.array([r.point for r in records]),
            class_ids=ids,
            colors=np.array([colour[n] for n in names], dtype=np.uint8),
            labels=[f"{r.name} {r.score:.2f}" for r in records],
            radii=DETECTION_RADIUS_M,
        ),
        static=True,
    )
    for c in classes:
        sel = by_class[c]
        path = f"{SCORES}/{rr.escape_entity_path_part(c)}"
        recording.log(
            path,
            rr.SeriesPoints(colors=[colour[c]], names=[c], markers=["circle"]),
            static=True,
        )
        recording.send_columns(
            path,
            indexes=[rr.TimeColumn(DETECTION_TIMELINE, sequence=[r.index for r in sel])],
            columns=rr.Scalars.columns(scalars=np.array([r.score for r in sel])),
        )
    _log_table(recording, records, verdicts)
    recording.log(
        SUMMARY,
        rr.TextDocument(_summary_markdown(records, verdicts), media_type="text/markdown"),
        static=True,
    )


def find_mesh(meshes: Mapping[str, TriangleMesh], record: DetectionRecord) -> TriangleMesh | None:
    """Mesh of a detection's object: by display name (``"Place-bowl"``), else object name."""
    mesh = meshes.get(record.name)
    return meshes.get(record.object_name) if mesh is None else mesh


def log_object_poses(
    recording: rr.RecordingStream | None,
    detections: Sequence[DetectionLike],
    meshes: Mapping[str, TriangleMesh],
    *,
    verdicts: VerdictsLike | None = None,
    entity: str = DETECTIONS,
) -> int:
    """Log each detection's query object at its predicted pose (static).

    Detection ``i`` becomes ``<entity>/<i>/<affordance>`` with a ``Transform3D`` (translation
    and ``xyzw`` quaternion of ``T_world_object``) and the object's ``Mesh3D`` in its own frame,
    with vertex normals, green if the verdict is ``"stable"``, red for any other verdict and grey
    without one.

    Parameters
    ----------
    recording : rerun.RecordingStream or None
        Target recording; None only checks the input.
    detections : sequence of Detection or dict
        Detections, in order.
    meshes : mapping of str to TriangleMesh
        Query-object meshes in the object frame, metres, keyed by display name
        (``"Place-bowl"``) or object name (``"bowl"``). A detection without a mesh gets only its
        transform (and a log warning).
    verdicts : sequence or mapping, optional
        Physics verdicts (see :data:`~afford_sim.viz.detection_records.VerdictsLike`).
    entity : str
        Parent entity path.

    Returns
    -------
    n_meshes : int
        Number of meshes logged.

    Raises
    ------
    ConfigError
        A detection lacks a key, or the verdicts do not match; the message names the index.
    ShapeError
        A point is not (3,) or a pose not (4, 4).
    """
    records = as_records(detections)
    verdict_list = as_verdicts(verdicts, len(records))
    if recording is None:
        return 0
    return log_poses(recording, records, verdict_list, meshes, entity)


def log_poses(
    recording: rr.RecordingStream,
    records: Sequence[DetectionRecord],
    verdicts: Sequence[str | None],
    meshes: Mapping[str, TriangleMesh],
    entity: str,
) -> int:
    """Log checked records' objects (see :func:`log_object_poses`); returns meshes logged."""
    n_meshes = 0
    missing: set[str] = set()
    for r, verdict in zip(records, verdicts, strict=True):
        path = f"{entity}/{r.index}/{rr.escape_entity_path_part(r.name)}"
        T = r.T_world_object
        recording.log(
            path,
            rr.Transform3D(translation=T[:3, 3], quaternion=rr.Quaternion(xyzw=quat_xyzw(T))),
            static=True,
        )
        mesh = find_mesh(meshes, r)
        if mesh is None:
            missing.add(r.name)
            continue
        recording.log(path, mesh3d(mesh, verdict_color(verdict)), static=True)
        n_meshes += 1
    if missing:
        log.warning("rerun: no mesh for %s; logged their poses only", sorted(missing))
    return n_meshes
