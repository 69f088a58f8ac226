"""Library builds: seeded streams, slimming, reproducibility and the committed descriptors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from afford_sim.descriptors.catalogue import Catalogue, CatalogueEntry
from afford_sim.descriptors.detection import DetectionConfig, score_test_points
from afford_sim.descriptors.library_build import (
    FIELD_SUBSAMPLE,
    entry_streams,
    is_current,
    library_key,
    slim_tensor,
    train_entry,
    training_clouds,
)
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import ConfigError
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.io.project.catalogue import (
    default_catalogue_path,
    default_library_dir,
    read_catalogue,
)
from afford_sim.io.project.tensor import read_tensor

SMALL = {"n_object_points": 3000, "n_scene_points": 9000}


@pytest.fixture(scope="module")
def catalogue() -> Catalogue:
    return read_catalogue(default_catalogue_path())


def _small(catalogue: Catalogue, name: str) -> CatalogueEntry:
    return dataclasses.replace(catalogue.get(name), **SMALL)


def _assert_same(a: InteractionTensor, b: InteractionTensor, atol: float = 0.0) -> None:
    for key in ("field_points", "field_vectors", "T_anchor_object", "anchor_scene"):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=0, atol=atol)
    np.testing.assert_array_equal(a.blocked_voxels, b.blocked_voxels)
    assert a.query_diagonal_m == pytest.approx(b.query_diagonal_m, abs=atol)
    assert a.keypoints.keys() == b.keypoints.keys()
    for name, ks in a.keypoints.items():
        other = b.keypoints[name]
        np.testing.assert_array_equal(ks.field_index, other.field_index)
        for key in ("points", "vectors", "weights"):
            np.testing.assert_allclose(getattr(ks, key), getattr(other, key), rtol=0, atol=atol)


def _self_score(tensor: InteractionTensor, scene_points: np.ndarray) -> float:
    config = DetectionConfig(sampler="uniform")
    scores = score_test_points(SceneIndex(scene_points), tensor.anchor_scene[None], tensor, config)
    return float(scores[0, 0])


# --- streams --------------------------------------------------------------------------------


def test_entry_streams_depend_on_seed_and_name_only() -> None:
    a, b = entry_streams(3, "Place-bowl"), entry_streams(3, "Place-bowl")
    assert a.scene.random() == b.scene.random()
    assert (
        entry_streams(3, "Place-cup").scene.random()
        != entry_streams(3, "Place-bowl").scene.random()
    )
    assert (
        entry_streams(4, "Place-bowl").scene.random()
        != entry_streams(3, "Place-bowl").scene.random()
    )
    s = entry_streams(0, "Place-bowl")
    draws = {s.object.random(), s.scene.random(), s.keypoints.random(), s.slim.random()}
    assert len(draws) == 4


def test_negative_seed_is_rejected() -> None:
    with pytest.raises(ConfigError, match="seed"):
        entry_streams(-1, "Place-bowl")


# --- training -------------------------------------------------------------------------------


def test_train_entry_is_deterministic_and_independent_of_other_builds(catalogue: Catalogue) -> None:
    entry = _small(catalogue, "Place-bowl")
    first = train_entry(entry, 0)
    train_entry(_small(catalogue, "Hang-mug"), 0)  # another entry in between changes nothing
    _assert_same(first, train_entry(entry, 0))
    other_seed = train_entry(entry, 1)
    assert not np.array_equal(
        first.keypoints["uniform"].points, other_seed.keypoints["uniform"].points
    )


def test_train_entry_meta_records_the_library_key(catalogue: Catalogue) -> None:
    entry = _small(catalogue, "Hang-mug")
    tensor = train_entry(entry, 7)
    meta = tensor.meta
    assert is_current(meta, entry, 7)
    assert not is_current(meta, entry, 8)
    assert not is_current(meta, dataclasses.replace(entry, n_object_points=3001), 7)
    assert not is_current({}, entry, 7)
    assert meta["library"]["field_subsample"] == FIELD_SUBSAMPLE
    assert meta["library"]["entry_hash"] == entry.content_hash()
    assert library_key(entry, 7).items() <= meta["library"].items()
    assert meta["catalogue_entry"]["name"] == "Hang-mug"
    assert meta["params"]["n_scene_points"] == SMALL["n_scene_points"]
    assert meta["affordance"] == "Hang"
    assert len(meta["sources"]["scene"]["mesh_sha256"]) == 64


def test_training_clouds_regenerate_the_training_scene(catalogue: Catalogue) -> None:
    entry = _small(catalogue, "Hang-mug")
    tensor = train_entry(entry, 0)
    query, scene = training_clouds(entry, 0)
    assert query.shape == (SMALL["n_object_points"], 3)
    assert scene.shape == (SMALL["n_scene_points"], 3)
    # The anchor is snapped to a training scene point, so it is one of these points exactly.
    assert np.min(np.linalg.norm(scene - tensor.anchor_scene, axis=1)) == 0.0
    assert _self_score(tensor, scene) >= 0.99


def test_too_sparse_an_example_raises(catalogue: Catalogue) -> None:
    entry = dataclasses.replace(catalogue.get("Place-bowl"), n_object_points=20, n_scene_points=40)
    with pytest.raises(ConfigError, match="keypoints are needed"):
        train_entry(entry, 0)


# --- slimming -------------------------------------------------------------------------------


def test_slim_tensor_keeps_every_keypoint_row(catalogue: Catalogue) -> None:
    full = train_entry(_small(catalogue, "Place-bowl"), 0, field_subsample=10**9)
    k = len(full.field_points)
    assert full.meta["library"]["field_points_full"] == k
    slim = slim_tensor(full, 1500, np.random.default_rng(0))
    assert len(slim.field_points) == 1500 < k
    for name, ks in slim.keypoints.items():
        np.testing.assert_array_equal(slim.field_points[ks.field_index], ks.points)
        np.testing.assert_array_equal(slim.field_vectors[ks.field_index], ks.vectors)
        np.testing.assert_array_equal(ks.points, full.keypoints[name].points)
    # Kept rows are a subset of the full field, in their original order.
    rows = {tuple(p): i for i, p in enumerate(full.field_points)}
    positions = [rows[tuple(p)] for p in slim.field_points]
    assert np.all(np.diff(positions) > 0)
    assert slim.meta["library"]["field_subsample"] == 1500
    assert slim.meta["library"]["field_points_full"] == k
    assert full.meta["library"]["field_subsample"] == 10**9  # the input is not modified


def test_slim_tensor_never_drops_keypoint_rows_below_their_count(catalogue: Catalogue) -> None:
    full = train_entry(_small(catalogue, "Place-bowl"), 0, field_subsample=10**9)
    slim = slim_tensor(full, 10, np.random.default_rng(0))
    must = np.unique(np.concatenate([ks.field_index for ks in full.keypoints.values()]))
    assert len(slim.field_points) == len(must)
    unchanged = slim_tensor(full, len(full.field_points), np.random.default_rng(0))
    np.testing.assert_array_equal(unchanged.field_points, full.field_points)


# --- the committed library ------------------------------------------------------------------


def _committed(name: str) -> Path:
    path = default_library_dir() / f"{name}.npz"
    if not path.is_file():
        pytest.skip(f"{path} is not built; run `afford-sim build-descriptors`")
    return path


@pytest.mark.slow
@pytest.mark.parametrize("name", ["Place-bowl", "Hang-mug", "Fill-cup"])
def test_rebuilding_reproduces_the_committed_descriptor(catalogue: Catalogue, name: str) -> None:
    stored = read_tensor(_committed(name))
    seed = stored.meta["library"]["seed"]
    entry = catalogue.get(name)
    assert is_current(stored.meta, entry, seed), "catalogue changed: rebuild the library"
    _assert_same(train_entry(entry, seed), stored, atol=1e-12)


@pytest.mark.slow
def test_every_committed_descriptor_scores_its_own_example(catalogue: Catalogue) -> None:
    if not default_library_dir().is_dir():
        pytest.skip("the library is not built; run `afford-sim build-descriptors`")
    low = {}
    for entry in catalogue:
        stored = read_tensor(_committed(entry.name))
        seed = stored.meta["library"]["seed"]
        assert is_current(stored.meta, entry, seed), f"{entry.name}: stale, rebuild the library"
        # The training scene cloud is regenerated from (seed, name): see training_clouds.
        _, scene = training_clouds(entry, seed)
        score = _self_score(stored, scene)
        if score < 0.99:
            low[entry.name] = score
    assert not low, f"descriptors scoring < 0.99 on their own example: {low}"
