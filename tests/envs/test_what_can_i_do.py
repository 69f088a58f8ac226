"""The gymnasium env AffordSim/WhatCanIDoHere-v0: API, determinism, asks, commits, registration.

Every env here is small (256 points, 20k points/m^2, the one-piece convex book), so each test
stays well under 2 s; the physics facts are checked on points whose place in the room is known
from the generated scene's own geometry.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from afford_sim.descriptors.multi_detection import score_multi
from afford_sim.envs import ENV_IDS, WHAT_CAN_I_DO_HERE_ID, register_envs
from afford_sim.envs._local_surface import BallSampler
from afford_sim.envs.what_can_i_do import WhatCanIDoHereEnv
from afford_sim.errors import ConfigError, DependencyNotInstalled, InputFileError
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.primitives import box_mesh
from afford_sim.scenes.rooms.generate import SCENE_KINDS

SMALL: dict[str, object] = {
    "kind": "office", "affordances": ["Place-book"], "n_points": 256, "n_crop": 64,
    "surface_density_m2": 20_000.0, "max_steps": 8,
}  # fmt: skip
"""A fast env: the smallest room kind, one convex object (no CoACD), few and sparse points."""


def small_env(**overrides: object) -> WhatCanIDoHereEnv:
    return WhatCanIDoHereEnv(**{**SMALL, **overrides})  # type: ignore[arg-type]


def floor_point_index(env: WhatCanIDoHereEnv, clearance_m: float = 0.35) -> int:
    """An observed point on the free floor with ``clearance_m`` of free floor all around it."""
    assert env.scene is not None and env.scene.annotations is not None
    free = env.scene.annotations.support("floor/free")
    pts = env.scene.points[: env.settings.n_points]
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = clearance_m * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    for i in np.flatnonzero(np.abs(pts[:, 2]) < 1e-9):
        if free.contains_xy(pts[i, :2][None])[0] and free.contains_xy(pts[i, :2] + ring).all():
            return int(i)
    raise AssertionError("no observed point on the free floor")


def wall_point_index(env: WhatCanIDoHereEnv) -> int:
    """An observed point on the inner face of the left wall (x = 0), 1-2 m up."""
    assert env.scene is not None
    pts = env.scene.points[: env.settings.n_points]
    hits = np.flatnonzero((np.abs(pts[:, 0]) < 1e-9) & (pts[:, 2] > 1.0) & (pts[:, 2] < 2.0))
    assert len(hits), "no observed point on the left wall"
    return int(hits[0])


@pytest.mark.parametrize(
    ("centre", "label"), [((1.0, 1.0, 0.0), "mid-top"), ((2.0, 1.0, 0.0), "on the top edge")]
)
def test_ball_sampler_draws_the_surface_inside_the_ball_at_the_density(centre, label):
    # A 2 x 2 x 0.1 m slab, top at z = 0; a 0.1 m ball holds pi r^2 of surface at mid-top (the
    # bottom is just out of reach) and two half discs (top and side) on the top edge.
    sampler = BallSampler.from_mesh(box_mesh((0.0, 0.0, -0.1), (2.0, 2.0, 0.0)))
    c, r, density = np.array(centre), 0.1, 50_000.0
    pts = sampler.sample(c, r, density, np.random.default_rng(0))
    expected = density * np.pi * r**2  # 1571 points
    assert abs(len(pts) - expected) < 4 * np.sqrt(expected), label
    assert np.linalg.norm(pts - c, axis=1).max() <= r
    on_top = np.abs(pts[:, 2]) < 1e-12
    on_side = np.abs(pts[:, 0] - 2.0) < 1e-12
    assert (on_top | on_side).all()
    if label == "mid-top":
        assert on_top.all()
        inner = np.linalg.norm(pts - c, axis=1) < r / 2  # a quarter of the disc's area
        assert abs(inner.mean() - 0.25) < 0.04
    else:
        assert abs(on_side.mean() - 0.5) < 0.05
    np.testing.assert_array_equal(pts, sampler.sample(c, r, density, np.random.default_rng(0)))
    assert len(sampler.sample(np.array([1.0, 1.0, 0.5]), r, density, np.random.default_rng(0))) == 0


def test_check_env_passes_without_a_warning():
    env = small_env()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)  # rendering: see the render-marked test
    assert [str(w.message) for w in caught] == []
    env.close()


def test_seeded_reset_gives_the_same_room_and_points():
    env = small_env()
    a, info_a = env.reset(seed=7)
    b, info_b = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    assert info_a == info_b == {"scene": "office"}
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["points"], c["points"])
    assert env.observation_space.contains(a) and env.observation_space.contains(c)


def test_room_kind_is_drawn_from_the_seed_when_not_fixed():
    env = small_env(kind=None)
    kinds = [env.reset(seed=s)[1]["scene"] for s in range(6)]
    assert set(kinds) <= set(SCENE_KINDS) and len(set(kinds)) > 1
    assert kinds == [env.reset(seed=s)[1]["scene"] for s in range(6)]


def test_an_ask_returns_the_scores_of_score_multi_and_the_crop_around_the_point():
    env = small_env(affordances=["Place-book", "Fill-cup"])
    obs, _ = env.reset(seed=0)
    assert not obs["crop_mask"].any() and not obs["scores"].any()
    i = floor_point_index(env)
    obs, reward, terminated, truncated, info = env.step(np.array([i, 0, 1, 3]))
    assert env.scene is not None
    point = env.scene.points[i]
    near = env.neighbourhood(i)
    np.testing.assert_array_equal(near, env.neighbourhood(i))  # the same cloud every time
    expected = score_multi(SceneIndex(near), point[None], env.descriptor, env.detection_config)[0]
    assert obs["scores"].shape == (2, 8)
    np.testing.assert_allclose(obs["scores"], expected, rtol=0, atol=1e-6)
    assert obs["scores"].max() > 0.1  # a floor point scores something for Place-book
    assert reward == pytest.approx(-0.01) and not terminated and not truncated
    assert info["mode"] == "ask" and info["point"] == point.tolist()
    np.testing.assert_allclose(obs["last_point"], point, atol=1e-6)
    r = env.descriptor.crop_radius_m
    n = int(obs["crop_mask"].sum())
    assert n == min(len(near), env.settings.n_crop) and obs["crop_mask"][:n].all()
    assert np.linalg.norm(obs["crop"][:n], axis=1).max() <= r + 1e-6
    assert not obs["crop"][n:].any()
    assert obs["commits_left"][0] == 3 and obs["steps_left"][0] == 7


def test_a_book_committed_on_free_floor_is_stable_and_one_in_a_wall_is_not():
    env = small_env()
    obs, _ = env.reset(seed=0)
    floor, wall = floor_point_index(env), wall_point_index(env)
    np.testing.assert_allclose(obs["normals"][floor], [0, 0, 1], atol=1e-6)  # faces up
    np.testing.assert_allclose(obs["normals"][wall], [1, 0, 0], atol=1e-6)  # into the room
    obs, reward, terminated, _, info = env.step(np.array([floor, 1, 0, 0]))
    assert info["verdict"]["verdict"] == "stable", info["verdict"]
    assert reward == 1.0 and not terminated and obs["commits_left"][0] == 2
    T = np.array(info["T_world_object"])
    assert T.shape == (4, 4) and np.allclose(T[:3, 3], env.scene.points[floor], atol=0.05)
    assert not obs["scores"].any()  # a commit is not an ask
    obs, reward, terminated, _, info = env.step(np.array([wall, 1, 0, 2]))
    assert info["verdict"]["verdict"] != "stable" and reward == -0.5
    assert obs["commits_left"][0] == 1 and not terminated


def test_the_episode_terminates_on_the_commit_budget_and_truncates_on_the_step_limit():
    env = small_env(commit_budget=2, reward_failed=-2.0)
    env.reset(seed=1)
    wall = wall_point_index(env)
    assert env.step(np.array([wall, 1, 0, 0]))[1:4] == (-2.0, False, False)
    assert env.step(np.array([wall, 1, 0, 4]))[2] is True
    with pytest.raises(ConfigError, match="episode has ended"):
        env.step(np.array([wall, 0, 0, 0]))
    env = small_env(max_steps=3)
    env.reset(seed=1)
    ends = [env.step(np.array([k, 0, 0, 0]))[2:4] for k in range(3)]
    assert ends == [(False, False), (False, False), (False, True)]


@pytest.mark.parametrize(
    "action", [[256, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 8], [-1, 0, 0, 0], [0, 0, 0]]
)
def test_an_action_outside_the_space_raises_naming_it(action):
    env = small_env()
    env.reset(seed=0)
    space = r"MultiDiscrete\(\[256   2   1   8\]\)"
    with pytest.raises(ConfigError, match=r"action: expected .*" + space):
        env.step(np.array(action))


def test_stepping_before_reset_raises():
    with pytest.raises(ConfigError, match="call reset"):
        small_env().step(np.array([0, 0, 0, 0]))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"affordances": ["Place-unicorn"]}, "build-descriptors --only Place-unicorn"),
        ({"affordances": ["Sit-stool"]}, "Kind one of"),
        ({"affordances": ["Place-book", "Place-book"]}, "distinct"),
        ({"library_dir": "/nonexistent/library"}, "library_dir: expected a folder"),
        ({"kind": "garage"}, "kind: expected one of"),
        ({"scene_path": "x.ply"}, "at most one"),
        ({"surface_density_m2": 0.0}, "surface_density_m2: expected a finite density"),
        ({"commit_budget": 0}, "commit_budget: expected a positive integer"),
        ({"ask_cost": float("nan")}, "ask_cost: expected a finite number"),
        ({"render_mode": "human"}, "render_mode: expected None or one of"),
    ],
)
def test_bad_arguments_raise_config_errors(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        small_env(**kwargs)


def _floor_scan(tmp_path: Path) -> Path:
    """A scanned 2 x 2 m floor slab (top and sides, with the scanner's normals) as a cloud file."""
    from afford_sim.geometry import PointCloud
    from afford_sim.geometry.mesh import triangle_normals
    from afford_sim.geometry.sampling import sample_surface
    from afford_sim.io import write_points

    slab = box_mesh((0.0, 0.0, -0.1), (2.0, 2.0, 0.0))
    sample = sample_surface(slab, 60_000, np.random.default_rng(0))
    normals = triangle_normals(slab.vertices, slab.faces)[sample.face_index]
    seen = sample.points[:, 2] > -0.099  # a scan does not see the underside
    path = tmp_path / "scan.ply"
    write_points(path, PointCloud(sample.points[seen], normals[seen]))
    return path


def test_a_point_cloud_scan_is_a_scene(tmp_path: Path):
    path = _floor_scan(tmp_path)
    env = small_env(kind=None, scene_path=str(path))
    obs, info = env.reset(seed=0)
    assert info == {"scene": str(path)} and obs["points"].shape == (256, 3)
    top = np.flatnonzero((obs["points"][:, 2] > -1e-3)
                         & (np.abs(obs["points"][:, :2] - 1.0).max(axis=1) < 0.5))  # fmt: skip
    assert np.allclose(obs["normals"][top], [0, 0, 1], atol=1e-6)  # the file's normals
    near = env.neighbourhood(int(top[0]))  # the scan's own points, not resampled
    assert len(near) > 100 and np.all(np.linalg.norm(near - obs["points"][top[0]], axis=1)
                                      <= env.descriptor.crop_radius_m + 1e-9)  # fmt: skip
    obs = env.step(np.array([top[0], 0, 0, 0]))[0]
    expected = score_multi(SceneIndex(near), obs["points"][top[0]][None].astype(np.float64),
                           env.descriptor, env.detection_config)[0]  # fmt: skip
    np.testing.assert_allclose(obs["scores"], expected, atol=1e-6)
    assert obs["scores"].max() > 0.1
    with pytest.raises(InputFileError, match="no such file"):
        small_env(kind=None, scene_path=str(tmp_path / "missing.ply"))


@pytest.mark.slow
def test_a_commit_on_a_point_cloud_scan_is_checked_on_its_reconstruction(tmp_path: Path):
    pytest.importorskip("open3d")
    env = small_env(kind=None, scene_path=str(_floor_scan(tmp_path)))
    obs = env.reset(seed=0)[0]
    top = np.flatnonzero((obs["points"][:, 2] > -1e-3)
                         & (np.abs(obs["points"][:, :2] - 1.0).max(axis=1) < 0.5))  # fmt: skip
    _, reward, _, _, info = env.step(np.array([top[0], 1, 0, 0]))
    assert reward == 1.0, info["verdict"]


def test_a_mesh_file_scene_commits_on_its_top(tmp_path: Path):
    from afford_sim.io import write_mesh

    path = tmp_path / "slab.ply"
    write_mesh(path, box_mesh((0.0, 0.0, -0.1), (2.0, 2.0, 0.0)))  # convex: one piece, no CoACD
    env = small_env(kind=None, scene_path=str(path))
    info = env.reset(seed=0)[1]
    assert info == {"scene": str(path)}
    pts = env.scene.points[:256] if env.scene else None
    assert pts is not None
    top = np.flatnonzero((pts[:, 2] > -1e-9) & (np.abs(pts[:, :2] - 1.0).max(axis=1) < 0.6))
    side = np.flatnonzero((pts[:, 2] < -0.01) & (pts[:, 2] > -0.09))
    assert env.step(np.array([top[0], 1, 0, 0]))[1] == 1.0
    assert env.step(np.array([side[0], 1, 0, 0]))[1] == -0.5
    env.reset(seed=0)  # a second episode reuses the compiled model
    assert env.step(np.array([top[0], 1, 0, 0]))[1] == 1.0


def test_a_generated_scene_folder_commits_like_the_room_it_was_written_from(tmp_path: Path):
    from afford_sim.io import write_mesh
    from afford_sim.scenes.mjcf import scene_to_mjcf
    from afford_sim.scenes.rooms.annotations import annotations_to_dict
    from afford_sim.scenes.rooms.generate import generate_scene

    room = generate_scene("office", np.random.default_rng(0))
    write_mesh(tmp_path / "scene.ply", room.mesh)
    (tmp_path / "scene.xml").write_text(scene_to_mjcf(room), encoding="utf-8")
    (tmp_path / "annotations.json").write_text(json.dumps(annotations_to_dict(room)))
    env = small_env(kind=None, scene_path=str(tmp_path))
    env.reset(seed=0)
    assert env.scene is not None
    free = room.annotations.support("floor/free")
    pts = env.scene.points[:256]
    on_floor = [i for i in np.flatnonzero(np.abs(pts[:, 2]) < 1e-9)
                if free.contains_xy(pts[i, :2] + 0.35 * np.array(
                    [[1, 0], [-1, 0], [0, 1], [0, -1], [0, 0]])).all()]  # fmt: skip
    _, reward, _, _, info = env.step(np.array([on_floor[0], 1, 0, 0]))
    assert reward == 1.0, info["verdict"]
    (tmp_path / "scene.xml").unlink()
    with pytest.raises(InputFileError, match=r"scene\.xml: missing"):
        small_env(kind=None, scene_path=str(tmp_path))


def test_make_vec_sync_steps_two_envs():
    envs = gym.make_vec(WHAT_CAN_I_DO_HERE_ID, num_envs=2, vectorization_mode="sync", **SMALL)
    try:
        obs, _ = envs.reset(seed=0)
        assert obs["points"].shape == (2, 256, 3) and obs["scores"].shape == (2, 1, 8)
        assert not np.array_equal(obs["points"][0], obs["points"][1])  # seeds 0 and 1
        envs.action_space.seed(0)
        for _ in range(3):
            obs, reward, terminated, truncated, _ = envs.step(envs.action_space.sample())
            assert reward.shape == (2,) and terminated.shape == truncated.shape == (2,)
            assert envs.observation_space.contains(obs)
    finally:
        envs.close()


def test_registration_is_idempotent_and_kwargs_are_json():
    register_envs()
    register_envs()
    assert WHAT_CAN_I_DO_HERE_ID in ENV_IDS and WHAT_CAN_I_DO_HERE_ID in gym.registry
    spec = gym.spec(WHAT_CAN_I_DO_HERE_ID)
    assert spec.entry_point == "afford_sim.envs.what_can_i_do:WhatCanIDoHereEnv"
    assert spec.max_episode_steps == 32
    env = gym.make(WHAT_CAN_I_DO_HERE_ID, **SMALL)
    assert env.spec is not None and json.loads(json.dumps(env.spec.kwargs)) == SMALL
    remade = env.spec.make()  # a spec rebuilds the same env from its JSON kwargs
    assert remade.unwrapped.settings == env.unwrapped.settings  # type: ignore[attr-defined]
    env.close()
    remade.close()


def _run(code: str) -> dict[str, object]:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout  # fmt: skip
    return json.loads(out.strip().splitlines()[-1])


_SMALL_SRC = repr(SMALL)


def test_make_after_import_afford_sim_envs_loads_mujoco_only_on_a_commit():
    got = _run(
        "import json, sys, numpy as np\n"
        "import afford_sim.envs, gymnasium\n"
        "early = 'mujoco' in sys.modules\n"
        f"env = gymnasium.make('AffordSim/WhatCanIDoHere-v0', **{_SMALL_SRC})\n"
        "after_make = 'mujoco' in sys.modules\n"
        "env.reset(seed=0); env.step(np.array([0, 0, 0, 0]))\n"
        "after_ask = 'mujoco' in sys.modules\n"
        "env.step(np.array([0, 1, 0, 0]))\n"
        "print(json.dumps([early, after_make, after_ask, 'mujoco' in sys.modules]))\n"
    )
    assert got == [False, False, False, True]


def test_make_with_the_module_prefix_in_a_fresh_process():
    got = _run(
        "import json, sys, gymnasium\n"
        f"env = gymnasium.make('afford_sim:AffordSim/WhatCanIDoHere-v0', **{_SMALL_SRC})\n"
        "print(json.dumps([type(env.unwrapped).__name__, 'mujoco' in sys.modules]))\n"
    )
    assert got == ["WhatCanIDoHereEnv", False]


def test_make_when_gymnasium_is_imported_first():
    got = _run(
        "import json, gymnasium, afford_sim\n"
        f"env = gymnasium.make('AffordSim/WhatCanIDoHere-v0', **{_SMALL_SRC})\n"
        "print(json.dumps(env.spec.id))\n"
    )
    assert got == "AffordSim/WhatCanIDoHere-v0"


@pytest.mark.render
def test_rgb_array_render_draws_the_room_and_the_committed_object():
    env = gym.make(WHAT_CAN_I_DO_HERE_ID, render_mode="rgb_array", **SMALL)
    try:
        env.reset(seed=0)
        try:
            before = env.render()
        except DependencyNotInstalled as err:
            pytest.skip(f"rendering unavailable: {err}")
        assert isinstance(before, np.ndarray)
        assert before.shape == (240, 320, 3) and before.dtype == np.uint8
        assert before.std() > 5.0  # not a constant image
        unwrapped = env.unwrapped
        assert isinstance(unwrapped, WhatCanIDoHereEnv)
        env.step(np.array([floor_point_index(unwrapped), 1, 0, 0]))
        after = env.render()
        assert isinstance(after, np.ndarray) and after.shape == before.shape
        assert np.abs(after.astype(int) - before.astype(int)).sum() > 0  # the book appeared
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(unwrapped)  # with the render check (makes an rgb_array env from the spec)
        assert [str(w.message) for w in caught] == []
    finally:
        env.close()
        env.close()


def test_fill_commits_are_judged_under_the_rooms_tap_outlets() -> None:
    """A Fill verdict needs a source above the container; the env hands the physics the room's
    annotated tap outlets (without them every Fill commit would be 'not checkable')."""
    env = WhatCanIDoHereEnv(kind="kitchen", n_points=256, surface_density_m2=20_000.0)
    env.reset(seed=0)
    taps = env.scene.annotations.taps
    assert taps, "a generated kitchen has a sink with a tap"
    np.testing.assert_allclose(env._physics.sources_world, [t.point for t in taps])
    env.close()


SALIENCY = Path(__file__).resolve().parents[2] / "descriptors" / "saliency" / "saliency-1cm.npz"


@pytest.mark.skipif(not SALIENCY.is_file(), reason="shipped saliency descriptor missing")
def test_a_built_descriptor_scores_its_affordances_as_the_whole_file_does():
    from afford_sim.io.project.agglomerated import read_agglomerated

    env = small_env(affordances=["Place-book", "Fill-cup"], descriptor_path=str(SALIENCY))
    assert env.descriptor.names == [("Place", "book"), ("Fill", "cup")]
    assert env.detection_config.threshold == 0.5  # the saliency kind's own threshold
    obs, _ = env.reset(seed=0)
    i = floor_point_index(env)
    obs, *_ = env.step(np.array([i, 0, 0, 0]))
    assert env.scene is not None
    whole = read_agglomerated(SALIENCY)
    ids = [whole.names.index(("Place", "book")), whole.names.index(("Fill", "cup"))]
    expected = score_multi(SceneIndex(env.neighbourhood(i)), env.scene.points[i][None], whole,
                           env.detection_config)[0][ids]  # fmt: skip
    np.testing.assert_allclose(obs["scores"], expected, rtol=0, atol=1e-6)


def test_a_built_descriptor_without_the_affordance_is_refused():
    if not SALIENCY.is_file():
        pytest.skip("shipped saliency descriptor missing")
    with pytest.raises(ConfigError, match="Place-nothing"):
        small_env(affordances=["Place-nothing"], descriptor_path=str(SALIENCY))
    with pytest.raises(ConfigError, match="at most one"):
        small_env(descriptor_path=str(SALIENCY), library_dir="descriptors/library")
