"""Footprints of query objects in the anchor frame."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.evaluation import footprint_from_entry, footprint_from_points


def test_footprint_of_a_box() -> None:
    pts = np.array([[x, y, z] for x in (-0.03, 0.05) for y in (-0.02, 0.02) for z in (0.1, 0.3)])
    fp = footprint_from_points("Fill-box", pts)
    assert fp.kind == "Fill"
    assert fp.base_anchor == pytest.approx([0.01, 0.0, 0.1])
    assert fp.radius_m == pytest.approx(np.hypot(0.04, 0.02))
    assert fp.height_m == pytest.approx(0.2)
    assert fp.opening_radius_m == pytest.approx(fp.radius_m)
    with pytest.raises(ShapeError):
        footprint_from_points("Place-x", np.zeros((0, 3)))


def test_footprint_from_catalogue_entries() -> None:
    from afford_sim.io.project.catalogue import default_catalogue_path, read_catalogue

    entries = {e.name: e for e in read_catalogue(default_catalogue_path()).entries}
    bowl = footprint_from_entry(entries["Place-bowl"], n_points=200)
    assert bowl.kind == "Place"
    assert bowl.base_anchor == pytest.approx([0.0, 0.0, 0.003], abs=1e-6)  # lifted 3 mm
    assert 0.05 < bowl.radius_m < 0.1 and 0.03 < bowl.height_m < 0.08
    cup = footprint_from_entry(entries["Fill-cup"], n_points=200)
    # the anchor is the basin floor under the outlet: the cup stands on it, 3 mm clear
    assert cup.base_anchor[2] == pytest.approx(0.003, abs=1e-6)
    assert np.linalg.norm(cup.base_anchor[:2]) < 0.01
