"""Support inference: the part below (Place, Fill) or nearest (Hang) at the predicted pose."""

from __future__ import annotations

import json

import numpy as np
import pytest

from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import box_mesh, merge_meshes
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms.assembly import box_vertices, prism_vertices
from afford_sim.validation import (
    PhysicsScene,
    ValidationConfig,
    infer_support,
    validate_pose,
    validate_pose_in,
)
from afford_sim.validation.mujoco_scene import build_mjcf
from afford_sim.validation.rigid_body import mass_properties
from afford_sim.validation.support import SceneHulls, part_of

pytest.importorskip("mujoco")

TABLE_TOP = 0.75
FLOOR = {"floor/0": box_vertices([-2.0, -2.0, -0.1], [2.0, 2.0, 0.0])}
TABLE = {**FLOOR, "table_0/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, TABLE_TOP])}
MAT_H = 0.004
MAT = {**FLOOR, "table_0/0": box_vertices([-0.5, -0.5, 0.0], [0.0, 0.5, MAT_H])}
"""A 4 mm board on the floor, its edge at x = 0."""


@pytest.fixture(scope="module")
def box() -> TriangleMesh:
    return box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1])


# -- the geometry ----------------------------------------------------------------------------


def test_part_of_strips_the_piece_index() -> None:
    assert part_of("table_0/3") == "table_0"
    assert part_of("a/b/2") == "a/b" and part_of("floor") == "floor"


def test_ray_down_distances_match_hand_computed() -> None:
    hulls = SceneHulls.from_pieces(TABLE)
    points = np.array([[0.0, 0.0, 0.8], [0.0, 0.0, 0.73], [1.0, 0.0, 0.8], [3.0, 0.0, 0.8]])
    t = hulls.ray_down(points)
    assert t.shape == (4, 2)
    np.testing.assert_allclose(t[0], [0.8, 0.05], atol=1e-12)  # floor, table top
    np.testing.assert_allclose(t[1], [0.73, 0.0], atol=1e-12)  # inside the table: 0
    assert t[2, 0] == pytest.approx(0.8) and np.isinf(t[2, 1])  # beside the table
    assert np.isinf(t[3]).all()  # outside the floor too
    deep = hulls.ray_down(points[1:2], inside_tol_m=0.001)  # 2 cm inside the table top
    assert np.isinf(deep[0, 1]) and deep[0, 0] == pytest.approx(0.73)
    shallow = hulls.ray_down(np.array([[0.0, 0.0, 0.7495]]), inside_tol_m=0.001)
    assert shallow[0, 1] == 0.0


def test_plane_distances_rank_pieces() -> None:
    hulls = SceneHulls.from_pieces(TABLE)
    d = hulls.distances(np.array([[0.0, 0.0, 0.76], [0.0, 0.0, 0.9]]))
    np.testing.assert_allclose(d, [0.76, 0.01], atol=1e-12)


def test_infer_support_place_hang_and_nothing_below(box: TriangleMesh) -> None:
    config = ValidationConfig()
    hulls = SceneHulls.from_pieces(TABLE)
    pts = box.vertices
    on_table = make_pose(None, np.array([0.0, 0.0, TABLE_TOP + 0.002]))
    assert infer_support(hulls, pts, on_table, "place", config) == "table_0"
    beside = make_pose(None, np.array([1.0, 0.0, 0.002]))
    assert infer_support(hulls, pts, beside, "fill", config) == "floor"
    outside = make_pose(None, np.array([5.0, 0.0, 1.0]))
    assert infer_support(hulls, pts, outside, "place", config) == ""
    # Hang: the nearest part that is not the floor, even when the floor is nearer.
    assert infer_support(hulls, pts, beside, "hang", config) == "table_0"
    assert infer_support(SceneHulls.from_pieces(FLOOR), pts, beside, "hang", config) == ""
    assert infer_support(SceneHulls.from_pieces({}), pts, beside, "place", config) == ""


def test_lowest_points_over_the_edge_pick_the_nearer_part(box: TriangleMesh) -> None:
    # Half the footprint over the table, half over the floor: the table is 2 mm below.
    T = make_pose(None, np.array([0.5, 0.0, TABLE_TOP + 0.002]))
    hulls = SceneHulls.from_pieces(TABLE)
    assert infer_support(hulls, box.vertices, T, "place", ValidationConfig()) == "table_0"


# -- the verdicts ----------------------------------------------------------------------------


def test_normal_table_placement_reports_its_table(box: TriangleMesh) -> None:
    result = validate_pose(TABLE, box, make_pose(None, np.array([0.1, 0.0, TABLE_TOP])), "Place")
    assert result.stable, result.reason
    assert result.support == "table_0" and result.support_inferred
    summary = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert summary["support"] == "table_0" and summary["support_inferred"] is True


def test_a_given_support_is_reported_not_inferred(box: TriangleMesh) -> None:
    T = make_pose(None, np.array([0.0, 0.0, TABLE_TOP]))
    result = validate_pose(TABLE, box, T, "Place", support="table_0")
    assert result.stable and result.support == "table_0" and not result.support_inferred
    penetrating = validate_pose(TABLE, box, make_pose(None, np.array([0.0, 0.0, 0.74])), "Place")
    assert penetrating.verdict == "penetrating" and penetrating.support == "table_0"


def test_predicted_on_a_board_but_tipped_onto_the_floor_is_unstable(box: TriangleMesh) -> None:
    # The centre of mass 2 cm past the board's edge: the box tips until it touches the floor,
    # within the 5 mm / 5 deg settle limits, so only the support rule catches it.
    T = make_pose(None, np.array([0.02, 0.0, MAT_H + 0.002]))
    result = validate_pose(MAT, box, T, "Place")
    assert result.support == "table_0" and result.support_inferred
    assert result.translation_m < 0.005 and result.rotation_deg < 5.0
    assert result.verdict == "unstable" and "resting on the floor" in result.reason
    assert "floor/0" in result.contacts


def test_on_the_floor_itself_is_stable(box: TriangleMesh) -> None:
    result = validate_pose(MAT, box, make_pose(None, np.array([0.3, 0.0, 0.001])), "Place")
    assert result.stable and result.support == "floor", result.reason


def _stepped_object_physics(pieces_world: dict[str, np.ndarray]) -> PhysicsScene:
    """A 10 x 10 x 7 cm block on a 2 x 2 x 3 cm peg under one end, as two convex pieces."""
    import mujoco

    body_lo, body_hi = [-0.05, -0.05, 0.03], [0.05, 0.05, 0.1]
    peg_lo, peg_hi = [-0.05, -0.01, 0.0], [-0.03, 0.01, 0.03]
    mesh = merge_meshes(box_mesh(body_lo, body_hi), box_mesh(peg_lo, peg_hi))
    mass, com, inertia = mass_properties(mesh, 500.0)
    parts = [box_vertices(body_lo, body_hi), box_vertices(peg_lo, peg_hi)]
    model = mujoco.MjModel.from_xml_string(build_mjcf(pieces_world, parts, mass, com, inertia))
    return PhysicsScene(model, mujoco.MjData(model), tuple(pieces_world), len(pieces_world),
                        mass, np.concatenate(parts), pieces_world)  # fmt: skip


def test_predicted_on_one_table_but_carried_by_another_is_unstable() -> None:
    # The peg's tip (the lowest points) is 2 mm over the low table; the block's base is 1 mm
    # over the high table beside it, which catches the block with the peg 1 mm in the air.
    low, high = 0.70, 0.731
    pieces = {**FLOOR, "table_0/0": box_vertices([-0.5, -0.5, 0.6], [-0.028, 0.5, low]),
              "table_1/0": box_vertices([-0.025, -0.5, 0.6], [0.5, 0.5, high])}  # fmt: skip
    physics = _stepped_object_physics(pieces)
    T = make_pose(None, np.array([0.0, 0.0, low + 0.002]))
    result = validate_pose_in(physics, T, "Place")
    assert result.support == "table_0"
    assert result.translation_m < 0.002 and result.contacts == ("table_1/0",)
    assert result.verdict == "unstable" and "not touching its support 'table_0'" in result.reason
    # on the table that carries it, it rests, but a quarter of the block is over the lower
    # table beside it (the peg hangs there): at rest, yet not placed on table_1
    carried = validate_pose_in(physics, T, "Place", support="table_1")
    assert carried.verdict == "unstable" and "overhangs its support" in carried.reason
    assert carried.footprint_distance_m == 0.0 and 0.15 < carried.unsupported_fraction < 0.4


def test_hang_infers_the_hook_not_the_floor(box: TriangleMesh) -> None:
    # A box with its top face on a horizontal bar cannot hang (it falls), but the support
    # inferred at the predicted pose is the bar, the nearest part that is not the floor.
    bar = {**FLOOR, "hook_0/0": prism_vertices([0, -0.1, 1.0], [0, 0.1, 1.0], 0.005)}
    T = make_pose(None, np.array([0.3, 0.0, 0.5]))
    result = validate_pose(bar, box, T, "Hang")
    assert result.support == "hook_0" and result.verdict == "unstable"


# -- support names are parts, not prefixes -----------------------------------------------------

TWO_TABLES = {
    **FLOOR,
    "table_1/0": box_vertices([-1.5, -0.5, 0.7], [-0.7, 0.5, TABLE_TOP]),
    "table_10/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, TABLE_TOP]),
}
"""Two tables whose part names share a prefix: ``table_1`` is not ``table_10``."""


def test_a_given_support_does_not_match_a_part_that_only_shares_its_prefix(
    box: TriangleMesh,
) -> None:
    # The box rests on table_10; naming table_1 as its support must not accept it.
    T = make_pose(None, np.array([0.0, 0.0, TABLE_TOP]))
    wrong = validate_pose(TWO_TABLES, box, T, "Place", support="table_1")
    assert wrong.contacts == ("table_10/0",)
    assert wrong.verdict == "unstable" and "not touching its support 'table_1'" in wrong.reason
    assert validate_pose(TWO_TABLES, box, T, "Place", support="table_10").stable
    assert validate_pose(TWO_TABLES, box, T, "Place", support="table_10/0").stable


def test_a_part_whose_name_starts_with_floor_is_not_the_floor(box: TriangleMesh) -> None:
    # A hanging rail called "floorlamp_0" is a part like any other, not floor to be excluded.
    rail = {**FLOOR, "floorlamp_0/0": prism_vertices([0, -0.1, 1.0], [0, 0.1, 1.0], 0.005)}
    T = make_pose(None, np.array([0.3, 0.0, 0.5]))
    hulls = SceneHulls.from_pieces(rail)
    assert infer_support(hulls, box.vertices, T, "hang", ValidationConfig()) == "floorlamp_0"
