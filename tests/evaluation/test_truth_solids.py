"""Convex solids as half-spaces and the cylinder sampler."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.evaluation.solids import ConvexSolids, cylinder_offsets

CUBE = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)


def test_inside_cube_with_margin_and_exclusion() -> None:
    solids = ConvexSolids.from_pieces({"cube/0": CUBE, "cube2/0": CUBE + np.array([2.0, 0.0, 0.0])})
    assert solids.parts == ("cube", "cube2")
    pts = np.array([[0.5, 0.5, 0.5], [0.999, 0.5, 0.5], [1.5, 0.5, 0.5], [2.5, 0.5, 0.5]])
    assert solids.inside(pts).tolist() == [True, True, False, True]
    assert solids.inside(pts, 0.01).tolist() == [True, False, False, True]
    assert solids.inside(pts, exclude=np.array([False, True])).tolist() == [
        True,
        True,
        False,
        False,
    ]
    assert solids.inside(np.zeros((0, 3))).shape == (0,)
    assert solids.pieces_near(np.array([1.5, 0.5, 0.5]), 0.6).tolist() == [True, True]
    assert solids.pieces_near(np.array([-1.0, 0.5, 0.5]), 0.6).tolist() == [False, False]


def test_degenerate_pieces_are_skipped_and_bad_shapes_raise() -> None:
    flat = CUBE.copy()
    flat[:, 2] = 0.0
    assert ConvexSolids.from_pieces({"flat/0": flat, "cube/0": CUBE}).names == ("cube/0",)
    with pytest.raises(ShapeError):
        ConvexSolids.from_pieces({"bad/0": np.zeros((4, 2))})


def test_cylinder_offsets_fill_the_cylinder() -> None:
    off = cylinder_offsets(0.05, 0.1, 0.01, 16)
    r = np.linalg.norm(off[:, :2], axis=1)
    assert r.max() == pytest.approx(0.05)
    assert off[:, 2].min() == 0.0 and off[:, 2].max() == pytest.approx(0.1)
    assert len(np.unique(np.round(off[:, 2], 9))) == 11  # layers every 1 cm
    # every point of the cylinder is within one step of a sample
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(0)
    probe = np.column_stack([rng.uniform(-0.05, 0.05, (2000, 2)), rng.uniform(0, 0.1, 2000)])
    probe = probe[np.linalg.norm(probe[:, :2], axis=1) <= 0.05]
    assert cKDTree(off).query(probe)[0].max() <= 0.01
