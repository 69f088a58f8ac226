from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest
from jobs_workfns import make_units

from afford_sim.errors import ConfigError, FileFormatError, InputFileError
from afford_sim.jobs import ResultStore
from afford_sim.jobs.store import DONE_NAME, MANIFEST_NAME


def test_write_then_read_and_done(store: ResultStore) -> None:
    (unit,) = make_units(1)
    assert not store.done(unit)
    store.write(unit, {"a.json": b'{"x": 1}', "b.npz": b"\x00\x01"})
    assert store.done(unit)
    assert store.read(unit, "a.json") == b'{"x": 1}'
    assert store.path(unit, "b.npz") == store.root / "units" / unit.key / "b.npz"
    record = json.loads((store.root / "units" / unit.key / DONE_NAME).read_text())
    assert record["files"]["b.npz"]["size"] == 2
    assert not list(store.units_dir.glob(".tmp-*"))


def test_manifest_lists_units_and_status(store: ResultStore) -> None:
    units = make_units(2)
    store.register(units)
    store.write(units[0], {"r": b"1"})
    store.flush()
    manifest = json.loads((store.root / MANIFEST_NAME).read_text())
    assert manifest["job"] == "test-job" and manifest["meta"] == {"version": 1}
    assert manifest["units"][units[0].key] == {"label": "unit 0", "status": "done"}
    assert manifest["units"][units[1].key]["status"] == "pending"


def test_rewrite_replaces_the_old_folder(store: ResultStore) -> None:
    (unit,) = make_units(1)
    store.write(unit, {"old": b"1"})
    store.write(unit, {"new": b"2"})
    assert store.done(unit)
    assert sorted(p.name for p in (store.units_dir / unit.key).iterdir()) == [DONE_NAME, "new"]


@pytest.mark.parametrize("damage", ["truncate", "alter", "delete_file", "delete_done"])
def test_done_detects_damage_and_removes_the_folder(
    store: ResultStore, damage: str, caplog: pytest.LogCaptureFixture
) -> None:
    (unit,) = make_units(1)
    store.write(unit, {"a.bin": b"0123456789"})
    path = store.path(unit, "a.bin")
    if damage == "truncate":
        path.write_bytes(b"01234")
    elif damage == "alter":
        path.write_bytes(b"0123456780")  # same size, other bytes
    elif damage == "delete_file":
        path.unlink()
    else:
        (path.parent / DONE_NAME).unlink()
    with caplog.at_level(logging.WARNING, logger="afford_sim.jobs.store"):
        assert not store.done(unit)
    assert "will be redone" in caplog.text
    assert not (store.units_dir / unit.key).exists()


def test_clean_partial_removes_stale_temporary_folders(store: ResultStore) -> None:
    (unit,) = make_units(1)
    stale = store.units_dir / f".tmp-{unit.key}-dead"
    stale.mkdir()
    (stale / "a.bin").write_bytes(b"half")
    assert store.clean_partial() == 1
    assert not stale.exists()
    assert store.clean_partial() == 0


def test_reopen_with_same_meta_resumes(tmp_path: Path) -> None:
    (unit,) = make_units(1)
    ResultStore(tmp_path / "out", "job", {"k": [1, 2]}).write(unit, {"r": b"1"})
    again = ResultStore(tmp_path / "out", "job", {"k": (1, 2)})  # tuples and lists are one
    assert again.done(unit)


@pytest.mark.parametrize(("job", "meta", "match"), [
    ("job", {"k": [1, 3]}, "differing: k"),
    ("other-job", {"k": [1, 2]}, "job name"),
])  # fmt: skip
def test_refuses_a_root_of_other_parameters(
    tmp_path: Path, job: str, meta: dict[str, object], match: str
) -> None:
    ResultStore(tmp_path / "out", "job", {"k": [1, 2]})
    with pytest.raises(InputFileError, match=match) as info:
        ResultStore(tmp_path / "out", job, meta)
    assert "another output folder" in str(info.value) and "same parameters" in str(info.value)


def test_refuses_a_folder_that_is_not_a_job(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(InputFileError, match="expected an empty folder or a job folder"):
        ResultStore(tmp_path, "job", {})


def test_refuses_a_corrupt_manifest(tmp_path: Path) -> None:
    ResultStore(tmp_path / "out", "job", {})
    (tmp_path / "out" / MANIFEST_NAME).write_text("{not json")
    with pytest.raises(FileFormatError, match="expected a job manifest"):
        ResultStore(tmp_path / "out", "job", {})


@pytest.mark.parametrize("files", [{".done.json": b"x"}, {"a/b": b"x"}, {"a": "text"}])
def test_write_refuses_bad_names_and_non_bytes(store: ResultStore, files: dict) -> None:
    (unit,) = make_units(1)
    with pytest.raises(ConfigError, match="unit 'unit 0'"):
        store.write(unit, files)
    assert not (store.units_dir / unit.key).exists()


def test_read_of_a_unit_not_done_says_so(store: ResultStore) -> None:
    (unit,) = make_units(1)
    with pytest.raises(InputFileError, match="Run the job"):
        store.read(unit, "r")


def test_meta_must_be_json(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="job meta must be JSON-able"):
        ResultStore(tmp_path / "out", "job", {"p": tmp_path})
