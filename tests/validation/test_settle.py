"""Physical facts of pose validation, on scenes built in code (boxes, a prism hook, the mug)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import ConfigError, FrameError, ShapeError, SimulationError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.rotations import rpy_matrix
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms.assembly import box_vertices, prism_vertices
from afford_sim.validation import (
    PhysicsScene,
    PoseValidation,
    ValidationConfig,
    build_physics_scene,
    validate_pose,
    validate_pose_in,
)
from afford_sim.validation.rigid_body import mass_properties, object_convex_pieces

pytest.importorskip("mujoco")

TABLE_TOP = 0.75
FLOOR = {"floor/0": box_vertices([-2.0, -2.0, -0.1], [2.0, 2.0, 0.0])}
TABLE = {**FLOOR, "table_0/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, TABLE_TOP])}
HOOK_Z, HOOK_R = 1.0, 0.005


@pytest.fixture(scope="module")
def box() -> TriangleMesh:
    return box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1])


@pytest.fixture(scope="module")
def table_physics(box: TriangleMesh) -> PhysicsScene:
    return build_physics_scene(TABLE, box)


def on_table(x: float = 0.0, dz: float = 0.0) -> np.ndarray:
    return make_pose(None, np.array([x, 0.0, TABLE_TOP + dz]))


def test_box_resting_on_table_is_stable(box: TriangleMesh) -> None:
    result = validate_pose(TABLE, box, on_table(), "Place", support="table_0")
    assert result.stable and result.verdict == "stable", result.reason
    assert result.translation_m < 1e-3 and result.rotation_deg < 0.5
    assert result.contacts == ("table_0/0",)
    assert 0.0 < result.settle_time_s < 1.0  # early exit, far below the 2 s limit
    summary = result.to_dict()
    assert summary["stable"] is True and summary["verdict"] == "stable"
    assert set(summary) >= {"stable", "reason", "translation_m", "rotation_deg", "settle_time_s"}


def test_box_5cm_above_its_pose_falls_and_is_unstable(table_physics: PhysicsScene) -> None:
    result = validate_pose_in(table_physics, on_table(dz=0.05), "Place")
    assert result.verdict == "unstable" and not result.stable
    # from the predicted pose, less the 1.5 cm drop a scan's noise may explain
    assert result.translation_m == pytest.approx(0.05 - 0.015, abs=2e-3)
    assert "settled" in result.reason


def test_box_over_the_table_edge_falls(table_physics: PhysicsScene) -> None:
    # Centre of mass 3 cm outside the edge at x = 0.5.
    result = validate_pose_in(table_physics, on_table(x=0.53), "Place", support="table_0")
    assert result.verdict == "unstable"
    assert result.translation_m > 0.3 and result.rotation_deg > 45.0


def test_box_mostly_on_the_table_stays(table_physics: PhysicsScene) -> None:
    # its side 3 mm inside the table's edge
    result = validate_pose_in(table_physics, on_table(x=0.447), "Place", support="table_0")
    assert result.stable, result.reason


def test_box_a_fifth_over_the_edge_rests_but_is_not_placed(table_physics: PhysicsScene) -> None:
    result = validate_pose_in(table_physics, on_table(x=0.47), "Place", support="table_0")
    assert result.verdict == "unstable" and "overhangs its support" in result.reason


def _slope_scene(angle_rad: float) -> tuple[dict[str, np.ndarray], np.ndarray]:
    T_world_slope = make_pose(rpy_matrix(0.0, angle_rad, 0.0), np.array([0.0, 0.0, 0.5]))
    slab = box_vertices([-0.5, -0.3, -0.05], [0.5, 0.3, 0.0]) @ T_world_slope[:3, :3].T
    return {**FLOOR, "slope/0": slab + T_world_slope[:3, 3]}, T_world_slope


@pytest.mark.parametrize(("angle_deg", "stable"), [(30.0, False), (10.0, True)])
def test_box_on_a_slope_slides_only_past_the_friction_angle(
    box: TriangleMesh, angle_deg: float, stable: bool
) -> None:
    # Friction 0.5: the box slides where tan(angle) > 0.5 (26.6 deg).
    pieces, T_world_slope = _slope_scene(math.radians(angle_deg))
    result = validate_pose(pieces, box, T_world_slope, "Place", support="slope")
    assert result.stable is stable, result.reason


def test_interpenetrating_pose_is_penetrating(table_physics: PhysicsScene) -> None:
    result = validate_pose_in(table_physics, on_table(dz=-0.01), "Place")
    assert result.verdict == "penetrating" and not result.stable
    assert result.max_penetration_m == pytest.approx(0.01, abs=1e-4)
    assert result.settle_time_s == 0.0


def test_touching_within_the_penetration_tolerance_is_simulated(
    table_physics: PhysicsScene,
) -> None:
    result = validate_pose_in(table_physics, on_table(dz=-0.0005), "Place")
    assert result.verdict == "stable", result.reason


def test_fill_needs_a_source_and_the_opening_up(table_physics: PhysicsScene) -> None:
    # An upright container on a bare table is no Fill: nothing pours into it.
    bare = validate_pose_in(table_physics, on_table(), "Fill-box")
    assert bare.verdict == "not_checkable" and not bare.stable
    assert "no source" in bare.reason and bare.settle_time_s == 0.0
    tap = np.array([0.0, 0.0, TABLE_TOP + 0.4])  # 30 cm above the box's open top
    upright = validate_pose_in(table_physics, on_table(), "Fill-box", sources_world=tap)
    assert upright.stable, upright.reason
    T_side = make_pose(rpy_matrix(math.pi / 2, 0.0, 0.0), np.array([0.0, 0.05, TABLE_TOP + 0.05]))
    side = validate_pose_in(table_physics, T_side, "Fill", sources_world=tap)
    assert side.verdict == "unstable" and "opening axis" in side.reason
    assert validate_pose_in(table_physics, T_side, "Place").stable


def test_placed_on_the_wrong_support_is_unstable(table_physics: PhysicsScene) -> None:
    result = validate_pose_in(table_physics, on_table(), "Place", support="shelf")
    assert result.verdict == "unstable" and "not touching" in result.reason


# -- the mug on a hook --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def mug_setup(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[TriangleMesh, float, np.ndarray, Path]:
    """The mug, its density, its hanging pose on the hook, and a decomposition cache."""
    scenes = pytest.importorskip("afford_sim.scenes")
    pytest.importorskip("coacd")
    mug, spec = scenes.build_object("mug"), scenes.object_spec("mug")
    cache = tmp_path_factory.mktemp("coacd")
    object_convex_pieces(mug, cache_dir=cache)  # the one-off decomposition (~2.5 s)
    hole = spec.parts["handle_hole"]
    centre = np.asarray(hole.center)
    _, com, _ = mass_properties(mug, spec.density_kg_m3)
    d = com - centre  # pitch the mug so its centre of mass hangs below the hole's centre
    R = rpy_matrix(0.0, math.atan2(d[0], -d[2]), 0.0)
    top_of_hole_on_hook = np.array([0.0, 0.0, HOOK_Z + HOOK_R - hole.radius]) - R @ centre
    return mug, spec.density_kg_m3, make_pose(R, top_of_hole_on_hook), cache


def test_mug_is_decomposed_and_cached(mug_setup: tuple, tmp_path: Path) -> None:
    mug, _, _, cache = mug_setup
    pieces = object_convex_pieces(mug, cache_dir=cache)
    assert len(pieces) > 3 and all(p.shape[1] == 3 for p in pieces)
    assert len(list(Path(cache).glob("*.npz"))) == 1
    box_pieces = object_convex_pieces(box_mesh([0, 0, 0], [1, 1, 1]), cache_dir=tmp_path)
    assert len(box_pieces) == 1 and not list(tmp_path.iterdir())  # convex: no decomposition


def test_mug_hung_by_its_handle_stays(mug_setup: tuple) -> None:
    mug, density, T_hang, cache = mug_setup
    hook = {**FLOOR, "hook/0": prism_vertices([0, -0.1, HOOK_Z], [0, 0.1, HOOK_Z], HOOK_R)}
    result = validate_pose(hook, mug, T_hang, "Hang-mug", support="hook",
                           density_kg_m3=density, cache_dir=cache)  # fmt: skip
    assert result.stable, result.reason
    assert result.contacts == ("hook/0",)


def test_mug_on_its_hook_infers_the_hook_as_support(mug_setup: tuple) -> None:
    mug, density, T_hang, cache = mug_setup
    wall = box_vertices([-0.3, 0.12, 0.5], [0.3, 0.15, 1.5])  # behind the hook, not touching
    hook = {**FLOOR, "wall/0": wall,
            "hook/0": prism_vertices([0, -0.1, HOOK_Z], [0, 0.12, HOOK_Z], HOOK_R)}  # fmt: skip
    result = validate_pose(hook, mug, T_hang, "Hang", density_kg_m3=density, cache_dir=cache)
    assert result.stable, result.reason
    assert result.support == "hook" and result.support_inferred


def test_mug_falls_when_the_hook_is_removed(mug_setup: tuple) -> None:
    mug, density, T_hang, cache = mug_setup
    result = validate_pose(FLOOR, mug, T_hang, "Hang", density_kg_m3=density, cache_dir=cache)
    assert result.verdict == "unstable" and result.translation_m > 0.5


def test_mug_standing_on_a_table_is_not_hanging(mug_setup: tuple) -> None:
    mug, density, _, cache = mug_setup
    result = validate_pose(TABLE, mug, on_table(), "Hang", density_kg_m3=density, cache_dir=cache)
    assert result.verdict == "unstable" and "standing on" in result.reason
    placed = validate_pose(TABLE, mug, on_table(), "Place", density_kg_m3=density,
                           cache_dir=cache)  # fmt: skip
    assert placed.stable, placed.reason


# -- divergence is "invalid", never stable ----------------------------------------------------


def test_huge_timestep_diverges_to_invalid(table_physics: PhysicsScene) -> None:
    config = ValidationConfig(timestep_s=1e3, settle_time_s=2e3, hold_time_s=2e3)
    result = validate_pose_in(table_physics, on_table(), "Place", config)
    assert result.verdict == "invalid" and not result.stable
    assert "diverged" in result.reason


def test_nan_in_the_state_is_invalid(
    table_physics: PhysicsScene, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    import mujoco

    monkeypatch.chdir(tmp_path)  # MuJoCo's own handler would log the bad qpos to ./MUJOCO_LOG.TXT

    step = mujoco.mj_step

    def poisoned(model: object, data: object, nstep: int = 1) -> None:
        step(model, data, nstep)
        data.qpos[0] = np.nan  # type: ignore[attr-defined]

    monkeypatch.setattr(mujoco, "mj_step", poisoned)
    result = validate_pose_in(table_physics, on_table(), "Place")
    assert result.verdict == "invalid" and not result.stable
    assert result.to_dict()["translation_m"] is None


def test_a_mujoco_warning_is_invalid(
    table_physics: PhysicsScene, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mujoco

    step = mujoco.mj_step

    def warned(model: object, data: object, nstep: int = 1) -> None:
        step(model, data, nstep)
        data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number += 1  # type: ignore[attr-defined]

    monkeypatch.setattr(mujoco, "mj_step", warned)
    result = validate_pose_in(table_physics, on_table(), "Place")
    assert result.verdict == "invalid" and "mjWARN_BADQACC" in result.reason


def test_a_start_that_overflows_the_contact_buffers_is_penetrating_not_invalid(
    table_physics: PhysicsScene, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A pose set deep in a dense scan fills MuJoCo's arena before anything moves."""
    import mujoco

    forward, step = mujoco.mj_forward, mujoco.mj_step

    def full(model: object, data: object) -> None:
        forward(model, data)
        data.warning[mujoco.mjtWarning.mjWARN_CNSTRFULL].number += 1  # type: ignore[attr-defined]

    monkeypatch.setattr(mujoco, "mj_forward", full)
    result = validate_pose_in(table_physics, on_table(dz=-0.05), "Place")
    assert result.verdict == "penetrating" and "deep inside" in result.reason

    # an overflow while it moves is still a breakdown of the simulation
    monkeypatch.setattr(mujoco, "mj_forward", forward)

    def full_later(model: object, data: object, nstep: int = 1) -> None:
        step(model, data, nstep)
        data.warning[mujoco.mjtWarning.mjWARN_CNSTRFULL].number += 1  # type: ignore[attr-defined]

    monkeypatch.setattr(mujoco, "mj_step", full_later)
    assert validate_pose_in(table_physics, on_table(), "Place").verdict == "invalid"


def test_an_arena_overflow_is_checked_again_on_a_bigger_arena(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A board on a table of 100 tiles makes more contacts than a 1 MiB arena holds."""
    import afford_sim.validation.mujoco_scene as mujoco_scene

    # 5 cm tiles overlapping by 1 mm (no seams for the footprint's support probe to fall in)
    tiles = {f"table_0/{i * 10 + j}": box_vertices([-0.25 + 0.05 * i, -0.25 + 0.05 * j, 0.7],
                                                   [-0.199 + 0.05 * i, -0.199 + 0.05 * j,
                                                    TABLE_TOP])
             for i in range(10) for j in range(10)}  # fmt: skip
    board = box_mesh([-0.15, -0.15, 0.0], [0.15, 0.15, 0.02])
    T = on_table(0.01)
    roomy = validate_pose_in(build_physics_scene(tiles, board), T, "Place", support="table_0")
    assert roomy.verdict == "stable", roomy.reason
    small = build_physics_scene(tiles, board, memory_mb=1)
    assert small.memory_mb == 1 and 'memory="1M"' in small.xml
    monkeypatch.setattr(mujoco_scene, "MAX_MEMORY_MB", 1)  # no retry: what the overflow gives
    overflowed = validate_pose_in(small, T, "Place", support="table_0")
    assert overflowed.verdict == "invalid" and "overflowed" in overflowed.reason
    monkeypatch.setattr(mujoco_scene, "MAX_MEMORY_MB", 64)
    again = validate_pose_in(small, T, "Place", support="table_0")
    assert again.verdict == roomy.verdict, again.reason
    assert small.memory_mb == 1  # the retry compiled a model of its own
    bigger = small.with_arena(4)
    assert bigger.memory_mb == 4 and bigger.model.narena == 4 * 2**20


def test_a_model_not_written_by_build_mjcf_cannot_grow_its_arena(
    table_physics: PhysicsScene,
) -> None:
    import dataclasses

    bare = dataclasses.replace(table_physics, xml="")
    with pytest.raises(SimulationError, match="not written by build_mjcf"):
        bare.with_arena(128)


# -- bad input raises typed errors ----------------------------------------------------------------


def test_non_finite_pose_raises_shape_error(table_physics: PhysicsScene) -> None:
    T = on_table()
    T[0, 3] = np.nan
    with pytest.raises(ShapeError, match="finite"):
        validate_pose_in(table_physics, T, "Place")


def test_non_rigid_pose_raises_frame_error(table_physics: PhysicsScene) -> None:
    T = on_table()
    T[:3, :3] *= 2.0
    with pytest.raises(FrameError, match="rigid"):
        validate_pose_in(table_physics, T, "Place")


def test_unknown_affordance_raises_config_error(table_physics: PhysicsScene) -> None:
    with pytest.raises(ConfigError, match="Place, Hang or Fill"):
        validate_pose_in(table_physics, on_table(), "Juggle")


def test_mesh_without_volume_raises_shape_error() -> None:
    flat = TriangleMesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float),
                        np.array([[0, 1, 2], [1, 3, 2]]))  # fmt: skip
    with pytest.raises(ShapeError, match="positive volume"):
        validate_pose(TABLE, flat, on_table(), "Place")


def test_bad_density_and_config_raise_config_error(box: TriangleMesh) -> None:
    with pytest.raises(ConfigError, match="density"):
        validate_pose(TABLE, box, on_table(), "Place", density_kg_m3=-1.0)
    with pytest.raises(ConfigError, match="timestep_s"):
        ValidationConfig(timestep_s=0.0)
    with pytest.raises(ConfigError, match="clearance_m"):
        ValidationConfig(clearance_m=float("nan"))


def test_uncompilable_model_raises_simulation_error(box: TriangleMesh) -> None:
    with pytest.raises(SimulationError, match="could not compile"):
        validate_pose(TABLE, box, on_table(), "Place", density_kg_m3=1e-12)


def test_bad_scene_piece_raises_shape_error(box: TriangleMesh) -> None:
    with pytest.raises(ShapeError, match="pieces_world"):
        validate_pose({"p/0": np.zeros((2, 3))}, box, on_table(), "Place")


def test_pose_validation_rejects_unknown_verdict() -> None:
    with pytest.raises(ValueError, match="verdict"):
        PoseValidation("maybe", "")  # type: ignore[arg-type]


def test_mujoco_warnings_go_to_logging_not_to_a_log_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """MuJoCo's own handler appends its warnings to MUJOCO_LOG.TXT in the current folder."""
    import logging

    import mujoco

    from afford_sim.validation.mujoco_scene import route_mujoco_warnings

    monkeypatch.chdir(tmp_path)
    physics = build_physics_scene(TABLE, box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]))
    assert mujoco.get_mju_user_warning() is not None  # installed by building a model
    route_mujoco_warnings.cache_clear()
    assert route_mujoco_warnings() is False  # a handler is there: left as it is
    physics.data.qpos[0] = np.nan  # MuJoCo warns (bad qpos) and resets the state
    with caplog.at_level(logging.INFO, logger="afford_sim.mujoco"):
        mujoco.mj_step(physics.model, physics.data)
    assert "QPOS" in caplog.text, caplog.text
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize("bad", [0, -4, 2.5, True, "64"])
def test_an_arena_that_is_not_a_whole_number_of_mib_is_refused(bad: object) -> None:
    with pytest.raises(ConfigError, match="memory_mb"):
        build_physics_scene(TABLE, box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]),
                            memory_mb=bad)  # type: ignore[arg-type]  # fmt: skip


def test_the_arena_retry_rule() -> None:
    from afford_sim.validation.mujoco_scene import MAX_MEMORY_MB, bigger_arena
    from afford_sim.validation.protocol import OVERFLOW

    assert bigger_arena(f"MuJoCo raised mjWARN_CNSTRFULL: its {OVERFLOW}", 64) == 256
    assert bigger_arena(f"... {OVERFLOW}", 512) == MAX_MEMORY_MB  # capped
    assert bigger_arena(f"... {OVERFLOW}", MAX_MEMORY_MB) is None
    assert bigger_arena("place: at rest and held as predicted", 64) is None
