"""Batched pose checks on threads give the serial loop's verdicts, in order."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ConfigError, ShapeError
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms.assembly import box_vertices
from afford_sim.validation import (
    PhysicsScene,
    build_physics_scene,
    validate_pose_in,
    validate_poses_in,
)

pytest.importorskip("mujoco")

TABLE_TOP = 0.75
TABLE = {"floor/0": box_vertices([-2.0, -2.0, -0.1], [2.0, 2.0, 0.0]),
         "table_0/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, TABLE_TOP])}  # fmt: skip


@pytest.fixture(scope="module")
def physics() -> PhysicsScene:
    return build_physics_scene(TABLE, box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]))


def _poses() -> list[np.ndarray]:
    xs_dz = [(0.0, 0.0), (0.53, 0.0), (0.447, 0.0), (0.0, 0.05), (0.0, -0.01), (0.2, 0.001)]
    return [make_pose(None, np.array([x, 0.0, TABLE_TOP + dz])) for x, dz in xs_dz]


def test_threads_give_the_serial_verdicts_in_order(physics: PhysicsScene) -> None:
    poses = _poses()
    supports = ["table_0", None, "table_0/0", None, None, "shelf"]
    serial = [validate_pose_in(physics, T, "Place", support=s)
              for T, s in zip(poses, supports, strict=True)]  # fmt: skip
    threaded = validate_poses_in(physics, np.stack(poses), "Place", supports=supports, threads=3)
    assert threaded == serial
    assert [v.verdict for v in threaded] == ["stable", "unstable", "stable", "unstable",
                                             "penetrating", "unstable"]  # fmt: skip
    assert validate_poses_in(physics, poses, ["Place"] * 6, supports=supports) == serial


def test_mixed_affordances_and_all_cores(physics: PhysicsScene) -> None:
    poses = _poses()[:2]
    tap = np.array([[0.0, 0.0, TABLE_TOP + 0.4]])  # above the box's top face
    out = validate_poses_in(physics, poses, ["Fill", "Place"], sources_world=tap, threads=0)
    assert [v.verdict for v in out] == ["stable", "unstable"]
    assert out[0].support == "table_0" and out[0].support_inferred
    no_tap = validate_poses_in(physics, poses, ["Fill", "Place"], threads=2)
    assert [v.verdict for v in no_tap] == ["not_checkable", "unstable"]


def test_views_copy_the_model_and_own_their_data(physics: PhysicsScene) -> None:
    view = physics.with_new_data()
    assert view.model is not physics.model and view.data is not physics.data
    assert view.model.ngeom == physics.model.ngeom
    assert view.model.opt.noslip_iterations == physics.model.opt.noslip_iterations
    view.model.opt.noslip_iterations += 1  # a view's solver switch leaves the others alone
    assert view.model.opt.noslip_iterations != physics.model.opt.noslip_iterations
    assert view.hulls is physics.hulls


def test_bad_batches_raise(physics: PhysicsScene) -> None:
    with pytest.raises(ShapeError, match="one affordance and one support per pose"):
        validate_poses_in(physics, _poses(), ["Place"])
    with pytest.raises(ConfigError, match="threads"):
        validate_poses_in(physics, _poses(), "Place", threads=-1)
    with pytest.raises(ConfigError, match="Place, Hang or Fill"):
        validate_poses_in(physics, _poses(), "Juggle")
    assert validate_poses_in(physics, [], "Place", threads=2) == []
