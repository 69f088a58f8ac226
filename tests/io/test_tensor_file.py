"""Descriptor files: exact round trips and every refusal names the file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from afford_sim.descriptors.detection import score_test_points
from afford_sim.descriptors.keypoints import SAMPLERS
from afford_sim.descriptors.tensor import FORMAT_VERSION, InteractionTensor
from afford_sim.errors import ConfigError, FileFormatError, InputFileError
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.transforms import random_rigid_transform
from afford_sim.io.project.tensor import read_tensor, write_tensor

if TYPE_CHECKING:
    from conftest import TrainedExample


def assert_tensors_equal(a: InteractionTensor, b: InteractionTensor) -> None:
    assert (a.affordance, a.object_name) == (b.affordance, b.object_name)
    for name in ("field_points", "field_vectors", "T_anchor_object", "anchor_scene",
                 "blocked_voxels", "R_world_descriptor"):  # fmt: skip
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    for name in ("query_diagonal_m", "voxel_m", "n_orientations"):
        assert getattr(a, name) == getattr(b, name), name
    assert set(a.keypoints) == set(b.keypoints) == set(SAMPLERS)
    for s in SAMPLERS:
        for field in ("points", "vectors", "weights", "field_index"):
            np.testing.assert_array_equal(
                getattr(a.keypoints[s], field), getattr(b.keypoints[s], field), err_msg=field
            )


def _arrays(path: Path) -> dict[str, Any]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


@pytest.fixture
def written(tmp_path: Path, place_bowl_tensor: InteractionTensor) -> Path:
    path = tmp_path / "place_bowl.npz"
    write_tensor(path, place_bowl_tensor)
    return path


def test_round_trip_is_exact(written: Path, place_bowl_tensor: InteractionTensor) -> None:
    back = read_tensor(written)
    assert_tensors_equal(back, place_bowl_tensor)
    assert back.meta == json.loads(json.dumps(place_bowl_tensor.meta))
    assert back.meta["format_version"] == FORMAT_VERSION


def test_round_trip_of_a_moved_descriptor(
    tmp_path: Path, place_bowl_tensor: InteractionTensor
) -> None:
    moved = place_bowl_tensor.transformed(random_rigid_transform(np.random.default_rng(0)))
    write_tensor(tmp_path / "m.NPZ", moved)  # the extension's case does not matter
    assert_tensors_equal(read_tensor(tmp_path / "m.NPZ"), moved)


def test_read_descriptor_scores_like_the_original(
    written: Path, place_bowl: TrainedExample
) -> None:
    scene = SceneIndex(place_bowl.scene_points)
    pts = place_bowl.scene_points[:: len(place_bowl.scene_points) // 5]
    np.testing.assert_array_equal(
        score_test_points(scene, pts, read_tensor(written)),
        score_test_points(scene, pts, place_bowl.tensor),
    )


def test_file_layout(written: Path) -> None:
    arrays = _arrays(written)
    expected = {"meta", "field_points", "field_vectors", "T_anchor_object", "anchor_scene",
                "R_world_descriptor", "query_diagonal_m", "n_orientations", "blocked_voxels",
                "voxel_m"}  # fmt: skip
    expected |= {f"{s}_{f}" for s in SAMPLERS for f in ("points", "vectors", "weights",
                                                         "field_index")}  # fmt: skip
    assert set(arrays) == expected
    assert arrays["n_orientations"].dtype == np.int64
    assert arrays["uniform_field_index"].dtype == np.int64
    assert json.loads(str(arrays["meta"]))["affordance"] == "Place"


def test_write_keeps_the_caller_meta_untouched(
    tmp_path: Path, place_bowl_tensor: InteractionTensor
) -> None:
    before = json.dumps(place_bowl_tensor.meta, sort_keys=True)
    write_tensor(tmp_path / "x.npz", place_bowl_tensor)
    assert json.dumps(place_bowl_tensor.meta, sort_keys=True) == before


def _rewrite(path: Path, **changes: Any) -> Path:
    arrays = _arrays(path)
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    out = path.with_name("edited.npz")
    np.savez(out, **arrays)
    return out


def _meta_with(path: Path, **fields: Any) -> np.ndarray:
    meta = json.loads(str(_arrays(path)["meta"]))
    meta.update(fields)
    return np.array(json.dumps(meta))


def assert_names_file(err: pytest.ExceptionInfo[InputFileError], path: Path) -> None:
    assert str(path) in str(err.value)
    assert err.value.path == str(path)
    assert "\n" not in str(err.value)


def test_wrong_version_is_refused(written: Path) -> None:
    bad = _rewrite(written, meta=_meta_with(written, format_version=FORMAT_VERSION + 1))
    with pytest.raises(FileFormatError, match="format version") as err:
        read_tensor(bad)
    assert_names_file(err, bad)
    assert "afford-sim train" in str(err.value)


def test_missing_version_is_refused(written: Path) -> None:
    meta = json.loads(str(_arrays(written)["meta"]))
    del meta["format_version"]
    bad = _rewrite(written, meta=np.array(json.dumps(meta)))
    with pytest.raises(FileFormatError, match="version None"):
        read_tensor(bad)


@pytest.mark.parametrize("key", ["uniform_points", "weighted_weights", "field_vectors", "meta",
                                 "T_anchor_object", "blocked_voxels"])  # fmt: skip
def test_missing_array_is_refused(written: Path, key: str) -> None:
    bad = _rewrite(written, **{key: None})
    with pytest.raises(FileFormatError, match=key) as err:
        read_tensor(bad)
    assert_names_file(err, bad)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("uniform_vectors", np.zeros((3, 3))),  # row count differs from uniform_points
        ("T_anchor_object", np.eye(3)),
        ("field_points", np.zeros((4, 2))),
        ("anchor_scene", np.array([0.0, np.nan, 0.0])),
    ],
)
def test_malformed_array_is_refused(written: Path, key: str, value: np.ndarray) -> None:
    bad = _rewrite(written, **{key: value})
    with pytest.raises(FileFormatError, match=key) as err:
        read_tensor(bad)
    assert_names_file(err, bad)


def test_bad_meta_json_is_refused(written: Path) -> None:
    bad = _rewrite(written, meta=np.array("{not json"))
    with pytest.raises(FileFormatError, match="JSON") as err:
        read_tensor(bad)
    assert_names_file(err, bad)


def test_not_a_zip_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "fake.npz"
    path.write_bytes(b"this is not a zip archive")
    with pytest.raises(FileFormatError) as err:
        read_tensor(path)
    assert_names_file(err, path)


def test_plain_npy_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "array.npz"
    with path.open("wb") as fh:
        np.save(fh, np.zeros(3))  # a .npy body under an .npz name: np.load returns an array
    with pytest.raises(FileFormatError) as err:
        read_tensor(path)
    assert_names_file(err, path)


def test_pickled_array_is_refused(written: Path) -> None:
    bad = _rewrite(written, field_points=np.array([{"evil": 1}], dtype=object))
    with pytest.raises(FileFormatError) as err:
        read_tensor(bad)
    assert_names_file(err, bad)


def test_missing_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "nowhere.npz"
    with pytest.raises(InputFileError, match="not found") as err:
        read_tensor(path)
    assert not isinstance(err.value, FileFormatError)
    assert_names_file(err, path)
    with pytest.raises(InputFileError, match="regular file"):
        read_tensor(tmp_path)


def test_write_needs_npz_extension(tmp_path: Path, place_bowl_tensor: InteractionTensor) -> None:
    path = tmp_path / "descriptor.pcd"
    with pytest.raises(InputFileError, match=r"\.npz") as err:
        write_tensor(path, place_bowl_tensor)
    assert_names_file(err, path)
    assert not path.exists()


def test_a_crop_set_at_training_survives_the_file(
    tmp_path: Path, place_bowl_tensor: InteractionTensor
) -> None:
    import dataclasses

    assert "crop_radius_m" not in _arrays(_write(tmp_path, place_bowl_tensor))  # the authors'
    wide = dataclasses.replace(place_bowl_tensor, crop_override_m=0.45)
    back = read_tensor(_write(tmp_path, wide, "wide.npz"))
    assert back.crop_override_m == 0.45 and back.crop_radius_m == 0.45
    assert read_tensor(_write(tmp_path, place_bowl_tensor)).crop_radius_m == pytest.approx(
        0.5 * place_bowl_tensor.query_diagonal_m
    )
    bad = _arrays(_write(tmp_path, wide, "bad.npz"))
    bad["crop_radius_m"] = np.float64(-1.0)
    np.savez(tmp_path / "bad.npz", **bad)
    with pytest.raises(ConfigError, match="crop_radius_m"):
        read_tensor(tmp_path / "bad.npz")


def _write(tmp_path: Path, tensor: InteractionTensor, name: str = "t.npz") -> Path:
    write_tensor(tmp_path / name, tensor)
    return tmp_path / name
