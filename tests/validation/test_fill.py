"""Fill means filling: upright, at rest, and under a tap outlet (or not checkable without one)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.geometry.primitives import revolve_profile
from afford_sim.geometry.rotations import rpy_matrix
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms.assembly import box_vertices
from afford_sim.validation import (
    PhysicsScene,
    ValidationConfig,
    build_physics_scene,
    validate_pose_in,
)
from afford_sim.validation.criteria import FillOpening, fill_opening, fill_source_failure

pytest.importorskip("mujoco")

CUP_R, CUP_H = 0.04, 0.095
CUP = revolve_profile(np.array([[0.0, 0.0], [CUP_R, 0.0], [CUP_R, CUP_H], [0.0, CUP_H]]))
"""A cup's outside (8 cm across, 9.5 cm tall): its opening is its top, of radius 4 cm."""
FLOOR = {"floor/0": box_vertices([-2.0, -2.0, -0.1], [2.0, 2.0, 0.0])}
TABLE_TOP = 0.75
TABLE = {**FLOOR, "table_0/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, TABLE_TOP])}
BASIN_Z = 0.70
SINK = {
    **FLOOR,
    "sink_0/0": box_vertices([-0.25, -0.2, 0.65], [0.25, 0.2, BASIN_Z]),  # basin bottom
    "sink_0/1": box_vertices([-0.27, -0.2, 0.65], [-0.25, 0.2, 0.9]),  # walls
    "sink_0/2": box_vertices([0.25, -0.2, 0.65], [0.27, 0.2, 0.9]),
    "sink_0/3": box_vertices([-0.27, -0.22, 0.65], [0.27, -0.2, 0.9]),
    "sink_0/4": box_vertices([-0.27, 0.2, 0.65], [0.27, 0.22, 0.9]),
    "tap_0/0": box_vertices([-0.01, 0.1, 1.0], [0.01, 0.22, 1.02]),  # spout over the basin
}
TAP_OUTLET = np.array([0.0, 0.11, 1.0])
"""The outlet at the spout's underside, 30 cm above the basin bottom."""


@pytest.fixture(scope="module")
def table() -> PhysicsScene:
    return build_physics_scene(TABLE, CUP)


@pytest.fixture(scope="module")
def sink() -> PhysicsScene:
    return build_physics_scene(SINK, CUP)


def test_cup_on_a_bare_table_is_not_checkable_without_a_source(table: PhysicsScene) -> None:
    result = validate_pose_in(table, make_pose(None, np.array([0.0, 0.0, TABLE_TOP])), "Fill-cup")
    assert result.verdict == "not_checkable" and not result.stable
    assert "no source" in result.reason
    assert result.to_dict()["verdict"] == "not_checkable"


def test_cup_on_a_table_with_a_tap_far_away_is_not_a_fill(table: PhysicsScene) -> None:
    far = np.array([[1.0, 0.0, 1.1]])
    result = validate_pose_in(table, make_pose(None, np.array([0.0, 0.0, TABLE_TOP])), "Fill",
                              sources_world=far)  # fmt: skip
    assert result.verdict == "unstable" and "nothing pours in" in result.reason
    assert validate_pose_in(table, make_pose(None, np.array([0.0, 0.0, TABLE_TOP])),
                            "Place").stable  # it does stand there  # fmt: skip


def test_cup_under_the_tap_in_a_basin_is_a_fill(sink: PhysicsScene) -> None:
    T = make_pose(None, np.array([0.0, 0.1, BASIN_Z]))
    result = validate_pose_in(sink, T, "Fill-cup", sources_world=TAP_OUTLET)
    assert result.stable, result.reason
    assert result.support == "sink_0" and result.support_inferred
    assert "under a source" in result.reason


def test_cup_in_the_basin_beside_the_tap_is_not_a_fill(sink: PhysicsScene) -> None:
    T = make_pose(None, np.array([0.15, -0.1, BASIN_Z]))  # in the basin, 25 cm from the outlet
    result = validate_pose_in(sink, T, "Fill", sources_world=TAP_OUTLET)
    assert result.verdict == "unstable" and "to the side" in result.reason


def test_cup_under_the_tap_tipped_over_is_not_a_fill(sink: PhysicsScene) -> None:
    T = make_pose(rpy_matrix(math.pi / 2, 0.0, 0.0), np.array([0.0, 0.15, BASIN_Z + CUP_R]))
    result = validate_pose_in(sink, T, "Fill", sources_world=TAP_OUTLET)
    assert not result.stable
    assert "opening axis" in result.reason or "did not come to rest" in result.reason


def test_fill_opening_of_the_cup_is_its_top() -> None:
    opening = fill_opening(CUP.vertices, ValidationConfig())
    np.testing.assert_allclose(opening.centre_object, [0.0, 0.0, CUP_H], atol=1e-12)
    assert opening.radius_m == pytest.approx(CUP_R, rel=1e-3)


def test_fill_source_must_be_above_and_within_the_radius() -> None:
    opening = fill_opening(CUP.vertices, ValidationConfig())
    T = make_pose(None, np.array([1.0, 2.0, 0.5]))
    top = 0.5 + CUP_H
    assert fill_source_failure(opening, T, np.array([[1.0, 2.0, top + 0.3]])) == ""
    assert fill_source_failure(opening, T, np.array([[1.03, 2.0, top + 0.3]])) == ""
    assert "to the side" in fill_source_failure(opening, T, np.array([[1.05, 2.0, top + 0.3]]))
    assert "above" in fill_source_failure(opening, T, np.array([[1.0, 2.0, top - 0.01]]))
    two = np.array([[5.0, 5.0, 3.0], [1.0, 2.0, top + 0.2]])  # any one source will do
    assert fill_source_failure(opening, T, two) == ""


def test_a_known_opening_replaces_the_rim_estimate(table: PhysicsScene) -> None:
    # A saucepan's handle rises above its rim, so the rim hides its opening: library objects
    # pass their "cavity" part instead (here one moved 3 cm off the axis, 1 cm wide).
    T = make_pose(None, np.array([0.0, 0.0, TABLE_TOP]))
    tap = np.array([0.03, 0.0, TABLE_TOP + 0.4])
    estimated = validate_pose_in(table, T, "Fill", sources_world=tap)
    assert estimated.stable  # within the 4 cm rim radius of the axis
    off_axis = FillOpening(np.array([-0.03, 0.0, CUP_H]), 0.01)
    given = validate_pose_in(table, T, "Fill", sources_world=tap, fill_opening=off_axis)
    assert given.verdict == "unstable" and "to the side" in given.reason


def test_many_poses_take_the_known_opening_too(table: PhysicsScene) -> None:
    from afford_sim.validation import validate_poses_in

    T = make_pose(None, np.array([0.0, 0.0, TABLE_TOP]))
    tap = np.array([0.03, 0.0, TABLE_TOP + 0.4])
    off_axis = FillOpening(np.array([-0.03, 0.0, CUP_H]), 0.01)
    for threads in (1, 2):
        estimated, given = (
            validate_poses_in(table, [T, T], "Fill", sources_world=tap, fill_opening=o,
                              threads=threads)
            for o in (None, off_axis)
        )
        assert [r.stable for r in estimated] == [True, True]
        assert all(r.verdict == "unstable" and "to the side" in r.reason for r in given)


def test_bad_sources_raise_shape_error(table: PhysicsScene) -> None:
    with pytest.raises(ShapeError, match="sources_world"):
        validate_pose_in(table, make_pose(None, np.array([0.0, 0.0, TABLE_TOP])), "Fill",
                         sources_world=np.array([[0.0, np.nan, 1.0]]))  # fmt: skip
