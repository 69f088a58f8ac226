"""The legacy format against the spec (it-method.md §6), not against our own writer.

Reading: a descriptor written by hand from the format description (``conftest.HandWrittenLegacy``)
is read value by value. Writing: the files :func:`write_legacy` produces are parsed here with a
few lines of plain Python and checked against the same description (header, row meaning,
prefix sums, blocks, ``point_count`` bytes, csv).
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor, agglomerate
from afford_sim.descriptors.tensor import TensorConfig, compute_interaction_tensor, place_on_anchor
from afford_sim.geometry.primitives import bowl_mesh, box_mesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io.legacy.descriptor import AUTHORS_CROP_RADIUS_M, read_legacy, write_legacy

if TYPE_CHECKING:
    from conftest import HandWrittenLegacy

FLOAT32_RTOL = 1e-6
"""Relative error of a float32 value printed with 10 decimals and read back."""
PRINTED_ATOL = 1e-10
"""Absolute error of 10 printed decimals, metres."""
HEADER = [
    "VERSION 0.7", "FIELDS x y z", "SIZE 4 4 4", "TYPE F F F", "COUNT 1 1 1",
]  # fmt: skip
"""First five header lines of every table (ASCII PCD v0.7, no leading comment line)."""


def _rz(o: int) -> np.ndarray:
    t = o * np.pi / 4
    return np.array([[np.cos(t), -np.sin(t), 0.0], [np.sin(t), np.cos(t), 0.0], [0.0, 0.0, 1.0]])


# --- reading a hand-written descriptor ---------------------------------------------------------


def test_hand_written_descriptor_is_read_value_by_value(hand_legacy: HandWrittenLegacy) -> None:
    h = hand_legacy
    desc = read_legacy(h.folder, h.descriptor_id)
    assert desc.names == h.names  # the csv's Affordance and Object columns, hyphens kept
    assert desc.n_orientations == 8 and desc.n_affordances == 2
    np.testing.assert_array_equal(desc.counts, h.counts)
    np.testing.assert_array_equal(desc.starts, h.starts)
    np.testing.assert_array_equal(desc.affordance_ids, h.affordance_ids)  # extra.x - 1
    np.testing.assert_array_equal(desc.orientations, h.orientations)  # extra.y
    np.testing.assert_array_equal(desc.keypoint_ids, h.keypoint_ids)  # extra.z
    for name in ("centroids", "points", "vectors", "weights"):
        np.testing.assert_allclose(
            getattr(desc, name), getattr(h, name), rtol=FLOAT32_RTOL, atol=PRINTED_ATOL,
            err_msg=name,
        )  # fmt: skip
    # Without our sidecar: the authors' code, so identity poses, their crop radius, no voxels.
    np.testing.assert_array_equal(desc.T_anchor_object, np.tile(np.eye(4), (2, 1, 1)))
    assert desc.crop_radius_m == pytest.approx(AUTHORS_CROP_RADIUS_M)
    assert all(len(b) == 0 for b in desc.blocked_voxels)


def test_hand_written_descriptor_has_the_documented_structure(
    hand_legacy: HandWrittenLegacy,
) -> None:
    # Facts of the format, checked on what was read: cell 0 of block 0 holds entries 0 and 1,
    # block o is R_z(o 45 deg) times block 0, vectors are the same in every block, and each
    # (affordance, orientation) has as many entries as point_count says (2 and 1).
    desc = read_legacy(hand_legacy.folder, hand_legacy.descriptor_id)
    assert desc.n_cells == 2 and len(desc.weights) == 8 * 3
    assert (desc.counts[0], desc.starts[0], desc.counts[1], desc.starts[1]) == (2, 0, 1, 2)
    c0 = desc.centroids[:2]
    np.testing.assert_allclose(c0[0], [0.010, 0.0, 0.005], atol=PRINTED_ATOL + 1e-9)
    for o in range(8):
        np.testing.assert_allclose(desc.centroids[2 * o : 2 * o + 2], c0 @ _rz(o).T, atol=1e-8)
        np.testing.assert_array_equal(desc.vectors[3 * o : 3 * o + 3], desc.vectors[:3])
    np.testing.assert_array_equal(desc.entry_counts(), np.tile([2, 1], (8, 1)))
    np.testing.assert_allclose(desc.group_weight_sums(), np.tile([[0.9 + 0.1], [0.5]], (1, 8)))
    place = desc.affordance_ids == 0
    ends = desc.points[place] + np.einsum(
        "eij,ej->ei", np.stack([_rz(int(o)) for o in desc.orientations[place]]),
        desc.vectors[place],
    )  # fmt: skip
    np.testing.assert_allclose(ends[:, 2], 0.0, atol=1e-8)  # Place: x + v on the plane z = 0


# --- writing: the files against the description ------------------------------------------------


def _read_ascii_pcd(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text(encoding="ascii").splitlines()
    data = lines.index("DATA ascii")
    rows = np.array([[float(w) for w in line.split()] for line in lines[data + 1 :]])
    return lines[: data + 1], rows.reshape(-1, 3)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[AgglomeratedDescriptor, Path]:
    """A Place-bowl + Place-box descriptor (64 keypoints each) written as legacy id 7."""
    table = box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0])
    tensors = []
    for seed, (query, obj) in enumerate(
        [(bowl_mesh(), "bowl"), (box_mesh([-0.04, -0.03, 0.0], [0.04, 0.03, 0.05]), "box")]
    ):
        rng = np.random.default_rng(seed)
        q = sample_surface(query, 3_000, rng).points
        s = sample_surface(table, 10_000, rng).points
        a = np.zeros(3)
        tensors.append(compute_interaction_tensor(
            q, s, place_on_anchor(q, a), a, affordance="Place", object_name=obj,
            config=TensorConfig(n_keypoints=64), rng=rng,
        ))  # fmt: skip
    desc = agglomerate(tensors)
    folder = tmp_path_factory.mktemp("written")
    write_legacy(folder, 7, desc)
    return desc, folder


def test_written_tables_follow_the_format(written: tuple[AgglomeratedDescriptor, Path]) -> None:
    desc, folder = written
    base = folder / "New7_Approx_descriptor_8"
    n_cells, n_entries = len(desc.counts), len(desc.weights)
    tables = {}
    row_counts = {"": n_cells, "_members": n_cells, "_extra": n_entries, "_points": n_entries,
                  "_vectors": n_entries, "_vdata": n_entries}  # fmt: skip
    for suffix, rows in row_counts.items():
        path = Path(f"{base}{suffix}.pcd")
        header, values = _read_ascii_pcd(path)
        assert header[:5] == HEADER, path
        assert f"WIDTH {rows}" in header and f"POINTS {rows}" in header and "HEIGHT 1" in header
        body = path.read_text(encoding="ascii").splitlines()[len(header) :]
        assert all(len(w.split(".")[1]) == 10 for line in body for w in line.split())  # 10 dp
        assert values.shape == (rows, 3)
        tables[suffix] = values
    n, s = tables["_members"][:, 0], tables["_members"][:, 1]
    np.testing.assert_array_equal(s, np.concatenate([[0], np.cumsum(n)[:-1]]))  # prefix sums
    np.testing.assert_array_equal(tables["_members"][:, 2], 0)
    extra = tables["_extra"]
    cell_of_entry = np.repeat(np.arange(n_cells), n.astype(int))
    block_of_cell = np.arange(n_cells) // (n_cells // 8)
    np.testing.assert_array_equal(extra[:, 1], block_of_cell[cell_of_entry])  # extra.y = o
    assert set(extra[:, 0].tolist()) == {1.0, 2.0}  # 1-based affordance ids
    vectors = tables["_vectors"].reshape(8, -1, 3)
    np.testing.assert_array_equal(vectors, np.broadcast_to(vectors[0], vectors.shape))
    vdata = tables["_vdata"]
    np.testing.assert_allclose(vdata[:, 0], np.linalg.norm(tables["_vectors"], axis=1), rtol=1e-6)
    np.testing.assert_allclose(vdata[:, 1], desc.weights, rtol=FLOAT32_RTOL, atol=PRINTED_ATOL)
    centroids = tables[""].reshape(8, -1, 3)
    for o in range(8):  # block o is R_z(o 45 deg) times block 0
        np.testing.assert_allclose(centroids[o], centroids[0] @ _rz(o).T, atol=1e-8)


def test_written_point_count_and_csv_follow_the_format(
    written: tuple[AgglomeratedDescriptor, Path],
) -> None:
    desc, folder = written
    raw = (folder / "point_count7.dat").read_bytes()
    rows, cols = struct.unpack("<II", raw[:8])
    assert (rows, cols) == (8, 2) and len(raw) == 8 + 4 * 8 * 2
    matrix = np.frombuffer(raw[8:], dtype="<f4").reshape(8, 2)  # row-major M[o, a]
    want = np.zeros((8, 2))
    np.add.at(want, (desc.orientations, desc.affordance_ids), 1)
    np.testing.assert_array_equal(matrix, want)
    lines = (folder / "tmp7.csv").read_text(encoding="ascii").splitlines()
    assert lines == ["Directory,Affordance,Object", "Placing,Place,bowl", "Placing,Place,box"]
