"""Scene objects of the training interactions: real sizes, closed meshes, usable anchors."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.scenes import Anchors, build_furniture, furniture_names
from afford_sim.scenes.furniture.anchors import SinkAnchors, TableAnchors

NAMES = (
    "table_top",
    "shelf",
    "kitchen_counter",
    "sink_with_tap",
    "wall_hook",
    "rack",
    "coat_stand",
    "stool",
    "chair",
)
ON_SURFACE_TOL_M = 0.002


@pytest.fixture(scope="module")
def built(queries):
    return {
        name: (*build_furniture(name), queries.to_trimesh(build_furniture(name)[0]))
        for name in furniture_names()
    }


def test_registry_lists_every_scene_object():
    assert sorted(NAMES) == furniture_names()


@pytest.mark.parametrize("name", NAMES)
def test_scene_object_is_closed_and_stands_on_the_floor(name, built):
    mesh, anchors, tm = built[name]
    assert isinstance(anchors, Anchors)
    assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.int64
    assert len(mesh.faces) <= 5000
    assert abs(mesh.bounds[0, 2]) <= 1e-9
    assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0
    assert tm.body_count == 1


@pytest.mark.parametrize("name", NAMES)
def test_anchors_lie_on_the_surface(name, built, queries):
    mesh, anchors, _ = built[name]
    points = anchors.points()
    assert points
    for anchor, p in points.items():
        assert p.shape == (3,) and p.dtype == np.float64
        assert queries.distance_to_mesh(mesh, p) <= ON_SURFACE_TOL_M, anchor


@pytest.mark.parametrize("name", NAMES)
def test_anchors_have_free_space_above(name, built, queries):
    mesh, anchors, _ = built[name]
    points = anchors.points()
    assert anchors.clear_above_m, "every scene object has a support or hanging anchor"
    for anchor, clearance in anchors.clear_above_m.items():
        p = points[anchor]
        up = queries.segment_hits(
            mesh, p + np.array([0, 0, 0.001]), p + np.array([0, 0, clearance])
        )
        assert up.size == 0, (anchor, up)
        # The anchor sits on an upward-facing surface: just below it is material.
        assert queries.winding_number(mesh, p - np.array([0, 0, 0.001]))[0] > 0.5, anchor


@pytest.mark.parametrize(
    ("name", "anchor", "height", "tol"),
    [
        ("table_top", "table_top", 0.75, 0.005),
        ("kitchen_counter", "counter_top", 0.9, 0.005),
        ("sink_with_tap", "counter_top", 0.9, 0.005),
        ("stool", "seat", 0.45, 0.01),
        ("chair", "seat", 0.45, 0.01),
        ("wall_hook", "hook", 1.6, 0.05),
        ("coat_stand", "hook", 1.65, 0.05),
        ("rack", "rail_top", 1.6, 0.05),
    ],
)
def test_anchor_heights_are_those_of_real_furniture(name, anchor, height, tol, built):
    assert built[name][1].points()[anchor][2] == pytest.approx(height, abs=tol)


def test_table_top_size(built):
    mesh, anchors, _ = built["table_top"]
    assert isinstance(anchors, TableAnchors)
    np.testing.assert_allclose(np.ptp(mesh.vertices, axis=0), [1.2, 0.8, 0.75], atol=1e-9)
    np.testing.assert_allclose(anchors.table_top, [0.0, 0.0, 0.75], atol=1e-9)


def test_shelf_anchor_is_a_board_with_a_shelf_gap_above(built, queries):
    mesh, anchors, _ = built["shelf"]
    p = anchors.points()["shelf"]
    hit = queries.first_hit(mesh, p + np.array([0, 0, 0.001]), p + np.array([0, 0, 2.0]))
    assert hit is not None and 0.25 <= hit[2] - p[2] <= 0.45


def test_tap_pours_into_the_basin(built, queries):
    mesh, anchors, _ = built["sink_with_tap"]
    assert isinstance(anchors, SinkAnchors)
    outlet, bottom, counter = anchors.tap_outlet, anchors.basin_bottom, anchors.counter_top
    assert outlet[2] - counter[2] >= 0.15
    assert counter[2] - bottom[2] >= 0.1
    # Water leaving the outlet straight down lands on the basin floor first.
    hit = queries.first_hit(mesh, outlet - np.array([0, 0, 0.001]), outlet - np.array([0, 0, 2.0]))
    assert hit is not None
    np.testing.assert_allclose(hit, bottom, atol=ON_SURFACE_TOL_M)
    # The outlet is the spout's lower end: material just above it.
    assert queries.winding_number(mesh, outlet + np.array([0, 0, 0.002]))[0] > 0.5


def test_wall_hook_sticks_out_of_the_wall(built):
    mesh, anchors, _ = built["wall_hook"]
    hook = anchors.points()["hook"]
    assert mesh.bounds[1, 1] == pytest.approx(0.1)
    assert hook[1] < -0.03


def test_anchors_move_with_their_object():
    _, anchors = build_furniture("stool")
    moved = anchors.translated(np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(
        moved.points()["seat"], anchors.points()["seat"] + np.array([1, 2, 3])
    )
    assert type(moved) is type(anchors)


def test_unknown_scene_object_suggests_close_matches():
    with pytest.raises(ConfigError, match=r"unknown scene object 'tabletop': did you mean "):
        build_furniture("tabletop")
    with pytest.raises(ConfigError, match="'table_top'"):
        build_furniture("table-top")
