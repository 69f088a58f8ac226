"""Reading one catalogue table's fields: typed readers whose errors name the entry and field.

Used by :mod:`afford_sim.descriptors.catalogue` (which re-exports the placement classes). Each
reader takes the entry's ``label`` (``"'Place-bowl' (#12)"``) for its messages and raises
:class:`~afford_sim.errors.ConfigError` saying what was expected and what was found.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from afford_sim._checks import MAX_COORDINATE_M
from afford_sim._typing import Pose
from afford_sim.descriptors.tensor import TensorConfig
from afford_sim.errors import ConfigError
from afford_sim.geometry.rotations import rpy_matrix
from afford_sim.geometry.transforms import make_pose

__all__ = [
    "DEFAULT_LIFT_M",
    "MAX_CATALOGUE_NUMBER",
    "MAX_SAMPLE_POINTS",
    "AnchorPlacement",
    "Placement",
    "PosePlacement",
    "field_error",
    "read_count",
    "read_number",
    "read_placement",
    "read_string",
    "unknown_error",
]

DEFAULT_LIFT_M = TensorConfig().lift_m
"""Default lift of an anchor placement, metres (the authors' 3 mm)."""
MAX_CATALOGUE_NUMBER = MAX_COORDINATE_M
"""Largest magnitude of any catalogue number (metres, radians or a factor): 1e6, as for poses."""
MAX_SAMPLE_POINTS = 10_000_000
"""Most surface points an entry may ask for (the authors use 100 000 and 300 000)."""
_POSE_KEYS = frozenset({"anchor", "translation_m", "roll_rad", "pitch_rad", "yaw_rad"})
_ANCHOR_KEYS = frozenset({"anchor", "lift_m"})


@dataclass(frozen=True)
class AnchorPlacement:
    """The query's bottom-mid on a scene anchor, lifted along +z.

    Attributes
    ----------
    anchor : str
        Anchor name of the scene object (e.g. ``"table_top"``).
    lift_m : float
        Clearance between the anchor and the query's lowest point, metres (0.003).
    """

    anchor: str
    lift_m: float = DEFAULT_LIFT_M
    kind: Literal["anchor"] = field(default="anchor", init=False)


@dataclass(frozen=True)
class PosePlacement:
    """An explicit pose of the query object in the scene object's frame.

    Attributes
    ----------
    anchor : str
        Anchor name of the scene object; the descriptor's origin.
    translation_m : tuple of 3 float
        Translation of ``T_scene_object``, metres.
    roll_rad, pitch_rad, yaw_rad : float
        Rotation ``R_z(yaw) R_y(pitch) R_x(roll)`` of ``T_scene_object``, radians.
    """

    anchor: str
    translation_m: tuple[float, float, float]
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    kind: Literal["pose"] = field(default="pose", init=False)

    def T_scene_object(self) -> Pose:
        """(4, 4) float64 pose of the object in the scene frame (maps object to scene)."""
        rotation = rpy_matrix(self.roll_rad, self.pitch_rad, self.yaw_rad)
        return make_pose(rotation, np.asarray(self.translation_m, dtype=np.float64))


Placement = AnchorPlacement | PosePlacement


def field_error(label: str, key: str, text: str) -> ConfigError:
    """Return the error ``catalogue entry <label>, field <key>: <text>``."""
    return ConfigError(f"catalogue entry {label}, field {key!r}: {text}")


def _hint(name: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=3, cutoff=0.6)
    return f"did you mean {', '.join(repr(c) for c in close)}? " if close else ""


def unknown_error(
    label: str, key: str, kind: str, value: object, known: Sequence[str]
) -> ConfigError:
    """Return the error for an unknown name, with close matches and every valid name."""
    return field_error(
        label,
        key,
        f"unknown {kind} {value!r}: {_hint(str(value), known)}expected one of "
        f"{', '.join(sorted(known))}",
    )


def read_string(table: Mapping[str, Any], key: str, label: str) -> str:
    """Return the required non-empty string ``table[key]``."""
    if key not in table:
        raise field_error(
            label, key, "missing; every entry needs name, affordance, object, scene, placement"
        )
    value = table[key]
    if not isinstance(value, str) or not value:
        raise field_error(label, key, f"expected a non-empty string, found {value!r}")
    return value


def _show(value: object) -> str:
    """``repr`` of a value for a message, a huge integer shortened to its digit count."""
    if isinstance(value, int) and abs(value) > MAX_CATALOGUE_NUMBER:
        text = str(value)
        return f"{text[:12]}... ({len(text.lstrip('-'))} digits)" if len(text) > 20 else text
    return repr(value)


def read_number(value: object, label: str, key: str, *, positive: bool = False) -> float:
    """Return ``value`` as a finite float (and ``> 0`` if ``positive``); ``key`` names it.

    Numbers beyond :data:`MAX_CATALOGUE_NUMBER` in magnitude are refused (a 401-digit integer
    cannot even be converted to float).
    """
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not abs(value) <= MAX_CATALOGUE_NUMBER  # before float(): huge ints, inf, nan
        or not math.isfinite(value)
    ):
        raise field_error(
            label,
            key,
            f"expected a finite number within +-{MAX_CATALOGUE_NUMBER:g}, found {_show(value)}",
        )
    if positive and not value > 0:
        raise field_error(label, key, f"expected a positive number, found {value!r}")
    return float(value)


def read_count(value: object, label: str, key: str) -> int:
    """Return ``value`` as a point count: an integer in ``4..MAX_SAMPLE_POINTS``."""
    if isinstance(value, bool) or not isinstance(value, int) or not 4 <= value <= MAX_SAMPLE_POINTS:
        raise field_error(
            label,
            key,
            f"expected an integer >= 4 and <= {MAX_SAMPLE_POINTS:,}, found {_show(value)}",
        )
    return value


def read_placement(value: object, label: str) -> Placement:
    """Read a placement table: a pose if it has ``translation_m``, else an anchor placement."""
    key = "placement"
    if not isinstance(value, Mapping):
        raise field_error(
            label,
            key,
            f'expected a table like {{anchor = "table_top", lift_m = 0.003}}, found {value!r}',
        )
    anchor = value.get("anchor")
    if not isinstance(anchor, str) or not anchor:
        raise field_error(label, "placement.anchor", f"expected an anchor name, found {anchor!r}")
    if "translation_m" in value:
        extra = set(value) - _POSE_KEYS
        if extra:
            raise field_error(
                label,
                f"placement.{sorted(extra)[0]}",
                f"unknown key of a pose placement; allowed: {', '.join(sorted(_POSE_KEYS))}",
            )
        t = value["translation_m"]
        if not isinstance(t, list) or len(t) != 3:
            raise field_error(
                label, "placement.translation_m", f"expected [x, y, z] in metres, found {t!r}"
            )
        xyz = tuple(read_number(v, label, "placement.translation_m") for v in t)
        angles = {
            k: read_number(value.get(k, 0.0), label, f"placement.{k}")
            for k in ("roll_rad", "pitch_rad", "yaw_rad")
        }
        return PosePlacement(anchor, (xyz[0], xyz[1], xyz[2]), **angles)
    extra = set(value) - _ANCHOR_KEYS
    if extra:
        raise field_error(
            label,
            f"placement.{sorted(extra)[0]}",
            "unknown key of an anchor placement; allowed: anchor, lift_m (or give "
            "translation_m for an explicit pose)",
        )
    lift = read_number(value.get("lift_m", DEFAULT_LIFT_M), label, "placement.lift_m")
    if lift < 0:
        raise field_error(label, "placement.lift_m", f"expected >= 0 metres, found {lift}")
    return AnchorPlacement(anchor, lift)
