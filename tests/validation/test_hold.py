"""The hold phase's early exit (:func:`afford_sim.validation.protocol.hold`).

A scripted engine moves the object along a given law, so each case's expected end is known
from the law alone: still objects end at ``hold_min_time_s``, a creep that would stay within a
quarter of the limits ends early, one that would not (or anything accelerating) is held in full.
A real MuJoCo check keeps its verdict with and without the early exit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.transforms import make_pose
from afford_sim.validation import ValidationConfig
from afford_sim.validation.protocol import hold

CONFIG = ValidationConfig()


class Scripted:
    """Object at ``x(t)`` along +x (metres) for simulated time ``t``; speeds by differences."""

    def __init__(self, x: Callable[[float], float], dt: float = CONFIG.timestep_s) -> None:
        self.x, self.dt, self.n = x, dt, 0

    def step(self, n: int) -> None:
        self.n += n

    def object_pose(self) -> np.ndarray:
        return make_pose(None, np.array([self.x(self.n * self.dt), 0.0, 0.0]))

    def velocities(self) -> tuple[float, float]:
        t = self.n * self.dt
        return abs(self.x(t) - self.x(t - self.dt)) / self.dt, 0.0


def _run(x: Callable[[float], float], config: ValidationConfig = CONFIG) -> float:
    engine = Scripted(x)
    return hold(engine, config, engine.object_pose())  # type: ignore[arg-type]


def test_a_still_object_is_held_only_the_minimum() -> None:
    assert _run(lambda t: 0.0) == pytest.approx(CONFIG.hold_min_time_s)
    assert _run(lambda t: 0.0, replace(CONFIG, hold_early_exit=False)) == pytest.approx(
        CONFIG.hold_time_s
    )


def test_a_slow_creep_ends_early_and_a_fast_one_is_held_in_full() -> None:
    limit = CONFIG.max_hold_translation_m / CONFIG.hold_time_s  # the rate that just fails
    # a tenth of the failing rate: 0.1 mm over the hold, within a quarter of the 1 mm limit
    assert _run(lambda t: 0.1 * limit * t) == pytest.approx(CONFIG.hold_min_time_s)
    # half the failing rate passes the hold too, but its extrapolation is over a quarter
    assert _run(lambda t: 0.5 * limit * t) == pytest.approx(CONFIG.hold_time_s)


def test_an_accelerating_object_is_never_let_go_early() -> None:
    # geometric growth, 2x every 0.1 s window, from a nanometre: each window's
    # extrapolation is small until late, but the motion grows from window to window
    assert _run(lambda t: 1e-9 * 2.0 ** (t / 0.1)) == pytest.approx(CONFIG.hold_time_s)


def test_the_config_refuses_a_window_longer_than_the_minimum() -> None:
    from afford_sim.errors import ConfigError

    with pytest.raises(ConfigError, match="hold_window_s"):
        ValidationConfig(hold_window_s=0.5, hold_min_time_s=0.3)


def test_a_box_on_a_table_keeps_its_verdict_and_drift_with_the_early_exit() -> None:
    from afford_sim.scenes.rooms.assembly import box_vertices
    from afford_sim.validation import build_physics_scene, validate_pose_in

    table = {"floor/0": box_vertices([-2.0, -2.0, -0.1], [2.0, 2.0, 0.0]),
             "table_0/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, 0.74])}  # fmt: skip
    physics = build_physics_scene(table, box_mesh((-0.05, -0.05, 0.0), (0.05, 0.05, 0.1)))
    pose = make_pose(None, np.array([0.1, 0.0, 0.74]))
    early = validate_pose_in(physics, pose, "Place")
    full = validate_pose_in(physics, pose, "Place",
                            config=replace(CONFIG, hold_early_exit=False))  # fmt: skip
    assert early.verdict == full.verdict == "stable", (early.reason, full.reason)
    assert early.hold_translation_m == pytest.approx(full.hold_translation_m, abs=1e-6)
    over = make_pose(None, np.array([0.49, 0.0, 0.74]))  # its centre of mass 1 cm from the edge
    assert validate_pose_in(physics, over, "Place").verdict == validate_pose_in(
        physics, over, "Place", config=replace(CONFIG, hold_early_exit=False)).verdict
