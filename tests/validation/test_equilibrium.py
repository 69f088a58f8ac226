"""Damped settling to the pose an object comes to rest at (the catalogue's Hang examples)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.rotations import rpy_matrix
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms.assembly import box_vertices
from afford_sim.validation import ValidationConfig, build_physics_scene
from afford_sim.validation.equilibrium import rest_pose

pytest.importorskip("mujoco")

TABLE = {"table/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, 0.75])}
BOX = box_mesh([-0.05, -0.03, 0.0], [0.05, 0.03, 0.04])  # 10 x 6 x 4 cm


def test_a_tilted_box_comes_to_rest_flat_on_its_broad_face(tmp_path) -> None:
    physics = build_physics_scene(TABLE, BOX, ValidationConfig(), cache_dir=tmp_path)
    start = make_pose(rpy_matrix(math.radians(25.0), 0.0, 0.0), [0.0, 0.0, 0.80])
    rest = rest_pose(physics, start)
    assert rest.at_rest and rest.touching == ("table/0",)
    R = rest.T_world_object[:3, :3]
    assert abs(R[2, 2]) > math.cos(math.radians(2.0))  # its 4 cm axis vertical again
    low = (BOX.vertices @ R.T + rest.T_world_object[:3, 3])[:, 2].min()
    assert low == pytest.approx(0.75, abs=0.001)  # on the table top
    # the damping is the caller's again
    assert np.all(physics.model.dof_damping == 0.0)


def test_rest_pose_refuses_nonsense(tmp_path) -> None:
    physics = build_physics_scene(TABLE, BOX, ValidationConfig(), cache_dir=tmp_path)
    with pytest.raises(ConfigError, match="damping_per_s"):
        rest_pose(physics, np.eye(4), damping_per_s=0.0)
