"""Descriptor files that parse but make no sense are refused, naming the file and the field."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from afford_sim.descriptors.agglomeration import (
    AgglomeratedDescriptor,
    AgglomerationConfig,
    agglomerate,
)
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import AffordSimError, ConfigError, FileFormatError, FrameError, ShapeError
from afford_sim.io.project.agglomerated import read_agglomerated, write_agglomerated
from afford_sim.io.project.tensor import read_tensor, write_tensor


def _arrays(path: Path) -> dict[str, Any]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _rewrite(path: Path, **changes: Any) -> Path:
    arrays = _arrays(path)
    arrays.update(changes)
    out = path.with_name("edited.npz")
    np.savez(out, **arrays)
    return out


def _with_meta(path: Path, **fields: Any) -> Path:
    meta = json.loads(str(_arrays(path)["meta"]))
    meta.update(fields)
    return _rewrite(path, meta=np.array(json.dumps(meta)))


def _pose(R: np.ndarray, t: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def _refused(read: Any, path: Path, kind: type[AffordSimError], match: str) -> str:
    with pytest.raises(kind, match=match) as err:
        read(path)
    message = str(err.value)
    assert message.startswith(str(path)), message
    assert "\n" not in message
    return message


# --- single iT --------------------------------------------------------------------------------


@pytest.fixture
def single(tmp_path: Path, place_bowl_tensor: InteractionTensor) -> Path:
    path = tmp_path / "single.npz"
    write_tensor(path, place_bowl_tensor)
    return path


@pytest.mark.parametrize("n", [0, -3, 10**12])  # 1e9 took 45 s and 4 GB, then MemoryError
def test_tensor_orientations_out_of_range(single: Path, n: int) -> None:
    bad = _rewrite(single, n_orientations=np.int64(n))
    message = _refused(read_tensor, bad, ConfigError, r"n_orientations: expected an integer in 1")
    assert f"found {n}" in message and "afford-sim train" in message


def test_tensor_orientations_stored_as_float(single: Path) -> None:
    bad = _rewrite(single, n_orientations=np.float64(8.5))
    _refused(read_tensor, bad, FileFormatError, "'n_orientations' has shape")


@pytest.mark.parametrize(
    ("key", "value"),
    [("voxel_m", 0.0), ("voxel_m", -0.005), ("query_diagonal_m", 0.0), ("voxel_m", 1e9)],
)
def test_tensor_sizes_must_be_finite_and_positive(single: Path, key: str, value: float) -> None:
    bad = _rewrite(single, **{key: np.float64(value)})
    _refused(read_tensor, bad, ConfigError, rf"{key}: expected a finite positive length")


@pytest.mark.parametrize(
    ("T", "match"),
    [
        (_pose(3.0 * np.eye(3)), "det=27"),  # detections came out scaled, exit 0
        (_pose(np.zeros((3, 3))), "det=0"),
        (_pose(np.eye(3), (1e30, 0.0, 0.0)), "translation within"),
    ],
)
def test_tensor_pose_must_be_rigid(single: Path, T: np.ndarray, match: str) -> None:
    bad = _rewrite(single, T_anchor_object=T)
    _refused(read_tensor, bad, FrameError, rf"T_anchor_object: .*{match}")


def test_tensor_descriptor_rotation_must_be_rigid(single: Path) -> None:
    bad = _rewrite(single, R_world_descriptor=2.0 * np.eye(3))
    _refused(read_tensor, bad, FrameError, "R_world_descriptor")


@pytest.mark.parametrize("w", [1.5, -0.1])
def test_tensor_weights_in_unit_interval(single: Path, w: float) -> None:
    weights = _arrays(single)["weighted_weights"].copy()
    weights[3] = w
    bad = _rewrite(single, weighted_weights=weights)
    _refused(read_tensor, bad, ShapeError, r"weighted_weights: expected keypoint weights in \[0,")


@pytest.mark.parametrize("offset", [0, -1])
def test_tensor_field_index_in_range(single: Path, offset: int) -> None:
    arrays = _arrays(single)
    index = arrays["uniform_field_index"].copy()
    index[0] = len(arrays["field_points"]) if offset == 0 else -1
    bad = _rewrite(single, uniform_field_index=index)
    _refused(read_tensor, bad, FileFormatError, r"uniform_field_index: expected indices in 0\.\.")


@pytest.mark.parametrize("key", ["field_points", "uniform_vectors", "anchor_scene"])
def test_tensor_coordinates_bounded(single: Path, key: str) -> None:
    values = _arrays(single)[key].copy()
    values.reshape(-1)[0] = 1e7
    bad = _rewrite(single, **{key: values})
    _refused(read_tensor, bad, ShapeError, rf"{key}: expected coordinates within \+-1e\+06 m")


def test_tensor_blocked_voxels_fit_the_voxel_keys(single: Path) -> None:
    bad = _rewrite(single, blocked_voxels=np.array([[2**40, 0, 0]], dtype=np.int64))
    _refused(read_tensor, bad, ShapeError, "blocked_voxels: expected voxel coordinates within")


def test_tensor_meta_names_must_be_strings(single: Path) -> None:
    bad = _with_meta(single, affordance=["Place"])
    _refused(read_tensor, bad, FileFormatError, "metadata 'affordance' is")


def test_tensor_meta_nested_too_deeply(single: Path) -> None:
    bad = _rewrite(single, meta=np.array("[" * 50_000 + "]" * 50_000))  # was RecursionError
    _refused(read_tensor, bad, FileFormatError, "nesting too deep")


def test_tensor_meta_that_is_not_a_string(single: Path) -> None:
    bad = _rewrite(single, meta=np.arange(3.0))
    _refused(read_tensor, bad, FileFormatError, "expected one JSON string")


def test_valid_tensor_still_reads(single: Path, place_bowl_tensor: InteractionTensor) -> None:
    back = read_tensor(single)
    assert back.n_orientations == place_bowl_tensor.n_orientations
    np.testing.assert_array_equal(back.T_anchor_object, place_bowl_tensor.T_anchor_object)


# --- agglomerated -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def multi_desc(place_bowl_tensor: InteractionTensor) -> AgglomeratedDescriptor:
    return agglomerate([place_bowl_tensor], AgglomerationConfig(cell_m=0.02))


@pytest.fixture
def multi(tmp_path: Path, multi_desc: AgglomeratedDescriptor) -> Path:
    path = tmp_path / "multi.npz"
    write_agglomerated(path, multi_desc)
    return path


@pytest.mark.parametrize("value", [[1, 2], 3, "blocks"])
def test_agglomerated_descriptor_meta_must_be_an_object(multi: Path, value: object) -> None:
    bad = _with_meta(multi, descriptor_meta=value)  # a list or number was a TypeError
    _refused(read_agglomerated, bad, FileFormatError, "'descriptor_meta' is a JSON")


def test_agglomerated_layout_must_be_a_string(multi: Path) -> None:
    meta = json.loads(str(_arrays(multi)["meta"]))
    bad = _with_meta(multi, descriptor_meta={**meta["descriptor_meta"], "layout": ["blocks"]})
    _refused(read_agglomerated, bad, FileFormatError, "'layout' is")


@pytest.mark.parametrize("names", [[[None, None]], [[1, 2]], [["Place", ""]], [["Place"]], 5, []])
def test_agglomerated_names_must_be_string_pairs(multi: Path, names: object) -> None:
    bad = _with_meta(multi, names=names)
    _refused(read_agglomerated, bad, FileFormatError, "'names' is")


@pytest.mark.parametrize("n", [0, -3, 10**12, True, 8.5, "8"])
def test_agglomerated_orientations_out_of_range(multi: Path, n: object) -> None:
    bad = _with_meta(multi, n_orientations=n)
    _refused(read_agglomerated, bad, ConfigError, r"n_orientations: expected an integer in 1")


def test_agglomerated_counts_that_would_wrap_are_refused(multi: Path) -> None:
    counts = _arrays(multi)["counts"].copy()
    counts[0], counts[1] = 2**62, 2**62  # with the rest, an int64 sum could wrap
    bad = _rewrite(multi, counts=counts)
    _refused(read_agglomerated, bad, FileFormatError, "cell counts sum")


def test_agglomerated_pose_must_be_rigid(multi: Path) -> None:
    poses = _arrays(multi)["T_anchor_object"].copy()
    poses[0, :3, :3] *= 3.0
    bad = _rewrite(multi, T_anchor_object=poses)
    _refused(read_agglomerated, bad, FrameError, r"T_anchor_object\[0\] \(Place-bowl\).*det=27")


def test_agglomerated_weights_in_unit_interval(multi: Path) -> None:
    weights = _arrays(multi)["weights"].copy()
    weights[-1] = -0.5
    bad = _rewrite(multi, weights=weights)
    _refused(read_agglomerated, bad, ShapeError, r"weights: expected keypoint weights in \[0, 1\]")


def test_agglomerated_voxel_edge_positive_where_voxels_exist(multi: Path) -> None:
    assert len(_arrays(multi)["blocked_voxels"]) > 0
    bad = _rewrite(multi, voxel_m=np.zeros(1))
    _refused(read_agglomerated, bad, ConfigError, r"voxel_m\[0\]: expected a finite positive")


def test_agglomerated_diagonal_positive(multi: Path) -> None:
    bad = _rewrite(multi, query_diagonal_m=np.array([-1.0]))
    _refused(read_agglomerated, bad, ConfigError, r"query_diagonal_m\[0\]: expected a finite")


def test_agglomerated_keypoint_ids_non_negative(multi: Path) -> None:
    ids = _arrays(multi)["keypoint_ids"].copy()
    ids[2] = -7
    bad = _rewrite(multi, keypoint_ids=ids)
    _refused(read_agglomerated, bad, FileFormatError, "keypoint_ids: expected indices >= 0")


def test_agglomerated_coordinates_bounded(multi: Path) -> None:
    centroids = _arrays(multi)["centroids"].copy()
    centroids[1, 2] = -1e9
    bad = _rewrite(multi, centroids=centroids)
    _refused(read_agglomerated, bad, ShapeError, r"centroids: expected coordinates within")


def test_valid_agglomerated_still_reads(multi: Path, multi_desc: AgglomeratedDescriptor) -> None:
    back = read_agglomerated(multi)
    assert back.names == multi_desc.names and back.n_orientations == multi_desc.n_orientations
    np.testing.assert_array_equal(back.weights, multi_desc.weights)
