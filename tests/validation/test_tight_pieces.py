"""Convex pieces refined to an absolute tolerance: checked against independent geometry."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.scenes.modelling.solids import box, difference, to_triangle_mesh, union
from afford_sim.validation.tight_pieces import measure_excess_m, refine_pieces


def _l_shape() -> TriangleMesh:
    """An L: a 10 x 2 x 2 cm bar and a 2 x 2 x 10 cm post at its end (a concave corner)."""
    return to_triangle_mesh(union([box((0.1, 0.02, 0.02), (0.05, 0.0, 0.01)),
                                   box((0.02, 0.02, 0.1), (0.01, 0.0, 0.05))]))  # fmt: skip


def _hull_of(mesh: TriangleMesh) -> tuple[np.ndarray, ...]:
    return (np.asarray(mesh.vertices, dtype=np.float64),)


def test_the_hull_of_an_l_reaches_far_outside_it_and_refinement_fixes_that() -> None:
    mesh = _l_shape()
    # the L's hull closes the triangle between bar and post with a face from the bar's end
    # (x, z) = (0.1, 0.02) to the post's top (0.02, 0.1); its midpoint (0.06, 0.06) is the hull
    # point farthest from the L: 4 cm above the bar and 4 cm beside the post
    coarse = _hull_of(mesh)
    assert measure_excess_m(coarse, mesh) == pytest.approx(0.04, abs=0.001)
    tight = refine_pieces(mesh, coarse, 0.001)
    assert tight.within_tolerance and tight.reason == ""
    assert 2 <= len(tight.pieces) <= 4  # two boxes, give or take a sliver
    assert measure_excess_m(tight.pieces, mesh) <= 0.001
    # the pieces still cover the L: every vertex of the mesh lies in some piece's hull
    from scipy.spatial import Delaunay

    inside = np.zeros(len(mesh.vertices), dtype=bool)
    for p in tight.pieces:
        inside |= Delaunay(p).find_simplex(mesh.vertices, tol=1e-7) >= 0
    assert inside.all()


def test_a_step_that_bisection_cannot_find_gives_up_with_the_initial_pieces() -> None:
    # a 3 mm plate with a 3.5 mm recess along its edges (a book's covers over its pages)
    plate = box((0.2, 0.15, 0.032), (0.0, 0.0, 0.016))
    recess = [box((0.2, 0.0035 * 2, 0.026), (0.0, s * 0.075, 0.016)) for s in (-1, 1)]
    mesh = to_triangle_mesh(difference(plate, recess))
    coarse = _hull_of(mesh)
    tight = refine_pieces(mesh, coarse, 0.001, max_pieces=32)
    if not tight.within_tolerance:  # the documented fallback, never a pile of slivers
        assert len(tight.pieces) == 1 and np.array_equal(tight.pieces[0], coarse[0])
        assert "kept the initial pieces" in tight.reason
    else:
        assert measure_excess_m(tight.pieces, mesh) <= 0.001


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ConfigError, match="tolerance_m"):
        refine_pieces(_l_shape(), _hull_of(_l_shape()), 0.0)
    with pytest.raises(ConfigError, match="max_pieces"):
        refine_pieces(_l_shape(), _hull_of(_l_shape()), 0.001, max_pieces=0)


def test_an_open_mesh_is_left_unrefined_with_a_reason() -> None:
    closed = _l_shape()
    open_mesh = TriangleMesh(closed.vertices, closed.faces[:-2])
    tight = refine_pieces(open_mesh, _hull_of(closed), 0.001)
    assert not tight.within_tolerance and "not a closed manifold" in tight.reason
