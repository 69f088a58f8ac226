"""``afford-sim batch``: chunked detection over generated scenes, resumable, runner-independent.

Independent expectations: a batch split into units must give exactly what one unit over all
test points gives (detection is per test point), and whatever the worker count, interruption or
corruption, the merged files are the same bytes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from afford_sim.cli import main

LIBRARY = Path(__file__).resolve().parents[2] / "descriptors" / "library"
PICKED = ("Place-umbrella", "Place-stool", "Place-chair", "Place-football", "Hang-handbag",
          "Fill-pitcher")  # fmt: skip
"""A few library interactions that fire at generated rooms' mesh vertices, fast to score."""
MERGED = ("index.json", "office0.detections.json", "office1.detections.json",
          "kitchen2.detections.json")  # fmt: skip


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[str], str]:
    """Three small generated scenes and a six-interaction agglomerated descriptor."""
    from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
    from afford_sim.io.project.agglomerated import write_agglomerated
    from afford_sim.io.project.tensor import read_tensor

    root = tmp_path_factory.mktemp("batch-inputs")
    scenes = []
    for kind, seed in (("office", 0), ("office", 1), ("kitchen", 2)):
        out = root / f"{kind}{seed}"
        argv = ["scene", "generate", "--kind", kind, "--seed", str(seed), "--out", str(out)]
        assert main(argv) == 0
        scenes.append(str(out))
    tensors = [read_tensor(LIBRARY / f"{name}.npz") for name in PICKED]
    desc = root / "six.npz"
    write_agglomerated(desc, agglomerate(tensors, AgglomerationConfig(cell_m=0.01, layout="joint")))
    return scenes, str(desc)


def _batch(inputs: tuple[list[str], str], out: Path, *extra: str) -> list[str]:
    scenes, desc = inputs
    return ["batch", *scenes, "--descriptor", desc, "--points", "48", "--chunk", "16",
            "--dense-points", "200000", "--out", str(out), "-q", *extra]  # fmt: skip


@pytest.fixture(scope="module")
def reference(inputs: tuple[list[str], str], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One serial, uninterrupted run."""
    out = tmp_path_factory.mktemp("batch-ref")
    assert main(_batch(inputs, out)) == 0
    return out


def _same(a: Path, b: Path, names: tuple[str, ...] = MERGED) -> None:
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_merged_results_do_not_depend_on_chunks(
    inputs: tuple[list[str], str], reference: Path, tmp_path: Path
) -> None:
    assert main([*_batch(inputs, tmp_path), "--chunk", "48"]) == 0  # one unit per scene
    index = json.loads((reference / "index.json").read_text())
    assert sum(s["n_detections"] for s in index["scenes"]) > 0, "nothing detected: a weak test"
    for row in index["scenes"]:
        name = row["files"]["detections"]
        chunked = json.loads((reference / name).read_text())
        whole = json.loads((tmp_path / name).read_text())
        assert chunked["detections"] == whole["detections"]
        assert len(chunked["meta"]["units"]) == 3 and len(whole["meta"]["units"]) == 1
        scores = [d["score"] for d in chunked["detections"]]
        assert scores == sorted(scores, reverse=True)
        assert all(0 <= d["point_index"] < 48 for d in chunked["detections"])


@pytest.mark.slow
def test_two_worker_processes_give_the_same_bytes(
    inputs: tuple[list[str], str], reference: Path, tmp_path: Path
) -> None:
    assert main([*_batch(inputs, tmp_path), "--workers", "2"]) == 0
    _same(reference, tmp_path)


def _done_units(out: Path) -> dict[str, float]:
    """Finished units by name; a unit still in its temp folder (a kill mid-rename) is not one."""
    return {p.parent.name: p.stat().st_mtime_ns for p in (out / "units").glob("*/.done.json")
            if not p.parent.name.startswith(".tmp-")}  # fmt: skip


def test_kill_9_then_rerun_finishes_without_redoing(
    inputs: tuple[list[str], str], reference: Path, tmp_path: Path
) -> None:
    argv = _batch(inputs, tmp_path)
    code = "import sys; from afford_sim.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", code, *argv], stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while len(_done_units(tmp_path)) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = _done_units(tmp_path)
    assert 2 <= len(before) < 9, "the kill should land mid-run"
    assert main(argv) == 0
    after = _done_units(tmp_path)
    assert len(after) == 9
    assert all(after[k] == t for k, t in before.items()), "a finished unit was redone"
    _same(reference, tmp_path)


def test_a_corrupted_unit_file_is_redone_alone(
    inputs: tuple[list[str], str], reference: Path, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    argv = _batch(inputs, tmp_path)
    assert main(argv) == 0
    victim = sorted((tmp_path / "units").glob("*/detections.json"))[4]
    victim.write_bytes(victim.read_bytes()[:-7])  # a partial write
    (tmp_path / "units" / ".tmp-stale-0").mkdir()  # and a unit that never finished
    capsys.readouterr()
    assert main(argv) == 0
    assert "1 units run, 8 already done" in capsys.readouterr().out
    assert not (tmp_path / "units" / ".tmp-stale-0").exists()
    _same(reference, tmp_path)


def test_changed_parameters_need_another_folder(
    inputs: tuple[list[str], str], reference: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([*_batch(inputs, reference), "--seed", "5"]) == 2
    assert "another" in capsys.readouterr().err


def test_bad_scene_arguments_are_typed_errors(
    inputs: tuple[list[str], str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, desc = inputs
    (tmp_path / "empty").mkdir()
    for scenes, text in (([str(tmp_path / "nope.ply")], "no such file"),
                         ([str(tmp_path / "empty")], "without scene files")):  # fmt: skip
        argv = ["batch", *scenes, "--descriptor", desc, "--out", str(tmp_path / "o")]
        assert main(argv) == 2
        assert text in capsys.readouterr().err
    single = str(LIBRARY / "Place-bowl.npz")
    argv = ["batch", inputs[0][0], "--descriptor", single, "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    assert "afford-sim agglomerate" in capsys.readouterr().err


@pytest.mark.slow
def test_validate_writes_verdicts_that_point_at_their_detections(
    inputs: tuple[list[str], str], tmp_path: Path
) -> None:
    assert main([*_batch(inputs, tmp_path), "--validate", "--max-checks", "2"]) == 0
    index = json.loads((tmp_path / "index.json").read_text())
    n = 0
    for row in index["scenes"]:
        dets = json.loads((tmp_path / row["files"]["detections"]).read_text())["detections"]
        for v in json.loads((tmp_path / row["files"]["verdicts"]).read_text())["verdicts"]:
            d = dets[v["index"]]
            assert (v["affordance"], v["object"]) == (d["affordance"], d["object"])
            assert v["verdict"] in ("stable", "unstable", "penetrating", "invalid",
                                    "not_checkable")  # fmt: skip
            n += 1
    assert n > 0


@pytest.mark.slow
def test_ray_gives_the_bytes_of_the_local_runner(
    inputs: tuple[list[str], str], reference: Path, tmp_path: Path
) -> None:
    pytest.importorskip("ray", reason="the ray extra is not installed")
    assert main([*_batch(inputs, tmp_path), "--runner", "ray", "--workers", "2"]) == 0
    _same(reference, tmp_path)


@pytest.mark.slow
@pytest.mark.real_data
def test_a_real_capture_as_it_comes(real_data_dir: Path, tmp_path: Path) -> None:
    """An organized Kinect PCD (NaN pixels, camera frame): up found, chunks = one unit."""
    capture = real_data_dir / "sensor" / "learn3.pcd"
    lib = str(LIBRARY)
    runs = []
    for chunk in ("20", "40"):
        out = tmp_path / chunk
        argv = ["batch", str(capture), "--descriptor", lib, "--up", "auto", "--points", "40",
                "--chunk", chunk, "--out", str(out), "-q"]  # fmt: skip
        assert main(argv) == 0
        runs.append(json.loads((out / "learn3.detections.json").read_text())["detections"])
    assert runs[0] == runs[1] and len(runs[0]) > 0
    # reported in the capture's own frame (camera: y down, z forward): the table lies ahead
    assert all(d["point"][2] > 0.3 for d in runs[0])
