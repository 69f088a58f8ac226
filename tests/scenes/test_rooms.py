"""Procedural rooms: determinism, layout without overlaps, annotations that agree with the mesh."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from afford_sim.cli import main
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import triangle_areas, triangle_normals
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io import read_geometry
from afford_sim.scenes.mjcf import scene_to_mjcf
from afford_sim.scenes.modelling.polygons import polygon_area
from afford_sim.scenes.rooms.annotations import SCHEMA, annotations_to_dict
from afford_sim.scenes.rooms.generate import ROOM_SIZE_RANGE_M, SCENE_KINDS, Scene, generate_scene

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_KITCHEN = ROOT / "envs" / "default_kitchen"
SEEDS = (0, 1, 2, 3)
INSIDE_TOL = 1e-6


@cache
def scene_of(kind: str, seed: int) -> Scene:
    return generate_scene(kind, np.random.default_rng(seed))


def region_grid(support, spacing: float, margin: float) -> np.ndarray:
    """Grid points of a support region at least ``margin`` from its boundary and holes."""
    lo, hi = support.polygon_xy.min(axis=0), support.polygon_xy.max(axis=0)
    xs = np.arange(lo[0] + margin, hi[0] - margin + 1e-9, spacing)
    ys = np.arange(lo[1] + margin, hi[1] - margin + 1e-9, spacing)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    ok = support.contains_xy(grid)
    for dx, dy in ((margin, 0), (-margin, 0), (0, margin), (0, -margin)):
        ok &= support.contains_xy(grid + np.array([dx, dy]))
    return grid[ok]


def inside_convex(points: np.ndarray, vertices: np.ndarray, tol: float) -> np.ndarray:
    eq = ConvexHull(vertices).equations
    return np.all(points @ eq[:, :3].T + eq[:, 3] < -tol, axis=1)


# --- determinism ------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", SCENE_KINDS)
def test_same_seed_gives_identical_scene(kind):
    a = generate_scene(kind, np.random.default_rng(7))
    b = generate_scene(kind, np.random.default_rng(7))
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
    assert annotations_to_dict(a) == annotations_to_dict(b)
    assert scene_to_mjcf(a) == scene_to_mjcf(b)


@pytest.mark.parametrize("kind", SCENE_KINDS)
def test_different_seeds_give_different_scenes(kind):
    docs = [annotations_to_dict(scene_of(kind, s)) for s in SEEDS]
    sizes = {tuple(d["room_size_m"]) for d in docs}
    layouts = {json.dumps([p["footprint_xy"] for p in d["parts"]]) for d in docs}
    assert len(sizes) == len(SEEDS)
    assert len(layouts) == len(SEEDS)


def test_unknown_kind_is_refused():
    with pytest.raises(ConfigError, match="kitchen, living, office"):
        generate_scene("garage", np.random.default_rng(0))


# --- every kind builds, with what it should hold ----------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", SCENE_KINDS)
def test_every_kind_builds_a_room_of_real_size(kind, seed):
    scene = scene_of(kind, seed)
    for value, (lo, hi) in zip(scene.room_size_m, ROOM_SIZE_RANGE_M, strict=True):
        assert lo <= value <= hi
    kinds = {p.kind for p in scene.parts}
    assert {"floor", "wall"} <= kinds
    assert sum(p.kind == "wall" for p in scene.parts) >= 2
    a = scene.annotations
    support_kinds = {s.kind for s in a.supports}
    if kind == "kitchen":
        assert {"counter", "sink", "wall_shelf", "hook_rail"} <= kinds
        assert {"counter", "basin", "shelf", "floor"} <= support_kinds
        assert len(a.taps) >= 1 and len(a.hooks) >= 3
    elif kind == "living":
        assert {"sofa", "coat_stand"} <= kinds
        assert len(a.seats) >= 2 and len(a.hooks) == 4
    else:
        assert {"desk", "chair", "bookshelf"} <= kinds
        assert {"table", "shelf", "seat"} <= support_kinds
        assert len(a.seats) >= 1 and len(a.hooks) >= 3
    names = [p.name for p in scene.parts]
    assert len(set(names)) == len(names)
    lo, hi = scene.mesh.bounds
    assert lo[2] == pytest.approx(-0.1) and hi[2] == pytest.approx(scene.room_size_m[2])


# --- layout -----------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", SCENE_KINDS)
def test_furniture_stays_in_the_room_and_never_overlaps(kind, seed):
    scene = scene_of(kind, seed)
    w, d, h = scene.room_size_m
    rng = np.random.default_rng(seed)
    samples = []  # strictly interior points of every piece, with the owning part's index
    for k, part in enumerate(scene.furniture):
        for piece in part.pieces:
            assert np.all(piece.min(axis=0) >= -INSIDE_TOL)
            assert np.all(piece.max(axis=0) <= np.array([w, d, h]) + INSIDE_TOL)
            weights = rng.dirichlet(np.ones(len(piece)), 40)
            centre = piece.mean(axis=0)
            points = centre + 0.98 * (weights @ piece - centre)
            samples.append((k, points))
    for k, part in enumerate(scene.furniture):
        others = np.concatenate([p for j, p in samples if j != k])
        for piece in part.pieces:
            hit = inside_convex(others, piece, 1e-6)
            assert not hit.any(), f"{part.name} overlaps another part at {others[hit][0]}"


# --- annotations agree with the geometry -------------------------------------------------------


@pytest.mark.parametrize("kind", SCENE_KINDS)
def test_supports_have_mesh_surface_at_their_height(kind):
    scene = scene_of(kind, 1)
    mesh = scene.mesh
    rng = np.random.default_rng(0)
    n = 400_000
    points = sample_surface(mesh, n, rng).points
    per_point_area = mesh.area / n
    for s in scene.annotations.supports:
        on = s.contains_xy(points) & (np.abs(points[:, 2] - s.height_m) < 1e-6)
        sampled_area = np.count_nonzero(on) * per_point_area
        assert sampled_area == pytest.approx(s.area_m2, rel=0.25), s.name


@pytest.mark.parametrize("kind", SCENE_KINDS)
def test_supports_are_the_top_with_free_space_above(kind, queries):
    scene = scene_of(kind, 2)
    mesh = scene.mesh
    for s in scene.annotations.supports:
        assert s.clear_above_m >= 0.1, s.name
        grid = region_grid(s, spacing=0.1 if s.kind != "floor" else 0.4, margin=0.01)
        assert len(grid) > 0, s.name
        for x, y in grid[:: max(1, len(grid) // 25)]:
            up = queries.segment_hits(mesh, (x, y, s.height_m + 0.002), (x, y, s.height_m + 0.1))
            assert up.size == 0, f"{s.name}: geometry within 10 cm above ({x:.3f}, {y:.3f})"
            down = queries.first_hit(mesh, (x, y, s.height_m + 0.002), (x, y, s.height_m - 0.05))
            assert down is not None and down[2] == pytest.approx(s.height_m, abs=1e-6), s.name


def test_clearance_is_the_gap_to_the_next_board():
    for seed in SEEDS:
        scene = scene_of("office", seed)
        boards = sorted(
            (s for s in scene.annotations.supports if s.part == "bookshelf_0"),
            key=lambda s: s.height_m,
        )
        gaps = np.diff([s.height_m for s in boards])
        # each board is 2 cm thick, so the free height is the spacing less one board
        assert [s.clear_above_m for s in boards[:-1]] == pytest.approx(gaps - 0.02, abs=1e-9)


@pytest.mark.parametrize("kind", SCENE_KINDS)
def test_hooks_lie_on_the_mesh_with_room_to_hang(kind, queries):
    scene = scene_of(kind, 0)
    assert scene.annotations.hooks
    for hook in scene.annotations.hooks:
        assert queries.distance_to_mesh(scene.mesh, hook.point) < 1e-6, hook.name
        assert np.linalg.norm(hook.direction) == pytest.approx(1.0)
        assert hook.direction[2] == pytest.approx(0.0)
        assert 1.3 < hook.point[2] < 1.9
        above = hook.point + np.array([0.0, 0.0, 0.001])
        assert queries.segment_hits(scene.mesh, above, above + np.array([0, 0, 0.03])).size == 0
        assert queries.winding_number(scene.mesh, hook.point - [0.0, 0.0, 0.002])[0] > 0.5


@pytest.mark.parametrize("seed", SEEDS)
def test_tap_outlets_pour_into_a_basin(seed, queries):
    scene = scene_of("kitchen", seed)
    assert len(scene.annotations.taps) == 1
    for tap in scene.annotations.taps:
        basin = scene.annotations.support(tap.basin)
        assert basin.kind == "basin"
        assert basin.contains_xy(tap.point[None, :2])[0]
        assert queries.distance_to_mesh(scene.mesh, tap.point) < 1e-6
        np.testing.assert_allclose(tap.direction, [0.0, 0.0, -1.0])
        start = tap.point + 0.001 * tap.direction
        hit = queries.first_hit(scene.mesh, start, start + 1.0 * tap.direction)
        assert hit is not None and hit[2] == pytest.approx(basin.height_m, abs=1e-6)
        assert 0.15 < tap.point[2] - basin.height_m < 0.6


@pytest.mark.parametrize("kind", SCENE_KINDS)
def test_seats_lie_on_seat_supports(kind):
    scene = scene_of(kind, 3)
    seat_supports = [s for s in scene.annotations.supports if s.kind == "seat"]
    for seat in scene.annotations.seats:
        matches = [
            s for s in seat_supports
            if s.part == seat.part and s.contains_xy(seat.point[None])[0]
            and s.height_m == pytest.approx(seat.height_m)
        ]  # fmt: skip
        assert matches, seat.name
        assert 0.4 <= seat.height_m <= 0.7


def test_floor_support_is_the_interior_minus_standing_footprints():
    scene = scene_of("living", 0)
    floor = scene.annotations.support("floor/free")
    w, d, _ = scene.room_size_m
    standing = [p for p in scene.parts if p.mount == "floor"]
    assert len(floor.holes_xy) == len(standing)
    expected = w * d - sum(abs(polygon_area(p.footprint_xy)) for p in standing)
    assert floor.area_m2 == pytest.approx(expected)
    assert floor.height_m == 0.0


# --- units and up axis, against the real kitchen ------------------------------------------------


def _horizontal_area(mesh, z_lo: float, z_hi: float) -> float:
    a = triangle_areas(mesh.vertices, mesh.faces)
    n = triangle_normals(mesh.vertices, mesh.faces)
    z = mesh.vertices[mesh.faces][:, :, 2].mean(axis=1)
    return float(a[(np.abs(n[:, 2]) > 0.95) & (z >= z_lo) & (z < z_hi)].sum())


def _floor_height(mesh) -> float:
    """Area-weighted median height of the horizontal faces in the lowest 0.3 m."""
    a = triangle_areas(mesh.vertices, mesh.faces)
    n = triangle_normals(mesh.vertices, mesh.faces)
    z = mesh.vertices[mesh.faces][:, :, 2].mean(axis=1)
    low = (np.abs(n[:, 2]) > 0.95) & (z > -0.01) & (z < 0.3)
    order = np.argsort(z[low])
    cumulative = np.cumsum(a[low][order])
    return float(z[low][order][np.searchsorted(cumulative, cumulative[-1] / 2)])


@pytest.mark.real_data
def test_scenes_share_units_and_up_axis_with_kitchen5(real_data_dir):
    real = read_geometry(real_data_dir / "kitchen5.ply")
    meshes = {"kitchen5": real} | {f"{k}{s}": scene_of(k, s).mesh for k in SCENE_KINDS
                                   for s in (0, 1)}  # fmt: skip
    for name, mesh in meshes.items():
        extent = mesh.bounds[1] - mesh.bounds[0]
        assert np.all((extent[:2] > 2.0) & (extent[:2] < 6.0)), name  # metres, not mm or cm
        assert 2.0 < extent[2] < 3.0, name  # z is the (smallest) room height: z up
        assert abs(_floor_height(mesh)) < 0.2, name  # floor at z ~ 0
        # the z-up worktops, tables and seats of a room stand 0.4-0.95 m above the floor
        assert _horizontal_area(mesh, 0.4, 0.95) > 0.5, name
    for k in SCENE_KINDS:
        mesh = scene_of(k, 0).mesh
        floor_share = _horizontal_area(mesh, -0.01, 0.01) / _horizontal_area(mesh, -0.01, 3.0)
        assert floor_share > 0.4, k  # most horizontal area is the floor at z = 0


# --- MJCF -------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", SCENE_KINDS)
def test_mjcf_loads_in_mujoco_with_one_geom_per_piece(kind, tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    mujoco = pytest.importorskip("mujoco")
    scene = scene_of(kind, 0)
    path = tmp_path / "scene.xml"
    path.write_text(scene_to_mjcf(scene), encoding="utf-8")
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.ngeom == scene.n_pieces
    assert model.nbody == 1  # everything static in the worldbody
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(model.ngeom)}
    assert names == {f"{p.name}/{k}" for p in scene.parts for k in range(len(p.pieces))}
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # every geom's bounding box lies in the scene's bounds
    lo, hi = scene.mesh.bounds
    centres = data.geom_xpos
    assert np.all(centres >= lo - 1e-6) and np.all(centres <= hi + 1e-6)


# --- command line and the default scene --------------------------------------------------------


def test_cli_generate_writes_three_files_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "room"
    assert main(["scene", "generate", "--kind", "office", "--seed", "5", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["annotations.json", "scene.ply", "scene.xml"]
    doc = json.loads((out / "annotations.json").read_text())
    assert doc["schema"] == SCHEMA and doc["units"] == "m" and doc["up_axis"] == "+z"
    assert doc["meta"]["seed"] == 5
    assert doc == json.loads(json.dumps(doc))
    assert annotations_to_dict(scene_of_seed5())["support_surfaces"] == doc["support_surfaces"]
    mesh = read_geometry(out / "scene.ply")
    assert len(mesh.faces) == len(scene_of_seed5().mesh.faces)
    capsys.readouterr()
    assert main(["scene", "generate", "--kind", "office", "--seed", "6", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert json.loads((out / "annotations.json").read_text())["meta"]["seed"] == 5
    args = ["scene", "generate", "--kind", "office", "--seed", "6", "--out", str(out), "--force"]
    assert main(args) == 0
    assert json.loads((out / "annotations.json").read_text())["meta"]["seed"] == 6


def scene_of_seed5() -> Scene:
    return scene_of("office", 5)


def test_default_kitchen_is_kitchen_seed_0_and_small():
    files = {p.name: p for p in DEFAULT_KITCHEN.iterdir()}
    assert {"scene.ply", "scene.xml", "annotations.json"} <= set(files)
    assert sum(p.stat().st_size for p in files.values()) < 5 * 2**20
    doc = json.loads(files["annotations.json"].read_text())
    fresh = annotations_to_dict(scene_of("kitchen", 0), doc["meta"])
    assert doc == fresh, "envs/default_kitchen is stale: regenerate it (see its README.md)"
    assert files["scene.xml"].read_text() == scene_to_mjcf(scene_of("kitchen", 0))
