"""Hostile legacy folders: malformed sidecars and absurd values raise typed errors naming a file."""

from __future__ import annotations

import json
import logging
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
from afford_sim.errors import AffordSimError, ConfigError, FileFormatError, ShapeError
from afford_sim.io.legacy.descriptor import LegacyPaths, legacy_paths, read_legacy, write_legacy

ID = 4
HEADER_LINES = 10


@pytest.fixture(scope="module")
def desc(place_bowl_tensor: InteractionTensor) -> AgglomeratedDescriptor:
    return agglomerate([place_bowl_tensor], AgglomerationConfig(cell_m=0.02))


@pytest.fixture
def paths(tmp_path: Path, desc: AgglomeratedDescriptor) -> LegacyPaths:
    write_legacy(tmp_path, ID, desc)
    return legacy_paths(tmp_path, ID)


def _refused(paths: LegacyPaths, kind: type[AffordSimError], match: str, file: Path) -> str:
    with pytest.raises(kind, match=match) as err:
        read_legacy(paths.centroids.parent, ID)
    message = str(err.value)
    assert message.startswith(str(file)), message
    return message


def _edit_sidecar(paths: LegacyPaths, **fields: Any) -> None:
    doc = json.loads(paths.sidecar.read_text())
    doc.update(fields)
    paths.sidecar.write_text(json.dumps(doc))


def _set_cell(path: Path, row: int, col: int, value: float) -> None:
    lines = path.read_text().splitlines()
    words = lines[HEADER_LINES + row].split()
    words[col] = f"{value:.10f}" if abs(value) < 1e15 else repr(value)
    lines[HEADER_LINES + row] = " ".join(words)
    path.write_text("\n".join(lines) + "\n")


def test_valid_folder_still_reads(paths: LegacyPaths, desc: AgglomeratedDescriptor) -> None:
    back = read_legacy(paths.centroids.parent, ID)
    assert back.names == desc.names


# --- sidecar ----------------------------------------------------------------------------------


@pytest.mark.parametrize("names", [[None, None], [[None, None]], [[1, 2]], [3], {"a": 1}])
def test_sidecar_names_of_the_wrong_type(paths: LegacyPaths, names: object) -> None:
    _edit_sidecar(paths, names=names)  # [null, null] was a TypeError
    _refused(paths, FileFormatError, r"its names .* differ from the csv rows", paths.sidecar)


def test_deeply_nested_sidecar(paths: LegacyPaths) -> None:
    paths.sidecar.write_text('{"names": ' + "[" * 50_000 + "]" * 50_000 + "}")
    _refused(paths, FileFormatError, "nesting too deep", paths.sidecar)  # was RecursionError


@pytest.mark.parametrize(
    "voxels",
    [
        [[[1e30, 0.0, 0.0]]],  # was OverflowError
        [[[1.5, 0.0, 0.0]]],  # silently truncated before
        [[[2**40, 0, 0]]],  # beyond the voxel keys
        [["a", "b", "c"]],
        5,
        "abc",
    ],
)
def test_sidecar_with_bad_voxels(paths: LegacyPaths, voxels: object) -> None:
    _edit_sidecar(paths, blocked_voxels=voxels)
    _refused(paths, FileFormatError, "poses, diagonals or voxels", paths.sidecar)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("query_diagonal_m", ["a"]),
        ("query_diagonal_m", {"x": 1}),
        ("voxel_m", "fast"),
        ("T_anchor_object", "eye"),
        ("T_anchor_object", [[[1, 0, 0, 1e30], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]]),
    ],
)
def test_sidecar_with_non_numeric_or_absurd_fields(
    paths: LegacyPaths, key: str, value: object
) -> None:
    _edit_sidecar(paths, **{key: value})
    _refused(paths, FileFormatError, "poses, diagonals or voxels", paths.sidecar)


def test_sidecar_with_a_huge_integer(paths: LegacyPaths) -> None:
    text = paths.sidecar.read_text().replace(
        '"query_diagonal_m": [', '"query_diagonal_m": [' + "9" * 401 + ", ", 1
    )
    paths.sidecar.write_text(text)
    _refused(paths, FileFormatError, "integer of 401 digits", paths.sidecar)


def test_sidecar_voxel_edge_must_be_positive_where_voxels_exist(paths: LegacyPaths) -> None:
    _edit_sidecar(paths, voxel_m=[0.0])
    _refused(paths, FileFormatError, "voxel_m must be a positive edge", paths.sidecar)


# --- tables -----------------------------------------------------------------------------------


def test_huge_keypoint_id_is_refused(paths: LegacyPaths) -> None:
    _set_cell(paths.extra, 0, 2, 1e30)  # cast to int64 it wrapped
    _refused(
        paths, FileFormatError, r"extra\.z \(keypoint id\) = .*whole number in 0\.\.", paths.extra
    )


def test_huge_centroid_is_refused(paths: LegacyPaths) -> None:
    _set_cell(paths.centroids, 0, 0, 1e30)
    _refused(paths, ShapeError, r"centroids: expected coordinates within", paths.centroids)


def test_weight_outside_the_unit_interval_is_refused(paths: LegacyPaths) -> None:
    _set_cell(paths.vdata, 0, 1, 2.0)
    _refused(paths, ShapeError, r"weights: expected keypoint weights in \[0, 1\]", paths.centroids)


@pytest.mark.parametrize("descriptor_id", ["abc", float("nan"), float("inf"), None, 2.5])
def test_descriptor_id_that_is_not_an_integer(tmp_path: Path, descriptor_id: Any) -> None:
    with pytest.raises(ConfigError, match="descriptor id: expected a non-negative integer"):
        legacy_paths(tmp_path, descriptor_id)


def test_identity_import_without_sidecar_still_reads(
    paths: LegacyPaths, caplog: pytest.LogCaptureFixture
) -> None:
    paths.sidecar.unlink()
    with caplog.at_level(logging.WARNING):
        back = read_legacy(paths.centroids.parent, ID)
    np.testing.assert_array_equal(back.voxel_m, np.zeros(1))  # 0: no free-space data
