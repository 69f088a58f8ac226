"""The command line, run in-process: train, detect, help, one-line errors (demo: test_demo.py)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from afford_sim import cli
from afford_sim.descriptors.tensor import place_on_anchor
from afford_sim.geometry.mesh import PointCloud
from afford_sim.geometry.primitives import box_mesh, merge_meshes
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.transforms import translation
from afford_sim.io import file_sha256, load_points, write_mesh, write_points
from afford_sim.io.project.tensor import read_tensor
from afford_sim.scenes.example import demo_query_object, demo_training_table

OBJECT_POINTS = 10_000
SCENE_POINTS = 30_000
DETECTION_KEYS = {"affordance", "object", "point", "orientation", "yaw", "score", "pose"}


def run(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str, str]:
    """Run ``afford-sim argv`` in-process; return (exit code, stdout, stderr)."""
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as stop:  # argparse: --help, --version and usage errors
        code = stop.code if isinstance(stop.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, *fragments: str) -> None:
    assert code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("afford-sim: error: ")
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Input files: the demo bowl and table as PLY meshes, a floor-and-wall mesh and cloud."""
    root = tmp_path_factory.mktemp("cli")
    write_mesh(root / "bowl.ply", demo_query_object())
    write_mesh(root / "table.ply", demo_training_table())
    floor = box_mesh([-0.5, -0.5, -0.02], [0.5, 0.5, 0.0])
    wall = box_mesh([0.5, -0.5, 0.0], [0.55, 0.5, 0.5])
    write_mesh(root / "room.ply", merge_meshes(floor, wall))
    # The cloud: the floor's top face and the wall's inner face only (~60k points per m²).
    rng = np.random.default_rng(2)
    floor_top = np.c_[rng.uniform(-0.5, 0.5, (60_000, 2)), np.zeros(60_000)]
    wall_face = np.c_[np.full(30_000, 0.5), rng.uniform(-0.5, 0.5, 30_000),
                      rng.uniform(0.0, 0.5, 30_000)]  # fmt: skip
    write_points(root / "room.npz", PointCloud(np.concatenate([floor_top, wall_face])))
    return root


@pytest.fixture(scope="module")
def descriptor(files: Path) -> Path:
    """A descriptor trained through the CLI with --anchor."""
    out = files / "place_bowl.npz"
    code = cli.main([
        "train", "--affordance", "Place", "--object", str(files / "bowl.ply"),
        "--scene", str(files / "table.ply"), "--anchor", "0", "0", "0", "-o", str(out),
        "--object-points", str(OBJECT_POINTS), "--scene-points", str(SCENE_POINTS), "-q",
    ])  # fmt: skip
    assert code == 0
    return out


def _train_args(files: Path, out: Path, *extra: str) -> list[str | Path]:
    return [
        "train", "--affordance", "Place", "--object", files / "bowl.ply",
        "--scene", files / "table.ply", "-o", out, "--object-points", str(OBJECT_POINTS),
        "--scene-points", str(SCENE_POINTS), "-q", *extra,
    ]  # fmt: skip


# --- train -------------------------------------------------------------------------------------


def test_train_with_anchor(descriptor: Path, files: Path) -> None:
    tensor = read_tensor(descriptor)
    assert tensor.affordance == "Place" and tensor.object_name == "bowl"  # name = file stem
    assert tensor.keypoints["uniform"].points.shape == (512, 3)
    meta = tensor.meta
    assert meta["seed"] == 0
    assert meta["placement"]["mode"] == "anchor"
    assert meta["params"]["n_object_points"] == OBJECT_POINTS
    assert meta["params"]["n_scene_points"] == SCENE_POINTS
    assert meta["sources"]["object"]["sha256"] == file_sha256(files / "bowl.ply")
    assert meta["sources"]["scene"]["sha256"] == file_sha256(files / "table.ply")
    # The bowl's bottom-mid sits 3 mm above the anchor.
    assert np.linalg.norm(tensor.anchor_scene) < 0.01
    pose = np.array(meta["placement"]["T_scene_object"])
    np.testing.assert_array_equal(pose[:3, :3], np.eye(3))
    assert pose[2, 3] == pytest.approx(0.003, abs=1e-6)


def test_train_prints_one_summary_line(
    capsys: pytest.CaptureFixture[str], files: Path, tmp_path: Path
) -> None:
    out = tmp_path / "d.npz"
    argv = _train_args(files, out, "--anchor", "0", "0", "0", "--name", "my-bowl")
    code, stdout, stderr = run(capsys, *argv)
    assert code == 0 and stderr == ""
    assert stdout.count("\n") == 1 and str(out) in stdout and "512 keypoints" in stdout
    assert read_tensor(out).object_name == "my-bowl"


def test_train_with_pose_equals_train_with_anchor(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path
) -> None:
    # The --anchor run's pose, rebuilt from the same seeded object sample, given as a file.
    query = load_points(files / "bowl.ply", n_samples=OBJECT_POINTS, rng=np.random.default_rng(0))
    pose = place_on_anchor(query.points, np.zeros(3))
    pose_file = tmp_path / "pose.json"
    pose_file.write_text(json.dumps({"T_scene_object": pose.tolist()}), encoding="utf-8")
    out = tmp_path / "from_pose.npz"
    code, _, _ = run(capsys, *_train_args(files, out, "--pose", str(pose_file),
                                          "--pose-anchor", "0", "0", "0"))  # fmt: skip
    assert code == 0
    a, b = read_tensor(out), read_tensor(descriptor)
    assert a.meta["placement"]["mode"] == "pose"
    np.testing.assert_array_equal(a.T_anchor_object, b.T_anchor_object)
    np.testing.assert_array_equal(a.field_points, b.field_points)
    np.testing.assert_array_equal(a.keypoints["uniform"].vectors, b.keypoints["uniform"].vectors)


def test_train_with_pose_alone_anchors_under_the_object(
    capsys: pytest.CaptureFixture[str], files: Path, tmp_path: Path
) -> None:
    # A bare 4x4 list; the anchor defaults to the scene point nearest the placed centroid.
    pose = translation([0.1, -0.05, 0.004])
    pose_file = tmp_path / "pose.json"
    pose_file.write_text(json.dumps(pose.tolist()), encoding="utf-8")
    out = tmp_path / "d.npz"
    code, _, err = run(capsys, *_train_args(files, out, "--pose", str(pose_file)))
    assert code == 0, err
    tensor = read_tensor(out)
    np.testing.assert_allclose(tensor.anchor_scene[:2], [0.1, -0.05], atol=0.01)
    assert tensor.anchor_scene[2] == 0.0  # on the table top
    np.testing.assert_allclose(
        tensor.T_anchor_object, translation(-tensor.anchor_scene) @ pose, atol=1e-12
    )


def test_train_with_a_source_faces_it(
    capsys: pytest.CaptureFixture[str], files: Path, tmp_path: Path
) -> None:
    # a Fill example: the bowl on the table under a 4 cm "tap" block whose bottom is 25 cm up
    tap = box_mesh([-0.02, -0.02, 0.25], [0.02, 0.02, 0.3])
    write_mesh(tmp_path / "sink.ply", merge_meshes(demo_training_table(), tap))
    out = tmp_path / "fill.npz"
    argv = [
        "train", "--affordance", "Fill", "--object", files / "bowl.ply",
        "--scene", tmp_path / "sink.ply", "-o", out, "--anchor", "0", "0", "0",
        "--object-points", str(OBJECT_POINTS), "--scene-points", str(SCENE_POINTS), "-q",
        "--source", "0", "0", "0.25", "--crop-radius", "0.3", "--clip-scale", "4",
    ]  # fmt: skip
    code, _, err = run(capsys, *argv)
    assert code == 0, err
    tensor = read_tensor(out)
    assert tensor.crop_radius_m == 0.3
    ks = tensor.keypoints["weighted"]
    on_tap = (ks.points + ks.vectors)[:, 2] > 0.2  # vectors ending on the tap, not the table
    assert on_tap.sum() == 256
    assert ks.weights[on_tap].sum() / ks.weights.sum() == pytest.approx(0.5)
    # the authors' crop (half the bowl's 0.2 m diagonal) cannot see a source 25 cm up
    code, _, err = run(capsys, *argv[:-4], "--clip-scale", "4", "--force")
    assert_one_line_error(code, err, "near the source", "crop_radius_m")


def test_train_refuses_to_overwrite(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path
) -> None:
    code, _, err = run(capsys, *_train_args(files, descriptor, "--anchor", "0", "0", "0"))
    assert_one_line_error(code, err, "--force")


# --- detect ------------------------------------------------------------------------------------


def _detect(files: Path, descriptor: Path, out: Path, *extra: str) -> list[str | Path]:
    return ["detect", files / "room.npz", "--descriptor", descriptor, "-o", out, "-q", *extra]


def test_detect_writes_the_documented_schema(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path
) -> None:
    out = tmp_path / "det.json"
    code, stdout, stderr = run(capsys, *_detect(files, descriptor, out, "--points", "12"))
    assert code == 0 and stderr == ""
    assert stdout.count("\n") == 1 and str(out) in stdout
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert set(doc) == {"detections", "meta"}
    assert len(doc["detections"]) >= 1  # the floor is free
    for d in doc["detections"]:
        assert set(d) == DETECTION_KEYS
        assert d["affordance"] == "Place" and d["object"] == "bowl"
        assert len(d["point"]) == 3 and all(isinstance(x, float) for x in d["point"])
        assert isinstance(d["orientation"], int) and 0 <= d["orientation"] < 8
        assert isinstance(d["yaw"], float)
        assert d["yaw"] == pytest.approx(d["orientation"] * np.pi / 4, abs=1e-12)
        assert isinstance(d["score"], float) and 0.5 <= d["score"] <= 1.0
        pose = np.array(d["pose"])
        assert pose.shape == (4, 4)
        np.testing.assert_array_equal(pose[3], [0, 0, 0, 1])
        np.testing.assert_allclose(pose[:3, :3], yaw_matrix(d["yaw"]), atol=1e-12)
    scores = [d["score"] for d in doc["detections"]]
    assert scores == sorted(scores, reverse=True)
    meta = doc["meta"]
    assert meta["n_test_points"] == 12 and meta["seed"] == 0 and meta["units"] == "m"
    scene = files / "room.npz"
    assert meta["scene"] == {
        "path": str(scene), "sha256": file_sha256(scene), "kind": "points",
        "test_points": "points", "T_up_file": np.eye(4).tolist(), "n_file_points": 90_000,
        "frame": "poses and points are in the file's frame; T_up_file took the scene to z-up "
        "for detection",
        # the room is sampled at 1.9 mm, denser than the default 2 mm voxel: thinned
        "notes": [f"thinned from 90,000 to {meta['n_scene_points']:,} points (2 mm voxels; the "
                  "capture's spacing was 1.9 mm)"],
    }  # fmt: skip
    assert meta["descriptor"]["sha256"] == file_sha256(descriptor)
    assert 0.8 * 90_000 < meta["n_scene_points"] < 90_000
    params = meta["params"]
    assert params["threshold"] == 0.5 and params["score"] == "code" and params["mode"] == "best"
    assert params["sampler"] == "uniform" and params["free_space"] is True
    assert params["crop_radius_m"] == pytest.approx(read_tensor(descriptor).crop_radius_m)
    assert params["dense_points"] is None


def test_detect_rrd_logs_scene_points_and_detections(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path
) -> None:
    from rerun.chunk import RrdReader

    rrd = tmp_path / "det.rrd"
    args = _detect(files, descriptor, tmp_path / "det.json", "--points", "12", "--rrd", rrd)
    code, _, _ = run(capsys, *args)
    assert code == 0 and rrd.is_file()
    paths = {c.entity_path for c in RrdReader(rrd).stream()}
    assert {"/world/scene", "/world/test_points"} <= paths


def test_compiled_method_is_for_agglomerated_descriptors(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path
) -> None:
    args = _detect(files, descriptor, tmp_path / "o.json", "--points", "4", "--method", "compiled")
    code, _, err = run(capsys, *args)
    assert_one_line_error(code, err, "compiled", "agglomerated")
    assert not (tmp_path / "o.json").exists()


def test_detect_is_seeded(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path
) -> None:
    # Threshold 0 in "all" mode without the free-space check lists every (test point,
    # orientation) with its score.
    docs = []
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        out = tmp_path / f"{name}.json"
        options = ["--points", "6", "--seed", seed, "--mode", "all", "--threshold", "0"]
        options.append("--no-free-space")
        code, _, _ = run(capsys, *_detect(files, descriptor, out, *options))
        assert code == 0
        docs.append(json.loads(out.read_text(encoding="utf-8")))
    assert len(docs[0]["detections"]) == 6 * 8
    assert docs[0]["detections"] == docs[1]["detections"]
    points = [{tuple(d["point"]) for d in doc["detections"]} for doc in docs]
    assert len(points[0]) == 6 and points[0] != points[2]


def test_detect_options_reach_the_config(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path
) -> None:
    out = tmp_path / "det.json"
    options = ["--sample", "0.0001", "--mode", "all", "--no-free-space", "--threshold", "0.4",
               "--sampler", "weighted", "--method", "reference", "--voxel", "0"]  # fmt: skip
    code, _, _ = run(capsys, *_detect(files, descriptor, out, *options))
    assert code == 0
    doc = json.loads(out.read_text(encoding="utf-8"))
    params = doc["meta"]["params"]
    assert params["mode"] == "all" and params["free_space"] is False
    assert params["threshold"] == 0.4 and params["sampler"] == "weighted"
    assert params["method"] == "reference"
    assert doc["meta"]["n_test_points"] == 9  # floor(1e-4 * 90000)
    # "all" mode: several orientations of one test point may be listed.
    assert len(doc["detections"]) >= len({tuple(d["point"]) for d in doc["detections"]})


def test_detect_on_a_mesh_scene(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path
) -> None:
    out = tmp_path / "det.json"
    code, _, _ = run(capsys, "detect", files / "room.ply", "--descriptor", descriptor, "-o", out,
                     "-q", "--sample", "1", "--dense-points", "50000")  # fmt: skip
    assert code == 0
    meta = json.loads(out.read_text(encoding="utf-8"))["meta"]
    assert meta["scene"]["kind"] == "mesh"
    assert meta["n_scene_points"] == 50_000 and meta["params"]["dense_points"] == 50_000
    assert meta["n_test_points"] == 16  # the vertices of the two boxes


# --- help and errors ---------------------------------------------------------------------------


def _subcommands() -> list[str]:
    parser = cli._build_parser()
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return sorted(action.choices)


def _subcommands_for_collection() -> list[str]:
    # A broken plug-in command module must fail one test, not the collection of this file.
    try:
        return _subcommands()
    except Exception:
        return ["demo", "detect", "train"]


def test_subcommands_include_the_engine() -> None:
    assert {"train", "detect", "demo"} <= set(_subcommands())


@pytest.mark.parametrize("command", _subcommands_for_collection())
def test_every_subcommand_has_help(capsys: pytest.CaptureFixture[str], command: str) -> None:
    code, out, err = run(capsys, command, "--help")
    assert code == 0 and err == ""
    assert out.startswith(f"usage: afford-sim {command}")


def test_top_level_help_and_version(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "train" in out and "detect" in out and "demo" in out
    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.startswith("afford-sim ")


def test_missing_scene_file(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path
) -> None:
    scene = tmp_path / "no_such_scene.ply"
    code, _, err = run(capsys, "detect", scene, "--descriptor", descriptor,
                       "-o", tmp_path / "o.json", "-q")  # fmt: skip
    assert_one_line_error(code, err, str(scene), "not found")
    assert not (tmp_path / "o.json").exists()


def test_missing_descriptor_file(
    capsys: pytest.CaptureFixture[str], files: Path, tmp_path: Path
) -> None:
    code, _, err = run(capsys, *_detect(files, tmp_path / "none.npz", tmp_path / "o.json"))
    assert_one_line_error(code, err, "none.npz")


def test_unknown_scene_extension(
    capsys: pytest.CaptureFixture[str], descriptor: Path, tmp_path: Path
) -> None:
    scene = tmp_path / "scene.xyz"
    scene.write_text("0 0 0\n1 1 1\n", encoding="utf-8")
    code, _, err = run(capsys, "detect", scene, "--descriptor", descriptor,
                       "-o", tmp_path / "o.json", "-q")  # fmt: skip
    assert_one_line_error(code, err, str(scene), ".xyz")


def test_corrupt_ply(capsys: pytest.CaptureFixture[str], descriptor: Path, tmp_path: Path) -> None:
    scene = tmp_path / "broken.ply"
    scene.write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 1000\n"
        b"property float x\nproperty float y\nproperty float z\nend_header\n\x00\x01"
    )
    code, _, err = run(capsys, "detect", scene, "--descriptor", descriptor,
                       "-o", tmp_path / "o.json", "-q")  # fmt: skip
    assert_one_line_error(code, err, str(scene))


def test_corrupt_object_file_in_train(
    capsys: pytest.CaptureFixture[str], files: Path, tmp_path: Path
) -> None:
    obj = tmp_path / "junk.ply"
    obj.write_bytes(b"\x00garbage\xff" * 10)
    code, _, err = run(capsys, "train", "--affordance", "Place", "--object", obj, "--scene",
                       files / "table.ply", "--anchor", "0", "0", "0", "-o",
                       tmp_path / "d.npz", "-q")  # fmt: skip
    assert_one_line_error(code, err, str(obj))


@pytest.mark.parametrize(
    ("matrix", "fragment"),
    [
        (np.diag([2.0, 1.0, 1.0, 1.0]).tolist(), "rigid"),
        ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0.5, 0, 0, 1]], "last row"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], "shape"),
    ],
)
def test_pose_file_with_a_bad_matrix(
    capsys: pytest.CaptureFixture[str],
    files: Path,
    tmp_path: Path,
    matrix: list[list[float]],
    fragment: str,
) -> None:
    pose_file = tmp_path / "pose.json"
    pose_file.write_text(json.dumps({"T_scene_object": matrix}), encoding="utf-8")
    code, _, err = run(capsys, *_train_args(files, tmp_path / "d.npz", "--pose", str(pose_file)))
    assert_one_line_error(code, err, str(pose_file), fragment)
    assert not (tmp_path / "d.npz").exists()


def test_pose_file_that_is_not_json(
    capsys: pytest.CaptureFixture[str], files: Path, tmp_path: Path
) -> None:
    pose_file = tmp_path / "pose.json"
    pose_file.write_text("[[1, 0, 0, 0], oops", encoding="utf-8")
    code, _, err = run(capsys, *_train_args(files, tmp_path / "d.npz", "--pose", str(pose_file)))
    assert_one_line_error(code, err, str(pose_file), "JSON")


@pytest.mark.parametrize("command", ["train", "detect"])
def test_output_folder_missing(
    capsys: pytest.CaptureFixture[str],
    files: Path,
    descriptor: Path,
    tmp_path: Path,
    command: str,
) -> None:
    if command == "train":
        out = tmp_path / "missing" / "d.npz"
        argv = _train_args(files, out, "--anchor", "0", "0", "0")
    else:
        out = tmp_path / "missing" / "det.json"
        argv = _detect(files, descriptor, out)
    code, _, err = run(capsys, *argv)
    assert_one_line_error(code, err, "does not exist")


def test_wrong_output_extension(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path
) -> None:
    code, _, err = run(capsys, *_detect(files, descriptor, tmp_path / "det.txt"))
    assert_one_line_error(code, err, ".json")


@pytest.mark.parametrize("value", ["0", "1.5", "abc"])
def test_sample_out_of_range_is_a_usage_error(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path, value: str
) -> None:
    code, _, err = run(capsys, *_detect(files, descriptor, tmp_path / "o.json", "--sample", value))
    assert code == 2
    assert "Traceback" not in err
    assert "error: argument --sample" in err.strip().splitlines()[-1]


def test_sample_zero_gives_one_line(
    capsys: pytest.CaptureFixture[str], files: Path, descriptor: Path, tmp_path: Path
) -> None:
    code, _, err = run(capsys, *_detect(files, descriptor, tmp_path / "o.json", "--sample", "0"))
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err


def test_multi_affordance_detect_runs_the_normal_check_it_records(
    capsys: pytest.CaptureFixture[str], descriptor: Path, tmp_path: Path
) -> None:
    # A board floating at z = 0.3 m, 8 cm thick (thicker than the bowl), as a cloud with its
    # outward normals: +z on top, -z underneath. Under it a bowl upside down sees a flat
    # surface like the table and scores as high, so only the normal check can refuse it.
    multi = tmp_path / "multi.npz"
    code, _, _ = run(capsys, "agglomerate", descriptor, "-o", multi)
    assert code == 0
    rng = np.random.default_rng(3)
    n = 40_000
    top = np.c_[rng.uniform(-0.4, 0.4, (n, 2)), np.full(n, 0.38)]
    under = np.c_[rng.uniform(-0.4, 0.4, (n, 2)), np.full(n, 0.30)]
    normals = np.repeat([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]], n, axis=0)
    board = tmp_path / "board.ply"
    write_points(board, PointCloud(np.concatenate([top, under]), normals))
    heights = {}
    for name, extra in (("checked", ()), ("unchecked", ("--no-normal-check",))):
        out = tmp_path / f"{name}.json"
        args = ["detect", board, "--descriptor", multi, "-o", out, "-q", "--points", "30"]
        code, _, _ = run(capsys, *args, *extra)
        assert code == 0
        doc = json.loads(out.read_text(encoding="utf-8"))
        assert doc["meta"]["params"]["descriptor_kind"] == "agglomerated"
        assert doc["meta"]["params"]["normal_check"] is (name == "checked")
        heights[name] = [round(d["point"][2], 6) for d in doc["detections"]]
    assert heights["checked"] and set(heights["checked"]) == {0.38}  # tops only
    assert 0.3 in heights["unchecked"]  # the underside scores high enough without the check
    assert heights["checked"] == [z for z in heights["unchecked"] if z == 0.38]


def test_multi_affordance_detect_prunes_and_exact_detects_the_same(
    capsys: pytest.CaptureFixture[str], descriptor: Path, tmp_path: Path
) -> None:
    """The default (compiled, pruned below the threshold) and --method exact (the reference
    path, every score) write the same detections, --method field (approximate) nearly the same;
    the meta says which ran."""
    multi = tmp_path / "multi.npz"
    assert run(capsys, "agglomerate", descriptor, "-o", multi)[0] == 0
    rng = np.random.default_rng(5)
    n = 30_000
    top = np.c_[rng.uniform(-0.4, 0.4, (n, 2)), np.full(n, 0.38)]
    box = np.c_[rng.uniform(-0.05, 0.05, (4_000, 2)), rng.uniform(0.38, 0.5, 4_000)]
    board = tmp_path / "board.ply"
    write_points(board, PointCloud(np.concatenate([top, box])))
    docs = {}
    for name, extra in (("pruned", ()), ("exact", ("--method", "exact")),
                        ("field", ("--method", "field"))):  # fmt: skip
        out = tmp_path / f"{name}.json"
        code, _, _ = run(capsys, "detect", board, "--descriptor", multi, "-o", out, "-q",
                         "--points", "24", "--seed", "2", *extra)  # fmt: skip
        assert code == 0
        docs[name] = json.loads(out.read_text(encoding="utf-8"))
    assert docs["pruned"]["meta"]["params"]["pruned_below_threshold"] is True
    assert docs["pruned"]["meta"]["params"]["method"] == "compiled"
    assert docs["exact"]["meta"]["params"]["pruned_below_threshold"] is False
    assert docs["exact"]["meta"]["params"]["method"] == "reference"
    key = lambda d: (d["affordance"], d["object"], tuple(d["point"]), d["orientation"])  # noqa: E731
    got = {key(d): d["score"] for d in docs["pruned"]["detections"]}
    want = {key(d): d["score"] for d in docs["exact"]["detections"]}
    assert got and got.keys() == want.keys()
    assert max(abs(got[k] - want[k]) for k in got) < 3.4e-4  # the compiled path's bound
    # the field path (approximate) is pruned as well, and lands within issue 16's score bound
    assert docs["field"]["meta"]["params"]["pruned_below_threshold"] is True
    assert docs["field"]["meta"]["params"]["method"] == "field"
    field = {key(d): d["score"] for d in docs["field"]["detections"]}
    common = field.keys() & want.keys()
    assert len(common) >= 0.9 * len(want.keys() | field.keys())
    assert max(abs(field[k] - want[k]) for k in common) <= 0.05
