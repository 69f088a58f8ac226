"""Detections files: the JSON schema, round trips and refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from afford_sim.descriptors.detection import Detection
from afford_sim.errors import FileFormatError, InputFileError, ShapeError
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.transforms import make_pose
from afford_sim.io.project.detections import read_detections, write_detections

DETECTION_KEYS = {"affordance", "object", "point", "orientation", "yaw", "score", "pose"}


def _detection(o: int, score: float) -> Detection:
    point = np.array([1.0, 2.0 + o, 0.74])
    return Detection(
        affordance="Place",
        object_name="bowl",
        point=point,
        orientation=o,
        yaw_rad=o * np.pi / 4,
        score=score,
        T_world_object=make_pose(yaw_matrix(o * np.pi / 4), point + np.array([0.0, 0.0, 0.003])),
    )


def test_file_entries_are_to_dicts_byte_for_byte(tmp_path: Path) -> None:
    """The writer builds its entries in one batch; they are the detections' to_dict, encoded
    one per line as json.dumps does, with no NaN allowed."""
    rng = np.random.default_rng(0)
    dets = [
        Detection("Place", "bowl", rng.normal(size=3).astype(np.float32), int(o), 0.3 * o,
                  float(rng.uniform()), make_pose(yaw_matrix(0.3 * o), rng.normal(size=3)))
        for o in range(8)
    ]  # fmt: skip
    write_detections(tmp_path / "d.json", dets, {"seed": 0})
    text = (tmp_path / "d.json").read_text(encoding="utf-8")
    lines = text.splitlines()
    assert lines[1 : 1 + len(dets)] == [
        json.dumps(d.to_dict(), allow_nan=False) + ("," if i < len(dets) - 1 else "")
        for i, d in enumerate(dets)
    ]
    assert json.loads(text)["detections"] == [d.to_dict() for d in dets]
    bad = [Detection("Place", "bowl", np.zeros(3), 0, 0.0, float("nan"), np.eye(4))]
    with pytest.raises(ValueError, match="not JSON compliant"):
        write_detections(tmp_path / "nan.json", bad, {})
    with pytest.raises(ShapeError, match="poses"):
        write_detections(tmp_path / "s.json", [Detection("Place", "bowl", np.zeros(3), 0, 0.0,
                                                         0.5, np.eye(3))], {})  # fmt: skip
    assert not (tmp_path / "nan.json").exists() and not (tmp_path / "s.json").exists()


def test_to_dict_schema() -> None:
    d = _detection(3, 0.81).to_dict()
    assert set(d) == DETECTION_KEYS
    assert d["affordance"] == "Place" and d["object"] == "bowl"
    assert d["point"] == [1.0, 5.0, 0.74]
    assert isinstance(d["orientation"], int) and d["orientation"] == 3
    assert d["yaw"] == pytest.approx(3 * np.pi / 4)
    assert isinstance(d["score"], float)
    assert len(d["pose"]) == 4 and all(len(row) == 4 for row in d["pose"])
    assert all(isinstance(x, float) for row in d["pose"] for x in row)
    np.testing.assert_array_equal(d["pose"], _detection(3, 0.81).T_world_object)
    json.dumps(d, allow_nan=False)


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "det.json"
    detections = [_detection(3, 0.9), _detection(0, 0.6)]
    meta = {"seed": 0, "units": "m", "params": {"threshold": 0.5}}
    write_detections(path, detections, meta)
    doc = read_detections(path)
    assert set(doc) == {"detections", "meta"}
    assert doc["meta"] == meta
    assert doc["detections"] == [d.to_dict() for d in detections]  # floats survive exactly
    np.testing.assert_array_equal(doc["detections"][0]["pose"], detections[0].T_world_object)


def test_one_detection_per_line(tmp_path: Path) -> None:
    """Each detection is one compact line (grep-able, and written by json's C encoder)."""
    path = tmp_path / "det.json"
    detections = [_detection(o, 0.5 + 0.1 * o) for o in range(3)]
    write_detections(path, detections, {"seed": 1})
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0] == '{"detections": ['
    rows = [json.loads(line.rstrip(",")) for line in lines[1:4]]
    assert rows == [d.to_dict() for d in detections]
    assert lines[4] == "],"


def test_no_detections(tmp_path: Path) -> None:
    path = tmp_path / "none.json"
    write_detections(path, [], {})
    assert read_detections(path) == {"detections": [], "meta": {}}


def test_missing_meta_reads_as_empty(tmp_path: Path) -> None:
    path = tmp_path / "bare.json"
    path.write_text('{"detections": []}', encoding="utf-8")
    assert read_detections(path)["meta"] == {}


@pytest.mark.parametrize(
    "text", ["not json", "[1, 2]", '{"detections": 3}', '{"meta": {}}', "\udcff"]
)
def test_bad_files_are_refused(tmp_path: Path, text: str) -> None:
    path = tmp_path / "bad.json"
    path.write_bytes(text.encode("utf-8", errors="surrogateescape"))
    with pytest.raises(FileFormatError, match="detections") as err:
        read_detections(path)
    assert str(path) in str(err.value) and err.value.path == str(path)


def test_missing_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "absent.json"
    with pytest.raises(InputFileError, match="not found") as err:
        read_detections(path)
    assert not isinstance(err.value, FileFormatError)
    assert err.value.path == str(path)


def test_write_is_atomic_on_bad_meta(tmp_path: Path) -> None:
    path = tmp_path / "det.json"
    write_detections(path, [_detection(1, 0.7)], {})
    before = path.read_bytes()
    with pytest.raises((TypeError, ValueError)):
        write_detections(path, [], {"bad": float("nan")})  # not JSON: refused before writing
    assert path.read_bytes() == before


@pytest.mark.parametrize(
    ("text", "found"),
    [
        ('{"detections": ' + "[" * 50_000 + "]" * 50_000 + "}", "nesting too deep"),
        ('{"detections": [], "meta": [1, 2]}', "'meta' to be a JSON object"),
        ('{"detections": [], "meta": "run 3"}', "'meta' to be a JSON object"),
        ('{"detections": [{"density_kg_m3": ' + "7" * 401 + "}]}", "integer of 401 digits"),
        ('{"detections": [{"score": NaN}]}', "literal NaN"),
        ('{"detections": [{"score": 1e999}]}', "overflows float64"),
    ],
)
def test_hostile_files_are_refused_naming_the_file(tmp_path: Path, text: str, found: str) -> None:
    path = tmp_path / "hostile.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(FileFormatError, match=found) as err:  # was RecursionError, OverflowError
        read_detections(path)
    assert str(err.value).startswith(str(path)) and err.value.path == str(path)
    assert "afford-sim detect" in str(err.value)
