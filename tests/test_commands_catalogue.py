"""``afford-sim catalogue`` and ``afford-sim build-descriptors`` end to end (small densities)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from afford_sim.cli import main
from afford_sim.io.project.tensor import read_tensor

SMALL = ["--object-points", "3000", "--scene-points", "9000"]
PAIR = ["Place-bowl", "Hang-mug"]


def _build(out: Path, *args: str, names: list[str] = PAIR) -> int:
    return main(["build-descriptors", "--only", *names, "-o", str(out), "-q", *SMALL, *args])


def _mtimes(out: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in sorted(out.glob("*.npz"))}


def test_catalogue_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["catalogue"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["name", "affordance", "object", "scene", "kind", "placement"]
    assert len(out) == 1 + 85 + 1
    assert out[-1].startswith("85 entries (8 Fill, 9 Hang, 67 Place, 1 Sit)")
    rows = {line.split()[0]: line.split() for line in out[1:-1]}
    assert rows["Place-bowl"][1:5] == ["Place", "bowl", "kitchen_counter", "anchor"]
    assert rows["Hang-mug"][1:5] == ["Hang", "mug", "wall_hook", "pose"]


def test_catalogue_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["catalogue", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["entries"]) == 85
    bowl = next(e for e in doc["entries"] if e["name"] == "Place-bowl")
    assert bowl["placement"] == {"anchor": "counter_top", "lift_m": 0.003, "kind": "anchor"}
    assert {e["affordance"] for e in doc["entries"]} == {"Place", "Hang", "Fill", "Sit"}


def test_catalogue_bad_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "c.toml"
    path.write_text("format = 1\n[[entry]\n", encoding="utf-8")
    assert main(["catalogue", "--catalogue", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{path}:2:" in err


def test_only_with_a_typo_lists_close_matches(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _build(tmp_path, names=["Hang-mugg"]) == 2
    err = capsys.readouterr().err
    assert "unknown catalogue entry 'Hang-mugg'" in err
    assert "Hang-mug" in err
    assert not list(tmp_path.glob("*.npz"))


def test_build_then_rerun_skips(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "lib"
    assert _build(out, "--jobs", "2") == 0
    text = capsys.readouterr().out
    assert "built 2, skipped 0, failed 0" in text
    assert sorted(_mtimes(out)) == ["Hang-mug.npz", "Place-bowl.npz"]
    tensor = read_tensor(out / "Hang-mug.npz")
    assert tensor.affordance == "Hang"
    assert tensor.meta["library"]["seed"] == 0
    assert tensor.meta["params"]["n_object_points"] == 3000
    before = _mtimes(out)
    assert _build(out) == 0
    assert "built 0, skipped 2, failed 0" in capsys.readouterr().out
    assert _mtimes(out) == before


def test_results_do_not_depend_on_jobs_or_company(tmp_path: Path) -> None:
    assert _build(tmp_path / "a", "--jobs", "2") == 0
    assert _build(tmp_path / "b", "--jobs", "1", names=["Place-bowl"]) == 0
    a = read_tensor(tmp_path / "a" / "Place-bowl.npz")
    b = read_tensor(tmp_path / "b" / "Place-bowl.npz")
    np.testing.assert_array_equal(a.field_points, b.field_points)
    np.testing.assert_array_equal(a.keypoints["uniform"].points, b.keypoints["uniform"].points)


def test_interrupted_build_keeps_finished_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # A build stopped after its first entry leaves that file; the next run builds the rest.
    assert _build(tmp_path, names=["Place-bowl"]) == 0
    first = _mtimes(tmp_path)
    capsys.readouterr()
    assert _build(tmp_path) == 0
    assert "built 1, skipped 1, failed 0" in capsys.readouterr().out
    after = _mtimes(tmp_path)
    assert after["Place-bowl.npz"] == first["Place-bowl.npz"]
    assert "Hang-mug.npz" in after
    assert not list(tmp_path.glob(".*.tmp"))


def test_force_and_changed_settings_rebuild(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _build(tmp_path, names=["Place-bowl"]) == 0
    capsys.readouterr()
    assert _build(tmp_path, "--force", names=["Place-bowl"]) == 0
    assert "built 1, skipped 0" in capsys.readouterr().out
    assert _build(tmp_path, "--seed", "5", names=["Place-bowl"]) == 0
    assert "built 1, skipped 0" in capsys.readouterr().out
    assert read_tensor(tmp_path / "Place-bowl.npz").meta["library"]["seed"] == 5


def _npy_body() -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, np.zeros(3))
    return buf.getvalue()


@pytest.mark.parametrize("body", [b"not a zip", _npy_body()], ids=["garbage", "npy"])
def test_unreadable_file_is_rebuilt(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], body: bytes
) -> None:
    (tmp_path / "Place-bowl.npz").write_bytes(body)
    assert _build(tmp_path, names=["Place-bowl"]) == 0
    assert "built 1, skipped 0" in capsys.readouterr().out
    assert read_tensor(tmp_path / "Place-bowl.npz").object_name == "bowl"


def test_failed_entry_is_reported_and_others_are_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        ["build-descriptors", "--only", "Place-bowl", "-o", str(tmp_path), "-q",
         "--object-points", "20", "--scene-points", "40"]
    )  # fmt: skip
    assert code == 1
    captured = capsys.readouterr()
    assert "FAILED" in captured.out
    assert "failed entries: Place-bowl" in captured.err
    assert not list(tmp_path.glob("*.npz"))


def test_custom_catalogue_and_missing_output_parent(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "c.toml"
    path.write_text(
        'format = 1\n[[entry]]\nname = "Place-cup"\naffordance = "Place"\nobject = "cup"\n'
        'scene = "shelf"\nplacement = { anchor = "shelf", lift_m = 0.003 }\n',
        encoding="utf-8",
    )
    out = tmp_path / "lib"
    assert main(["build-descriptors", "--catalogue", str(path), "-o", str(out), "-q", *SMALL]) == 0
    assert [p.name for p in out.glob("*.npz")] == ["Place-cup.npz"]
    capsys.readouterr()
    missing = tmp_path / "no" / "such" / "lib"
    assert main(["build-descriptors", "--catalogue", str(path), "-o", str(missing), "-q"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_bad_flags_exit_2(tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as info:
        main(["build-descriptors", "-o", str(tmp_path), "--jobs", "0"])
    assert info.value.code == 2
    with pytest.raises(SystemExit) as info:
        main(["build-descriptors", "-o", str(tmp_path), "--seed", "-3"])
    assert info.value.code == 2


@pytest.mark.slow
def test_a_ray_build_equals_a_local_one(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="the ray extra is not installed")
    assert _build(tmp_path / "local", "--jobs", "1", names=["Place-bowl"]) == 0
    assert _build(tmp_path / "ray", "--runner", "ray", "--jobs", "2", names=["Place-bowl"]) == 0
    a = read_tensor(tmp_path / "local" / "Place-bowl.npz")
    b = read_tensor(tmp_path / "ray" / "Place-bowl.npz")
    np.testing.assert_array_equal(a.field_points, b.field_points)
    np.testing.assert_array_equal(a.keypoints["uniform"].points, b.keypoints["uniform"].points)
    assert not (tmp_path / "ray" / ".build-units").exists()  # published, then cleaned up
