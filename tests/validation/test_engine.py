"""One engine interface: make_engine(name).checker(scene, object).check(pose, affordance).

Expectations come from the physics of the set-up, not from the code: a box resting on a table
top stays; 5 cm above the edge it falls; on a scan of that table (its points only) it stays too.
"""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms.assembly import box_vertices
from afford_sim.validation.engine import ENGINES, CollisionScene, make_engine
from afford_sim.validation.scan_check import ScanCloud

pytest.importorskip("mujoco")

TOP = 0.75
TABLE = {"floor/0": box_vertices([-2.0, -2.0, -0.1], [2.0, 2.0, 0.0]),
         "table_0/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, TOP])}  # fmt: skip
BOX = box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1])


def _at(x: float, dz: float = 0.0) -> np.ndarray:
    return make_pose(None, np.array([x, 0.0, TOP + dz]))


@pytest.mark.parametrize("name", ENGINES)
def test_both_engines_judge_a_box_on_a_table_alike(name: str) -> None:
    if name == "bullet":
        pytest.importorskip("pybullet")
    checker = make_engine(name).checker(CollisionScene(pieces=TABLE), BOX)
    try:
        assert checker.check(_at(0.0), "Place").verdict == "stable"
        assert checker.check(_at(0.52, 0.05), "Place").verdict == "unstable"  # off the edge
        many = checker.check_many([_at(0.0), _at(0.2)], "Place")
        assert [r.verdict for r in many] == ["stable", "stable"]
    finally:
        checker.close()


def test_mujoco_check_many_on_threads_equals_one_by_one() -> None:
    checker = make_engine("mujoco").checker(CollisionScene(pieces=TABLE), BOX)
    poses = [_at(x) for x in (-0.3, 0.0, 0.3, 0.52)]
    one = [checker.check(T, "Place").to_dict() for T in poses]
    assert [r.to_dict() for r in checker.check_many(poses, "Place", threads=2)] == one


def test_a_scan_is_checked_on_patches_of_its_points() -> None:
    table = box_mesh([-0.5, -0.5, 0.7], [0.5, 0.5, TOP])
    points = sample_surface(table, 200_000, np.random.default_rng(0)).points
    noisy = points + np.random.default_rng(1).normal(0.0, 0.002, points.shape)  # 2 mm noise
    scene = CollisionScene(scan=ScanCloud(noisy))
    assert "height-field" in scene.description
    result = make_engine("mujoco").checker(scene, BOX).check(_at(0.0, 0.004), "Place")
    assert result.verdict == "stable", result.reason


def test_unknown_engine_and_concave_mujoco_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="expected one of mujoco, bullet"):
        make_engine("havok")
    concave = CollisionScene(concave={"scan": box_mesh([-1, -1, -0.1], [1, 1, 0.0])})
    with pytest.raises(ConfigError, match="bullet"):
        make_engine("mujoco").checker(concave, BOX)
