"""Convex outlines: samples, inside tests and grids, against hand-counted answers."""

from __future__ import annotations

import numpy as np

from afford_sim.geometry.convex2d import grid_in_convex, inside_convex, outline_samples

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_outline_samples_keep_the_vertices_and_the_spacing() -> None:
    pts = outline_samples(SQUARE, 0.5)
    assert len(pts) == 8  # two per side
    assert {tuple(p) for p in SQUARE} <= {tuple(p) for p in pts}
    gaps = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    np.testing.assert_allclose(gaps, 0.5)
    assert len(outline_samples(SQUARE, 0.3)) == 16  # ceil(1 / 0.3) = 4 per side
    assert len(outline_samples(SQUARE[:1], 0.1)) == 1


def test_inside_convex_and_its_boundary() -> None:
    pts = np.array([[0.5, 0.5], [1.0, 0.5], [1.5, 0.5], [0.0, 0.0]])
    assert inside_convex(pts, SQUARE).tolist() == [True, True, False, True]
    assert inside_convex(pts, SQUARE, strict=True).tolist() == [True, False, False, False]
    assert not inside_convex(pts, SQUARE[:2]).any()  # a segment holds nothing


def test_grid_in_convex_keeps_the_cell_centres_inside() -> None:
    assert len(grid_in_convex(SQUARE, 0.25)) == 16
    triangle = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    grid = grid_in_convex(triangle, 0.25)  # centres 0.125 + 0.25 k with x + y <= 1
    assert len(grid) == 10 and np.all(grid.sum(axis=1) <= 1.0)
