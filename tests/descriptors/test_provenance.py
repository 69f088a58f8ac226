"""Provenance vectors and the Place filter."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from afford_sim.descriptors.provenance import compute_provenance_vectors, place_filter_mask
from afford_sim.descriptors.tensor import TensorConfig, compute_interaction_tensor
from afford_sim.errors import ConfigError, ShapeError

if TYPE_CHECKING:
    from conftest import TrainedExample


def test_vectors_point_to_the_nearest_scene_point_in_the_anchor_crop(
    rng: np.random.Generator,
) -> None:

    scene = rng.uniform(-1, 1, size=(2000, 3))
    bisector = rng.uniform(-0.6, 0.6, size=(300, 3))
    anchor, radius = np.array([0.1, -0.2, 0.0]), 0.4
    vectors = compute_provenance_vectors(bisector, scene, anchor, radius)
    assert vectors.shape == bisector.shape
    crop = scene[np.linalg.norm(scene - anchor, axis=1) <= radius]
    d = np.linalg.norm(bisector[:, None, :] - crop[None], axis=2)
    np.testing.assert_allclose(vectors, crop[d.argmin(axis=1)] - bisector, atol=1e-15)
    # Far bisector points get vectors to the crop, not to their global nearest neighbour (the
    # authors' crop, kept on purpose; see the module docstring).
    glob = scene[np.linalg.norm(bisector[:, None, :] - scene[None], axis=2).argmin(axis=1)]
    assert np.any(np.linalg.norm(glob - bisector, axis=1) < np.linalg.norm(vectors, axis=1))


def test_vector_hand_value() -> None:
    scene = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 0, 5.0]])
    vectors = compute_provenance_vectors(np.array([[0.2, 0.0, 0.3]]), scene, np.zeros(3), 2.0)
    np.testing.assert_allclose(vectors, [[-0.2, 0.0, -0.3]])


def test_empty_crop_is_an_error() -> None:
    with pytest.raises(ConfigError, match="anchor"):
        compute_provenance_vectors(np.zeros((2, 3)), np.ones((5, 3)), np.zeros(3), 0.1)


def test_no_bisector_points_gives_no_vectors() -> None:
    out = compute_provenance_vectors(np.zeros((0, 3)), np.ones((5, 3)), np.ones(3), 0.1)
    assert out.shape == (0, 3)


def test_bad_shapes_are_errors() -> None:
    with pytest.raises(ShapeError):
        compute_provenance_vectors(np.zeros((2, 2)), np.ones((5, 3)), np.zeros(3), 1.0)
    with pytest.raises(ShapeError):
        compute_provenance_vectors(np.zeros((2, 3)), np.zeros((0, 3)), np.zeros(3), 1.0)


def test_place_filter_mask_drops_upward_vectors() -> None:
    vectors = np.array([[0, 0, -1.0], [0, 0, 0.0], [1, 0, 1e-9], [0, 1, 0.3], [0, 0, -1e-12]])
    np.testing.assert_array_equal(place_filter_mask(vectors), [True, True, False, False, True])
    assert place_filter_mask(np.zeros((0, 3))).shape == (0,)


def test_place_filter_in_training(rng: np.random.Generator) -> None:
    # A ball between a floor and a ceiling: half the bisector's vectors point up to the ceiling.
    d = rng.normal(size=(1500, 3))
    ball = 0.05 * d / np.linalg.norm(d, axis=1, keepdims=True)
    floor = np.c_[rng.uniform(-0.3, 0.3, (3000, 2)), np.full(3000, -0.053)]
    ceiling = np.c_[rng.uniform(-0.3, 0.3, (3000, 2)), np.full(3000, 0.06)]
    scene = np.concatenate([floor, ceiling])
    config = TensorConfig(n_keypoints=64)
    kw = {"object_name": "ball", "config": config}
    anchor = np.array([0.0, 0.0, -0.053])
    place = compute_interaction_tensor(
        ball, scene, np.eye(4), anchor, affordance="Place", rng=rng, **kw
    )
    other = compute_interaction_tensor(
        ball, scene, np.eye(4), anchor, affordance="Hang", rng=rng, **kw
    )
    assert np.all(place.field_vectors[:, 2] <= 0)
    assert np.any(other.field_vectors[:, 2] > 0)
    assert place.meta["params"]["place_filter"] is True
    assert other.meta["params"]["place_filter"] is False
    assert len(other.field_points) == other.meta["stats"]["n_bisector_points"]
    n_up = int((other.field_vectors[:, 2] > 0).sum())
    assert len(place.field_points) == len(other.field_points) - n_up
    # The filter can be forced either way, whatever the affordance's name.
    forced = compute_interaction_tensor(
        ball, scene, np.eye(4), anchor, affordance="Hang", rng=rng, object_name="ball",
        config=TensorConfig(n_keypoints=64, place_filter=True),
    )  # fmt: skip
    assert np.all(forced.field_vectors[:, 2] <= 0)


def test_place_bowl_field_vectors_point_to_the_table(place_bowl: TrainedExample) -> None:
    tensor = place_bowl.tensor
    ends = tensor.field_points + tensor.field_vectors + tensor.anchor_scene
    # Every vector ends on a scene point inside the crop about the anchor.
    scene = place_bowl.scene_points
    crop = scene[np.linalg.norm(scene - tensor.anchor_scene, axis=1) <= tensor.crop_radius_m]
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(crop).query(ends)
    assert dist.max() < 1e-12
    assert np.all(tensor.field_vectors[:, 2] <= 0)
