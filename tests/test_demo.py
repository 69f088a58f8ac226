"""``afford-sim demo``: refusals before any work, the choice of checks, and the run end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_cli import assert_one_line_error, run

from afford_sim.descriptors.detection import Detection
from afford_sim.pipeline.detect import choose_checks
from afford_sim.pipeline.report import DEMO_FILES, claim_out


def test_demo_out_pointing_at_a_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    target = tmp_path / "not_a_folder"
    target.write_text("x", encoding="utf-8")
    code, _, err = run(capsys, "demo", "--out", target, "-q")
    assert_one_line_error(code, err, str(target), "folder")
    assert target.read_text(encoding="utf-8") == "x"


@pytest.mark.parametrize("name", ["detections.json", "demo.png", "place_bowl.npz"])
def test_demo_refuses_foreign_files(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, name: str
) -> None:
    (tmp_path / name).write_bytes(b"mine")
    code, _, err = run(capsys, "demo", "--out", tmp_path, "-q")
    assert_one_line_error(code, err, name, "--force")
    assert (tmp_path / name).read_bytes() == b"mine"


def test_demo_unreadable_scene(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = tmp_path / "scan.ply"
    bad.write_text("not a ply", encoding="utf-8")
    code, _, err = run(capsys, "demo", "--out", tmp_path / "o", "--scene", bad, "-q")
    assert_one_line_error(code, err, "scan.ply")


def _det(affordance: str, obj: str, score: float) -> Detection:
    return Detection(affordance, obj, np.zeros(3), 0, 0.0, score, np.eye(4))


def test_choose_checks_takes_the_best_of_each_checkable_affordance() -> None:
    dets = [
        _det("Place", "bowl", 0.95), _det("Sit", "human-sitting", 0.94),
        _det("Place", "bowl", 0.93), _det("Hang", "mug", 0.90), _det("Fill", "cup", 0.80),
        _det("Place", "mug", 0.75),
    ]  # fmt: skip
    assert choose_checks(dets, per_affordance=1, max_checks=10) == [0, 3, 4, 5]
    assert choose_checks(dets, per_affordance=2, max_checks=10) == [0, 2, 3, 4, 5]
    assert choose_checks(dets, per_affordance=1, max_checks=2) == [0, 3]


@pytest.mark.slow
@pytest.mark.render
def test_demo_end_to_end(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    out = tmp_path / "demo"
    code, stdout, _ = run(capsys, "demo", "--out", out, "--points", "12", "--max-checks", "3", "-q")
    assert code == 0, stdout
    for name in DEMO_FILES:
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    detections = json.loads((out / "detections.json").read_text(encoding="utf-8"))["detections"]
    verdicts = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    assert summary["n_affordances"] >= 84 and summary["n_test_points"] == 12
    assert len(detections) == summary["n_detections"]
    assert len(verdicts["verdicts"]) == summary["n_checked"] <= 3
    for v in verdicts["verdicts"]:  # each verdict points at its detection
        d = detections[v["index"]]
        assert (v["affordance"], v["object"]) == (d["affordance"], d["object"])
        assert v["verdict"] in ("stable", "unstable", "penetrating", "invalid")
    assert verdicts["summary"]["n"] == summary["n_checked"]
    assert (out / "demo.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    paths = {chunk.entity_path for chunk in RrdReader(out / "demo.rrd").stream()}
    assert "/world/scene" in paths and "/world/test_points" in paths
    for v in verdicts["verdicts"]:  # each checked object is drawn (its mesh was built)
        assert any(p.startswith(f"/world/detections/{v['index']}/") for p in paths), v
    assert "what can I do here?" in stdout and "affordance" in stdout
    claim_out(out, force=False)  # the demo's own folder needs no --force


@pytest.mark.slow
@pytest.mark.real_data
def test_demo_on_kitchen5(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, real_data_dir: Path
) -> None:
    out = tmp_path / "k5"
    code, stdout, _ = run(capsys, "demo", "--out", out, "--scene", real_data_dir / "kitchen5.ply",
                          "--points", "8", "--max-checks", "2", "-q")  # fmt: skip
    assert code == 0, stdout
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["scene"].startswith("kitchen5.ply (mesh") and summary["n_test_points"] == 8


def test_without_opengl_the_kitchen_mesh_is_sampled(monkeypatch: pytest.MonkeyPatch) -> None:
    from afford_sim.errors import DependencyNotInstalled
    from afford_sim.pipeline.scene import load_default_kitchen
    from afford_sim.sensing import scan

    def no_gl(*args: object, **kwargs: object) -> None:
        raise DependencyNotInstalled("no OpenGL backend for MuJoCo rendering")

    monkeypatch.setattr(scan, "simulate_scan", no_gl)
    scene = load_default_kitchen(np.random.default_rng(0), 20)
    assert "mesh samples" in scene.label and "no simulated scan" in scene.notes[0]
    assert scene.test_points.shape == scene.test_normals.shape == (20, 3)
    assert np.allclose(np.linalg.norm(scene.test_normals, axis=1), 1.0)
    pieces = scene.pieces()
    assert any(name.startswith("floor") for name in pieces)


@pytest.mark.slow
def test_a_cloud_scene_is_checked_without_the_recon_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from afford_sim.errors import DependencyNotInstalled
    from afford_sim.geometry.mesh import PointCloud
    from afford_sim.geometry.primitives import box_mesh
    from afford_sim.geometry.sampling import sample_surface
    from afford_sim.io import write_points
    from afford_sim.pipeline import demo as demo_run
    from afford_sim.validation import scene_input

    table = box_mesh((-0.6, -0.4, 0.70), (0.6, 0.4, 0.74))
    cloud = sample_surface(table, 150_000, np.random.default_rng(0)).points
    write_points(tmp_path / "table.ply", PointCloud(cloud))

    def no_open3d(*args: object, **kwargs: object) -> None:
        raise DependencyNotInstalled('point clouds need open3d: pip install "afford-sim[recon]"')

    monkeypatch.setattr(scene_input, "pieces_from_geometry", no_open3d)  # never needed: patches
    summary = demo_run.run_demo(tmp_path / "out", scene=tmp_path / "table.ply", n_points=6)
    assert not any("no physics check" in n for n in summary["notes"])
    for name in DEMO_FILES:
        assert (tmp_path / "out" / name).is_file(), name


SALIENCY = Path(__file__).resolve().parents[1] / "descriptors" / "saliency" / "saliency-1cm.npz"


@pytest.mark.slow
@pytest.mark.skipif(not SALIENCY.is_file(), reason="shipped saliency descriptor missing")
def test_demo_with_a_built_descriptor_detects_at_its_threshold_and_says_which(
    tmp_path: Path,
) -> None:
    from afford_sim.geometry.mesh import PointCloud
    from afford_sim.geometry.primitives import box_mesh
    from afford_sim.geometry.sampling import sample_surface
    from afford_sim.io import write_points
    from afford_sim.pipeline import demo as demo_run

    table = box_mesh((-0.6, -0.4, 0.70), (0.6, 0.4, 0.74))
    write_points(tmp_path / "table.ply",
                 PointCloud(sample_surface(table, 150_000, np.random.default_rng(0)).points))
    summary = demo_run.run_demo(tmp_path / "out", scene=tmp_path / "table.ply", n_points=6,
                                descriptor=SALIENCY, max_checks=2)  # fmt: skip
    assert list(summary["thresholds"].values()) == [0.5] and "saliency" in summary["descriptor"]
    doc = json.loads((tmp_path / "out" / "detections.json").read_text())
    assert "saliency" in doc["meta"]["descriptor"]
    assert all(d["score"] >= 0.5 for d in doc["detections"])


def test_demo_refuses_a_descriptor_that_is_not_one(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    code, _, err = run(capsys, "demo", "--out", tmp_path / "o", "--descriptor", bad)
    assert_one_line_error(code, err, str(bad))
    assert not (tmp_path / "o").exists()  # refused before any work


def test_the_default_descriptors_take_each_kind_from_the_best_one() -> None:
    """Place/Fill from the shipped saliency descriptor at 0.5, Hang/Sit agglomerated at 0.7."""
    from afford_sim.kinds import kind_of
    from afford_sim.pipeline.detect import BEST_BY_KIND, best_descriptors, library_descriptor

    parts = best_descriptors()
    library = library_descriptor()
    got = {(a, o): p for p in parts for a, o in p.descriptor.names}
    assert sorted(got) == sorted(library.names)  # every affordance exactly once
    for (a, _), part in got.items():
        want = BEST_BY_KIND.get(kind_of(a).name, "agglomeration")
        assert (part.descriptor.meta.get("kind") == "saliency") == (want == "saliency"), a
        assert part.threshold == (0.5 if want == "saliency" else 0.7)
    lib = Path(__file__).resolve().parents[1] / "descriptors" / "library"
    assert [p.descriptor.n_affordances for p in best_descriptors(lib)] == [85]
