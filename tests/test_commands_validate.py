"""``afford-sim validate`` end to end on a generated kitchen (library boxes, MuJoCo)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from afford_sim.cli import main
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.primitives import box_mesh
from afford_sim.io import write_mesh

pytest.importorskip("mujoco")

LIFT_M = 0.002
"""Predicted poses sit this far above their support (a detector's few millimetres)."""


@pytest.fixture(scope="module")
def kitchen(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("kitchen") / "scene"
    assert main(["scene", "generate", "--kind", "kitchen", "--seed", "0", "--out", str(out)]) == 0
    return out, json.loads((out / "annotations.json").read_text(encoding="utf-8"))


def _pose(x: float, y: float, z: float) -> list[list[float]]:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T.tolist()


def _on_support(doc: dict[str, Any], kind: str) -> list[list[float]]:
    """A pose in the middle of the roomiest support surface of this kind, LIFT_M above it."""
    surface = max((s for s in doc["support_surfaces"] if s["kind"] == kind),
                  key=lambda s: s["clear_above_m"])  # fmt: skip
    cx, cy = np.mean(np.asarray(surface["polygon_xy"]), axis=0)
    return _pose(float(cx), float(cy), surface["height_m"] + LIFT_M)


def _in_wall(doc: dict[str, Any]) -> list[list[float]]:
    """The brick (half length 0.1075 m along x) 5 cm into the left wall (its face at x = 0)."""
    _, depth, height = doc["room_size_m"]
    return _pose(0.1075 - 0.05, depth / 2, height / 2)


def _good(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return [
        {"affordance": "Place", "object": "brick", "pose": _on_support(doc, "counter")},
        {"affordance": "Place-crackers-box", "object": "crackers-box",
         "pose": _on_support(doc, "table")},
        {"affordance": "Place", "object": "brick", "pose": _in_wall(doc)},
    ]


def _run(tmp_path: Path, scene: Path, detections: list[Any], *extra: str) -> tuple[int, Path]:
    det = tmp_path / "det.json"
    det.write_text(json.dumps({"detections": detections, "meta": {}}), encoding="utf-8")
    out = tmp_path / "verdicts.json"
    code = main(["validate", str(det), "--scene", str(scene), "-o", str(out), "--force", *extra])
    return code, out


def test_stable_and_penetrating_verdicts_with_summary(
    kitchen: tuple[Path, dict[str, Any]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene, doc = kitchen
    code, out = _run(tmp_path, scene, _good(doc))
    assert code == 0
    assert "3 detections (2 stable, 1 penetrating)" in capsys.readouterr().out
    result = json.loads(out.read_text(encoding="utf-8"))
    assert result["complete"] is True and result["engine"] == "mujoco"
    verdicts = result["verdicts"]
    assert [v["index"] for v in verdicts] == [0, 1, 2]
    assert [v["verdict"] for v in verdicts] == ["stable", "stable", "penetrating"], verdicts
    assert verdicts[0]["contacts"][0].startswith("counter")
    assert verdicts[1]["contacts"][0].startswith("table")
    assert verdicts[2]["contacts"] == ["wall_left/0"]
    assert verdicts[2]["max_penetration_m"] == pytest.approx(0.05, abs=0.01)
    summary = result["summary"]
    assert summary["n"] == 3
    assert summary["by_verdict"] == {"stable": 2, "unstable": 0, "penetrating": 1, "invalid": 0,
                                     "not_checkable": 0}  # fmt: skip
    assert summary["by_affordance"]["Place"] == {"stable": 1, "unstable": 0, "penetrating": 1,
                                                 "invalid": 0, "not_checkable": 0}  # fmt: skip
    assert summary["by_affordance"]["Place-crackers-box"]["stable"] == 1


def test_fill_is_judged_under_the_kitchen_tap(
    kitchen: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    from afford_sim.geometry.primitives import revolve_profile

    scene, doc = kitchen
    cup = revolve_profile(np.array([[0.0, 0.0], [0.04, 0.0], [0.04, 0.095], [0.0, 0.095]]))
    write_mesh(tmp_path / "cup.ply", cup)
    tap = doc["tap_outlets"][0]
    basin = next(s for s in doc["support_surfaces"] if s["name"] == tap["basin"])
    x, y, _ = tap["point"]
    on_table = _on_support(doc, "table")
    above_it = [row[3] for row in on_table[:3]]
    above_it[2] += 0.4
    detections = [
        {"affordance": "Fill", "object_mesh": "cup.ply", "pose": _pose(x, y, basin["height_m"])},
        {"affordance": "Fill", "object_mesh": "cup.ply", "pose": on_table},
        {"affordance": "Fill", "object_mesh": "cup.ply", "pose": on_table, "source": above_it},
    ]
    code, out = _run(tmp_path, scene, detections)
    assert code == 0
    verdicts = json.loads(out.read_text(encoding="utf-8"))["verdicts"]
    assert [v["verdict"] for v in verdicts] == ["stable", "unstable", "stable"], verdicts
    assert "nothing pours in" in verdicts[1]["reason"]


def test_object_mesh_file_and_a_mesh_scene(tmp_path: Path) -> None:
    slab = box_mesh([-1.0, -1.0, -0.1], [1.0, 1.0, 0.0])
    write_mesh(tmp_path / "slab.ply", slab)
    write_mesh(tmp_path / "cube.ply", box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]))
    detections = [
        {"affordance": "Place", "object_mesh": "cube.ply", "density_kg_m3": 700.0,
         "pose": _pose(0.0, 0.0, LIFT_M)},
        {"affordance": "Place", "object_mesh": "cube.ply", "pose": _pose(1.03, 0.0, LIFT_M)},
    ]  # fmt: skip
    code, out = _run(tmp_path, tmp_path / "slab.ply", detections)
    assert code == 0
    verdicts = json.loads(out.read_text(encoding="utf-8"))["verdicts"]
    assert [v["verdict"] for v in verdicts] == ["stable", "unstable"]
    assert verdicts[0]["object"] == "cube.ply" and verdicts[0]["contacts"] == ["scene/0"]


def _flat_square(tmp_path: Path) -> str:
    flat = TriangleMesh(
        np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], dtype=np.float64),
        np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64),
    )
    write_mesh(tmp_path / "flat.ply", flat)
    return str(tmp_path / "flat.ply")


BAD_CASES = {
    "missing pose": (lambda p: {"affordance": "Place", "object": "brick"}, "missing pose"),
    "not an object": (lambda p: [1, 2, 3], "expected a JSON object"),
    "non-rigid pose": (
        lambda p: {"affordance": "Place", "object": "brick", "pose": (2 * np.eye(4)).tolist()},
        "last row",
    ),
    # (a NaN cannot get this far: strict JSON has none, and the reader refuses the file)
    "pose beyond 1e6 m": (
        lambda p: {"affordance": "Place", "object": "brick",
                   "pose": [[1, 0, 0, 1e30], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
        "translation within",
    ),
    "no volume": (
        lambda p: {"affordance": "Place", "object_mesh": _flat_square(p), "pose": _pose(1, 1, 1)},
        "positive volume",
    ),
    "unknown object": (
        lambda p: {"affordance": "Place", "object": "brik", "pose": _pose(1, 1, 1)},
        "unknown object 'brik'",
    ),
    "unknown affordance": (
        lambda p: {"affordance": "Juggle", "object": "brick", "pose": _pose(1, 1, 1)},
        "Place, Hang or Fill",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_detection_exits_2_and_keeps_earlier_verdicts(
    case: str,
    kitchen: tuple[Path, dict[str, Any]],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    scene, doc = kitchen
    make, text = BAD_CASES[case]
    good = _good(doc)[:2]
    code, out = _run(tmp_path, scene, [*good, make(tmp_path), good[0]])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "detection 2 " in err and text in err, err
    assert "2 verdicts before it" in err
    partial = json.loads(out.read_text(encoding="utf-8"))
    assert partial["complete"] is False and "detection 2" in partial["error"]
    assert [v["verdict"] for v in partial["verdicts"]] == ["stable", "stable"]
    assert partial["summary"]["by_verdict"]["stable"] == 2


def test_unreadable_detections_file_exits_2_without_output(
    kitchen: tuple[Path, dict[str, Any]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det, out = tmp_path / "det.json", tmp_path / "verdicts.json"
    det.write_text("{not json", encoding="utf-8")
    assert main(["validate", str(det), "--scene", str(kitchen[0]), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a JSON detections file" in err
    assert not out.exists()


def test_existing_output_needs_force_and_scene_folder_must_be_generated(
    kitchen: tuple[Path, dict[str, Any]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det, out = tmp_path / "det.json", tmp_path / "verdicts.json"
    det.write_text(json.dumps({"detections": []}), encoding="utf-8")
    out.write_text("{}", encoding="utf-8")
    assert main(["validate", str(det), "--scene", str(kitchen[0]), "-o", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["validate", str(det), "--scene", str(tmp_path), "-o", str(out), "--force"]) == 2
    assert "scene.xml: missing" in capsys.readouterr().err


def test_bullet_engine_agrees_on_the_kitchen(
    kitchen: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    pytest.importorskip("pybullet")
    scene, doc = kitchen
    code, out = _run(tmp_path, scene, _good(doc), "--engine", "bullet")
    assert code == 0
    result = json.loads(out.read_text(encoding="utf-8"))
    assert result["engine"] == "bullet"
    assert [v["verdict"] for v in result["verdicts"]] == ["stable", "stable", "penetrating"]


def _floor_cloud(tmp_path: Path) -> Path:
    """A 1 x 1 m floor scan at z = 0 as a PLY of points (no faces)."""
    from afford_sim.geometry.mesh import PointCloud
    from afford_sim.io import write_points

    rng = np.random.default_rng(0)
    points = np.c_[rng.uniform(-0.5, 0.5, (20000, 2)), np.zeros(20000)]
    write_points(tmp_path / "floor_scan.ply", PointCloud(points))
    return tmp_path / "floor_scan.ply"


def test_point_cloud_scene_needs_no_reconstruction(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    scene = _floor_cloud(tmp_path)
    monkeypatch.setitem(sys.modules, "open3d", None)  # each pose on a patch of the cloud
    det = [{"affordance": "Place", "object": "brick", "pose": _pose(0.0, 0.0, LIFT_M)}]
    code, out = _run(tmp_path, scene, det, "--cache-dir", str(tmp_path / "cache"))
    assert code == 0
    assert "height-field patches" in capsys.readouterr().out
    verdicts = json.loads(out.read_text(encoding="utf-8"))["verdicts"]
    assert [v["verdict"] for v in verdicts] == ["stable"], verdicts


@pytest.mark.slow
def test_point_cloud_scene_is_checked_on_patches(tmp_path: Path) -> None:
    scene = _floor_cloud(tmp_path)
    det = [{"affordance": "Place", "object": "brick", "pose": _pose(0.0, 0.0, LIFT_M)},
           {"affordance": "Place", "object": "brick", "pose": _pose(0.1, 0.1, 0.2)}]  # fmt: skip
    code, out = _run(tmp_path, scene, det, "--cache-dir", str(tmp_path / "cache"))
    assert code == 0
    verdicts = json.loads(out.read_text(encoding="utf-8"))["verdicts"]
    assert [v["verdict"] for v in verdicts] == ["stable", "unstable"], verdicts
    assert verdicts[0]["support"] == "scene"


def test_rrd_holds_verdict_coloured_objects_and_trajectories(
    kitchen: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    from rerun.chunk import RrdReader

    scene, doc = kitchen
    rrd = tmp_path / "run.rrd"
    code, _ = _run(tmp_path, scene, _good(doc), "--rrd", str(rrd))
    assert code == 0 and rrd.is_file()
    chunks = list(RrdReader(rrd).stream())
    paths = {c.entity_path for c in chunks}
    assert "/world/scene" in paths and "/world/detections" in paths
    # simulated drops on the sim_time timeline, one per simulated detection (not the penetrating)
    timed = {c.entity_path for c in chunks if "sim_time" in c.timeline_names}
    assert any(p.startswith("/world/trajectories/0/") for p in timed), sorted(timed)
    assert not any(p.startswith("/world/trajectories/2/") for p in timed)


def test_no_rrd_without_the_option(kitchen: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    scene, doc = kitchen
    code, _ = _run(tmp_path, scene, _good(doc)[:1])
    assert code == 0 and not list(tmp_path.glob("*.rrd"))


def test_an_open_scan_mesh_is_checked_on_patches_in_bullet(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("pybullet")
    # an open, unevenly wound "scan": a 2 x 2 m floor of 8 x 8 quads, every other one flipped
    n = 8
    xs = np.linspace(-1.0, 1.0, n + 1)
    grid = np.array([[x, y, 0.0] for y in xs for x in xs])
    faces = []
    for j in range(n):
        for i in range(n):
            a, b = j * (n + 1) + i, j * (n + 1) + i + 1
            c, d = b + n + 1, a + n + 1
            tris = [[a, b, c], [a, c, d]] if (i + j) % 2 == 0 else [[a, c, b], [a, d, c]]
            faces += tris
    write_mesh(tmp_path / "scan.ply", TriangleMesh(grid, np.array(faces, dtype=np.int64)))
    write_mesh(tmp_path / "cube.ply", box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]))
    detections = [
        {"affordance": "Place", "object_mesh": "cube.ply", "pose": _pose(0.3, 0.2, LIFT_M)},
        {"affordance": "Place", "object_mesh": "cube.ply", "pose": _pose(0.3, 0.2, 0.05)},
        {"affordance": "Place", "object_mesh": "cube.ply", "pose": _pose(0.3, 0.2, -0.02)},
        {"affordance": "Place", "object_mesh": "cube.ply", "pose": _pose(0.3, 0.2, -0.05)},
    ]
    code, out = _run(tmp_path, tmp_path / "scan.ply", detections, "--engine", "bullet")
    assert code == 0
    assert "height-field patches" in capsys.readouterr().out
    verdicts = json.loads(out.read_text(encoding="utf-8"))["verdicts"]
    assert [v["verdict"] for v in verdicts] == ["stable", "unstable", "stable", "penetrating"]
    assert verdicts[2]["release_lift_m"] == pytest.approx(0.02, abs=2e-3)  # lifted out, held
    assert verdicts[0]["release_lift_m"] == 0.0


def test_a_camera_frame_scene_is_checked_in_the_frame_its_detections_were_made_in(
    tmp_path: Path,
) -> None:
    """A slab and a cube pose given in a camera frame (world up = file -y + tilt): with the
    T_up_file that detect records, gravity is the scene's; without it, gravity is the file's -z,
    along which the slab is a 50 deg incline, and the cube slides off."""
    from afford_sim.geometry.gravity import rotation_to_z_up

    up_file = np.array([0.0, -np.cos(np.deg2rad(50)), -np.sin(np.deg2rad(50))])
    T_up_file = rotation_to_z_up(up_file)
    T_file_up = np.linalg.inv(T_up_file)
    slab = box_mesh([-1.0, -1.0, -0.1], [1.0, 1.0, 0.0])
    slab_file = TriangleMesh(slab.vertices @ T_file_up[:3, :3].T, slab.faces)
    write_mesh(tmp_path / "slab.ply", slab_file)
    write_mesh(tmp_path / "cube.ply", box_mesh([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]))
    pose_file = T_file_up @ np.asarray(_pose(0.0, 0.0, LIFT_M))
    det = {"affordance": "Place", "object_mesh": "cube.ply", "pose": pose_file.tolist()}
    meta = {"scene": {"T_up_file": T_up_file.tolist()}}
    verdicts = []
    for name, doc_meta in (("with", meta), ("without", {})):
        path = tmp_path / f"det-{name}.json"
        path.write_text(json.dumps({"detections": [det], "meta": doc_meta}), encoding="utf-8")
        out = tmp_path / f"verdicts-{name}.json"
        code = main(["validate", str(path), "--scene", str(tmp_path / "slab.ply"), "-o",
                     str(out), "--voxel", "0"])  # fmt: skip
        assert code == 0
        verdicts.append(json.loads(out.read_text(encoding="utf-8"))["verdicts"][0]["verdict"])
    assert verdicts == ["stable", "unstable"], verdicts
