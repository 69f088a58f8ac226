"""Scans that collide like the scan: height-field patches in MuJoCo, convex pieces in PyBullet."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.transforms import make_pose
from afford_sim.validation.hfield import build_scan_physics
from afford_sim.validation.scan_check import ScanChecker
from afford_sim.validation.scan_patch import ScanPatchConfig, fit_height_patch

mujoco = pytest.importorskip("mujoco")

HAS_BULLET = importlib.util.find_spec("pybullet") is not None
ENGINES = ["mujoco", pytest.param("bullet", marks=pytest.mark.skipif(
    not HAS_BULLET, reason="pybullet not installed"))]  # fmt: skip
BOX = box_mesh([-0.04, -0.04, 0.0], [0.04, 0.04, 0.1])
BOOK = box_mesh([-0.1175, -0.0775, 0.0], [0.1175, 0.0775, 0.032])
TOP = 0.75


@pytest.fixture(scope="module")
def table_scan() -> np.ndarray:
    """A scanned table top (z = 0.75, its edge at x = 0.3) above a floor seen at z = 0."""
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.6, 0.6, (150_000, 2))
    z = np.where(xy[:, 0] < 0.3, TOP, 0.0) + rng.normal(0.0, 0.001, len(xy))
    return np.c_[xy, z]


def test_mujoco_heights_follow_the_patch(table_scan: np.ndarray) -> None:
    scan = build_scan_physics(BOX)
    patch = fit_height_patch(table_scan, np.array([0.25, 0.02]), scan.n_samples, TOP, TOP + 0.1,
                             scan.span_m, ScanPatchConfig())  # fmt: skip
    scan.load_patch(patch)
    model, data = scan.physics.model, scan.physics.data
    mujoco.mj_resetData(model, data)
    data.qpos[2] = 10.0  # the object out of the way
    mujoco.mj_forward(model, data)
    geom = np.zeros(1, dtype=np.int32)
    rng = np.random.default_rng(0)
    for _ in range(20):  # cell centres, away from the samples' shared edges
        r, c = rng.integers(0, patch.n - 1, 2)
        x, y = patch.origin_xy + patch.cell_m * (np.array([c, r]) + 0.3)
        d = mujoco.mj_ray(model, data, np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1,
                          -1, geom)  # fmt: skip
        h = patch.heights
        corners = [h[r, c], h[r + 1, c + 1], h[r, c + 1]]  # the cell's lower-right triangle
        assert min(corners) - 1e-6 <= 5.0 - d <= max(corners) + 1e-6, (r, c)


def test_a_patch_of_another_size_is_refused() -> None:
    scan = build_scan_physics(BOX)
    patch = fit_height_patch(np.zeros((0, 3)), np.zeros(2), scan.n_samples + 5, 0.0, 0.1,
                             scan.span_m, ScanPatchConfig())  # fmt: skip
    with pytest.raises(ConfigError, match="load_patch"):
        scan.load_patch(patch)


def test_tiles_keep_every_contact_of_a_book_on_a_flat_scan() -> None:
    # One 30 x 30 field gives a flat book more than MuJoCo's 50 contacts per geom pair: it
    # tips. Tiles of 5 x 5 cells (50 prisms) hold it.
    rng = np.random.default_rng(2)
    flat = np.c_[rng.uniform(-0.35, 0.35, (30_000, 2)), np.zeros(30_000)]
    T = make_pose(yaw_matrix(0.3), np.zeros(3))
    with ScanChecker(flat, BOOK) as tiled:
        assert tiled.check(T, "Place").stable
    one_field = ScanPatchConfig(tile_cells=30)
    with ScanChecker(flat, BOOK, patch_config=one_field) as single:
        assert not single.check(T, "Place").stable


CASES = {
    "on the table": (make_pose(yaw_matrix(0.4), np.array([0.0, 0.1, TOP])), "stable"),
    "in the air": (make_pose(None, np.array([0.0, 0.0, TOP + 0.05])), "unstable"),
    # a detector's pose a sensor's noise above the surface drops 1 cm: still a placement
    "1 cm above, as a noisy scan puts it": (make_pose(None, np.array([0.0, 0.0, TOP + 0.01])),
                                            "stable"),
    "3 cm in the air": (make_pose(None, np.array([0.0, 0.0, TOP + 0.03])), "unstable"),
    "over the edge": (make_pose(None, np.array([0.33, 0.0, TOP])), "unstable"),
    "sunk 5 cm": (make_pose(None, np.array([0.0, 0.0, TOP - 0.05])), "penetrating"),
}


@pytest.mark.parametrize("engine", ENGINES)
def test_engines_agree_on_a_scanned_table(engine: str, table_scan: np.ndarray) -> None:
    with ScanChecker(table_scan, BOX, engine=engine) as checker:
        for name, (T, expected) in CASES.items():
            result = checker.check(T, "Place")
            assert result.verdict == expected, (name, result.reason)


def test_hang_is_not_checkable_and_fill_needs_a_source(table_scan: np.ndarray) -> None:
    with ScanChecker(table_scan, BOX) as checker:
        T = make_pose(None, np.array([0.0, 0.0, TOP]))
        hang = checker.check(T, "Hang")
        assert hang.verdict == "not_checkable" and "overhangs" in hang.reason
        assert checker.check(T, "Fill").verdict == "not_checkable"
        tap = np.array([0.0, 0.0, TOP + 0.4])
        assert checker.check(T, "Fill", sources_world=tap).stable


def test_unknown_engine_raises_config_error(table_scan: np.ndarray) -> None:
    with pytest.raises(ConfigError, match="engine"):
        ScanChecker(table_scan, BOX, engine="havok")


@pytest.mark.slow
@pytest.mark.real_data
@pytest.mark.parametrize("engine", ENGINES)
def test_boxes_dropped_on_a_real_table_capture_hold(engine: str, real_data_dir) -> None:  # type: ignore[no-untyped-def]
    from afford_sim.geometry.gravity import estimate_up, rotation_to_z_up
    from afford_sim.io import read_geometry

    path = real_data_dir / "sensor" / "learn3.pcd"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    points = read_geometry(path).points  # camera frame, NaN pixels dropped
    up = estimate_up(points, rng=np.random.default_rng(0)).up
    points = points @ rotation_to_z_up(up)[:3, :3].T
    table = np.median(points[:, 2])  # most of the capture is the table top
    free = points[np.abs(points[:, 2] - table) < 0.01]
    centre = np.median(free[:, :2], axis=0)
    with ScanChecker(points, BOX, engine=engine) as checker:
        for dx in (-0.05, 0.0, 0.05, 0.1):
            xy = centre + np.array([dx, 0.0])
            near = free[np.linalg.norm(free[:, :2] - xy, axis=1) < 0.06]
            T = make_pose(yaw_matrix(dx), np.r_[xy, np.median(near[:, 2])])
            result = checker.check(T, "Place")
            if dx < 0.0:
                # 5 cm to the left, 2 of the footprint's 5 cell columns were never seen (the
                # sensor's shadow beside a tall object, wider than the 3 cm the patch fills):
                # an unseen region is not assumed to carry the box
                assert result.verdict == "unstable" and "overhangs" in result.reason
                continue
            assert result.stable, result.reason
            assert result.release_lift_m < 0.01


def _arrays(model: object) -> dict[str, np.ndarray]:
    names = ("body_mass", "body_inertia", "body_ipos", "geom_size", "geom_pos", "geom_quat",
             "mesh_vert", "mesh_vertadr", "hfield_size", "geom_friction",
             "opt.timestep")  # fmt: skip
    out = {}
    for name in names:
        obj = model
        for part in name.split("."):
            obj = getattr(obj, part)
        out[name] = np.array(obj)
    return out


def test_a_cached_model_is_the_compiled_one(tmp_path, monkeypatch, table_scan) -> None:
    # The second build of an object loads the first one's model (no compile at all) and checks
    # every pose exactly as the freshly compiled model does.
    import afford_sim.validation.hfield as hfield

    first = build_scan_physics(BOOK, cache_dir=tmp_path)
    assert sorted(p.suffix for p in (tmp_path / hfield.MODEL_CACHE).iterdir()) == [".mjb", ".npy"]

    def no_compile(*args: object, **kwargs: object) -> None:
        raise AssertionError("compiled although the model is cached")

    monkeypatch.setattr(hfield, "_compile", no_compile)
    second = build_scan_physics(BOOK, cache_dir=tmp_path)
    a, b = _arrays(first.physics.model), _arrays(second.physics.model)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    np.testing.assert_array_equal(first.physics.points_object, second.physics.points_object)
    assert second.physics.mass_kg == first.physics.mass_kg
    monkeypatch.undo()
    T = make_pose(yaw_matrix(0.3), np.array([0.0, 0.1, TOP]))
    verdicts = []
    for _ in range(2):  # cold, then warm: the same numbers to the last bit
        with ScanChecker(table_scan, BOOK, cache_dir=tmp_path / "run") as checker:
            verdicts.append(checker.check(T, "Place"))
    assert verdicts[0].verdict == "stable"
    assert verdicts[0] == verdicts[1]


def test_a_changed_setting_or_a_torn_file_compiles_afresh(tmp_path) -> None:
    import afford_sim.validation.hfield as hfield
    from afford_sim.validation import ValidationConfig

    build_scan_physics(BOX, cache_dir=tmp_path)
    folder = tmp_path / hfield.MODEL_CACHE
    build_scan_physics(BOX, ValidationConfig(friction=(0.5, 0.005, 0.0001)), cache_dir=tmp_path)
    assert len(list(folder.glob("*.mjb"))) == 2  # another key: another model
    build_scan_physics(BOX, density_kg_m3=2400.0, cache_dir=tmp_path)
    assert len(list(folder.glob("*.mjb"))) == 3
    for path in folder.glob("*.mjb"):
        path.write_bytes(b"torn")
    scan = build_scan_physics(BOX, cache_dir=tmp_path)  # read fails: compiled and rewritten
    assert scan.physics.model.ngeom > 1
    assert sum(p.stat().st_size > 1000 for p in folder.glob("*.mjb")) == 1  # its own, rewritten


def test_a_cache_that_cannot_be_written_still_builds(tmp_path, monkeypatch) -> None:
    import afford_sim.io.atomic as atomic
    import afford_sim.validation.hfield as hfield

    def refuse(path: object) -> None:
        raise OSError(30, "Read-only file system")

    build_scan_physics(BOX, cache_dir=tmp_path)  # the collision pieces cached
    for path in (tmp_path / hfield.MODEL_CACHE).iterdir():
        path.unlink()
    monkeypatch.setattr(atomic, "atomic_open", refuse)
    scan = build_scan_physics(BOX, cache_dir=tmp_path)
    assert scan.physics.model.ngeom > 1
    assert not list((tmp_path / hfield.MODEL_CACHE).glob("*.mjb"))


def test_an_arena_overflow_is_checked_again_on_a_bigger_arena(tmp_path, monkeypatch) -> None:
    # A 1 MiB arena cannot hold a book's contacts on a flat scan: the check overflows, and the
    # checker runs the same pose again on 4, then 16 MiB instead of reporting "invalid".
    import afford_sim.validation.mujoco_scene as mujoco_scene
    import afford_sim.validation.scan_check as scan_check

    rng = np.random.default_rng(2)
    flat = np.c_[rng.uniform(-0.35, 0.35, (30_000, 2)), np.zeros(30_000)]
    T = make_pose(yaw_matrix(0.3), np.zeros(3))
    monkeypatch.setattr(mujoco_scene, "MAX_MEMORY_MB", 1)  # no retry: what the overflow gives
    monkeypatch.setattr(scan_check, "MEMORY_MB", 1)
    with ScanChecker(flat, BOOK, cache_dir=tmp_path) as small:
        overflowed = small.check(T, "Place")
    assert overflowed.verdict == "invalid" and "overflowed" in overflowed.reason
    monkeypatch.setattr(mujoco_scene, "MAX_MEMORY_MB", 64)
    with ScanChecker(flat, BOOK, cache_dir=tmp_path) as growing:
        again = growing.check(T, "Place")
        assert growing._memory_mb > 1
    assert again.verdict == "stable", again.reason
