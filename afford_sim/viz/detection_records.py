"""Detections as the viz layer sees them: checked records, display names, colours, verdicts.

Pure numpy and stdlib (no rerun): :mod:`afford_sim.viz.rerun_log` turns these into archetypes.
Detections come either as :class:`~afford_sim.descriptors.detection.Detection` objects or as
the dicts of a detections file (:mod:`afford_sim.io.project.detections`, schema in the README).
"""

from __future__ import annotations

import colorsys
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeAlias

import numpy as np
from numpy.typing import NDArray

from afford_sim._checks import check_shape
from afford_sim._typing import Pose, Vector3
from afford_sim.descriptors.detection import Detection
from afford_sim.errors import ConfigError

__all__ = [
    "STABLE_COLOR",
    "UNKNOWN_COLOR",
    "UNSTABLE_COLOR",
    "DetectionLike",
    "DetectionRecord",
    "VerdictsLike",
    "affordance_color",
    "as_records",
    "as_verdicts",
    "class_ids",
    "display_name",
    "verdict_color",
]

DetectionLike: TypeAlias = Detection | Mapping[str, Any]
"""A :class:`Detection` or one dict of a detections file's ``"detections"`` list."""
VerdictsLike: TypeAlias = Sequence[Any] | Mapping[int, Any]
"""Verdicts in detection order, or by detection index; each a verdict string (``"stable"``,
...), a verdicts-file entry (a dict with ``"verdict"`` and optionally ``"index"``), an object with
a ``verdict`` attribute (:class:`~afford_sim.validation.result.PoseValidation`) or None."""

STABLE_COLOR = (40, 180, 70)
"""RGB of an object whose pose validated as stable."""
UNSTABLE_COLOR = (220, 50, 40)
"""RGB of an object with any other verdict."""
UNKNOWN_COLOR = (150, 150, 150)
"""RGB of an object without a verdict."""

_REQUIRED_KEYS = ("affordance", "point", "score")
"""Keys every detection dict must have (besides a pose)."""
_POSE_KEYS = ("pose", "T_world_object")
"""Accepted names of the (4, 4) pose: the file's ``pose`` or the dataclass field name."""


@dataclass(frozen=True)
class DetectionRecord:
    """One detection, checked.

    Attributes
    ----------
    index : int
        Position in the detections list.
    affordance : str
        Affordance name (``"Place"``).
    object_name : str
        Query object name (``"bowl"``; empty if unknown).
    name : str
        Display name, ``"<affordance>-<object>"`` (``"Place-bowl"``), or the affordance alone
        when it already ends with the object name or there is none.
    point : (3,) float64
        Test point, world frame, metres.
    score : float
        Score in [0, 1].
    orientation : int
        Orientation index (-1 if absent).
    yaw_rad : float
        Yaw about +z, radians (NaN if absent).
    T_world_object : (4, 4) float64
        Pose of the query object.
    """

    index: int
    affordance: str
    object_name: str
    name: str
    point: Vector3
    score: float
    orientation: int
    yaw_rad: float
    T_world_object: Pose


def display_name(affordance: str, object_name: str) -> str:
    """Name an affordance for labels and entity paths: ``"Place"``, ``"bowl"`` -> ``"Place-bowl"``.

    Parameters
    ----------
    affordance : str
        Affordance name.
    object_name : str
        Query object name, possibly empty.

    Returns
    -------
    name : str
        ``affordance-object``, or ``affordance`` alone when the object is empty or already its
        suffix.
    """
    if not object_name or affordance.endswith(f"-{object_name}"):
        return affordance
    return f"{affordance}-{object_name}"


def _from_mapping(i: int, d: Mapping[str, Any]) -> DetectionRecord:
    missing = [k for k in _REQUIRED_KEYS if k not in d]
    pose_key = next((k for k in _POSE_KEYS if k in d), "")
    if not pose_key:
        missing.append("pose")
    if missing:
        raise ConfigError(
            f"detections[{i}]: missing key(s) {missing}; expected a detections-file entry with "
            f"'affordance', 'object', 'point', 'orientation', 'yaw', 'score' and 'pose' (4x4), "
            f"found keys {sorted(d)}; pass the output of `afford-sim detect` or Detection objects"
        )
    point = check_shape(d["point"], (3,), f"detections[{i}]['point']")
    pose = check_shape(d[pose_key], (4, 4), f"detections[{i}]['{pose_key}']")
    try:
        score = float(d["score"])
    except (TypeError, ValueError) as err:
        raise ConfigError(
            f"detections[{i}]['score']: expected a number, found {d['score']!r}"
        ) from err
    affordance = str(d["affordance"])
    object_name = str(d.get("object", d.get("object_name", "")) or "")
    return DetectionRecord(
        index=i,
        affordance=affordance,
        object_name=object_name,
        name=display_name(affordance, object_name),
        point=point,
        score=score,
        orientation=int(d.get("orientation", -1)),
        yaw_rad=float(d.get("yaw", d.get("yaw_rad", np.nan))),
        T_world_object=pose,
    )


def as_records(detections: Sequence[DetectionLike]) -> list[DetectionRecord]:
    """Check detections and turn them into records.

    Parameters
    ----------
    detections : sequence of Detection or dict
        Detections (objects or detections-file dicts), in their stored order.

    Returns
    -------
    records : list of DetectionRecord
        One per detection, same order.

    Raises
    ------
    ConfigError
        A dict lacks a required key, or an entry is neither a Detection nor a dict; the message
        names the detection index.
    ShapeError
        A point is not (3,) or a pose not (4, 4) (or not finite); the name says which detection.
    """
    if isinstance(detections, Mapping):
        raise ConfigError(
            "detections: expected a list of detections, found a mapping; pass "
            "doc['detections'] of a detections file, not the whole document"
        )
    fast = _records_of_detections(detections)
    if fast is not None:
        return fast
    records = []
    for i, d in enumerate(detections):
        if isinstance(d, Detection):
            d = {
                "affordance": d.affordance, "object": d.object_name, "point": d.point,
                "score": d.score, "orientation": d.orientation, "yaw": d.yaw_rad,
                "pose": d.T_world_object,
            }  # fmt: skip
        elif not isinstance(d, Mapping):
            raise ConfigError(
                f"detections[{i}]: expected a Detection or a detections-file dict, found "
                f"{type(d).__name__}"
            )
        records.append(_from_mapping(i, d))
    return records


def _records_of_detections(detections: Sequence[Any]) -> list[DetectionRecord] | None:
    """:func:`as_records` of Detection objects, their points and poses checked at once.

    ``None`` when an entry is not a Detection or a point or pose is off (not (3,) or (4, 4),
    or not finite): the item-by-item path then names the culprit. The per-item checks cost the
    demo 0.41 s for 10k detections (cProfile).
    """
    if not all(isinstance(d, Detection) for d in detections):
        return None
    try:
        points = np.array([d.point for d in detections], dtype=np.float64).reshape(-1, 3)
        poses = np.array([d.T_world_object for d in detections], dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if len(points) != len(detections) or poses.shape != (len(detections), 4, 4):
        return None
    if not (np.isfinite(points).all() and np.isfinite(poses).all()):
        return None
    records = []
    for i, d in enumerate(detections):
        affordance, obj = str(d.affordance), str(d.object_name or "")
        records.append(DetectionRecord(
            index=i, affordance=affordance, object_name=obj, name=display_name(affordance, obj),
            point=points[i], score=float(d.score), orientation=int(d.orientation),
            yaw_rad=float(d.yaw_rad), T_world_object=poses[i],
        ))  # fmt: skip
    return records


def _verdict_of(i: int, value: Any) -> str | None:
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, Mapping):
        return None if value.get("verdict") is None else str(value["verdict"])
    verdict = getattr(value, "verdict", None)
    if verdict is None:
        raise ConfigError(
            f"verdicts[{i}]: expected a verdict string, a verdicts-file entry or a "
            f"PoseValidation, found {type(value).__name__}"
        )
    return str(verdict)


def as_verdicts(verdicts: VerdictsLike | None, n_detections: int) -> list[str | None]:
    """Align verdicts with detections.

    Parameters
    ----------
    verdicts : sequence or mapping, optional
        See :data:`VerdictsLike`. A sequence of verdicts-file entries is placed by their
        ``"index"``; any other sequence must have one entry per detection.
    n_detections : int
        Number of detections.

    Returns
    -------
    verdicts : list of (str or None)
        ``n_detections`` verdicts, None where there is none.

    Raises
    ------
    ConfigError
        A sequence of the wrong length, an index out of range, or an entry of unknown type.
    """
    out: list[str | None] = [None] * n_detections
    if verdicts is None:
        return out
    if isinstance(verdicts, Mapping):
        items = [(int(k), v) for k, v in verdicts.items()]
    elif all(isinstance(v, Mapping) and "index" in v for v in verdicts) and len(verdicts):
        items = [(int(v["index"]), v) for v in verdicts]
    else:
        if len(verdicts) != n_detections:
            raise ConfigError(
                f"verdicts: expected one per detection ({n_detections}), found {len(verdicts)}; "
                "pass verdicts in detection order, or a mapping from detection index to verdict"
            )
        items = list(enumerate(verdicts))
    for i, value in items:
        if not 0 <= i < n_detections:
            raise ConfigError(
                f"verdicts: detection index {i} is out of range for {n_detections} detections; "
                "pass the verdicts of these detections"
            )
        out[i] = _verdict_of(i, value)
    return out


def affordance_color(name: str) -> tuple[int, int, int]:
    """Pick a colour that depends on the name only (stable across runs, processes, machines).

    Parameters
    ----------
    name : str
        Affordance display name.

    Returns
    -------
    rgb : tuple of 3 int
        Colour in 0..255, bright and saturated; hue from the CRC-32 of the name.
    """
    hue = zlib.crc32(name.encode("utf-8")) / 2**32
    r, g, b = colorsys.hsv_to_rgb(hue, 0.8, 0.95)
    return round(r * 255), round(g * 255), round(b * 255)


def verdict_color(verdict: str | None) -> tuple[int, int, int]:
    """Colour of an object by its physics verdict.

    Parameters
    ----------
    verdict : str or None
        ``"stable"``, another verdict, or None.

    Returns
    -------
    rgb : tuple of 3 int
        Green for stable, red for any other verdict, grey for none.
    """
    if verdict is None:
        return UNKNOWN_COLOR
    return STABLE_COLOR if verdict == "stable" else UNSTABLE_COLOR


def class_ids(names: Sequence[str]) -> tuple[list[str], NDArray[np.uint16]]:
    """Assign rerun class ids 1..k to the distinct names, in sorted order.

    Parameters
    ----------
    names : sequence of str
        One name per detection.

    Returns
    -------
    classes : list of str
        Sorted distinct names; class id ``j + 1`` is ``classes[j]``.
    ids : (n,) uint16
        Class id of each name.
    """
    classes = sorted(set(names))
    if len(classes) >= 2**16 - 1:
        raise ConfigError(f"detections: at most 65534 distinct affordances, found {len(classes)}")
    lookup = {c: j + 1 for j, c in enumerate(classes)}
    return classes, np.array([lookup[n] for n in names], dtype=np.uint16)
