"""The free-upward-surface test of validation/scan_detections.py, on synthetic scans."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "validation"))
scan_detections = pytest.importorskip("scan_detections")

BOX = np.array([[x, y, z] for x in (-0.04, 0.04) for y in (-0.04, 0.04) for z in (0.0, 0.1)])


def _table(rng: np.random.Generator, with_can: bool = False) -> np.ndarray:
    """A 60 x 60 cm table top at z = 0.75 ending at x = 0.3 (1 mm noise), a can on it."""
    xy = rng.uniform(-0.3, 0.3, (60_000, 2))
    top = np.c_[xy, rng.normal(0.75, 0.001, len(xy))]
    if not with_can:
        return top
    a = rng.uniform(0, 2 * np.pi, 3000)
    z = rng.uniform(0.75, 0.87, 3000)
    can = np.c_[0.1 + 0.03 * np.cos(a), 0.03 * np.sin(a), z]
    return np.r_[top, can]


def _pose(x: float, z: float = 0.75) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, 0.0, z]
    return T


def test_free_surface_on_a_table_and_not_past_its_edge_or_under_a_can() -> None:
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(0)
    top = _table(rng)
    tree = cKDTree(top[:, :2])
    assert scan_detections.on_free_surface(top, tree, _pose(0.0), BOX)
    assert not scan_detections.on_free_surface(top, tree, _pose(0.28), BOX)  # 2 cm past the edge
    assert not scan_detections.on_free_surface(top, tree, _pose(0.0, 0.80), BOX)  # 5 cm up
    cluttered = _table(rng, with_can=True)
    tree = cKDTree(cluttered[:, :2])
    assert scan_detections.on_free_surface(cluttered, tree, _pose(-0.15), BOX)
    assert not scan_detections.on_free_surface(cluttered, tree, _pose(0.08), BOX)  # into the can
