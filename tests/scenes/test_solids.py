"""Solid primitives, cross-section solids and parts: closed-form volumes and frames."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import AffordSimError
from afford_sim.scenes.modelling.sections import arc_tube, extrude, rounded_rectangle, vessel
from afford_sim.scenes.modelling.solids import (
    Solid,
    box,
    capsule,
    cylinder,
    difference,
    sphere,
    surface_point,
    to_triangle_mesh,
    union,
)
from afford_sim.scenes.objects.parts import box_part, finalize, opening_part, point_part


def _polygon_factor(n: int) -> float:
    """Area of a regular n-gon inscribed in the unit circle over the circle's area."""
    return n * np.sin(2 * np.pi / n) / (2 * np.pi)


def test_box_volume_and_centre(queries):
    mesh = to_triangle_mesh(box((0.2, 0.3, 0.4), (1.0, 2.0, 3.0)))
    tm = queries.to_trimesh(mesh)
    assert tm.is_watertight and tm.volume == pytest.approx(0.024)
    np.testing.assert_allclose(mesh.bounds, [[0.9, 1.85, 2.8], [1.1, 2.15, 3.2]])


def test_cylinder_between_points_has_faceted_cylinder_volume(queries):
    n, r = 16, 0.05
    start, end = np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.6, 0.3])
    tm = queries.to_trimesh(to_triangle_mesh(cylinder(r, start, end, segments=n)))
    length = np.linalg.norm(end - start)
    assert tm.volume == pytest.approx(np.pi * r**2 * length * _polygon_factor(n), rel=1e-9)
    centroid = np.asarray(tm.center_mass)
    np.testing.assert_allclose(centroid, (start + end) / 2, atol=1e-9)


def test_capsule_volume_lies_between_cylinder_and_cylinder_plus_ball(queries):
    r, length = 0.02, 0.1
    vol = queries.to_trimesh(to_triangle_mesh(capsule((0, 0, 0), (length, 0, 0), r, segments=24)))
    exact = np.pi * r**2 * length + 4 / 3 * np.pi * r**3
    assert 0.9 * exact < vol.volume < exact


def test_arc_in_the_xz_plane_sweeps_from_x_towards_z():
    quarter = arc_tube((0.0, 0.0, 0.0), 0.1, 0.01, 0.0, 90.0, plane="xz")
    x0, y0, z0, x1, y1, z1 = quarter.bounding_box()
    assert x1 == pytest.approx(0.11, abs=1e-3) and z1 == pytest.approx(0.11, abs=1e-3)
    assert y0 == pytest.approx(-0.01, abs=1e-3) and y1 == pytest.approx(0.01, abs=1e-3)
    assert x0 > -0.011 and z0 > -0.011


def test_extrude_with_a_hole_makes_a_ring(queries):
    outer = rounded_rectangle((0.1, 0.06), 0.01)
    hole = np.array([[-0.02, -0.01], [0.02, -0.01], [0.02, 0.01], [-0.02, 0.01]])
    mesh = to_triangle_mesh(extrude([outer, hole], 0.005))
    assert queries.genus(mesh) == 1
    np.testing.assert_allclose(mesh.bounds[:, 2], [-0.0025, 0.0025])


def test_rounded_rectangle_spans_its_size():
    outline = rounded_rectangle((0.3, 0.1), 0.02)
    np.testing.assert_allclose(outline.min(axis=0), [-0.15, -0.05], atol=1e-12)
    np.testing.assert_allclose(outline.max(axis=0), [0.15, 0.05], atol=1e-12)


def test_straight_cup_vessel_has_the_shell_volume(queries):
    n, radius, height, wall, bottom = 48, 0.04, 0.1, 0.003, 0.006
    v = vessel(np.array([[radius, 0.0], [radius, height]]), wall, bottom, n)
    assert v.mouth_radius == pytest.approx(radius - wall)
    assert v.floor_height == pytest.approx(bottom)
    tm = queries.to_trimesh(to_triangle_mesh(difference(v.body, [v.cavity])))
    shell = np.pi * (radius**2 * height - (radius - wall) ** 2 * (height - bottom))
    assert tm.volume == pytest.approx(shell * _polygon_factor(n), rel=1e-6)
    assert tm.is_watertight and tm.body_count == 1


def test_shallow_sloped_vessel_keeps_its_rim_attached(queries):
    outer = np.array([[0.085, 0.0], [0.09, 0.006], [0.11, 0.014], [0.13, 0.022]])
    v = vessel(outer, 0.004, 0.005)
    tm = queries.to_trimesh(to_triangle_mesh(difference(v.body, [v.cavity])))
    assert tm.body_count == 1
    assert 0.1 < v.mouth_radius < 0.13


def test_union_of_overlapping_and_disjoint_solids(queries):
    a, b = box((1, 1, 1)), box((1, 1, 1), (0.5, 0.0, 0.0))
    assert queries.to_trimesh(to_triangle_mesh(union([a, b]))).volume == pytest.approx(1.5)
    far = box((1, 1, 1), (5.0, 0.0, 0.0))
    assert queries.to_trimesh(to_triangle_mesh(union([a, far]))).body_count == 2


def test_surface_point_finds_the_first_crossing():
    p = surface_point(sphere(0.1, (0, 0, 0), 32), (0, 0, 1), (0, 0, -1))
    np.testing.assert_allclose(p, [0, 0, 0.1], atol=1e-9)
    with pytest.raises(AffordSimError, match="misses the solid"):
        surface_point(box((1, 1, 1)), (5, 5, 5), (6, 6, 6))


def test_empty_solid_is_rejected():
    with pytest.raises(AffordSimError, match="non-empty manifold"):
        to_triangle_mesh(difference(box((1, 1, 1)), [box((2, 2, 2))]))
    with pytest.raises(AffordSimError):
        to_triangle_mesh(Solid())


def test_finalize_moves_mesh_and_parts_together():
    solid = box((0.2, 0.1, 0.05), (1.0, -2.0, 3.0))
    parts = {
        "top": point_part((1.0, -2.0, 3.025)),
        "corner": box_part((0.9, -2.05, 2.975), (1.0, -2.0, 3.0)),
    }
    g = finalize(solid, parts)
    lo, hi = g.mesh.bounds
    assert lo[2] == 0.0
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-12)
    np.testing.assert_allclose(g.parts["top"].point, [0.0, 0.0, 0.05], atol=1e-12)
    np.testing.assert_allclose(g.parts["corner"].lo, [-0.1, -0.05, 0.0], atol=1e-12)
    np.testing.assert_allclose(g.parts["corner"].hi, [0.0, 0.0, 0.025], atol=1e-12)
    with pytest.raises(TypeError):
        g.parts["new"] = parts["top"]  # type: ignore[index]


def test_part_constructors_normalise_axes():
    hole = opening_part((0, 0, 0), (0, 0, 2), 0.01)
    assert hole.kind == "opening" and hole.axis == (0.0, 0.0, 1.0) and hole.radius == 0.01
    contact = point_part((1, 2, 3), (0, -3, 0))
    assert contact.axis == (0.0, -1.0, 0.0)
    region = box_part((1, 1, 1), (0, 0, 0))
    np.testing.assert_allclose(region.lo, [0, 0, 0])
    np.testing.assert_allclose(region.hi, [1, 1, 1])
    np.testing.assert_allclose(region.translated((1, 0, 0)).point, [1.5, 0.5, 0.5])
