"""Recording the object's motion during a pose check (Trajectory)."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms.assembly import box_vertices
from afford_sim.validation import (
    PhysicsScene,
    Trajectory,
    ValidationConfig,
    build_physics_scene,
    validate_pose_in,
)
from afford_sim.validation.protocol import settled_error

pytest.importorskip("mujoco")

TABLE_TOP = 0.75
TABLE = {"floor/0": box_vertices([-2.0, -2.0, -0.1], [2.0, 2.0, 0.0]),
         "table_0/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, TABLE_TOP])}  # fmt: skip
CONFIG = ValidationConfig()


@pytest.fixture(scope="module")
def physics() -> PhysicsScene:
    return build_physics_scene(TABLE, box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]))


def on_table(x: float = 0.0, dz: float = 0.0) -> np.ndarray:
    return make_pose(None, np.array([x, 0.0, TABLE_TOP + dz]))


def test_stable_check_records_lifted_start_to_final_pose(physics: PhysicsScene) -> None:
    trajectory = Trajectory()
    result = validate_pose_in(physics, on_table(), "Place", trajectory=trajectory)
    times, poses = trajectory.as_arrays()
    assert result.stable, result.reason
    assert times.shape == (len(trajectory),) and poses.shape == (len(trajectory), 4, 4)
    assert times[0] == 0.0 and np.all(np.diff(times) > 0)
    lifted = on_table(dz=CONFIG.clearance_m)
    np.testing.assert_allclose(poses[0], lifted, atol=1e-12)
    np.testing.assert_allclose(poses[-1], physics.object_pose(), atol=1e-12)  # the final state
    # the hold ends early once the box provably holds still (ValidationConfig.hold_early_exit)
    held = times[-1] - result.settle_time_s
    assert CONFIG.hold_min_time_s - 1e-9 <= held <= CONFIG.hold_time_s + 1e-9
    np.testing.assert_allclose(np.diff(times)[:-1], 0.02, atol=1e-9)  # every_s
    dt, _ = settled_error(on_table(), poses[-1], 0.0, CONFIG.max_settle_drop_m)
    assert dt == pytest.approx(result.translation_m, abs=1e-12)


def test_the_whole_hold_is_recorded_without_the_early_exit(physics: PhysicsScene) -> None:
    from dataclasses import replace

    trajectory = Trajectory()
    config = replace(CONFIG, hold_early_exit=False)
    result = validate_pose_in(physics, on_table(), "Place", config=config, trajectory=trajectory)
    times, _ = trajectory.as_arrays()
    assert result.stable, result.reason
    assert times[-1] == pytest.approx(result.settle_time_s + CONFIG.hold_time_s)


def test_falling_check_ends_at_its_final_pose(physics: PhysicsScene) -> None:
    trajectory = Trajectory(every_s=0.01)
    result = validate_pose_in(physics, on_table(x=0.53), "Place", trajectory=trajectory)
    times, poses = trajectory.as_arrays()
    assert result.verdict == "unstable"
    assert np.all(np.diff(times) > 0) and poses[0][2, 3] == pytest.approx(0.755)
    assert poses[-1][2, 3] < 0.2  # on the floor
    np.testing.assert_allclose(poses[-1], physics.object_pose(), atol=1e-12)


def test_recording_does_not_change_the_verdict(physics: PhysicsScene) -> None:
    for T in (on_table(), on_table(x=0.47), on_table(dz=0.05), on_table(x=0.53)):
        plain = validate_pose_in(physics, T, "Place")
        recorded = validate_pose_in(physics, T, "Place", trajectory=Trajectory(every_s=0.013))
        assert recorded == plain


def test_penetrating_start_records_nothing_and_reuse_clears(physics: PhysicsScene) -> None:
    trajectory = Trajectory()
    validate_pose_in(physics, on_table(), "Place", trajectory=trajectory)
    assert len(trajectory) > 0
    result = validate_pose_in(physics, on_table(dz=-0.01), "Place", trajectory=trajectory)
    assert result.verdict == "penetrating" and len(trajectory) == 0
    times, poses = trajectory.as_arrays()
    assert times.shape == (0,) and poses.shape == (0, 4, 4)


@pytest.mark.parametrize("every", [0.0, -1.0, float("nan")])
def test_bad_interval_raises_config_error(every: float) -> None:
    with pytest.raises(ConfigError, match="every_s"):
        Trajectory(every_s=every)
