"""Intersection volume and clearance of closed meshes (manifold3d booleans)."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.transforms import translation
from afford_sim.scenes.modelling.overlap import intersection_volume, mesh_gap, to_solid


def test_overlapping_boxes_share_the_closed_form_volume() -> None:
    a = box_mesh((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    b = box_mesh((0.5, 0.25, 0.0), (1.5, 1.25, 1.0))
    assert intersection_volume(a, b) == pytest.approx(0.5 * 0.75 * 1.0, rel=1e-6)


def test_pose_moves_the_second_mesh() -> None:
    a = box_mesh((0.0, 0.0, 0.0), (0.1, 0.1, 0.1))
    assert intersection_volume(a, a, translation(np.array([0.2, 0.0, 0.0]))) == 0.0
    assert intersection_volume(a, a, translation(np.array([0.05, 0.0, 0.0]))) == pytest.approx(
        0.05 * 0.1 * 0.1, rel=1e-5
    )


def test_gap_of_separated_and_touching_boxes() -> None:
    a = box_mesh((0.0, 0.0, 0.0), (0.1, 0.1, 0.1))
    assert mesh_gap(a, a, translation(np.array([0.0, 0.0, 0.103]))) == pytest.approx(
        0.003, abs=1e-6
    )
    assert mesh_gap(a, a, translation(np.array([0.0, 0.0, 0.05]))) == 0.0
    assert mesh_gap(a, a, translation(np.array([0.0, 0.0, 1.0])), search_length_m=0.01) == 0.01


def test_open_mesh_is_rejected() -> None:
    box = box_mesh((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    open_box = TriangleMesh(box.vertices, box.faces[:-1])
    with pytest.raises(ShapeError, match="2-manifold"):
        to_solid(open_box)
