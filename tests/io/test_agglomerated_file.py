"""Agglomerated descriptor files: exact round trips, kind dispatch, refusals that name the file."""

from __future__ import annotations

import dataclasses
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
from afford_sim.descriptors.tensor import (
    InteractionTensor,
    TensorConfig,
    compute_interaction_tensor,
    place_on_anchor,
)
from afford_sim.errors import FileFormatError, InputFileError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import bowl_mesh, box_mesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io.project.agglomerated import (
    AGGLOMERATED_FORMAT_VERSION,
    AGGLOMERATED_KIND,
    SINGLE_KIND,
    descriptor_kind,
    read_agglomerated,
    read_any_descriptor,
    write_agglomerated,
)
from afford_sim.io.project.tensor import write_tensor

ARRAYS = (
    "centroids", "counts", "starts", "points", "vectors", "weights", "affordance_ids",
    "orientations", "keypoint_ids", "T_anchor_object", "query_diagonal_m", "voxel_m",
)  # fmt: skip


def _train(query: TriangleMesh, n_query: int, obj: str, seed: int) -> InteractionTensor:
    rng = np.random.default_rng(seed)
    q = sample_surface(query, n_query, rng).points
    s = sample_surface(box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0]), 12_000, rng).points
    a = np.zeros(3)
    return compute_interaction_tensor(
        q, s, place_on_anchor(q, a), a, affordance="Place", object_name=obj,
        config=TensorConfig(n_keypoints=64), rng=rng,
    )  # fmt: skip


@pytest.fixture(scope="module")
def tensors() -> list[InteractionTensor]:
    return [
        _train(bowl_mesh(), 4_000, "bowl", 1),
        _train(box_mesh([-0.04, -0.03, 0.0], [0.04, 0.03, 0.05]), 3_000, "big-box", 2),
    ]


@pytest.fixture(scope="module")
def desc(tensors: list[InteractionTensor]) -> AgglomeratedDescriptor:
    return agglomerate(tensors, AgglomerationConfig(cell_m=0.01))


@pytest.fixture
def written(tmp_path: Path, desc: AgglomeratedDescriptor) -> Path:
    path = tmp_path / "multi.npz"
    write_agglomerated(path, desc)
    return path


def assert_descriptors_equal(a: AgglomeratedDescriptor, b: AgglomeratedDescriptor) -> None:
    assert a.names == b.names
    assert a.n_orientations == b.n_orientations
    for name in ARRAYS:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert len(a.blocked_voxels) == len(b.blocked_voxels)
    for x, y in zip(a.blocked_voxels, b.blocked_voxels, strict=True):
        assert x.dtype == y.dtype == np.int64
        np.testing.assert_array_equal(x, y)


def _arrays(path: Path) -> dict[str, Any]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _rewrite(path: Path, **changes: Any) -> None:
    arrays = _arrays(path)
    arrays.update(changes)
    np.savez(path, **arrays)


def _meta(path: Path) -> dict[str, Any]:
    meta: dict[str, Any] = json.loads(str(_arrays(path)["meta"]))
    return meta


def test_round_trip_is_exact(written: Path, desc: AgglomeratedDescriptor) -> None:
    back = read_agglomerated(written)
    assert_descriptors_equal(back, desc)
    assert back.meta == desc.meta


def test_joint_layout_round_trips(tmp_path: Path, tensors: list[InteractionTensor]) -> None:
    joint = agglomerate(tensors, AgglomerationConfig(cell_m=0.01, layout="joint"))
    assert len(joint.counts) % 8  # not a whole number of blocks: the reader must not ask
    path = tmp_path / "joint.npz"
    write_agglomerated(path, joint)
    back = read_agglomerated(path)
    assert_descriptors_equal(back, joint)
    assert back.layout == "joint" and back.n_cells == len(joint.counts)


def test_unknown_layout_is_refused(written: Path) -> None:
    meta = _meta(written)
    meta["descriptor_meta"]["layout"] = "rows"
    _rewrite(written, meta=np.array(json.dumps(meta)))
    with pytest.raises(FileFormatError, match="layout 'rows'"):
        read_agglomerated(written)


def test_file_layout(written: Path, desc: AgglomeratedDescriptor) -> None:
    arrays = _arrays(written)
    meta = _meta(written)
    assert meta["kind"] == AGGLOMERATED_KIND
    assert meta["format_version"] == AGGLOMERATED_FORMAT_VERSION
    assert meta["names"] == [["Place", "bowl"], ["Place", "big-box"]]
    assert meta["descriptor_meta"]["cell_m"] == 0.01
    sizes = arrays["blocked_voxel_counts"]
    assert sizes.tolist() == [len(b) for b in desc.blocked_voxels]
    assert arrays["blocked_voxels"].shape == (int(sizes.sum()), 3)
    assert arrays["blocked_voxels"].dtype == np.int64


def test_descriptor_without_voxels_round_trips(
    tmp_path: Path, desc: AgglomeratedDescriptor
) -> None:
    bare = dataclasses.replace(desc, blocked_voxels=[], voxel_m=np.zeros(0))
    write_agglomerated(tmp_path / "bare.npz", bare)
    back = read_agglomerated(tmp_path / "bare.npz")
    assert back.blocked_voxels == [] and back.voxel_m.shape == (0,)


def test_read_any_dispatches_on_kind(
    tmp_path: Path, written: Path, tensors: list[InteractionTensor], desc: AgglomeratedDescriptor
) -> None:
    single = tmp_path / "place_bowl.npz"
    write_tensor(single, tensors[0])
    assert descriptor_kind(single) == SINGLE_KIND
    assert descriptor_kind(written) == AGGLOMERATED_KIND
    one = read_any_descriptor(single)
    assert isinstance(one, InteractionTensor) and one.object_name == "bowl"
    many = read_any_descriptor(written)
    assert isinstance(many, AgglomeratedDescriptor)
    assert_descriptors_equal(many, desc)


def test_single_file_is_refused_by_the_agglomerated_reader(
    tmp_path: Path, tensors: list[InteractionTensor]
) -> None:
    single = tmp_path / "place_bowl.npz"
    write_tensor(single, tensors[0])
    with pytest.raises(FileFormatError, match=r"place_bowl\.npz: descriptor kind is 'single'"):
        read_agglomerated(single)


def test_unknown_kind_is_refused(written: Path) -> None:
    meta = _meta(written)
    meta["kind"] = "saliency"
    _rewrite(written, meta=np.array(json.dumps(meta)))
    with pytest.raises(FileFormatError, match=r"multi\.npz: unknown descriptor kind 'saliency'"):
        read_any_descriptor(written)


def test_wrong_version_is_refused(written: Path) -> None:
    meta = _meta(written)
    meta["format_version"] = 99
    _rewrite(written, meta=np.array(json.dumps(meta)))
    with pytest.raises(FileFormatError, match=r"version 99.*afford-sim agglomerate"):
        read_agglomerated(written)


@pytest.mark.parametrize("key", ["centroids", "counts", "weights", "blocked_voxel_counts"])
def test_missing_array_is_refused(written: Path, key: str) -> None:
    arrays = _arrays(written)
    del arrays[key]
    np.savez(written, **arrays)
    with pytest.raises(FileFormatError, match=rf"multi\.npz: .*'{key}' is missing"):
        read_agglomerated(written)


def test_inconsistent_counts_are_refused(written: Path) -> None:
    counts = _arrays(written)["counts"].copy()
    counts[0] += 1
    _rewrite(written, counts=counts)
    with pytest.raises(FileFormatError, match=r"multi\.npz: cell counts sum to"):
        read_agglomerated(written)


def test_broken_starts_are_refused(written: Path) -> None:
    starts = _arrays(written)["starts"].copy()
    starts[3] += 1
    _rewrite(written, starts=starts)
    with pytest.raises(FileFormatError, match="cell 3 starts at entry"):
        read_agglomerated(written)


def test_out_of_range_affordance_is_refused(written: Path) -> None:
    ids = _arrays(written)["affordance_ids"].copy()
    ids[5] = 2
    _rewrite(written, affordance_ids=ids)
    with pytest.raises(FileFormatError, match=r"affordance ids span 0\.\.2, expected 0\.\.1"):
        read_agglomerated(written)


def test_non_finite_values_are_refused(written: Path) -> None:
    w = _arrays(written)["weights"].copy()
    w[0] = np.nan
    _rewrite(written, weights=w)
    with pytest.raises(FileFormatError, match="'weights' holds NaN"):
        read_agglomerated(written)


def test_bad_voxel_split_is_refused(written: Path) -> None:
    sizes = _arrays(written)["blocked_voxel_counts"].copy()
    sizes[0] += 1
    _rewrite(written, blocked_voxel_counts=sizes)
    with pytest.raises(FileFormatError, match="blocked_voxel_counts"):
        read_agglomerated(written)


def test_not_an_npz_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "multi.npz"
    path.write_bytes(b"not a zip archive")
    with pytest.raises(FileFormatError, match=r"multi\.npz: cannot read as an \.npz"):
        read_any_descriptor(path)


def test_npz_without_meta_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "cloud.npz"
    np.savez(path, points=np.zeros((3, 3)))
    with pytest.raises(FileFormatError, match=r"cloud\.npz: no 'meta' entry"):
        read_any_descriptor(path)


def test_missing_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"nothing\.npz: file not found"):
        read_any_descriptor(tmp_path / "nothing.npz")


def test_write_needs_npz_extension(tmp_path: Path, desc: AgglomeratedDescriptor) -> None:
    with pytest.raises(InputFileError, match=r"multi\.pcd: descriptor files end in \.npz"):
        write_agglomerated(tmp_path / "multi.pcd", desc)
    assert not (tmp_path / "multi.pcd").exists()


def test_write_replaces_atomically(written: Path, desc: AgglomeratedDescriptor) -> None:
    write_agglomerated(written, desc)
    assert [p.name for p in written.parent.iterdir()] == ["multi.npz"]
    assert_descriptors_equal(read_agglomerated(written), desc)
