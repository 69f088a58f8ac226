"""Simulated scans: camera maths on hand-made images, and rendered scans of a generated kitchen."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import cKDTree

from afford_sim.errors import ConfigError, DependencyNotInstalled, ShapeError
from afford_sim.scenes.depth import (
    CameraIntrinsics,
    DepthNoiseModel,
    apply_depth_noise,
    back_project,
    look_at,
    opencv_to_opengl,
    voxel_downsample,
)
from afford_sim.sensing.scan import (
    ScanConfig,
    fuse_views,
    obstacles_from_annotations,
    place_cameras,
    render_depth,
)

NO_NOISE = DepthNoiseModel(axial_a_m=0.0, axial_b_per_m=0.0, dropout=0.0)


# --- intrinsics and poses ---------------------------------------------------------------------


def test_intrinsics_from_fovy_match_the_pinhole_formula():
    k = CameraIntrinsics.from_fovy(np.deg2rad(60.0), 8, 6)
    assert k.fy == pytest.approx(3.0 / np.tan(np.deg2rad(30.0)))
    assert k.fx == k.fy and (k.cx, k.cy) == (3.5, 2.5)
    assert k.fovy_rad == pytest.approx(np.deg2rad(60.0))
    np.testing.assert_allclose(k.matrix, [[k.fx, 0, 3.5], [0, k.fy, 2.5], [0, 0, 1]])
    with pytest.raises(ConfigError, match="radians"):
        CameraIntrinsics.from_fovy(60.0, 8, 6)


def test_look_at_points_z_at_the_target_with_image_down_towards_the_floor():
    T = look_at(np.array([1.0, 2.0, 1.5]), np.array([4.0, 2.0, 1.5]))
    np.testing.assert_allclose(T[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)  # optical axis
    np.testing.assert_allclose(T[:3, 0], [0.0, -1.0, 0.0], atol=1e-12)  # image right
    np.testing.assert_allclose(T[:3, 1], [0.0, 0.0, -1.0], atol=1e-12)  # image down
    np.testing.assert_allclose(T[:3, 3], [1.0, 2.0, 1.5])
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    gl = opencv_to_opengl(T)
    np.testing.assert_allclose(gl[:3, 1], [0.0, 0.0, 1.0], atol=1e-12)  # MuJoCo: y up
    np.testing.assert_allclose(gl[:3, 2], [-1.0, 0.0, 0.0], atol=1e-12)  # looks along -z
    with pytest.raises(ShapeError, match="parallel"):
        look_at(np.zeros(3), np.array([0.0, 0.0, -1.0]))


# --- back-projection on hand-made depth images -----------------------------------------------


def test_back_projection_of_a_hand_made_image():
    # A camera 2 m above the floor looking straight down, image up = +y in the world.
    k = CameraIntrinsics(width=3, height=2, fx=100.0, fy=50.0, cx=1.0, cy=0.5)
    T = look_at(np.array([0.0, 0.0, 2.0]), np.zeros(3), up=np.array([0.0, 1.0, 0.0]))
    depth = np.array([[2.0, 2.0, 0.0], [np.nan, 2.0, 1.0]])
    points, index = back_project(depth, k, T)
    np.testing.assert_array_equal(index, [0, 1, 4, 5])
    # pixel (u, v) -> camera ((u - cx) z / fx, (v - cy) z / fy, z); camera x = world x,
    # camera y (image down) = world -y, camera z = world -z
    expected = np.array([
        [(0 - 1.0) * 2 / 100, -(0 - 0.5) * 2 / 50, 0.0],
        [0.0, -(0 - 0.5) * 2 / 50, 0.0],
        [0.0, -(1 - 0.5) * 2 / 50, 0.0],
        [(2 - 1.0) * 1 / 100, -(1 - 0.5) * 1 / 50, 1.0],
    ])  # fmt: skip
    np.testing.assert_allclose(points, expected, atol=1e-12)


def test_back_projection_of_a_tilted_plane_lands_on_the_plane():
    k = CameraIntrinsics.from_fovy(np.deg2rad(50.0), 40, 30)
    T = look_at(np.array([0.3, -1.0, 1.4]), np.array([0.5, 0.0, 0.0]))
    n, c = np.array([0.1, 0.2, 1.0]) / np.linalg.norm([0.1, 0.2, 1.0]), 0.05  # n . p = c
    u, v = np.meshgrid(np.arange(40), np.arange(30))
    rays_cam = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, float)], -1)
    rays_world = rays_cam @ T[:3, :3].T
    depth = (c - n @ T[:3, 3]) / (rays_world @ n)  # z-depth: the ray has unit camera z
    points, index = back_project(depth, k, T)
    assert len(points) == depth.size and np.array_equal(index, np.arange(depth.size))
    np.testing.assert_allclose(points @ n, c, atol=1e-12)


def test_back_projection_checks_the_image_size():
    k = CameraIntrinsics.from_fovy(1.0, 4, 3)
    with pytest.raises(ShapeError, match=r"\(3, 4\)"):
        back_project(np.ones((4, 3)), k, np.eye(4))
    points, index = back_project(np.zeros((3, 4)), k, np.eye(4))
    assert points.shape == (0, 3) and index.shape == (0,)


# --- sensor model -----------------------------------------------------------------------------


def test_noise_sigma_follows_the_kinect_fit():
    model = DepthNoiseModel()
    z = np.array([0.4, 1.0, 2.0, 4.0])
    np.testing.assert_allclose(model.sigma_m(z), 0.0012 + 0.0019 * (z - 0.4) ** 2)
    with pytest.raises(ConfigError, match="dropout"):
        DepthNoiseModel(dropout=1.5)


@pytest.mark.parametrize("depth_m", [0.8, 2.5, 4.0])
def test_noise_std_dropouts_and_range_on_a_flat_image(depth_m):
    model = DepthNoiseModel(dropout=0.05)
    clean = np.full((300, 400), depth_m)
    clean[:10] = 0.0  # no return
    clean[10:20] = 5.0  # beyond the range
    clean[20:30] = 0.2  # too close
    noisy = apply_depth_noise(clean, model, np.random.default_rng(0))
    n_valid = clean.size - 30 * 400
    assert noisy.n_in_range == n_valid and noisy.n_out_of_range == 30 * 400
    assert not noisy.depth_m[:30].any()
    assert noisy.n_dropped / n_valid == pytest.approx(0.05, abs=4 * np.sqrt(0.05 * 0.95 / n_valid))
    kept = noisy.depth_m[30:][noisy.depth_m[30:] > 0]
    assert len(kept) == n_valid - noisy.n_dropped
    assert kept.std() == pytest.approx(float(model.sigma_m(depth_m)), rel=0.02)
    assert kept.mean() == pytest.approx(depth_m, abs=4 * float(model.sigma_m(depth_m)) / 300)


def test_voxel_downsample_keeps_the_point_nearest_each_voxel_centroid():
    pts = np.array([[0.01, 0.01, 0.01], [0.02, 0.02, 0.02], [0.09, 0.09, 0.09], [0.15, 0.0, 0.0]])
    # voxel [0, 0.1)^3 holds three points with centroid 0.04: the nearest is the second
    np.testing.assert_array_equal(voxel_downsample(pts, 0.1), [1, 3])
    rng = np.random.default_rng(0)
    cloud = rng.uniform(0.0, 1.0, (20_000, 3))
    keep = voxel_downsample(cloud, 0.1)
    assert len(keep) == 1000  # every voxel of a dense cube is occupied once
    assert len(np.unique(np.floor(cloud[keep] / 0.1), axis=0)) == 1000
    assert voxel_downsample(np.zeros((0, 3)), 0.1).shape == (0,)
    with pytest.raises(ConfigError, match="positive"):
        voxel_downsample(cloud, 0.0)


def test_cameras_ring_the_room_at_eye_height_looking_at_its_centre():
    config = ScanConfig(n_views=6)
    obstacle = np.array([[[2.5, 0.0, 0.0], [4.0, 0.62, 0.9]]])
    poses = place_cameras((4.0, 3.0, 2.5), obstacle, config, np.random.default_rng(3))
    assert poses.shape == (6, 4, 4)
    eyes = poses[:, :3, 3]
    assert np.all(np.abs(eyes[:, 2] - 1.5) <= 0.1 + 1e-12)
    assert np.all((eyes[:, :2] > 0) & (eyes[:, :2] < [4.0, 3.0]))
    pad = config.obstacle_clearance_m
    assert not np.any(np.all((eyes >= obstacle[0, 0] - pad) & (eyes <= obstacle[0, 1] + pad), 1))
    to_centre = np.array([2.0, 1.5]) - eyes[:, :2]
    axis_xy = poses[:, :2, 2]
    cos = np.sum(axis_xy * to_centre, 1) / np.linalg.norm(axis_xy, axis=1)
    np.testing.assert_allclose(cos / np.linalg.norm(to_centre, axis=1), 1.0, atol=1e-9)


def test_fusing_hand_made_views_counts_pixels_and_points():
    config = ScanConfig(n_views=2, width=20, height=10, noise=NO_NOISE, voxel_m=None)
    poses = np.stack([look_at([0.0, 0.0, 2.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])] * 2)
    depths = np.full((2, 10, 20), 2.0)
    depths[1, :5] = 100.0  # far plane: nothing seen
    scan = fuse_views(depths, poses, config, np.random.default_rng(0))
    assert scan.stats["n_points"] == 300 and scan.stats["n_out_of_range"] == 100
    np.testing.assert_array_equal(np.bincount(scan.view_index), [200, 100])
    np.testing.assert_allclose(scan.points_world[:, 2], 0.0, atol=1e-12)


# --- rendered scans of a generated kitchen ------------------------------------------------------

SCAN_SIZE = (320, 240)
N_VIEWS = 4


@pytest.fixture(scope="module")
def rendered():
    """A seed-0 kitchen, its cameras and clean depth images (rendered once for the module)."""
    from afford_sim.scenes.mjcf import scene_to_mjcf
    from afford_sim.scenes.rooms.annotations import annotations_to_dict
    from afford_sim.scenes.rooms.generate import generate_scene

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MUJOCO_GL", "egl")
        try:
            import mujoco  # noqa: F401
        except Exception as err:
            pytest.skip(f"rendering unavailable: mujoco does not import with MUJOCO_GL=egl ({err})")
        scene = generate_scene("kitchen", np.random.default_rng(0))
        obstacles = obstacles_from_annotations(annotations_to_dict(scene))
        config = ScanConfig(n_views=N_VIEWS, width=SCAN_SIZE[0], height=SCAN_SIZE[1])
        poses = place_cameras(scene.room_size_m, obstacles, config, np.random.default_rng(1))
        try:
            depths = render_depth(scene_to_mjcf(scene), poses, config.intrinsics)
        except DependencyNotInstalled as err:
            pytest.skip(f"rendering unavailable (needs EGL: libegl1 libegl-mesa0 ...): {err}")
    return scene, config, poses, depths


def _over(support, points, band_m, margin_m=0.05):
    """Points within ``band_m`` of a support's height, ``margin_m`` inside its region."""
    ok = np.abs(points[:, 2] - support.height_m) < band_m
    for dx, dy in ((0, 0), (margin_m, 0), (-margin_m, 0), (0, margin_m), (0, -margin_m)):
        ok &= support.contains_xy(points[:, :2] + np.array([dx, dy]))
    return ok


def _floor_points(scene, points):
    """Points over the free floor, 5 cm from walls and furniture footprints."""
    return _over(scene.annotations.support("floor/free"), points, 0.15)


@pytest.mark.render
def test_clean_render_back_projects_onto_the_mesh(rendered):
    scene, _, poses, depths = rendered
    clean = fuse_views(depths, poses, ScanConfig(width=SCAN_SIZE[0], height=SCAN_SIZE[1],
                                                 n_views=N_VIEWS, noise=NO_NOISE, voxel_m=None))
    pts = clean.points_world
    on_floor = _floor_points(scene, pts)
    assert on_floor.sum() > 10_000
    assert np.abs(pts[on_floor, 2]).max() < 2e-4
    for s in scene.annotations.supports:
        if s.kind in ("counter", "table"):
            over = _over(s, pts, 0.005, margin_m=0.03)
            assert over.sum() > 100, s.name
            assert np.abs(pts[over, 2] - s.height_m).max() < 2e-4, s.name
    w, d, h = scene.room_size_m
    assert np.all(pts >= [-0.1 - 1e-3, -0.1 - 1e-3, -0.1 - 1e-3])
    assert np.all(pts <= [w + 0.1 + 1e-3, d + 0.1 + 1e-3, h + 1e-3])


def _coverage(scene, tree, kinds, spacing=0.05):
    targets = []
    for s in scene.annotations.supports:
        if s.kind not in kinds:
            continue
        lo, hi = s.polygon_xy.min(axis=0), s.polygon_xy.max(axis=0)
        xs, ys = np.meshgrid(np.arange(lo[0], hi[0], spacing), np.arange(lo[1], hi[1], spacing))
        grid = np.stack([xs.ravel(), ys.ravel()], 1)
        grid = grid[s.contains_xy(grid)]
        targets.append(np.column_stack([grid, np.full(len(grid), s.height_m)]))
    targets = np.concatenate(targets)
    dist, _ = tree.query(targets, distance_upper_bound=0.01)
    return float(np.mean(dist <= 0.01))


@pytest.mark.render
def test_coverage_of_floor_and_tables_grows_with_the_views(rendered):
    scene, config, poses, depths = rendered
    rng = np.random.default_rng(2)
    one = fuse_views(depths[:1], poses[:1], ScanConfig(n_views=1, width=SCAN_SIZE[0],
                                                       height=SCAN_SIZE[1]), rng)
    all_views = fuse_views(depths, poses, config, rng)
    kinds = ("floor", "table", "counter")
    c1 = _coverage(scene, cKDTree(one.points_world), kinds)
    c4 = _coverage(scene, cKDTree(all_views.points_world), kinds)
    # measured for this kitchen at 320 x 240: 0.23 with one view, 0.58 with four
    assert 0.1 < c1 < 0.5
    assert 0.45 < c4 < 0.95
    assert c4 > c1 + 0.2


@pytest.mark.render
def test_residuals_grow_with_distance_and_match_the_noise_model(rendered):
    scene, _, poses, depths = rendered
    model = DepthNoiseModel()
    config = ScanConfig(n_views=N_VIEWS, width=SCAN_SIZE[0], height=SCAN_SIZE[1], noise=model,
                        voxel_m=None)
    scan = fuse_views(depths, poses, config, np.random.default_rng(4))
    pts, owner = scan.points_world, scan.view_index
    # floor points (the mesh there is the plane z = 0): residual = z
    on_floor = _floor_points(scene, pts)
    p, eye = pts[on_floor], poses[owner[on_floor], :3, 3]
    axis = poses[owner[on_floor], :3, 2]
    ray = p - eye
    depth = np.einsum("ij,ij->i", ray, axis)  # z-depth of the noisy point
    # a depth error e moves the point by e * ray / depth; its z part is the residual
    depth_true = depth * (eye[:, 2] / (eye[:, 2] - p[:, 2]))
    sigma_z = model.sigma_m(depth_true) * np.abs(ray[:, 2] / depth)
    standardised = p[:, 2] / sigma_z
    assert len(p) > 10_000
    assert np.std(standardised) == pytest.approx(1.0, rel=0.3)
    bins = np.quantile(depth_true, [0.0, 0.25, 0.5, 0.75, 1.0])
    medians = []
    for lo, hi in itertools.pairwise(bins):
        inside = (depth_true >= lo) & (depth_true <= hi)
        assert np.std(standardised[inside]) == pytest.approx(1.0, rel=0.3)
        medians.append(np.median(np.abs(p[inside, 2])))
    # the distance to the floor grows with depth (3.4 mm at 2 m to 5.5 mm beyond 3 m here),
    # less than sigma(z) does because far floor points are seen at grazing angles
    assert np.all(np.diff(medians) > 0)
    assert medians[-1] > 1.3 * medians[0]


@pytest.mark.render
def test_dropout_fraction_matches_the_configuration(rendered):
    _, _, poses, depths = rendered
    kw = {"n_views": N_VIEWS, "width": SCAN_SIZE[0], "height": SCAN_SIZE[1], "voxel_m": None}
    full = fuse_views(depths, poses, ScanConfig(noise=DepthNoiseModel(dropout=0.0), **kw),
                      np.random.default_rng(5))
    holey = fuse_views(depths, poses, ScanConfig(noise=DepthNoiseModel(dropout=0.05), **kw),
                       np.random.default_rng(5))
    st = holey.stats
    assert st["n_dropped"] / st["n_in_range"] == pytest.approx(0.05, abs=0.003)
    assert 1 - st["n_points"] / full.stats["n_points"] == pytest.approx(0.05, abs=0.003)
    assert full.stats["n_in_range"] == st["n_in_range"]
    # no point comes from beyond the working range
    for k, view in enumerate(holey.views):
        z = view.noisy.depth_m[view.noisy.depth_m > 0]
        assert z.max() < DepthNoiseModel().max_range_m + 0.1, k


@pytest.mark.render
def test_cli_scan_writes_a_binary_ply(tmp_path, monkeypatch, capsys):
    from afford_sim.cli import main
    from afford_sim.io import read_geometry

    monkeypatch.setenv("MUJOCO_GL", "egl")
    room = tmp_path / "room"
    assert main(["scene", "generate", "--kind", "living", "--seed", "1", "--out", str(room)]) == 0
    out = tmp_path / "scan.ply"
    args = ["scene", "scan", str(room), "--views", "2", "--seed", "3", "-o", str(out),
            "--width", "160", "--height", "120", "--voxel", "0.01"]  # fmt: skip
    code = main(args)
    if code == 2 and "OpenGL" in capsys.readouterr().err:
        pytest.skip("rendering unavailable")
    assert code == 0
    assert out.read_bytes().startswith(b"ply\nformat binary_little_endian")
    cloud = read_geometry(out)
    assert 1000 < len(cloud) <= 2 * 160 * 120
    assert main(args) == 2  # refuses to overwrite without --force


@pytest.mark.render
def test_cli_scan_normals_face_the_cameras(tmp_path, monkeypatch, capsys):
    from afford_sim.cli import main
    from afford_sim.io import read_geometry

    monkeypatch.setenv("MUJOCO_GL", "egl")
    room = tmp_path / "room"
    assert main(["scene", "generate", "--kind", "office", "--seed", "2", "--out", str(room)]) == 0
    out = tmp_path / "scan.ply"
    code = main(["scene", "scan", str(room), "--views", "2", "--seed", "3", "-o", str(out),
                 "--width", "160", "--height", "120", "--normals"])  # fmt: skip
    if code == 2 and "OpenGL" in capsys.readouterr().err:
        pytest.skip("rendering unavailable")
    assert code == 0
    cloud = read_geometry(out)
    assert cloud.normals is not None
    assert np.allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-5)
    floor = cloud.points[:, 2] < 0.003  # the floor is seen from above: normals point up
    assert floor.sum() > 100 and np.median(cloud.normals[floor, 2]) > 0.95
