"""A hand-built room with known answers for the ground-truth labels."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.evaluation.footprint import ObjectFootprint, footprint_from_points
from afford_sim.evaluation.solids import ConvexSolids
from afford_sim.evaluation.truth import TruthScene
from afford_sim.scenes.modelling.polygons import rectangle_xy
from afford_sim.scenes.rooms.annotations import Hook, SceneAnnotations, SupportSurface, TapOutlet


def box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> np.ndarray:
    """The 8 corners of an axis-aligned box, metres."""
    lo_, hi_ = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return np.array(
        [[x, y, z] for x in (lo_[0], hi_[0]) for y in (lo_[1], hi_[1]) for z in (lo_[2], hi_[2])]
    )


def cylinder_points(radius: float, height: float, z0: float = 0.0) -> np.ndarray:
    """Surface points of an upright cylinder on the origin's vertical axis, metres."""
    a = np.linspace(0.0, 2.0 * np.pi, 48, endpoint=False)
    rings = [
        np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(48, z)])
        for z in np.linspace(z0, z0 + height, 6)
    ]
    return np.concatenate([*rings, np.array([[0.0, 0.0, z0], [0.0, 0.0, z0 + height]])])


TABLE_TOP_M = 0.75
SHELF_GAP_M = 0.03
"""Gap between the table top and the board above its left part."""


@pytest.fixture(scope="session")
def tiny_room() -> TruthScene:
    """A room with known answers (world frame, metres).

    - floor ``[0, 3] x [0, 3]`` at z = 0;
    - table top ``[1, 2] x [1, 1.6]`` at z = 0.75; a board 3 cm above its part ``x < 1.3``;
    - a wall hook at ``(0.5, 2.9, 1.5)`` (arm along -y from the wall at y = 3);
    - a sink: basin floor ``[2.3, 2.7] x [0.2, 0.6]`` at z = 0.6 with walls, a tap outlet at
      ``(2.5, 0.4, 0.95)``.
    """
    t = TABLE_TOP_M
    pieces = {
        "floor/0": box((0, 0, -0.1), (3, 3, 0)),
        "wall/0": box((0, 3, 0), (3, 3.1, 2.5)),
        "table/0": box((1, 1, t - 0.04), (2, 1.6, t)),
        "table/1": box((1, 1, 0), (1.05, 1.05, t - 0.04)),
        "board/0": box((1, 1, t + SHELF_GAP_M), (1.3, 1.6, t + SHELF_GAP_M + 0.02)),
        "hook/0": box((0.49, 2.9, 1.48), (0.51, 3.0, 1.5)),
        "sink/0": box((2.2, 0.1, 0.55), (2.8, 0.7, 0.6)),
        "sink/1": box((2.2, 0.1, 0.6), (2.3, 0.7, 0.8)),
        "sink/2": box((2.7, 0.1, 0.6), (2.8, 0.7, 0.8)),
        "tap/0": box((2.48, 0.38, 0.95), (2.52, 0.7, 0.99)),
    }
    supports = (
        SupportSurface(
            "floor/free",
            "floor",
            "floor",
            0.0,
            rectangle_xy((0, 0), (3, 3)),
            (rectangle_xy((1, 1), (2, 1.6)), rectangle_xy((2.2, 0.1), (2.8, 0.7))),
        ),
        SupportSurface("table/top", "table", "table", t, rectangle_xy((1, 1), (2, 1.6))),
        SupportSurface("sink/basin", "sink", "basin", 0.6, rectangle_xy((2.3, 0.1), (2.7, 0.7))),
        SupportSurface("chair/seat", "chair", "seat", 0.45, rectangle_xy((0.2, 0.2), (0.6, 0.6))),
    )
    pieces["chair/0"] = box((0.2, 0.2, 0.4), (0.6, 0.6, 0.45))
    hooks = (Hook("hook/0", "hook", np.array([0.5, 2.92, 1.5]), np.array([0.0, -1.0, 0.0])),)
    taps = (
        TapOutlet(
            "tap/0", "tap", np.array([2.5, 0.4, 0.95]), np.array([0.0, 0.0, -1.0]), "sink/basin"
        ),
    )
    annotations = SceneAnnotations(supports=supports, hooks=hooks, taps=taps)
    return TruthScene(annotations, ConvexSolids.from_pieces(pieces))


@pytest.fixture(scope="session")
def can() -> ObjectFootprint:
    """Place: an upright can of radius 5 cm and height 10 cm standing on the anchor."""
    return footprint_from_points("Place-can", cylinder_points(0.05, 0.10, 0.003))


@pytest.fixture(scope="session")
def cup_under_tap() -> ObjectFootprint:
    """Fill: a cup of radius 4 cm and height 9.5 cm whose bottom is 35 cm below the anchor."""
    return footprint_from_points("Fill-cup", cylinder_points(0.04, 0.095, -0.347))


@pytest.fixture(scope="session")
def hanging_ring() -> ObjectFootprint:
    """Hang: a 6 cm ring hanging from the anchor (its top at the anchor), 2 cm thick."""
    a = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
    ring = np.column_stack([0.03 * np.cos(a), np.zeros(64), -0.03 + 0.03 * np.sin(a)])
    return footprint_from_points(
        "Hang-ring", np.concatenate([ring, ring + np.array([0.0, 0.01, 0.0])])
    )
