"""PyBullet and MuJoCo agree on the physical facts of tests/validation/test_settle.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.rotations import rpy_matrix
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms.assembly import box_vertices
from afford_sim.validation import (
    Trajectory,
    ValidationConfig,
    build_physics_scene,
    validate_pose,
    validate_pose_in,
)

pytest.importorskip("mujoco")
pytest.importorskip("pybullet")

from afford_sim.validation.bullet import (
    BulletScene,
    build_bullet_scene,
    validate_pose_bullet,
    validate_pose_bullet_in,
)

TABLE_TOP = 0.75
FLOOR = {"floor/0": box_vertices([-2.0, -2.0, -0.1], [2.0, 2.0, 0.0])}
TABLE = {**FLOOR, "table_0/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, TABLE_TOP])}


@pytest.fixture(scope="module")
def box() -> TriangleMesh:
    return box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1])


@pytest.fixture(scope="module")
def bullet_table(box: TriangleMesh) -> BulletScene:
    with build_bullet_scene(TABLE, box) as scene:
        yield scene


def on_table(x: float = 0.0, dz: float = 0.0) -> np.ndarray:
    return make_pose(None, np.array([x, 0.0, TABLE_TOP + dz]))


CASES = {
    "resting": (on_table(), "stable"),
    "in the air": (on_table(dz=0.05), "unstable"),
    "over the edge": (on_table(x=0.53), "unstable"),
    "mostly on the table": (on_table(x=0.447), "stable"),
    "a fifth over the edge": (on_table(x=0.47), "unstable"),
    "penetrating": (on_table(dz=-0.01), "penetrating"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_engines_agree_on_the_table(
    case: str, box: TriangleMesh, bullet_table: BulletScene
) -> None:
    T, expected = CASES[case]
    mujoco_result = validate_pose_in(build_physics_scene(TABLE, box), T, "Place", support="table_0")
    bullet_result = validate_pose_bullet_in(bullet_table, T, "Place", support="table_0")
    assert mujoco_result.verdict == expected, mujoco_result.reason
    assert bullet_result.verdict == expected, bullet_result.reason


def test_bullet_measures_like_mujoco(bullet_table: BulletScene) -> None:
    resting = validate_pose_bullet_in(bullet_table, on_table(), "Place", support="table_0")
    assert resting.contacts == ("table_0/0",) and resting.translation_m < 1e-3
    assert 0.0 < resting.settle_time_s < 1.0
    fallen = validate_pose_bullet_in(bullet_table, on_table(x=0.53), "Place")
    assert fallen.translation_m > 0.3 and fallen.rotation_deg > 45.0
    penetrating = validate_pose_bullet_in(bullet_table, on_table(dz=-0.01), "Place")
    assert penetrating.max_penetration_m == pytest.approx(0.01, abs=5e-4)
    assert penetrating.settle_time_s == 0.0


@pytest.mark.parametrize(("angle_deg", "stable"), [(30.0, False), (10.0, True)])
def test_bullet_slope_slides_only_past_the_friction_angle(
    box: TriangleMesh, angle_deg: float, stable: bool
) -> None:
    T_world_slope = make_pose(rpy_matrix(0.0, math.radians(angle_deg), 0.0),
                              np.array([0.0, 0.0, 0.5]))  # fmt: skip
    slab = box_vertices([-0.5, -0.3, -0.05], [0.5, 0.3, 0.0]) @ T_world_slope[:3, :3].T
    pieces = {**FLOOR, "slope/0": slab + T_world_slope[:3, 3]}
    bullet = validate_pose_bullet(pieces, box, T_world_slope, "Place", support="slope")
    assert bullet.stable is stable, bullet.reason


def test_fill_needs_a_source_and_the_opening_up_in_bullet(bullet_table: BulletScene) -> None:
    assert validate_pose_bullet_in(bullet_table, on_table(), "Fill").verdict == "not_checkable"
    tap = np.array([[0.0, 0.0, TABLE_TOP + 0.4]])
    assert validate_pose_bullet_in(bullet_table, on_table(), "Fill", sources_world=tap).stable
    T_side = make_pose(rpy_matrix(math.pi / 2, 0.0, 0.0), np.array([0.0, 0.05, TABLE_TOP + 0.05]))
    side = validate_pose_bullet_in(bullet_table, T_side, "Fill", sources_world=tap)
    assert side.verdict == "unstable" and "opening axis" in side.reason


def test_missing_pybullet_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from afford_sim.errors import DependencyNotInstalled
    from afford_sim.validation.bullet import require_pybullet

    monkeypatch.setitem(sys.modules, "pybullet", None)
    with pytest.raises(DependencyNotInstalled, match=r'pip install "afford-sim\[bullet\]"'):
        require_pybullet()


def test_config_thresholds_are_shared(bullet_table: BulletScene) -> None:
    strict = ValidationConfig(max_penetration_m=0.0, clearance_m=0.0, max_solid_lift_m=0.0)
    T = on_table(dz=-0.0005)
    assert validate_pose_bullet_in(bullet_table, T, "Place", strict).verdict == "penetrating"


# -- support inference and trajectories go through the same protocol ---------------------------


def test_bullet_infers_the_same_support(box: TriangleMesh, bullet_table: BulletScene) -> None:
    resting = validate_pose_bullet_in(bullet_table, on_table(), "Place")
    assert resting.stable and resting.support == "table_0" and resting.support_inferred
    mat = {**FLOOR, "table_0/0": box_vertices([-0.5, -0.5, 0.0], [0.0, 0.5, 0.004])}
    T = make_pose(None, np.array([0.02, 0.0, 0.006]))  # tips off the board onto the floor
    mj = validate_pose(mat, box, T, "Place")
    bt = validate_pose_bullet(mat, box, T, "Place")
    assert (mj.verdict, mj.support) == (bt.verdict, bt.support) == ("unstable", "table_0")
    assert "resting on the floor" in bt.reason


def test_bullet_records_a_trajectory(bullet_table: BulletScene) -> None:
    trajectory = Trajectory(every_s=0.05)
    result = validate_pose_bullet_in(bullet_table, on_table(), "Place", trajectory=trajectory)
    times, poses = trajectory.as_arrays()
    assert result.stable and len(times) > 10 and np.all(np.diff(times) > 0)
    assert poses[0][2, 3] == pytest.approx(TABLE_TOP + ValidationConfig().clearance_m)
    np.testing.assert_allclose(poses[-1], bullet_table.object_pose(), atol=1e-12)
    # PyBullet always holds in full (its contacts at rest flicker), early exit or not
    config = ValidationConfig()
    assert config.hold_early_exit
    assert times[-1] == pytest.approx(result.settle_time_s + config.hold_time_s, abs=0.05)


def test_an_object_of_more_than_127_convex_pieces_keeps_them_all(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A 2 m plank of 200 pieces across two blocks rests on both ends in both engines.

    PyBullet's createMultiBody silently keeps 127 links: with the pieces on links, the plank
    lost its far 73 pieces, rested on the near block only and tipped off it.
    """
    from afford_sim.validation import bullet_scene, mujoco_scene

    plank = box_mesh([0.0, -0.05, 0.0], [2.0, 0.05, 0.02])
    pieces = [box_vertices([0.01 * k, -0.05, 0.0], [0.01 * (k + 1), 0.05, 0.02])
              for k in range(200)]  # fmt: skip
    for module in (bullet_scene, mujoco_scene):
        if hasattr(module, "collision_pieces"):
            monkeypatch.setattr(module, "collision_pieces", lambda *a, **k: pieces)
    blocks = {**FLOOR, "near/0": box_vertices([-0.05, -0.2, 0.0], [0.1, 0.2, 0.3]),
              "far/0": box_vertices([1.9, -0.2, 0.0], [2.05, 0.2, 0.3])}  # fmt: skip
    T = make_pose(None, np.array([0.0, 0.0, 0.3]))
    with build_bullet_scene(blocks, plank) as scene:
        scene.set_pose(T)
        scene.step(1000)  # 2 s
        moved = scene.object_pose()
        touching = {name for name, _, _ in scene.contacts()}
    assert np.linalg.norm(moved[:3, 3] - T[:3, 3]) < 0.002
    assert moved[2, 2] > math.cos(math.radians(0.5))
    assert {"near/0", "far/0"} <= touching


def test_a_many_piece_object_rests_on_its_true_surface(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every piece carries the thin collision margin (a URDF's hulls keep 1 mm: 1.09 mm up)."""
    from afford_sim.validation import bullet_scene

    box = box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1])
    pieces = [box_vertices([-0.05 + 0.005 * k, -0.05, 0.0], [-0.045 + 0.005 * k, 0.05, 0.1])
              for k in range(20)]  # fmt: skip
    monkeypatch.setattr(bullet_scene, "collision_pieces", lambda *a, **k: pieces)
    with build_bullet_scene(FLOOR, box) as scene:
        scene.set_pose(make_pose(None, np.array([0.0, 0.0, 0.002])))
        scene.step(500)
        z = scene.object_pose()[2, 3]
    assert 0.0 <= z < 0.0005


def test_a_rod_that_rolls_onto_a_facet_lies_as_predicted_in_both_engines() -> None:
    """Pose error modulo the object's symmetry: a turn about its own axis is no error."""
    from afford_sim.geometry.primitives import revolve_profile

    profile = np.array([[0.0, -0.05], [0.008, -0.05], [0.008, 0.05], [0.0, 0.05]])
    rod = revolve_profile(profile, 10)  # a 10-sided rod, 0.3 mm from round: symmetric
    lying = rpy_matrix(0.0, math.pi / 2, 0.0)  # its axis along world x
    roll = rpy_matrix(math.radians(12.0), 0.0, 0.0)  # 12 deg off a facet: it rolls back
    R = roll @ lying
    z0 = -float((rod.vertices @ R.T)[:, 2].min())
    T = make_pose(R, np.array([0.0, 0.0, TABLE_TOP + z0]))
    for result in (validate_pose(TABLE, rod, T, "Place", support="table_0"),
                   validate_pose_bullet(TABLE, rod, T, "Place", support="table_0")):  # fmt: skip
        assert result.verdict == "stable", result.reason
        assert result.rotation_deg < 1.0
