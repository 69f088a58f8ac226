"""A user's scene read into the detection frame: z up (given or estimated), thinned, and results
mapped back to the file's frame (the CLI's --up, --voxel)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import PointCloud
from afford_sim.io import write_points
from afford_sim.io.scene_frame import SceneOptions, parse_up, read_scene

PITCH_RAD = np.deg2rad(40.0)
"""The simulated camera looks 40 deg down at the table."""


def _camera_frame_table(rng: np.random.Generator, spacing_m: float = 0.002) -> tuple:
    """A 0.6 x 0.4 m table top at z = 0.75 (world) with a 10 cm box on it, seen from a camera at
    (0, -1, 1.4) pitched down 40 deg: points in the camera's optical frame (y down, z forward),
    the world's up in that frame, and R_world_cam."""
    nx, ny = int(0.6 / spacing_m), int(0.4 / spacing_m)
    gx, gy = np.meshgrid(np.linspace(-0.3, 0.3, nx), np.linspace(-0.2, 0.2, ny))
    table = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, 0.75)]
    box = np.c_[rng.uniform(-0.05, 0.05, (2000, 2)), rng.uniform(0.75, 0.85, 2000)]
    world = np.vstack([table, box]) + rng.normal(0, 0.001, (len(table) + len(box), 3))
    forward = np.array([0, np.cos(PITCH_RAD), -np.sin(PITCH_RAD)])
    right = np.array([1.0, 0, 0])
    R_world_cam = np.c_[right, np.cross(forward, right), forward]
    points_cam = (world - np.array([0, -1.0, 1.4])) @ R_world_cam
    return points_cam, R_world_cam.T @ np.array([0, 0, 1.0]), len(table)


def test_auto_up_turns_a_camera_frame_table_level(tmp_path: Path, rng) -> None:
    points, up_file, n_table = _camera_frame_table(rng)
    path = tmp_path / "capture.ply"
    write_points(path, PointCloud(points))
    scene = read_scene(path, SceneOptions(up="auto", voxel_m=0), rng)
    table_z = scene.geometry.points[:n_table, 2]
    assert np.std(table_z) < 0.002  # level within the noise: the table is horizontal now
    assert np.all(scene.geometry.points[n_table:, 2] > np.median(table_z) - 0.005)  # box on top
    np.testing.assert_allclose(scene.T_up_file[:3, :3] @ up_file, [0, 0, 1], atol=2e-3)
    assert "estimated" in scene.notes[0]


def test_given_up_and_the_way_back_to_the_file_frame(tmp_path: Path, rng) -> None:
    points, _, _ = _camera_frame_table(rng, spacing_m=0.01)
    path = tmp_path / "capture.ply"
    write_points(path, PointCloud(points))
    scene = read_scene(path, SceneOptions(up=(0.0, -1.0, 0.0)), rng)
    np.testing.assert_allclose(scene.T_up_file[:3, :3] @ [0, -1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(scene.points_to_file(scene.geometry.points), points, atol=1e-9)
    T_up_object = np.eye(4)
    T_up_object[:3, 3] = scene.geometry.points[0]
    T_file_object = scene.to_file(T_up_object)
    np.testing.assert_allclose(T_file_object[:3, 3], points[0], atol=1e-9)
    np.testing.assert_allclose(T_file_object[:3, 2], [0, -1, 0], atol=1e-12)  # object up = file up
    assert json.loads(json.dumps(scene.meta()))["T_up_file"] == scene.T_up_file.tolist()


def test_many_detections_map_to_the_file_frame_as_one_does(tmp_path: Path, rng) -> None:
    """The batch mapping (the demo's 10k detections) gives what the one-by-one mapping gives,
    and both put a pose back where the file has it."""
    from afford_sim.descriptors.detection import Detection

    points, _, _ = _camera_frame_table(rng, spacing_m=0.01)
    path = tmp_path / "capture.ply"
    write_points(path, PointCloud(points))
    scene = read_scene(path, SceneOptions(up=(0.0, -1.0, 0.0)), rng)
    dets = []
    for k in range(7):
        T = np.eye(4)
        T[:3, :3] = np.array([[np.cos(k), -np.sin(k), 0], [np.sin(k), np.cos(k), 0], [0, 0, 1]])
        T[:3, 3] = scene.geometry.points[k]
        dets.append(Detection("Place", "bowl", scene.geometry.points[k].copy(), k, 0.0,
                              0.8, T))  # fmt: skip
    many = scene.detections_to_file(dets)
    for d, one, m in zip(dets, (scene.detection_to_file(d) for d in dets), many, strict=True):
        np.testing.assert_allclose(m.point, one.point, rtol=0, atol=1e-14)  # a matmul's rounding
        np.testing.assert_array_equal(m.T_world_object, one.T_world_object)
        assert (m.affordance, m.object_name, m.score) == (d.affordance, d.object_name, d.score)
    np.testing.assert_allclose([m.point for m in many], points[:7], atol=1e-9)
    assert scene.detections_to_file([]) == []


def test_z_up_files_are_left_as_they_are(tmp_path: Path, rng) -> None:
    points = rng.uniform(-1, 1, (500, 3))
    path = tmp_path / "room.ply"
    write_points(path, PointCloud(points))
    scene = read_scene(path, SceneOptions(voxel_m=0.0), rng)
    np.testing.assert_array_equal(scene.T_up_file, np.eye(4))
    np.testing.assert_allclose(scene.geometry.points, points, atol=1e-6)  # float32 on disk


def test_voxel_thins_dense_clouds_only(tmp_path: Path, rng) -> None:
    dense, _, _ = _camera_frame_table(rng, spacing_m=0.001)
    path = tmp_path / "dense.ply"
    write_points(path, PointCloud(dense))
    thin = read_scene(path, SceneOptions(voxel_m=0.005), rng)
    # ~one point per 5 mm voxel on the 0.6 x 0.4 m table (+ the box): 24,000 cells touched by a
    # plane, between 1x and 2x that as the plane cuts voxels obliquely
    assert 0.6 * 0.4 / 0.005**2 < len(thin.geometry.points) < 2 * 0.6 * 0.4 / 0.005**2 + 5000
    assert thin.n_file_points == len(dense)
    assert "thinned" in thin.notes[-1]
    sparse = read_scene(path, SceneOptions(voxel_m=0.0005), rng)  # already sparser: untouched
    assert len(sparse.geometry.points) == len(dense)


def test_duplicated_points_are_dropped_and_the_real_spacing_reported(tmp_path: Path, rng) -> None:
    # a 5 mm grid stored three times: sparser than the 2 mm voxel, yet two thirds duplicates
    g = np.arange(0.0, 0.3, 0.005)
    grid = np.c_[np.repeat(g, len(g)), np.tile(g, len(g)), np.zeros(len(g) ** 2)]
    path = tmp_path / "twice.ply"
    write_points(path, PointCloud(np.vstack([grid, grid, grid])))
    scene = read_scene(path, SceneOptions(voxel_m=0.002), rng)
    assert len(scene.geometry.points) == len(grid)  # one per position, none lost
    assert "spacing was 5.0 mm, 100% of its points stored twice or more" in scene.notes[-1]
    single = tmp_path / "once.ply"
    write_points(single, PointCloud(grid))
    assert not read_scene(single, SceneOptions(voxel_m=0.002), rng).notes  # nothing to do


def test_auto_up_on_a_mesh_says_a_z_up_mesh_needs_no_up(tmp_path: Path, rng) -> None:
    from afford_sim.geometry.primitives import box_mesh
    from afford_sim.io import write_mesh

    path = tmp_path / "slab.ply"
    write_mesh(path, box_mesh((-1.0, -0.02, -1.0), (1.0, 0.0, 1.0)))  # a floor facing -y
    scene = read_scene(path, SceneOptions(up="auto"), rng)
    assert "leave --up out" in scene.notes[0]


@pytest.mark.parametrize("bad", [["up"], ["0", "0"], ["0", "0", "0"], ["1", "nan", "0"]])
def test_parse_up_refuses_anything_but_auto_or_a_direction(bad: list[str]) -> None:
    with pytest.raises(ConfigError, match="--up: expected 'auto' or three numbers"):
        parse_up(bad)


def test_parse_up_accepts_auto_and_a_direction() -> None:
    assert parse_up(["AUTO"]) == "auto"
    assert parse_up(["0", "-1", "0"]) == (0.0, -1.0, 0.0)
    assert parse_up(None) is None


def test_negative_voxel_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="voxel_m"):
        SceneOptions(voxel_m=-0.01)


def test_detect_on_a_camera_frame_capture_reports_poses_in_the_files_frame(
    tmp_path: Path, rng, place_bowl_tensor
) -> None:
    """With --up auto the bowl is placed on the tilted table of the capture, object up = file
    up, every pose on the table plane; the table is where the training anchor was (a level top)."""
    from afford_sim.cli import main
    from afford_sim.io.project.tensor import write_tensor

    points, up_file, n_table = _camera_frame_table(rng, spacing_m=0.004)
    scene = tmp_path / "capture.ply"
    write_points(scene, PointCloud(points))
    desc = tmp_path / "place-bowl.npz"
    write_tensor(desc, place_bowl_tensor)
    out = tmp_path / "det.json"
    code = main(["detect", str(scene), "--descriptor", str(desc), "--points", "60", "--up",
                 "auto", "--seed", "1", "-o", str(out), "-q"])  # fmt: skip
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["detections"], "no Place-bowl on a bare table top"
    plane_point = points[:n_table].mean(axis=0)
    for det in doc["detections"]:
        pose = np.asarray(det["pose"])
        assert pose[:3, 2] @ up_file > 0.999  # the bowl stands upright in the file's frame
        assert abs((np.asarray(det["point"]) - plane_point) @ up_file) < 0.01  # on the table
    R = np.asarray(doc["meta"]["scene"]["T_up_file"])[:3, :3]
    np.testing.assert_allclose(R @ up_file, [0, 0, 1], atol=3e-3)
