"""Rerun logging: recordings are written to tmp .rrd files and read back with rerun's own reader.

``rerun.chunk.RrdReader(path).stream()`` yields chunks; each has ``entity_path`` (with a leading
``/``), ``is_static``, ``timeline_names`` and ``to_record_batch()``, which is what these tests
inspect. The blueprint is read back the same way from the file's blueprint store.
"""

from __future__ import annotations

import argparse
import colorsys
import subprocess
import sys
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from afford_sim.descriptors.detection import Detection  # noqa: E402
from afford_sim.errors import (  # noqa: E402
    ConfigError,
    DependencyNotInstalled,
    InputFileError,
    ShapeError,
)
from afford_sim.geometry.primitives import box_mesh  # noqa: E402
from afford_sim.geometry.rotations import quat_to_matrix, yaw_matrix  # noqa: E402
from afford_sim.io.project.detections import read_detections, write_detections  # noqa: E402
from afford_sim.viz import (  # noqa: E402
    add_rerun_arguments,
    affordance_color,
    close_recording,
    default_blueprint,
    display_name,
    log_detection_run,
    log_detections,
    log_object_poses,
    log_scene,
    log_test_points,
    log_trajectory,
    open_recording,
    recording,
    recording_from_args,
    verdict_color,
)
from afford_sim.viz.detection_records import STABLE_COLOR, UNSTABLE_COLOR, as_verdicts  # noqa: E402

# --- helpers ---------------------------------------------------------------------------------


@pytest.fixture(autouse=True)
def _strict_rerun() -> Iterator[None]:
    """Make rerun raise on misuse (a wrong component type) instead of only warning."""
    before = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(before)


def read_entities(path: Path) -> dict[str, list[Any]]:
    """Chunks of the recording store of an .rrd file by entity path (without the leading /)."""
    out: dict[str, list[Any]] = {}
    for chunk in RrdReader(path).stream():
        out.setdefault(chunk.entity_path.lstrip("/"), []).append(chunk)
    return out


def column(chunks: list[Any], name: str) -> list[Any]:
    """Concatenated values of a column over the chunks that have it."""
    values: list[Any] = []
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if name in batch.schema.names:
            values.extend(batch.column(name).to_pylist())
    return values


def packed(rgb: tuple[int, int, int]) -> int:
    """Rerun's packed 0xRRGGBBAA colour of an opaque RGB."""
    return (rgb[0] << 24) | (rgb[1] << 16) | (rgb[2] << 8) | 0xFF


def pose(yaw_rad: float, t: tuple[float, float, float]) -> np.ndarray:
    """T_world_object of a yaw about +z and a translation."""
    T = np.eye(4)
    T[:3, :3] = yaw_matrix(yaw_rad)
    T[:3, 3] = t
    return T


def detection_dicts() -> list[dict[str, Any]]:
    """Three detections in the detections-file schema: two Place-bowl, one Hang-mug."""
    return [
        {"affordance": "Place", "object": "bowl", "point": [1.0, 0.3, 0.74], "orientation": 1,
         "yaw": np.pi / 4, "score": 0.83, "pose": pose(np.pi / 4, (1.0, 0.3, 0.75)).tolist()},
        {"affordance": "Hang", "object": "mug", "point": [0.2, 1.1, 1.5], "orientation": 0,
         "yaw": 0.0, "score": 0.71, "pose": pose(0.0, (0.2, 1.1, 1.45)).tolist()},
        {"affordance": "Place", "object": "bowl", "point": [1.4, 0.2, 0.74], "orientation": 2,
         "yaw": np.pi / 2, "score": 0.64, "pose": pose(np.pi / 2, (1.4, 0.2, 0.75)).tolist()},
    ]  # fmt: skip


@pytest.fixture
def meshes() -> dict[str, Any]:
    """Query-object meshes keyed by object name."""
    return {
        "bowl": box_mesh((-0.05, -0.05, 0.0), (0.05, 0.05, 0.05)),
        "mug": box_mesh((-0.04, -0.04, 0.0), (0.04, 0.04, 0.1)),
    }


# --- recordings: sinks, atomic files, isolation ----------------------------------------------


def test_import_afford_sim_does_not_import_rerun() -> None:
    code = "import sys, afford_sim; sys.exit('rerun' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_missing_rerun_raises_dependency_not_installed(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in [m for m in sys.modules if m.split(".")[:2] == ["afford_sim", "viz"]]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "rerun", None)  # makes `import rerun` raise ImportError
    with pytest.raises(DependencyNotInstalled, match=r'pip install "rerun-sdk==0\.41\.0"'):
        import afford_sim.viz  # noqa: F401


def test_rrd_appears_only_after_close(tmp_path: Path) -> None:
    target = tmp_path / "run.rrd"
    rec = open_recording(rrd_path=target, recording_id="run-1")
    log_test_points(rec, np.zeros((4, 3)))
    rec.flush()
    assert not target.exists()
    temps = list(tmp_path.glob(".run.rrd.*.tmp"))
    assert len(temps) == 1
    assert close_recording(rec) == target
    assert target.is_file() and not temps[0].exists()
    (entry,) = RrdReader(target).recordings()
    assert entry.application_id == "afford-sim" and entry.recording_id == "run-1"
    entities = read_entities(target)
    assert "world/test_points" in entities
    assert column(entities["world"], "ViewCoordinates:xyz"), "RIGHT_HAND_Z_UP is not logged"
    assert all(c.is_static for c in entities["world"])


def test_recording_context_discards_on_error(tmp_path: Path) -> None:
    target = tmp_path / "run.rrd"
    with pytest.raises(RuntimeError, match="boom"), recording(rrd_path=target) as rec:
        log_test_points(rec, np.zeros((2, 3)))
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_close_twice_and_unknown_recording_raise(tmp_path: Path) -> None:
    rec = open_recording(rrd_path=tmp_path / "a.rrd")
    close_recording(rec)
    with pytest.raises(ConfigError, match="already closed"):
        close_recording(rec)
    with pytest.raises(ConfigError, match="open_recording"):
        close_recording(rr.RecordingStream("other"))


def test_open_recording_needs_a_sink_and_a_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="--rrd PATH or --spawn"):
        open_recording()
    with pytest.raises(InputFileError, match="does not exist"):
        open_recording(rrd_path=tmp_path / "missing" / "run.rrd")
    with pytest.raises(InputFileError, match="found a folder"):
        open_recording(rrd_path=tmp_path)


def test_two_recordings_never_mix(tmp_path: Path) -> None:
    with recording(rrd_path=tmp_path / "a.rrd") as a, recording(rrd_path=tmp_path / "b.rrd") as b:
        log_test_points(a, np.zeros((3, 3)))
        log_scene(b, np.ones((5, 3)))
    ea, eb = read_entities(tmp_path / "a.rrd"), read_entities(tmp_path / "b.rrd")
    assert "world/test_points" in ea and "world/scene" not in ea
    assert "world/scene" in eb and "world/test_points" not in eb
    ids = {RrdReader(tmp_path / n).recordings()[0].recording_id for n in ("a.rrd", "b.rrd")}
    assert len(ids) == 2


def test_spawn_streams_to_the_viewer_sink_as_well(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spawned: list[dict[str, Any]] = []
    monkeypatch.setattr(rr.RecordingStream, "spawn", lambda self, **kw: spawned.append(kw))
    viewer = tmp_path / "viewer.rrd"  # stands in for the viewer's gRPC sink
    urls: list[str] = []

    def fake_grpc(url: str) -> Any:
        urls.append(url)
        return rr.FileSink(str(viewer))

    monkeypatch.setattr(rr, "GrpcSink", fake_grpc)
    with recording(rrd_path=tmp_path / "run.rrd", spawn=True) as rec:
        log_test_points(rec, np.zeros((2, 3)))
    assert spawned == [{"port": 9876, "connect": False}]
    assert urls == ["rerun+http://127.0.0.1:9876/proxy"]
    for path in (tmp_path / "run.rrd", viewer):
        assert "world/test_points" in read_entities(path)


def test_rerun_arguments(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    add_rerun_arguments(parser)
    assert recording_from_args(parser.parse_args([]), "afford-sim") is None
    args = parser.parse_args(["--rrd", str(tmp_path / "x.rrd")])
    assert args.spawn is False
    rec = recording_from_args(args, "afford-sim-test")
    assert rec is not None
    assert close_recording(rec) == tmp_path / "x.rrd"
    assert RrdReader(tmp_path / "x.rrd").recordings()[0].application_id == "afford-sim-test"


def test_default_blueprint_is_saved_with_the_views(tmp_path: Path) -> None:
    assert isinstance(default_blueprint(), rr.blueprint.Blueprint)
    with recording(rrd_path=tmp_path / "bp.rrd"):
        pass
    reader = RrdReader(tmp_path / "bp.rrd")
    (store,) = reader.blueprints()
    views: dict[str, str] = {}
    for chunk in reader.stream(store=store):
        for kind, origin in zip(
            column([chunk], "ViewBlueprint:class_identifier"),
            column([chunk], "ViewBlueprint:space_origin"),
            strict=True,
        ):
            views[kind[0]] = origin[0]
    assert views == {
        "3D": "world",
        "Dataframe": "detections_table",
        "TextDocument": "detections_summary",
        "TimeSeries": "scores",
    }


# --- what a detection run logs ---------------------------------------------------------------


def test_detection_run_logs_every_entity(tmp_path: Path, meshes: dict[str, Any]) -> None:
    rng = np.random.default_rng(0)
    scene = rng.uniform(0.0, 2.0, (300, 3))
    normals = np.tile([0.0, 0.0, 1.0], (300, 1))
    colors = rng.integers(0, 256, (300, 3), dtype=np.uint8)
    dets: list[Any] = detection_dicts()
    d1 = dets[1]
    dets[1] = Detection(  # the dataclass is accepted beside file dicts
        affordance=d1["affordance"], object_name=d1["object"], point=np.array(d1["point"]),
        orientation=d1["orientation"], yaw_rad=d1["yaw"], score=d1["score"],
        T_world_object=np.array(d1["pose"]),
    )  # fmt: skip
    times = np.linspace(0.0, 0.4, 5)
    traj = np.stack([pose(np.pi / 4, (1.0, 0.3, 0.75 - 0.01 * t)) for t in range(5)])

    class Empty:  # a check that simulated nothing (validation's Trajectory.as_arrays())
        def as_arrays(self) -> tuple[np.ndarray, np.ndarray]:
            return np.zeros(0), np.zeros((0, 4, 4))

    with recording(rrd_path=tmp_path / "run.rrd") as rec:
        log_detection_run(
            rec, scene_points=scene, test_points=scene[:20], detections=dets, meshes=meshes,
            verdicts=["stable", "unstable", None], trajectories={0: (times, traj), 1: Empty()},
            scene_colors=colors, scene_normals=normals, rng=rng,
        )  # fmt: skip
    e = read_entities(tmp_path / "run.rrd")
    expected = {
        "world", "world/scene", "world/scene/normals", "world/test_points", "world/detections",
        "world/detections/0/Place-bowl", "world/detections/1/Hang-mug",
        "world/detections/2/Place-bowl", "scores/Place-bowl", "scores/Hang-mug",
        "detections_table", "detections_summary", "world/trajectories/0/Place-bowl",
        "world/trajectories/0/path",
    }  # fmt: skip
    assert expected <= set(e)
    assert not any(k.startswith("world/trajectories/1") for k in e)
    assert len(column(e["world/scene"], "Points3D:positions")[0]) == 300
    assert len(column(e["world/test_points"], "Points3D:positions")[0]) == 20
    # detections: labels, class ids with one annotated class per affordance
    assert column(e["world/detections"], "Points3D:labels")[0] == [
        "Place-bowl 0.83", "Hang-mug 0.71", "Place-bowl 0.64",
    ]  # fmt: skip
    ((context,),) = column(e["world/detections"], "AnnotationContext:context")
    labels = {c["class_id"]: c["class_description"]["info"]["label"] for c in context}
    for c in context:
        info = c["class_description"]["info"]
        assert info["color"] == packed(affordance_color(info["label"]))
    ids = column(e["world/detections"], "Points3D:class_ids")[0]
    assert [labels[i] for i in ids] == ["Place-bowl", "Hang-mug", "Place-bowl"]
    # scores on the detection timeline, at the detections' indices
    place = e["scores/Place-bowl"]
    assert column(place, "detection") == [0, 2]
    assert np.allclose(np.concatenate(column(place, "Scalars:scalars")), [0.83, 0.64])
    # the table: one row per detection
    table = e["detections_table"]
    assert column(table, "detection") == [0, 1, 2]
    assert [v[0] for v in column(table, "verdict")] == ["stable", "unstable", "-"]
    (summary,) = column(e["detections_summary"], "TextDocument:text")[0]
    assert "| Place-bowl | 2 | 0.830 | 1 | 1 |\n| Hang-mug | 1 | 0.710 | 1 | 0 |" in summary
    # objects coloured by verdict, with vertex normals
    def albedo(entity: str) -> int:
        return int(column(e[entity], "Mesh3D:albedo_factor")[0][0])

    assert albedo("world/detections/0/Place-bowl") == packed(STABLE_COLOR)
    assert albedo("world/detections/1/Hang-mug") == packed(UNSTABLE_COLOR)
    assert albedo("world/detections/2/Place-bowl") == packed(verdict_color(None))
    mesh_normals = np.array(column(e["world/detections/0/Place-bowl"], "Mesh3D:vertex_normals")[0])
    assert mesh_normals.shape == (len(meshes["bowl"].vertices), 3)
    assert np.allclose(np.linalg.norm(mesh_normals, axis=1), 1.0, atol=1e-6)
    # the trajectory: k transforms on sim_time, the path static
    moving = [c for c in e["world/trajectories/0/Place-bowl"] if not c.is_static]
    assert all(c.timeline_names == ["sim_time"] for c in moving)
    sim = column(moving, "sim_time")
    assert [t.total_seconds() for t in sim] == pytest.approx(times.tolist())
    z = [row[0][2] for row in column(moving, "Transform3D:translation")]
    assert z == pytest.approx((0.75 - 0.01 * np.arange(5)).tolist())
    (strip,) = column(e["world/trajectories/0/path"], "LineStrips3D:strips")[0]
    assert np.allclose(strip, traj[:, :3, 3])


def test_logged_quaternion_is_the_pose_rotation(tmp_path: Path, meshes: dict[str, Any]) -> None:
    yaw = 0.7
    det = detection_dicts()[0] | {"pose": pose(yaw, (0.5, 0.0, 0.2)).tolist()}
    with recording(rrd_path=tmp_path / "q.rrd") as rec:
        log_object_poses(rec, [det], meshes)
    chunks = read_entities(tmp_path / "q.rrd")["world/detections/0/Place-bowl"]
    (q_xyzw,) = column(chunks, "Transform3D:quaternion")[0]
    assert q_xyzw == pytest.approx([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)], abs=1e-6)
    x, y, z, w = q_xyzw
    assert np.allclose(quat_to_matrix(np.array([w, x, y, z])), yaw_matrix(yaw), atol=1e-6)
    (t,) = column(chunks, "Transform3D:translation")[0]
    assert t == pytest.approx([0.5, 0.0, 0.2])


def test_detections_file_round_trip(tmp_path: Path) -> None:
    dets = [
        Detection("Place", "bowl", np.array([0.1, 0.2, 0.3]), 3, 3 * np.pi / 4, 0.9,
                  pose(3 * np.pi / 4, (0.1, 0.2, 0.31))),
    ]  # fmt: skip
    write_detections(tmp_path / "d.json", dets, {})
    doc = read_detections(tmp_path / "d.json")
    with recording(rrd_path=tmp_path / "d.rrd") as rec:
        records = log_detections(rec, doc["detections"])
    assert records[0].name == "Place-bowl" and records[0].yaw_rad == pytest.approx(3 * np.pi / 4)
    assert "scores/Place-bowl" in read_entities(tmp_path / "d.rrd")


def test_scene_is_subsampled_with_the_injected_rng(tmp_path: Path) -> None:
    points = np.random.default_rng(1).normal(size=(1000, 3))
    with recording(rrd_path=tmp_path / "s.rrd") as rec:
        n = log_scene(rec, points, max_points=100, rng=np.random.default_rng(7))
    assert n == 100
    chunks = read_entities(tmp_path / "s.rrd")["world/scene"]
    logged = np.array(column(chunks, "Points3D:positions")[0])
    keep = np.sort(np.random.default_rng(7).choice(1000, size=100, replace=False))
    assert np.allclose(logged, points[keep], atol=1e-6)  # positions are stored as float32


def test_no_recording_only_checks_input() -> None:
    assert log_scene(None, np.zeros((3, 3))) == 0
    assert log_object_poses(None, detection_dicts(), {}) == 0
    assert len(log_detections(None, detection_dicts())) == 3
    with pytest.raises(ShapeError):
        log_test_points(None, np.zeros((3, 2)))


# --- bad input -------------------------------------------------------------------------------


def test_missing_key_names_the_detection() -> None:
    dets = detection_dicts()
    del dets[1]["score"]
    with pytest.raises(ConfigError, match=r"detections\[1\]: missing key\(s\) \['score'\]"):
        log_detections(None, dets)


def test_bad_pose_names_the_detection(meshes: dict[str, Any]) -> None:
    dets = detection_dicts()
    dets[2]["pose"] = np.eye(3).tolist()
    with pytest.raises(ShapeError, match=r"detections\[2\]\['pose'\]: expected shape \(4, 4\)"):
        log_object_poses(None, dets, meshes)


def test_detection_objects_give_the_records_their_dicts_give() -> None:
    """Detection objects take a batched check (the demo's 10k): the same records as the
    item-by-item path of their detections-file dicts, and a bad one is still named."""
    from afford_sim.viz.detection_records import as_records

    rng = np.random.default_rng(3)
    dets = []
    for k in range(40):
        T = np.eye(4)
        T[:3, :3] = yaw_matrix(float(k))
        T[:3, 3] = rng.normal(size=3)
        affordance, obj = ["Place", "Hang"][k % 2], ["bowl", "mug", ""][k % 3]
        dets.append(Detection(affordance, obj, T[:3, 3].copy(), k % 8, k * 0.1,
                              float(rng.uniform()), T))  # fmt: skip
    fast = as_records(dets)
    slow = as_records([d.to_dict() for d in dets])
    assert len(fast) == len(slow) == 40
    for a, b in zip(fast, slow, strict=True):
        assert (a.index, a.affordance, a.object_name, a.name, a.orientation) == (
            b.index, b.affordance, b.object_name, b.name, b.orientation)  # fmt: skip
        assert a.score == pytest.approx(b.score, abs=1e-12)
        assert a.yaw_rad == pytest.approx(b.yaw_rad, abs=1e-12)
        np.testing.assert_allclose(a.point, b.point, atol=1e-12)
        np.testing.assert_allclose(a.T_world_object, b.T_world_object, atol=1e-12)
    bad = list(dets)
    bad[7] = Detection("Place", "bowl", np.array([0.0, np.nan, 0.0]), 0, 0.0, 0.5, np.eye(4))
    with pytest.raises(ShapeError, match=r"detections\[7\]\['point'\]"):
        as_records(bad)


def test_bad_arrays_and_verdicts_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(ShapeError, match="colors"):
        log_scene(None, np.zeros((4, 3)), colors=np.zeros((3, 3), dtype=np.uint8))
    with pytest.raises(ShapeError, match=r"\[0, 1\]"):
        log_scene(None, np.zeros((2, 3)), colors=np.full((2, 3), 2.0))
    with pytest.raises(ConfigError, match=r"one per detection \(3\), found 2"):
        log_detections(None, detection_dicts(), verdicts=["stable", "stable"])
    with pytest.raises(ShapeError, match="poses"):
        log_trajectory(None, "world/x", np.zeros(3), np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(ConfigError, match="index 5 is out of range"):
        log_detection_run(
            None, scene_points=np.zeros((2, 3)), test_points=np.zeros((1, 3)),
            detections=detection_dicts(), trajectories={5: (np.zeros(1), np.eye(4)[None])},
        )  # fmt: skip
    with pytest.raises(ConfigError, match="not the whole document"):
        log_detections(None, {"detections": []})  # type: ignore[arg-type]


# --- names, colours, verdicts ----------------------------------------------------------------


def test_names_colours_and_verdicts() -> None:
    assert display_name("Place", "bowl") == "Place-bowl"
    assert display_name("Place-bowl", "bowl") == "Place-bowl"
    assert display_name("Sit", "") == "Sit"
    assert affordance_color("Place-bowl") == affordance_color("Place-bowl")
    assert affordance_color("Place-bowl") != affordance_color("Hang-mug")
    # the documented recipe (CRC-32 hue), so the colour never depends on PYTHONHASHSEED
    rgb = colorsys.hsv_to_rgb(zlib.crc32(b"Place-bowl") / 2**32, 0.8, 0.95)
    assert affordance_color("Place-bowl") == tuple(round(c * 255) for c in rgb)
    entries = [{"index": 2, "verdict": "stable"}, {"index": 0, "verdict": "penetrating"}]
    assert as_verdicts(entries, 3) == ["penetrating", None, "stable"]
    assert as_verdicts({1: "unstable"}, 2) == [None, "unstable"]
    assert verdict_color("penetrating") == UNSTABLE_COLOR
