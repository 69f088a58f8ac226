"""The release protocol a robot would use, and the stability conditions, in MuJoCo and PyBullet.

A pose that starts inside a scanned surface is lifted out (and the lift recorded), as is one a
few millimetres into a closed solid (a scan's noise); a pose deeper inside a closed solid stays
"penetrating"; the settled pose is judged in the support plane and
in rotation; an object is stable only when slow, carried and balanced on its support.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from afford_sim.errors import ConfigError
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms.assembly import box_vertices
from afford_sim.validation import ValidationConfig, validate_pose
from afford_sim.validation.criteria import (
    Stability,
    footprint_distance,
    footprint_origins,
    stability_failure,
    unsupported_fraction,
)
from afford_sim.validation.protocol import settled_error
from afford_sim.validation.scan_check import ScanChecker
from afford_sim.validation.scan_patch import ScanPatchConfig

pytest.importorskip("mujoco")

ENGINES = ["mujoco", pytest.param("bullet", marks=pytest.mark.skipif(
    __import__("importlib").util.find_spec("pybullet") is None, reason="pybullet not installed"))]
TABLE_TOP = 0.75
TABLE = {"floor/0": box_vertices([-2.0, -2.0, -0.1], [2.0, 2.0, 0.0]),
         "table_0/0": box_vertices([-0.5, -0.5, 0.7], [0.5, 0.5, TABLE_TOP])}  # fmt: skip
BOX = box_mesh([-0.04, -0.04, 0.0], [0.04, 0.04, 0.1])


def _noisy_floor(noise_m: float, seed: int = 0) -> np.ndarray:
    """A scanned floor at z = 0: 60k points over 60 x 60 cm with Gaussian depth noise."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.3, 0.3, (60_000, 2))
    return np.c_[xy, rng.normal(0.0, noise_m, len(xy))]


@pytest.fixture(scope="module")
def bumpy() -> np.ndarray:
    return _noisy_floor(0.004)


def _validate(engine: str, pieces: dict, T: np.ndarray, **kw: object):  # type: ignore[no-untyped-def]
    if engine == "bullet":
        from afford_sim.validation.bullet import validate_pose_bullet

        return validate_pose_bullet(pieces, BOX, T, "Place", **kw)  # type: ignore[arg-type]
    return validate_pose(pieces, BOX, T, "Place", **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("engine", ENGINES)
def test_box_on_a_bumpy_scan_is_stable_after_a_small_lift(
    engine: str, bumpy: np.ndarray
) -> None:
    # The predicted base lies on the mean surface, so the box starts inside the bumps (the
    # patch is not smoothed here: its cells keep their +-2 mm of noise).
    raw = ScanPatchConfig(smooth_cells=0)
    with ScanChecker(bumpy, BOX, patch_config=raw, engine=engine) as checker:
        result = checker.check(make_pose(None, np.zeros(3)), "Place")
    assert result.stable, result.reason
    assert 0.0 < result.release_lift_m < 0.01  # a few millimetres of noise, not centimetres
    assert result.to_dict()["release_lift_m"] == pytest.approx(result.release_lift_m)
    assert result.support == "scene" and result.contacts[0].startswith("scene/")
    assert result.final_speed_m_s < ValidationConfig().max_final_speed_m_s
    assert result.footprint_distance_m < 1e-3
    assert 0.8 <= result.support_force_ratio <= 1.25


@pytest.mark.parametrize("engine", ENGINES)
def test_sunk_into_a_scan_is_lifted_out_within_the_bound(engine: str) -> None:
    flat = _noisy_floor(0.0005)
    with ScanChecker(flat, BOX, engine=engine) as checker:
        sunk = checker.check(make_pose(None, np.array([0.0, 0.0, -0.02])), "Place")
        deep = checker.check(make_pose(None, np.array([0.0, 0.0, -0.05])), "Place")
    assert sunk.stable, sunk.reason
    assert sunk.release_lift_m == pytest.approx(0.02, abs=0.002)
    assert sunk.max_penetration_m == pytest.approx(0.02, abs=0.002)
    assert sunk.translation_m < 0.002  # the 2 cm it rose is no error
    assert deep.verdict == "penetrating" and "does not free it" in deep.reason
    assert deep.release_lift_m == pytest.approx(ValidationConfig().max_release_lift_m)
    assert deep.settle_time_s == 0.0


@pytest.mark.parametrize("engine", ENGINES)
def test_box_4mm_into_a_closed_table_is_lifted_out_and_stable(engine: str) -> None:
    """A pose a scan's noise puts 4 mm into the true table top: lifted out, then stable; 8 mm
    deep is beyond max_solid_lift_m (6 mm) and stays penetrating."""
    result = _validate(engine, TABLE, make_pose(None, np.array([0.1, 0.0, TABLE_TOP - 0.004])))
    assert result.verdict == "stable", result.reason
    assert 0.003 <= result.release_lift_m <= ValidationConfig().max_solid_lift_m
    assert result.max_penetration_m == pytest.approx(0.004, abs=5e-4)
    deep = _validate(engine, TABLE, make_pose(None, np.array([0.1, 0.0, TABLE_TOP - 0.008])))
    assert deep.verdict == "penetrating" and "closed solid" in deep.reason


@pytest.mark.parametrize("engine", ENGINES)
def test_box_2cm_inside_a_closed_solid_is_penetrating(engine: str) -> None:
    result = _validate(engine, TABLE, make_pose(None, np.array([0.0, 0.0, TABLE_TOP - 0.02])))
    assert result.verdict == "penetrating" and "closed solid" in result.reason
    assert result.release_lift_m == 0.0 and result.settle_time_s == 0.0
    assert result.max_penetration_m == pytest.approx(0.02, abs=5e-4)


@pytest.mark.parametrize("engine", ENGINES)
def test_box_5cm_above_a_scan_falls_and_is_unstable(engine: str, bumpy: np.ndarray) -> None:
    with ScanChecker(bumpy, BOX, engine=engine) as checker:
        result = checker.check(make_pose(None, np.array([0.0, 0.0, 0.05])), "Place")
    assert result.verdict == "unstable" and "settled" in result.reason
    assert result.release_lift_m == 0.0
    # the drop beyond the 1.5 cm a scan's noise may explain (max_settle_drop_m)
    assert result.translation_m == pytest.approx(0.05 - 0.015, abs=0.006)


@pytest.mark.parametrize("engine", ENGINES)
def test_stability_conditions_are_measured_on_a_table(engine: str) -> None:
    # the box's side 3 mm inside the table's edge (within support_inset_m of flush)
    result = _validate(engine, TABLE, make_pose(None, np.array([0.457, 0.0, TABLE_TOP])))
    assert result.stable, result.reason
    assert result.support_force_ratio == pytest.approx(1.0, abs=0.02)
    assert result.footprint_distance_m < 1e-6  # centre of mass over the table's contacts
    assert result.final_speed_m_s < 1e-3
    assert result.unsupported_fraction == 0.0
    assert result.to_dict()["unsupported_fraction"] == 0.0


@pytest.mark.parametrize("engine", ENGINES)
def test_a_box_over_the_table_edge_rests_but_is_not_placed(engine: str) -> None:
    """Centre of mass 2 cm inside the edge, 2 cm of the 8 cm box over it: at rest and balanced
    (no earlier condition fails), but a quarter of its footprint has no support under it."""
    result = _validate(engine, TABLE, make_pose(None, np.array([0.48, 0.0, TABLE_TOP])))
    assert result.verdict == "unstable"
    assert "overhangs its support" in result.reason
    assert result.footprint_distance_m < 1e-6 and result.final_speed_m_s < 1e-3
    # 2 cm of 8, less the 2 mm inset: between an eighth and a third of the rays miss
    assert 0.12 < result.unsupported_fraction < 0.34


@pytest.mark.parametrize("engine", ENGINES)
def test_a_box_across_two_tables_of_one_height_is_carried_by_both(engine: str) -> None:
    """The seam under the box's middle: the inferred support (the table under its lowest
    points) carries half of it, the other table the rest; both count."""
    pieces = {"floor/0": TABLE["floor/0"],
              "table_0/0": box_vertices([-0.5, -0.5, 0.7], [0.0, 0.5, TABLE_TOP]),
              "table_1/0": box_vertices([0.0, -0.5, 0.7], [0.5, 0.5, TABLE_TOP])}  # fmt: skip
    result = _validate(engine, pieces, make_pose(None, np.array([0.01, 0.0, TABLE_TOP])))
    assert result.stable, result.reason
    assert result.support_force_ratio == pytest.approx(1.0, abs=0.05)
    assert set(result.contacts) == {"table_0/0", "table_1/0"}


@pytest.mark.parametrize("engine", ENGINES)
def test_a_box_over_a_scanned_table_edge_is_not_placed(engine: str) -> None:
    # a table top ending at x = 0, and the floor seen beyond its edge (an unseen region
    # within ScanPatchConfig.fill_distance_m of the top would be filled at its height)
    rng = np.random.default_rng(3)
    xy = rng.uniform([-0.3, -0.3], [0.0, 0.3], (40_000, 2))
    floor = rng.uniform([0.0, -0.3], [0.3, 0.3], (40_000, 2))
    scan = np.r_[np.c_[xy, rng.normal(0.75, 0.001, len(xy))], np.c_[floor, np.zeros(len(xy))]]
    with ScanChecker(scan, BOX, engine=engine) as checker:
        inside = checker.check(make_pose(None, np.array([-0.1, 0.0, 0.75])), "Place")
        over = checker.check(make_pose(None, np.array([-0.02, 0.0, 0.75])), "Place")
    assert inside.stable, inside.reason
    assert inside.unsupported_fraction == 0.0
    assert not over.stable and "overhangs" in over.reason, over.reason


def test_footprint_origins_cover_the_footprint_inside_its_outline() -> None:
    config = ValidationConfig(support_sample_step_m=0.02, support_inset_m=0.005,
                              max_support_gap_m=0.01)  # fmt: skip
    box = box_mesh([0.1, -0.04, 0.3], [0.18, 0.04, 0.4]).vertices
    origins = footprint_origins(box, config)
    assert np.allclose(origins[:, 2], 0.3 + 0.01)
    # 4 sides of 8 cm at 2 cm: 16 outline points; a 4 x 4 grid at 1, 3, 5, 7 cm inside
    assert len(origins) == 32
    x, y = origins[:, 0] - 0.14, origins[:, 1]
    assert np.all(np.abs(x) < 0.04) and np.all(np.abs(y) < 0.04)
    corner = np.hypot(0.04, 0.04) - 0.005  # a corner moved 5 mm towards the centre
    assert np.hypot(x, y).max() == pytest.approx(corner)
    assert unsupported_fraction(np.array([0.0, 0.015, 0.021, np.inf]), config) == 0.5
    assert unsupported_fraction(np.zeros(0), config) == 0.0


def test_a_tight_speed_limit_fails_a_held_pose() -> None:
    config = ValidationConfig(max_final_speed_m_s=0.0, settle_qvel_tol_lin_m_s=1e-3)
    result = validate_pose(TABLE, BOX, make_pose(None, np.array([0.0, 0.0, TABLE_TOP])),
                           "Place", config)  # fmt: skip
    if result.final_speed_m_s > 0.0:  # MuJoCo may come to an exact standstill
        assert result.verdict == "unstable" and "still moving" in result.reason


def test_stability_failure_names_each_condition() -> None:
    config = ValidationConfig()
    assert stability_failure(Stability(0.001, 1.0, 0.0), config) == ""
    assert "still moving" in stability_failure(Stability(0.01, 1.0, 0.0), config)
    assert "not carried" in stability_failure(Stability(0.0, 0.3, 0.0), config)
    assert "outside the footprint" in stability_failure(Stability(0.0, 1.0, 0.02), config)
    assert "still moving" in stability_failure(Stability(float("nan"), 1.0, 0.0), config)


def test_footprint_distance_against_hand_computed_values() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]])
    assert footprint_distance(np.array([0.5, 0.5]), square) == 0.0
    assert footprint_distance(np.array([1.0, 0.5]), square) == 0.0  # on an edge
    assert footprint_distance(np.array([1.3, 0.5]), square) == pytest.approx(0.3)
    assert footprint_distance(np.array([2.0, 2.0]), square) == pytest.approx(math.sqrt(2.0))
    line = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]])  # a hook's line of contacts
    assert footprint_distance(np.array([0.5, 0.2]), line) == pytest.approx(0.2)
    assert footprint_distance(np.array([0.5, 0.0]), line) == 0.0
    assert footprint_distance(np.array([3.0, 4.0]), np.zeros((1, 2))) == pytest.approx(5.0)
    assert math.isinf(footprint_distance(np.zeros(2), np.zeros((0, 2))))


def test_settled_error_ignores_the_rise_of_the_lift_only() -> None:
    T = make_pose(None, np.array([0.0, 0.0, 1.0]))
    risen = make_pose(None, np.array([0.003, 0.004, 1.01]))
    assert settled_error(T, risen, 0.02) == pytest.approx((0.005, 0.0))
    assert settled_error(T, risen, 0.0)[0] == pytest.approx(math.sqrt(0.005**2 + 0.01**2))
    dropped = make_pose(None, np.array([0.0, 0.0, 0.95]))
    assert settled_error(T, dropped, 0.02)[0] == pytest.approx(0.05)
    # ending up to drop_m lower is no error, lower still is (by the excess)
    assert settled_error(T, dropped, 0.02, drop_m=0.015)[0] == pytest.approx(0.035)
    assert settled_error(T, make_pose(None, np.array([0.0, 0.0, 0.99])), 0.0, 0.015)[0] == 0.0


def test_release_settings_are_checked() -> None:
    with pytest.raises(ConfigError, match="max_release_lift_m"):
        ValidationConfig(max_release_lift_m=-0.01)
    with pytest.raises(ConfigError, match="support_force_ratio_range"):
        ValidationConfig(support_force_ratio_range=(1.2, 0.8))


def test_a_hanging_object_may_lean_on_the_wall_behind_its_hook() -> None:
    from afford_sim.validation.criteria import ContactForce, measure_stability

    weight = 1.0 * 9.81
    # carried at the hook (z = 1.6, y = -0.06) and pushed off the wall (y = 0) lower down; the
    # centre of mass 2 cm farther out than the hook, 10 cm below it: a saucepan against a wall
    hook = ContactForce("wall_hook/3", np.array([0.0, -0.06, 1.6]), np.array([0.0, 0.3, weight]))
    wall = ContactForce("wall_hook/0", np.array([0.0, 0.0, 1.45]), np.array([0.0, -0.3, 0.0]))
    com = np.array([0.0, -0.08, 1.5])
    hanging = measure_stability([hook, wall], com, 1.0, 0.0, "wall_hook", True, hanging=True)
    assert hanging.footprint_distance_m == 0.0
    standing = measure_stability([hook, wall], com, 1.0, 0.0, "wall_hook", True)
    assert standing.footprint_distance_m == pytest.approx(0.02)
    # balanced on top of the hook (centre of mass above the contact): judged like standing
    above = measure_stability([hook], com + np.array([0, 0, 0.2]), 1.0, 0.0, "wall_hook", True,
                              hanging=True)  # fmt: skip
    assert above.footprint_distance_m == pytest.approx(0.02)


def _noisy_scan(seed: int, tilt_deg: float = 0.0) -> np.ndarray:
    """A 60 x 60 cm scanned floor with 2 mm depth noise, tilted about y by ``tilt_deg``."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.3, 0.3, (60_000, 2))
    z = xy[:, 0] * math.tan(math.radians(tilt_deg)) + rng.normal(0.0, 0.002, len(xy))
    return np.c_[xy, z]


@pytest.mark.parametrize("engine", ENGINES)
def test_a_football_holds_on_a_scan_tilted_a_third_of_a_degree(engine: str) -> None:
    """A polyhedral ball cannot roll over its facets on a 0.3 deg slope. Without MuJoCo's
    no-slip solver on the patch (ScanPatchConfig.noslip_iterations = 0) it crept 8 deg in the
    hold, at rest by its speed yet turning; PyBullet held it."""
    from afford_sim.scenes import build_object, object_spec

    ball = build_object("football")
    with ScanChecker(_noisy_scan(0, 0.3), ball, engine=engine,
                     density_kg_m3=object_spec("football").density_kg_m3) as checker:  # fmt: skip
        result = checker.check(make_pose(None, np.zeros(3)), "Place")
    assert result.stable, result.reason
    assert math.degrees(result.hold_rotation_rad) < 0.1


@pytest.mark.parametrize("engine", ENGINES)
def test_a_banana_comes_to_rest_on_a_noisy_scan(engine: str) -> None:
    """PyBullet reports a resting body's velocity before its position correction: a banana at
    rest kept 'moving' and never came to rest (2 of these 4 poses, before speeds were measured
    from the pose)."""
    from afford_sim.geometry.rotations import yaw_matrix
    from afford_sim.scenes import build_object, object_spec

    banana = build_object("banana")
    with ScanChecker(_noisy_scan(1), banana, engine=engine,
                     density_kg_m3=object_spec("banana").density_kg_m3) as checker:  # fmt: skip
        results = [checker.check(make_pose(yaw_matrix(k * 0.7), np.array([0.05 * k - 0.1, 0, 0])),
                                 "Place") for k in range(4)]  # fmt: skip
    assert all(r.stable for r in results), [r.reason for r in results]


@pytest.mark.skipif(__import__("importlib").util.find_spec("pybullet") is None,
                    reason="pybullet not installed")  # fmt: skip
def test_bullet_speeds_are_measured_from_the_motion() -> None:
    """A box released 5 cm above a table: over its first 10 steps of 2 ms it moves on average
    at g dt (n + 1) / 2 = 0.108 m/s (Bullet's semi-implicit Euler: the step's velocity first,
    then the position); at rest on the table at 0."""
    from afford_sim.validation.bullet import _BulletEngine
    from afford_sim.validation.bullet_scene import build_bullet_scene

    with build_bullet_scene(TABLE, BOX, ValidationConfig()) as scene:
        scene.p.setPhysicsEngineParameter(fixedTimeStep=0.002, physicsClientId=scene.client)
        engine = _BulletEngine(scene)
        engine.set_pose(make_pose(None, np.array([0.0, 0.0, TABLE_TOP + 0.05])))
        assert engine.velocities() == (0.0, 0.0)
        engine.step(10)
        lin, ang = engine.velocities()
        assert lin == pytest.approx(9.81 * 0.002 * 11 / 2, rel=0.01) and ang < 1e-6
        engine.step(1000)  # falls, lands, rests
        engine.step(50)
        assert engine.velocities()[0] < 1e-4 and engine.velocities()[1] < 1e-3


def test_support_plane_from_contacts_by_hand() -> None:
    from afford_sim.validation.criteria import support_plane

    t = math.tan(math.radians(10.0))
    corners = np.array([[x, y, 0.5 - t * x] for x in (-0.05, 0.05) for y in (-0.05, 0.05)])
    assert support_plane(corners) == pytest.approx((-t, 0.0, 0.5), abs=1e-12)
    line = corners[[0, 3]]  # two contacts, along the diagonal
    a, b, c = support_plane(line)
    assert a * 0.05 + b * 0.05 + c == pytest.approx(0.5 - t * 0.05, abs=1e-12)
    assert a * -0.05 + b * -0.05 + c == pytest.approx(0.5 + t * 0.05, abs=1e-12)
    assert support_plane(corners[:1]) == (0.0, 0.0, corners[0, 2])
    wall = np.array([[0.0, y, z] for y in (0.0, 0.1) for z in (0.0, 0.1)])
    assert support_plane(wall)[:2] == pytest.approx((0.0, 0.0), abs=1e-12)  # no tilt from a wall
    assert math.isnan(support_plane(np.zeros((0, 3)))[2])
