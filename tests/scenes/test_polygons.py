"""Plane polygons of the room layouts."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.scenes.modelling.polygons import (
    convex_polygons_overlap,
    points_in_polygon,
    points_in_region,
    polygon_area,
    rectangle_xy,
    regular_polygon_xy,
    transform_polygon,
)
from afford_sim.scenes.rooms.assembly import planar_pose


def test_rectangle_and_regular_polygon_are_counter_clockwise_with_the_right_area():
    rect = rectangle_xy((0.0, 0.0), (2.0, 1.0))
    assert polygon_area(rect) == pytest.approx(2.0)
    assert polygon_area(rect[::-1]) == pytest.approx(-2.0)
    hexagon = regular_polygon_xy((1.0, 1.0), 1.0, 6)
    assert polygon_area(hexagon) == pytest.approx(3 * np.sqrt(3) / 2)


def test_points_in_polygon_and_region():
    outer = rectangle_xy((0.0, 0.0), (4.0, 3.0))
    hole = rectangle_xy((1.0, 1.0), (2.0, 2.0))
    pts = np.array([[0.5, 0.5], [1.5, 1.5], [3.9, 2.9], [4.1, 1.0], [-0.1, 1.0]])
    np.testing.assert_array_equal(points_in_polygon(pts, outer), [1, 1, 1, 0, 0])
    np.testing.assert_array_equal(points_in_region(pts, outer, [hole]), [1, 0, 1, 0, 0])
    assert points_in_polygon(np.zeros((0, 2)), outer).shape == (0,)


def test_separating_axis_test_with_margin():
    a = rectangle_xy((0.0, 0.0), (1.0, 1.0))
    touching = rectangle_xy((1.0, 0.0), (2.0, 1.0))
    near = rectangle_xy((1.05, 0.0), (2.0, 1.0))
    diamond = transform_polygon(planar_pose(1.6, 0.5, np.pi / 4), rectangle_xy((-0.5, -0.5),
                                                                               (0.5, 0.5)))
    assert not convex_polygons_overlap(a, touching)
    assert convex_polygons_overlap(a, touching, margin_m=0.01)
    assert not convex_polygons_overlap(a, near, margin_m=0.04)
    assert convex_polygons_overlap(a, near, margin_m=0.06)
    # the diamond's corner reaches x = 1.6 - 0.707 < 1: overlaps although its box centre is out
    assert convex_polygons_overlap(a, diamond)


def test_transform_polygon_rotates_and_translates():
    square = rectangle_xy((0.0, 0.0), (1.0, 1.0))
    moved = transform_polygon(planar_pose(2.0, 3.0, np.pi / 2), square)
    np.testing.assert_allclose(moved, [[2, 3], [2, 4], [1, 4], [1, 3]], atol=1e-12)
    assert polygon_area(moved) == pytest.approx(1.0)
