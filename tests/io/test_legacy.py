"""The legacy multi-affordance format: exact layout, float32 round trip, every consistency rule."""

from __future__ import annotations

import dataclasses
import json
import logging
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from afford_sim.descriptors.agglomeration import (
    AgglomeratedDescriptor,
    AgglomerationConfig,
    agglomerate,
)
from afford_sim.descriptors.multi_detection import score_multi
from afford_sim.descriptors.tensor import (
    InteractionTensor,
    TensorConfig,
    compute_interaction_tensor,
    place_on_anchor,
)
from afford_sim.errors import ConfigError, FileFormatError, InputFileError
from afford_sim.geometry.mesh import PointCloud, TriangleMesh
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.primitives import bowl_mesh, box_mesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io.formats.pcd import write_pcd
from afford_sim.io.legacy._text import directory_name
from afford_sim.io.legacy.descriptor import (
    AUTHORS_CROP_RADIUS_M,
    LegacyPaths,
    find_legacy_ids,
    legacy_paths,
    read_legacy,
    write_legacy,
)

ID = 7
HEADER_LINES = 10
"""The published header: VERSION .. DATA, no leading comment line."""
TABLE = box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0])


def _train(query: TriangleMesh, n_query: int, obj: str, seed: int) -> InteractionTensor:
    rng = np.random.default_rng(seed)
    q = sample_surface(query, n_query, rng).points
    s = sample_surface(TABLE, 12_000, rng).points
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
def paths(tmp_path: Path, desc: AgglomeratedDescriptor) -> LegacyPaths:
    folder = tmp_path / "legacy"
    folder.mkdir()
    write_legacy(folder, ID, desc)
    return legacy_paths(folder, ID)


def _read(paths: LegacyPaths) -> AgglomeratedDescriptor:
    return read_legacy(paths.centroids.parent, ID)


def _body(path: Path) -> list[str]:
    return path.read_text().splitlines()[HEADER_LINES:]


def _set_row(path: Path, row: int, text: str) -> None:
    lines = path.read_text().splitlines()
    lines[HEADER_LINES + row] = text
    path.write_text("\n".join(lines) + "\n")


def _drop_rows(path: Path, rows: int, *, fix_header: bool = True) -> None:
    """Remove the last ``rows`` rows (and update WIDTH/POINTS unless told not to)."""
    lines = path.read_text().splitlines()[:-rows]
    if fix_header:
        n = len(lines) - HEADER_LINES
        lines = [re.sub(r"^(WIDTH|POINTS) \d+$", rf"\g<1> {n}", line) for line in lines]
    path.write_text("\n".join(lines) + "\n")


def _values(path: Path, row: int) -> list[float]:
    return [float(x) for x in _body(path)[row].split()]


def _fmt(values: list[float]) -> str:
    return " ".join(f"{v:.10f}" for v in values)


# --- layout ------------------------------------------------------------------------------------


def test_writes_the_published_files(paths: LegacyPaths, desc: AgglomeratedDescriptor) -> None:
    names = sorted(p.name for p in paths.centroids.parent.iterdir())
    assert names == sorted(
        [
            f"New{ID}_Approx_descriptor_8.pcd", f"New{ID}_Approx_descriptor_8_members.pcd",
            f"New{ID}_Approx_descriptor_8_extra.pcd", f"New{ID}_Approx_descriptor_8_points.pcd",
            f"New{ID}_Approx_descriptor_8_vectors.pcd", f"New{ID}_Approx_descriptor_8_vdata.pcd",
            f"point_count{ID}.dat", f"tmp{ID}.csv", f"New{ID}_Approx_descriptor_8_poses.json",
        ]
    )  # fmt: skip
    assert find_legacy_ids(paths.centroids.parent) == [ID]
    number = r"-?\d+\.\d{10}"
    row_pattern = re.compile(rf"^{number} {number} {number}$")
    n_cells, n_entries = len(desc.counts), len(desc.weights)
    for path, n in [(paths.centroids, n_cells), (paths.members, n_cells), (paths.extra, n_entries),
                    (paths.points, n_entries), (paths.vectors, n_entries),
                    (paths.vdata, n_entries)]:  # fmt: skip
        text = path.read_text()
        assert text.endswith("\n")
        assert text.splitlines()[:HEADER_LINES] == [
            "VERSION 0.7", "FIELDS x y z", "SIZE 4 4 4", "TYPE F F F", "COUNT 1 1 1",
            f"WIDTH {n}", "HEIGHT 1", "VIEWPOINT 0.0 0.0 0.0 1.0 0.0 0.0 0.0", f"POINTS {n}",
            "DATA ascii",
        ]  # fmt: skip
        body = _body(path)
        assert len(body) == n
        assert all(row_pattern.match(row) for row in body), path.name
    assert _values(paths.members, 1) == [desc.counts[1], desc.starts[1], 0.0]
    assert _values(paths.extra, 0) == [
        desc.affordance_ids[0] + 1, desc.orientations[0], desc.keypoint_ids[0]
    ]  # fmt: skip
    data = paths.point_count.read_bytes()
    assert struct.unpack_from("<II", data) == (8, 2)
    assert len(data) == 8 + 4 * 16
    matrix = np.frombuffer(data, "<f4", offset=8).reshape(8, 2)
    np.testing.assert_array_equal(matrix, desc.entry_counts())
    assert paths.csv.read_text() == (
        "Directory,Affordance,Object\nPlacing,Place,bowl\nPlacing,Place,big-box\n"
    )
    side = json.loads(paths.sidecar.read_text())
    assert side["names"] == [["Place", "bowl"], ["Place", "big-box"]]
    np.testing.assert_array_equal(side["T_anchor_object"], desc.T_anchor_object)


def test_vdata_holds_norm_and_weight(paths: LegacyPaths, desc: AgglomeratedDescriptor) -> None:
    x, w, z = _values(paths.vdata, 3)
    assert x == pytest.approx(np.linalg.norm(desc.vectors[3]), abs=1e-9)
    assert w == pytest.approx(desc.weights[3], abs=1e-7)
    assert z == 0.0


@pytest.mark.parametrize(
    ("affordance", "directory"),
    [("Place", "Placing"), ("Fill", "Filling"), ("Hang", "Hanging"), ("Sit", "Sitting"),
     ("Ride", "Riding"), ("Push", "Pushing")],
)  # fmt: skip
def test_directory_column(affordance: str, directory: str) -> None:
    assert directory_name(affordance) == directory


# --- round trip ---------------------------------------------------------------------------------


def test_round_trip_to_float32_precision(paths: LegacyPaths, desc: AgglomeratedDescriptor) -> None:
    back = _read(paths)
    assert back.names == desc.names
    assert back.n_orientations == 8
    for name in ("centroids", "points", "vectors", "weights"):
        np.testing.assert_allclose(
            getattr(back, name), getattr(desc, name), rtol=2e-7, atol=1e-10, err_msg=name
        )
    for name in ("counts", "starts", "affordance_ids", "orientations", "keypoint_ids"):
        got, want = getattr(back, name), getattr(desc, name)
        assert got.dtype == np.int64, name
        np.testing.assert_array_equal(got, want, err_msg=name)
    np.testing.assert_array_equal(back.T_anchor_object, desc.T_anchor_object)
    np.testing.assert_array_equal(back.query_diagonal_m, desc.query_diagonal_m)
    np.testing.assert_array_equal(back.voxel_m, desc.voxel_m)
    for x, y in zip(back.blocked_voxels, desc.blocked_voxels, strict=True):
        np.testing.assert_array_equal(x, y)
    assert back.meta == desc.meta
    np.testing.assert_array_equal(back.entry_counts(), desc.entry_counts())


def test_round_trip_of_it_all(tmp_path: Path, tensors: list[InteractionTensor]) -> None:
    every = agglomerate(tensors, AgglomerationConfig(variant="all", centroid="selected"))
    write_legacy(tmp_path, ID, every)
    back = read_legacy(tmp_path, ID)
    assert len(back.weights) == 8 * 2 * 64
    for name in ("counts", "starts", "affordance_ids", "orientations", "keypoint_ids"):
        np.testing.assert_array_equal(getattr(back, name), getattr(every, name), err_msg=name)
    np.testing.assert_allclose(back.points, every.points, rtol=2e-7, atol=1e-10)


def test_joint_layout_is_refused_before_writing(
    tmp_path: Path, tensors: list[InteractionTensor]
) -> None:
    joint = agglomerate(tensors, AgglomerationConfig(layout="joint"))
    with pytest.raises(ConfigError, match=r"layout='joint'.*layout='blocks'"):
        write_legacy(tmp_path, ID, joint)
    assert list(tmp_path.iterdir()) == []


def test_imported_descriptor_scores_like_the_original(
    paths: LegacyPaths, desc: AgglomeratedDescriptor
) -> None:
    rng = np.random.default_rng(3)
    pts = np.concatenate(
        [sample_surface(TABLE, 15_000, rng).points, rng.uniform(-0.2, 0.2, (2_000, 3))]
    )
    scene = SceneIndex(pts)
    test_points = pts[rng.choice(15_000, 6, replace=False)]
    np.testing.assert_allclose(
        score_multi(scene, test_points, _read(paths)),
        score_multi(scene, test_points, desc),
        atol=1e-5,
    )


def test_import_without_sidecar_uses_identity_poses_and_the_authors_radius(
    paths: LegacyPaths, desc: AgglomeratedDescriptor, caplog: pytest.LogCaptureFixture
) -> None:
    paths.sidecar.unlink()
    with caplog.at_level(logging.WARNING, logger="afford_sim.io.legacy.descriptor"):
        back = _read(paths)
    assert "_poses.json not found" in caplog.text and "identity" in caplog.text
    np.testing.assert_array_equal(back.T_anchor_object, np.tile(np.eye(4), (2, 1, 1)))
    assert back.crop_radius_m == pytest.approx(AUTHORS_CROP_RADIUS_M)
    assert back.crop_radius_m == pytest.approx(0.806884)
    assert [len(b) for b in back.blocked_voxels] == [0, 0]
    np.testing.assert_array_equal(back.keypoint_ids, desc.keypoint_ids)
    assert back.meta["sidecar"] is False
    custom = read_legacy(paths.centroids.parent, ID, crop_radius_m=0.25)
    assert custom.crop_radius_m == pytest.approx(0.25)


def test_crop_radius_is_ignored_with_a_sidecar(
    paths: LegacyPaths, desc: AgglomeratedDescriptor, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING, logger="afford_sim.io.legacy.descriptor"):
        back = read_legacy(paths.centroids.parent, ID, crop_radius_m=0.25)
    assert back.crop_radius_m == pytest.approx(desc.crop_radius_m)
    assert "ignored" in caplog.text


def test_binary_tables_are_read_too(paths: LegacyPaths, desc: AgglomeratedDescriptor) -> None:
    write_pcd(paths.points, PointCloud(desc.points), encoding="binary")
    np.testing.assert_allclose(_read(paths).points, desc.points, rtol=2e-7, atol=1e-10)


# --- refusals ----------------------------------------------------------------------------------


def test_point_count_that_disagrees_is_refused(paths: LegacyPaths) -> None:
    data = bytearray(paths.point_count.read_bytes())
    m = np.frombuffer(bytes(data[8:]), "<f4").reshape(8, 2).copy()
    m[3, 1] += 1
    paths.point_count.write_bytes(bytes(data[:8]) + m.astype("<f4").tobytes())
    with pytest.raises(FileFormatError) as err:
        _read(paths)
    msg = str(err.value)
    assert f"point_count{ID}.dat: row 3 (orientation 3), column 1 (affordance 2" in msg
    assert "Place-big-box" in msg and "rule: entry counts" in msg


@pytest.mark.parametrize(
    ("data", "match"),
    [(struct.pack("<II", 4, 2) + bytes(32), "header gives 4 rows, expected 8"),
     (struct.pack("<II", 8, 2) + bytes(60), "68 bytes, expected 8 \\+ 4 \\* 8 \\* 2 = 72"),
     (b"\x08\x00", "2 bytes, expected at least"),
     (struct.pack("<II", 8, 1) + np.full(8, 1.5, "<f4").tobytes(), "row 0 .* 1.5 is not")],
    ids=["rows", "size", "header", "fraction"],
)  # fmt: skip
def test_malformed_point_count_is_refused(paths: LegacyPaths, data: bytes, match: str) -> None:
    paths.point_count.write_bytes(data)
    with pytest.raises(FileFormatError, match=rf"point_count{ID}\.dat: {match}"):
        _read(paths)


def test_broken_prefix_sum_is_refused(paths: LegacyPaths) -> None:
    n, s, _ = _values(paths.members, 5)
    _set_row(paths.members, 5, _fmt([n, s + 1, 0]))
    with pytest.raises(FileFormatError) as err:
        _read(paths)
    msg = str(err.value)
    assert f"New{ID}_Approx_descriptor_8_members.pcd: row 5 (line 16): s = {int(s) + 1}" in msg
    assert "rule: s is the exclusive prefix sum of n" in msg


def test_entries_past_the_end_are_refused(paths: LegacyPaths) -> None:
    last = len(_body(paths.members)) - 1
    n, s, _ = _values(paths.members, last)
    _set_row(paths.members, last, _fmt([n + 3, s, 0]))
    match = rf"members\.pcd: row {last} .*run past.*rule: s \+ n"
    with pytest.raises(FileFormatError, match=match):
        _read(paths)


def test_non_whole_count_is_refused(paths: LegacyPaths) -> None:
    _set_row(paths.members, 2, _fmt([1.5, 2, 0]))
    with pytest.raises(FileFormatError, match=r"members\.pcd: row 2 \(line 13\): n .*whole number"):
        _read(paths)


def test_short_row_is_refused(paths: LegacyPaths) -> None:
    _set_row(paths.extra, 3, "1.0000000000 0.0000000000")
    with pytest.raises(
        FileFormatError, match=r"extra\.pcd: row 3 \(line 14\): expected 3 numbers .*found 2"
    ):
        _read(paths)


def test_missing_rows_are_refused(paths: LegacyPaths) -> None:
    n = len(_body(paths.points))
    _drop_rows(paths.points, 1, fix_header=False)
    with pytest.raises(
        FileFormatError, match=rf"points\.pcd: .*POINTS {n}, found {n - 1} rows \(fewer\)"
    ):
        _read(paths)


@pytest.mark.parametrize(
    ("text", "match"),
    [("0.1 abc 0.3", "expected a number, found 'abc'"), ("0.1 nan 0.3", "expected finite")],
)
def test_non_numeric_value_is_refused(paths: LegacyPaths, text: str, match: str) -> None:
    _set_row(paths.vectors, 2, text)
    with pytest.raises(FileFormatError, match=rf"vectors\.pcd: row 2 \(line 13\): {match}"):
        _read(paths)


def test_csv_with_a_missing_row_is_refused(paths: LegacyPaths) -> None:
    paths.csv.write_text("Directory,Affordance,Object\nPlacing,Place,bowl\n")
    with pytest.raises(
        FileFormatError,
        match=rf"tmp{ID}\.csv: row count: 1 affordance rows, but point_count{ID}\.dat has 2",
    ):
        _read(paths)


@pytest.mark.parametrize(
    ("text", "match"),
    [("Affordance,Object\nPlace,bowl\n", "line 1: expected the header"),
     ("Directory,Affordance,Object\nPlacing,Place\nPlacing,Place,box\n", "row 0 \\(line 2\\)")],
)  # fmt: skip
def test_malformed_csv_is_refused(paths: LegacyPaths, text: str, match: str) -> None:
    paths.csv.write_text(text)
    with pytest.raises(FileFormatError, match=rf"tmp{ID}\.csv: {match}"):
        _read(paths)


def test_orientation_outside_its_block_is_refused(paths: LegacyPaths) -> None:
    a, o, k = _values(paths.extra, 0)
    assert o == 0
    _set_row(paths.extra, 0, _fmt([a, 1, k]))
    with pytest.raises(FileFormatError) as err:
        _read(paths)
    msg = str(err.value)
    assert "extra.pcd: row 0 (line 11): extra.y = 1, but the entry belongs to cell 0 " in msg
    assert "of block 0" in msg
    assert "rule: every entry of a cell of block o has extra.y = o" in msg


@pytest.mark.parametrize("value", [0, 3])
def test_affordance_id_out_of_range_is_refused(paths: LegacyPaths, value: int) -> None:
    _, o, k = _values(paths.extra, 4)
    _set_row(paths.extra, 4, _fmt([value, o, k]))
    with pytest.raises(FileFormatError, match=r"extra\.pcd: row 4 \(line 15\): extra\.x .* 1\.\.2"):
        _read(paths)


def test_vdata_norm_that_disagrees_is_refused(paths: LegacyPaths) -> None:
    x, w, z = _values(paths.vdata, 4)
    _set_row(paths.vdata, 4, _fmt([x * 1.01, w, z]))
    with pytest.raises(FileFormatError) as err:
        _read(paths)
    msg = str(err.value)
    assert "vdata.pcd: row 4 (line 15): vdata.x = " in msg and "rule: vdata.x = |vectors|" in msg


def test_row_counts_that_disagree_are_refused(paths: LegacyPaths) -> None:
    n = len(_body(paths.extra))
    _drop_rows(paths.vectors, 8)
    with pytest.raises(
        FileFormatError, match=rf"vectors\.pcd: row count: {n - 8} rows, but .*extra\.pcd has {n}"
    ):
        _read(paths)


def test_rows_that_do_not_split_into_8_blocks_are_refused(paths: LegacyPaths) -> None:
    _drop_rows(paths.centroids, 1)
    _drop_rows(paths.members, 1)
    with pytest.raises(FileFormatError, match=r"descriptor_8\.pcd: row count: .*8 orientation"):
        _read(paths)


def test_wrong_fields_are_refused(paths: LegacyPaths) -> None:
    paths.points.write_text(paths.points.read_text().replace("FIELDS x y z", "FIELDS x y w"))
    with pytest.raises(FileFormatError, match=r"points\.pcd: expected FIELDS x y z"):
        _read(paths)


def test_missing_file_is_refused(paths: LegacyPaths) -> None:
    paths.vdata.unlink()
    with pytest.raises(InputFileError, match=rf"missing New{ID}_Approx_descriptor_8_vdata\.pcd"):
        _read(paths)


def test_wrong_id_names_the_ids_present(paths: LegacyPaths) -> None:
    with pytest.raises(InputFileError, match=rf"descriptor 8 is incomplete.*ids found there: {ID}"):
        read_legacy(paths.centroids.parent, 8)


def test_missing_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="nowhere: folder not found"):
        read_legacy(tmp_path / "nowhere", ID)


def test_sidecar_of_another_descriptor_is_refused(paths: LegacyPaths) -> None:
    doc = json.loads(paths.sidecar.read_text())
    doc["names"] = [["Place", "bowl"], ["Fill", "mug"]]
    paths.sidecar.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match=r"_poses\.json: its names .* differ from the csv"):
        _read(paths)


def test_sidecar_with_a_bad_pose_is_refused(paths: LegacyPaths) -> None:
    doc = json.loads(paths.sidecar.read_text())
    doc["T_anchor_object"][0][0][0] = 2.0
    paths.sidecar.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match=r"_poses\.json: poses, diagonals or voxels"):
        _read(paths)


# --- export refusals ---------------------------------------------------------------------------


def test_existing_files_are_kept_unless_overwrite(
    paths: LegacyPaths, desc: AgglomeratedDescriptor
) -> None:
    before = paths.extra.read_bytes()
    with pytest.raises(InputFileError, match=rf"legacy descriptor {ID} exists .*--force"):
        write_legacy(paths.centroids.parent, ID, desc)
    assert paths.extra.read_bytes() == before
    write_legacy(paths.centroids.parent, ID, desc, overwrite=True)
    assert paths.extra.read_bytes() == before


def test_export_needs_8_orientations(tmp_path: Path, tensors: list[InteractionTensor]) -> None:
    four = agglomerate([dataclasses.replace(t, n_orientations=4) for t in tensors])
    with pytest.raises(ConfigError, match="holds 8 orientations, the descriptor has 4"):
        write_legacy(tmp_path, ID, four)


def test_export_refuses_names_with_commas(tmp_path: Path, desc: AgglomeratedDescriptor) -> None:
    odd = dataclasses.replace(desc, names=[("Place", "bowl, large"), ("Place", "big-box")])
    with pytest.raises(ConfigError, match="comma"):
        write_legacy(tmp_path, ID, odd)
    assert list(tmp_path.iterdir()) == []


def test_export_refuses_entries_out_of_their_block(
    tmp_path: Path, desc: AgglomeratedDescriptor
) -> None:
    shuffled = dataclasses.replace(desc, orientations=desc.orientations[::-1].copy())
    with pytest.raises(ConfigError, match="block by block"):
        write_legacy(tmp_path, ID, shuffled)


def test_negative_id_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="non-negative"):
        legacy_paths(tmp_path, -1)


def test_a_folder_mixing_two_exports_is_flagged(
    tmp_path: Path, desc: AgglomeratedDescriptor, tensors: list[InteractionTensor],
    caplog: pytest.LogCaptureFixture,
) -> None:
    """New tables beside the old names and sidecar (an export killed during its renames) read
    consistently by every format rule; the sidecar's hashes are what tells."""
    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir()
    new.mkdir()
    write_legacy(old, ID, desc)
    write_legacy(new, ID, agglomerate(tensors, AgglomerationConfig(cell_m=0.02)))
    assert "files_changed_since_export" not in read_legacy(old, ID).meta
    for name in ("centroids", "members", "extra", "points", "vectors", "vdata", "point_count"):
        src = getattr(legacy_paths(new, ID), name)
        (old / src.name).write_bytes(src.read_bytes())
    with caplog.at_level(logging.WARNING):
        mixed = read_legacy(old, ID)
    assert len(mixed.meta["files_changed_since_export"]) == 7
    assert "differ from the export that wrote this sidecar" in caplog.text
