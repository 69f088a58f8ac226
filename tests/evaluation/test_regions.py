"""Distances to a region's edges and the footprint-on-support test."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.evaluation.regions import boundary_distance, on_support
from afford_sim.scenes.modelling.polygons import rectangle_xy
from afford_sim.scenes.rooms.annotations import SupportSurface

SQUARE = rectangle_xy((0, 0), (1, 1))
HOLE = rectangle_xy((0.4, 0.4), (0.6, 0.6))


def test_boundary_distance_hand_computed() -> None:
    pts = np.array([[0.5, 0.2], [0.1, 0.1], [0.5, 0.3], [1.5, 0.5], [0.5, 0.5]])
    d = boundary_distance(pts, SQUARE, [HOLE])
    assert d == pytest.approx([0.2, 0.1, 0.1, 0.5, 0.1])
    assert boundary_distance(np.zeros((0, 2)), SQUARE).shape == (0,)


def test_on_support_needs_height_inside_and_margin() -> None:
    s = SupportSurface("t/top", "t", "table", 0.7, SQUARE, (HOLE,))
    pts = np.array(
        [[0.2, 0.5, 0.7], [0.02, 0.5, 0.7], [0.5, 0.5, 0.7], [0.2, 0.5, 0.75], [1.2, 0.5, 0.7]]
    )
    assert on_support(pts, s, 0.05, 0.01).tolist() == [True, False, False, False, False]
