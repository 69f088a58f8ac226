"""Named anchor points of the scene objects used as training examples.

An anchor is where the example interaction happens: the centre of a table top an object is
placed on, the saddle of a hook a mug hangs from, the outlet of a tap that fills a cup. Every
anchor is a ``(3,) float64`` point on the scene object's surface, in the scene object's frame
(z up, floor at ``z = 0``), metres.

Each anchors class lists in ``clear_above_m`` the anchors that have free space above them and
how much (metres): a support or hanging anchor must leave room for the object that rests there.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import ClassVar

import numpy as np

from afford_sim._typing import Vector3

__all__ = [
    "Anchors",
    "ChairAnchors",
    "CoatStandAnchors",
    "CounterAnchors",
    "RackAnchors",
    "ShelfAnchors",
    "SinkAnchors",
    "StoolAnchors",
    "TableAnchors",
    "WallHookAnchors",
]


@dataclass(frozen=True, eq=False)
class Anchors:
    """Base class: a frozen set of named ``(3,) float64`` anchor points, metres."""

    clear_above_m: ClassVar[Mapping[str, float]] = MappingProxyType({})
    """Anchors with free space above them, and the free height (metres)."""

    def points(self) -> dict[str, Vector3]:
        """Return every anchor by name as a ``(3,) float64`` point, metres."""
        return {f.name: np.asarray(getattr(self, f.name), dtype=np.float64) for f in fields(self)}

    def translated(self, offset: Vector3) -> Anchors:
        """Return a copy with every anchor moved by ``offset`` ((3,) float64, metres)."""
        shift = np.asarray(offset, dtype=np.float64)
        moved = {name: p + shift for name, p in self.points().items()}
        return type(self)(**moved)


@dataclass(frozen=True, eq=False)
class TableAnchors(Anchors):
    """Anchors of ``table_top``.

    Attributes
    ----------
    table_top : (3,) float64
        Centre of the top surface, metres.
    """

    table_top: Vector3
    clear_above_m: ClassVar[Mapping[str, float]] = MappingProxyType({"table_top": 1.0})


@dataclass(frozen=True, eq=False)
class ShelfAnchors(Anchors):
    """Anchors of ``shelf``.

    Attributes
    ----------
    shelf : (3,) float64
        Centre of the top surface of the second board from the floor, metres.
    """

    shelf: Vector3
    clear_above_m: ClassVar[Mapping[str, float]] = MappingProxyType({"shelf": 0.3})


@dataclass(frozen=True, eq=False)
class CounterAnchors(Anchors):
    """Anchors of ``kitchen_counter``.

    Attributes
    ----------
    counter_top : (3,) float64
        Centre of the worktop surface, metres.
    """

    counter_top: Vector3
    clear_above_m: ClassVar[Mapping[str, float]] = MappingProxyType({"counter_top": 1.0})


@dataclass(frozen=True, eq=False)
class SinkAnchors(Anchors):
    """Anchors of ``sink_with_tap``.

    Attributes
    ----------
    tap_outlet : (3,) float64
        Centre of the tap's outlet; water leaves it straight down (-z), metres.
    basin_bottom : (3,) float64
        Point of the basin floor straight below the outlet, metres.
    counter_top : (3,) float64
        A point on the worktop beside the basin, metres.
    """

    tap_outlet: Vector3
    basin_bottom: Vector3
    counter_top: Vector3
    clear_above_m: ClassVar[Mapping[str, float]] = MappingProxyType(
        {"basin_bottom": 0.3, "counter_top": 0.5}
    )


@dataclass(frozen=True, eq=False)
class WallHookAnchors(Anchors):
    """Anchors of ``wall_hook``.

    Attributes
    ----------
    hook : (3,) float64
        Top of the hook's saddle (the low point of its J) where a loop rests, metres.
    """

    hook: Vector3
    clear_above_m: ClassVar[Mapping[str, float]] = MappingProxyType({"hook": 0.05})


@dataclass(frozen=True, eq=False)
class RackAnchors(Anchors):
    """Anchors of ``rack``.

    Attributes
    ----------
    rail_top : (3,) float64
        Top of the hanging rail at its middle, metres.
    """

    rail_top: Vector3
    clear_above_m: ClassVar[Mapping[str, float]] = MappingProxyType({"rail_top": 0.3})


@dataclass(frozen=True, eq=False)
class CoatStandAnchors(Anchors):
    """Anchors of ``coat_stand``.

    Attributes
    ----------
    hook : (3,) float64
        Top of the saddle of the hook pointing along -y, metres.
    """

    hook: Vector3
    clear_above_m: ClassVar[Mapping[str, float]] = MappingProxyType({"hook": 0.04})


@dataclass(frozen=True, eq=False)
class StoolAnchors(Anchors):
    """Anchors of ``stool``.

    Attributes
    ----------
    seat : (3,) float64
        Centre of the seat's top surface, metres.
    """

    seat: Vector3
    clear_above_m: ClassVar[Mapping[str, float]] = MappingProxyType({"seat": 1.0})


@dataclass(frozen=True, eq=False)
class ChairAnchors(Anchors):
    """Anchors of ``chair``.

    Attributes
    ----------
    seat : (3,) float64
        Centre of the seat's top surface, metres (the backrest is on the +y side).
    """

    seat: Vector3
    clear_above_m: ClassVar[Mapping[str, float]] = MappingProxyType({"seat": 1.0})
