"""Verdicts files: written atomically, read with every field checked (typed errors only)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from afford_sim.errors import FileFormatError
from afford_sim.io.project.verdicts import read_verdicts, write_verdicts

GOOD = {"verdicts": [{"index": 0, "verdict": "stable", "stable": True, "translation_m": 0.001}],
        "summary": {"stable": 1}}  # fmt: skip


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "v.json"
    write_verdicts(path, GOOD)
    assert read_verdicts(path) == GOOD
    assert path.read_text(encoding="utf-8").endswith("\n")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[]", "expected an object with a 'verdicts' list, found list"),
        ('{"verdicts": {}}', "no 'verdicts' list"),
        ('{"verdicts": [3]}', r"verdicts\[0\]: expected a JSON object"),
        ('{"verdicts": [{"stable": true}]}', "expected a string 'verdict'"),
        ('{"verdicts": [{"verdict": "stable", "stable": 1}]}', "expected a boolean 'stable'"),
        ('{"verdicts": [{"verdict": "x", "stable": false, "index": -2}]}', "non-negative"),
        ('{"verdicts": [{"verdict": "x", "stable": false, "index": true}]}', "non-negative"),
        ('{"verdicts": [{"verdict": "x", "stable": false, "t": NaN}]}', "NaN"),
        ("[" * 50_000 + "]" * 50_000, "nesting too deep"),
        ('{"verdicts": [{"verdict": "x", "stable": false, "t": 1' + "0" * 500 + "}]}", "digit"),
    ],
)
def test_bad_files_are_typed_errors_naming_the_file(
    tmp_path: Path, text: str, message: str
) -> None:
    path = tmp_path / "v.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(FileFormatError, match=message) as info:
        read_verdicts(path)
    assert str(path) in str(info.value)


def test_what_validate_writes_reads_back(tmp_path: Path) -> None:
    from afford_sim.cli import main
    from afford_sim.geometry.primitives import box_mesh
    from afford_sim.io import write_mesh

    write_mesh(tmp_path / "slab.ply", box_mesh([-1.0, -1.0, -0.1], [1.0, 1.0, 0.0]))
    write_mesh(tmp_path / "cube.ply", box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]))
    pose = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.002], [0, 0, 0, 1]]
    det = tmp_path / "det.json"
    det.write_text(json.dumps({"detections": [
        {"affordance": "Place", "object_mesh": "cube.ply", "pose": pose}]}), encoding="utf-8")
    out = tmp_path / "verdicts.json"
    assert main(["validate", str(det), "--scene", str(tmp_path / "slab.ply"), "-o", str(out)]) == 0
    doc = read_verdicts(out)
    assert doc["complete"] is True and doc["verdicts"][0]["stable"] is True
