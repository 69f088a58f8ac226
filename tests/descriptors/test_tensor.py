"""Training one interaction tensor: placement, stored arrays, frames and errors."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np
import pytest

from afford_sim.descriptors.keypoints import SAMPLERS, keypoint_weights
from afford_sim.descriptors.tensor import (
    FORMAT_VERSION,
    TensorConfig,
    compute_interaction_tensor,
    place_on_anchor,
)
from afford_sim.errors import ConfigError, FrameError, ShapeError
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.transforms import (
    compose,
    make_pose,
    random_rigid_transform,
    transform_points,
    translation,
)

if TYPE_CHECKING:
    from conftest import TrainedExample


def test_place_on_anchor_puts_the_bottom_mid_on_the_anchor() -> None:
    q = np.array([[0.0, 0.0, 1.0], [2.0, 4.0, 1.5], [1.0, -2.0, 3.0]])
    anchor = np.array([10.0, 20.0, 0.5])
    pose = place_on_anchor(q, anchor, lift_m=0.01)
    np.testing.assert_array_equal(pose[:3, :3], np.eye(3))  # a pure translation
    # bottom-mid (1, 1, 1) goes to anchor + (0, 0, 0.01)
    np.testing.assert_allclose(pose[:3, 3], [9.0, 19.0, -0.49])
    placed = transform_points(pose, q)
    assert placed[:, 2].min() == pytest.approx(anchor[2] + 0.01)
    np.testing.assert_allclose(placed.min(axis=0)[:2] + placed.max(axis=0)[:2], 2 * anchor[:2])
    np.testing.assert_allclose(place_on_anchor(q, anchor)[2, 3], -0.5 + 0.003)  # default 3 mm
    with pytest.raises(ShapeError):
        place_on_anchor(np.zeros((0, 3)), anchor)


def test_trained_arrays_are_consistent(place_bowl: TrainedExample) -> None:
    t = place_bowl.tensor
    assert t.affordance == "Place" and t.object_name == "bowl"
    k = len(t.field_points)
    assert t.field_vectors.shape == (k, 3)
    assert k == t.meta["stats"]["n_field_points"] >= 512
    mags = np.linalg.norm(t.field_vectors, axis=1)
    for name in SAMPLERS:
        ks = t.keypoints[name]
        assert ks.points.shape == (512, 3) and ks.vectors.shape == (512, 3)
        assert ks.weights.shape == (512,) and ks.field_index.shape == (512,)
        np.testing.assert_array_equal(ks.points, t.field_points[ks.field_index])
        np.testing.assert_array_equal(ks.vectors, t.field_vectors[ks.field_index])
        # Weights normalised over the whole filtered field (spec §1.6), not the 512.
        np.testing.assert_allclose(ks.weights, keypoint_weights(ks.magnitudes, mags.min(),
                                                                mags.max()))  # fmt: skip
        assert np.all(np.diff(ks.magnitudes) >= 0)  # most important first
    assert set(t.keypoints) == set(SAMPLERS)
    assert t.n_orientations == 8
    np.testing.assert_allclose(t.yaws_rad, np.arange(8) * np.pi / 4)


def test_anchor_is_snapped_to_a_scene_point(place_bowl: TrainedExample) -> None:
    t = place_bowl.tensor
    scene = place_bowl.scene_points
    dist = np.linalg.norm(scene - t.anchor_scene, axis=1)
    assert dist.min() == 0.0  # it is a scene point...
    # ... the one nearest the requested anchor (0, 0, 0).
    assert np.linalg.norm(t.anchor_scene) == pytest.approx(np.linalg.norm(scene, axis=1).min())
    assert t.meta["stats"]["anchor_snap_distance_m"] == pytest.approx(
        np.linalg.norm(t.anchor_scene)
    )


def test_frames_of_the_stored_pose(place_bowl: TrainedExample) -> None:
    t = place_bowl.tensor
    a = t.anchor_scene
    np.testing.assert_allclose(
        t.T_anchor_object, compose(translation(-a), place_bowl.T_scene_object)
    )
    # The object pose with the anchor back on the anchor scene point at orientation 0 is the
    # training pose; at orientation o it is turned by o * 45 degrees about the anchor.
    np.testing.assert_allclose(t.object_pose(a, 0), place_bowl.T_scene_object, atol=1e-15)
    p = np.array([1.0, -2.0, 0.7])
    pose = t.object_pose(p, 3)
    np.testing.assert_allclose(pose[:3, :3], yaw_matrix(3 * np.pi / 4), atol=1e-15)
    q_world = transform_points(pose, place_bowl.query_points_object)
    q_train = transform_points(place_bowl.T_scene_object, place_bowl.query_points_object) - a
    np.testing.assert_allclose(q_world, p + q_train @ yaw_matrix(3 * np.pi / 4).T, atol=1e-12)


def test_query_diagonal_and_crop_radius(place_bowl: TrainedExample) -> None:
    t = place_bowl.tensor
    q = place_bowl.query_points_object
    diag = np.linalg.norm(q.max(axis=0) - q.min(axis=0))
    assert t.query_diagonal_m == pytest.approx(diag)  # translation does not change it
    assert t.crop_radius_m == pytest.approx(0.5 * diag)
    assert t.query_diagonal_m == pytest.approx(np.hypot(np.hypot(0.146, 0.146), 0.047), abs=0.002)
    assert t.meta["stats"]["clip_radius_m"] == pytest.approx(diag)  # clip_scale 2: rho = diag


def test_meta_is_json_and_complete(place_bowl: TrainedExample) -> None:
    meta = json.loads(json.dumps(place_bowl.tensor.meta, allow_nan=False))
    assert meta["format_version"] == FORMAT_VERSION
    assert meta["units"] == "m" and meta["up_axis"] == "+z"
    assert meta["params"]["n_keypoints"] == 512
    assert meta["params"]["place_filter"] is True
    n_scene = len(place_bowl.scene_points)
    assert meta["stats"]["n_query_points"] == len(place_bowl.query_points_object)
    assert meta["stats"]["n_scene_points"] == n_scene
    assert meta["stats"]["n_scene_points_triangulated"] < n_scene  # the pre-crop at work


def test_blocked_voxels_cover_the_bowl_above_the_table(place_bowl: TrainedExample) -> None:
    t = place_bowl.tensor
    assert len(t.blocked_voxels) > 100
    z = (t.blocked_voxels[:, 2] + 0.5) * t.voxel_m
    assert z.min() > 0.0  # nothing in or under the table top is blocked
    assert z.max() == pytest.approx(0.047 + 0.003, abs=t.voxel_m)  # the rim is
    assert 0.09 < t.object_reach_m < 0.13


def test_transformed_keeps_arrays_and_turns_the_frame(place_bowl: TrainedExample) -> None:
    t = place_bowl.tensor
    pose = random_rigid_transform(np.random.default_rng(1))
    moved = t.transformed(pose)
    np.testing.assert_allclose(moved.R_world_descriptor, pose[:3, :3])
    np.testing.assert_array_equal(moved.keypoints["uniform"].points, t.keypoints["uniform"].points)
    np.testing.assert_array_equal(t.R_world_descriptor, np.eye(3))  # the original is unchanged
    # Translation does not matter: only R_world_descriptor changes.
    twice = moved.transformed(translation([5.0, 0, 0]))
    np.testing.assert_allclose(twice.R_world_descriptor, pose[:3, :3])
    # The pose follows the frame: the moved descriptor's pose is the moved scene's pose.
    p = t.anchor_scene
    np.testing.assert_allclose(
        moved.object_pose(transform_points(pose, p), 2), pose @ t.object_pose(p, 2), atol=1e-12
    )
    with pytest.raises(FrameError):
        t.transformed(np.diag([2.0, 1.0, 1.0, 1.0]))


# --- errors, on tiny inputs --------------------------------------------------------------------


def _tiny(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    d = rng.normal(size=(800, 3))
    ball = 0.03 * d / np.linalg.norm(d, axis=1, keepdims=True)
    plane = np.c_[rng.uniform(-0.15, 0.15, (2500, 2)), np.zeros(2500)]
    return ball, plane


def test_tiny_example_trains(rng: np.random.Generator) -> None:
    ball, plane = _tiny(rng)
    pose = translation([0.0, 0.0, 0.033])
    t = compute_interaction_tensor(
        ball, plane, pose, np.zeros(3), affordance="Place", object_name="ball",
        config=TensorConfig(n_keypoints=32, n_orientations=4), rng=rng,
    )  # fmt: skip
    assert t.keypoints["uniform"].points.shape == (32, 3)
    assert t.n_orientations == 4
    np.testing.assert_allclose(t.yaws_rad, [0, np.pi / 2, np.pi, 1.5 * np.pi])
    assert t.orientation_rotations().shape == (4, 3, 3)


def test_too_many_keypoints_is_an_error(rng: np.random.Generator) -> None:
    ball, plane = _tiny(rng)
    with pytest.raises(ConfigError, match="keypoints are needed"):
        compute_interaction_tensor(
            ball, plane, translation([0, 0, 0.033]), np.zeros(3), affordance="Place",
            object_name="ball", config=TensorConfig(n_keypoints=10**6), rng=rng,
        )  # fmt: skip


def test_query_far_from_the_scene_is_an_error(rng: np.random.Generator) -> None:
    ball, plane = _tiny(rng)
    with pytest.raises(ConfigError, match="placed next to the scene object"):
        compute_interaction_tensor(
            ball, plane, translation([0, 0, 5.0]), np.zeros(3), affordance="Place",
            object_name="ball", config=TensorConfig(n_keypoints=32), rng=rng,
        )  # fmt: skip


def test_non_rigid_pose_is_an_error(rng: np.random.Generator) -> None:
    ball, plane = _tiny(rng)
    with pytest.raises(FrameError, match="rigid"):
        compute_interaction_tensor(
            ball, plane, np.diag([1.0, 1.0, 2.0, 1.0]), np.zeros(3), affordance="Place",
            object_name="ball",
        )  # fmt: skip
    with pytest.raises(ShapeError, match="anchor"):
        compute_interaction_tensor(
            ball, plane, make_pose(), np.zeros(2), affordance="Place", object_name="ball"
        )


@pytest.mark.parametrize("kwargs", [{"n_keypoints": 0}, {"n_orientations": 0}])
def test_tensor_config_errors(kwargs: dict[str, int]) -> None:
    with pytest.raises(ConfigError):
        TensorConfig(**kwargs)
