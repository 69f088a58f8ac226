"""The no-slip solver runs while few contacts need it and steps aside for many.

``ValidationConfig.noslip_max_contacts``: the solver's cost grows with the square of the
contacts, while the creep it removes shrinks as the load spreads over more contacts. The
physical expectations here are independent of the code: a box on a tilted table creeps under
MuJoCo's soft contacts unless the no-slip solver holds it; an object carried by over a hundred
contacts creeps a small fraction of the protocol's 1 mm hold tolerance even without it.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.geometry.primitives import box_mesh
from afford_sim.scenes import build_object
from afford_sim.scenes.rooms.assembly import box_vertices
from afford_sim.validation import build_physics_scene, validate_pose_in, validate_poses_in
from afford_sim.validation.config import ValidationConfig

mujoco = pytest.importorskip("mujoco")
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "validation"))
import physics_creep  # noqa: E402  (the measurement the config's documentation quotes)

TABLE = {"table_0/0": box_vertices([-0.6, -0.6, -0.05], [0.6, 0.6, 0.0])}


def _hold_drift(physics, config: ValidationConfig, tilt_deg: float) -> tuple[int, float]:
    """Rest 0.3 s, hold 2 s on a table tilted by turning gravity; (contacts, drift in m)."""
    ncon, drift, _ = physics_creep.hold_drift(physics, config, tilt_deg, config.steps(0.3),
                                              config.steps(2.0))  # fmt: skip
    return ncon, drift


def test_a_box_on_four_contacts_is_held_by_the_solver_and_creeps_without_it() -> None:
    physics = build_physics_scene(TABLE, box_mesh([-0.05, -0.03, 0.0], [0.05, 0.03, 0.2]))
    ncon, held = _hold_drift(physics, ValidationConfig(), 15.0)
    assert ncon == 4
    assert held < 1e-5  # the solver removes the creep
    # the same box when the rule says "too many contacts" (more than 3): soft contacts creep
    ncon, crept = _hold_drift(physics, ValidationConfig(noslip_max_contacts=3), 15.0)
    assert ncon == 4
    assert crept > 3e-4
    # the switch restores the model's own setting after stepping
    assert physics.model.opt.noslip_iterations == ValidationConfig().noslip_iterations


def test_an_object_on_over_a_hundred_contacts_creeps_little_without_the_solver() -> None:
    physics = build_physics_scene(TABLE, build_object("book"))
    config = ValidationConfig()
    ncon, drift = _hold_drift(physics, config, 15.0)
    assert ncon > config.noslip_max_contacts  # so the solver was off
    assert drift < 0.1 * config.max_hold_translation_m


def test_threads_give_the_serial_verdicts_for_a_many_contact_object() -> None:
    physics = build_physics_scene(TABLE, build_object("book"))
    lowest = float(physics.points_object[:, 2].min())
    poses = []
    for x, dz in [(0.0, 0.001), (0.58, 0.001)]:  # on the table; half over its edge
        T = np.eye(4)
        T[:3, 3] = [x, 0.0, -lowest + dz]
        poses.append(T)
    serial = [validate_pose_in(physics, T, "Place") for T in poses]
    threaded = validate_poses_in(physics, poses, "Place", threads=2)
    assert threaded == serial
    assert [v.verdict for v in serial] == ["stable", "unstable"]


def test_a_negative_cap_is_refused() -> None:
    with pytest.raises(ConfigError, match="noslip_max_contacts"):
        replace(ValidationConfig(), noslip_max_contacts=-1)
