"""Hang that can be judged: thin parts collide like their meshes (issue 11, items 3 and 7).

A torus ring (major radius 4 cm, tube 8 mm) hangs on a horizontal peg of 1 cm radius with 1 mm
of clearance between the ring's inner top and the peg. With CoACD's pieces alone the ring
started "penetrating" by 6.8 mm in MuJoCo and 7.7 mm in PyBullet, because CoACD's hulls of a
thin curved tube stand millimetres proud of it. With pieces refined to 1 mm
(:mod:`afford_sim.validation.tight_pieces`) it must hold in both engines, and fall when the peg
is removed: the physical facts, not the code's output.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.modelling.sections import arc_tube
from afford_sim.scenes.modelling.solids import to_triangle_mesh
from afford_sim.scenes.rooms.assembly import box_vertices, prism_vertices
from afford_sim.validation import ValidationConfig
from afford_sim.validation.engine import CollisionScene, make_engine
from afford_sim.validation.rigid_body import collision_pieces, object_convex_pieces
from afford_sim.validation.tight_pieces import measure_excess_m, refine_pieces

pytest.importorskip("mujoco")

ENGINES = ["mujoco", pytest.param("bullet", marks=pytest.mark.skipif(
    __import__("importlib").util.find_spec("pybullet") is None, reason="pybullet not installed"))]
MAJOR, TUBE, PEG_R, CLEARANCE = 0.04, 0.008, 0.01, 0.001
PEG_Z = 1.5
WALL = {"wall/0": box_vertices([-0.3, 0.0, 1.0], [0.3, 0.05, 2.0])}
# the peg sticks out of the wall along -y, its axis at z = PEG_Z
PEG = {"peg/0": prism_vertices([0.0, 0.0, PEG_Z], [0.0, -0.12, PEG_Z], PEG_R, 32)}
FLOOR = {"floor/0": box_vertices([-1.0, -1.0, -0.1], [1.0, 1.0, 0.0])}


@cache
def ring() -> TriangleMesh:
    """The ring in its object frame: in the xz plane (its hole along y), centred at the origin."""
    return to_triangle_mesh(arc_tube((0.0, 0.0, 0.0), MAJOR, TUBE, plane="xz"))


def _hung() -> np.ndarray:
    # the ring's inner top (z = MAJOR - TUBE above its centre) 1 mm above the peg's top
    z = PEG_Z + PEG_R + CLEARANCE - (MAJOR - TUBE)
    return make_pose(None, [0.0, -0.06, z])


def test_refined_pieces_stay_within_a_millimetre_of_the_ring(tmp_path) -> None:
    config = ValidationConfig()
    coarse = object_convex_pieces(ring(), config, tmp_path)
    tight = refine_pieces(ring(), coarse, 0.001)
    assert tight.within_tolerance, tight.reason
    # measured independently, by sampling the hulls against the ring's surface
    assert measure_excess_m(tight.pieces, ring()) <= 0.0011
    assert measure_excess_m(coarse, ring()) > 0.0013  # CoACD alone breaks the bound


@pytest.mark.parametrize("engine", ENGINES)
def test_a_ring_on_a_peg_with_1_mm_clearance_holds(engine: str, tmp_path) -> None:
    eng = make_engine(engine, ValidationConfig(), cache_dir=tmp_path)
    with eng.checker(CollisionScene({**WALL, **PEG, **FLOOR}), ring()) as checker:
        result = checker.check(_hung(), "Hang")
    assert result.stable, result.reason
    assert result.support.startswith("peg")


@pytest.mark.parametrize("engine", ENGINES)
def test_the_ring_falls_when_the_peg_is_removed(engine: str, tmp_path) -> None:
    eng = make_engine(engine, ValidationConfig(), cache_dir=tmp_path)
    with eng.checker(CollisionScene({**WALL, **FLOOR}), ring()) as checker:
        result = checker.check(_hung(), "Hang")
    assert not result.stable
    assert result.verdict != "penetrating"


def test_collision_pieces_are_the_refined_ones(tmp_path) -> None:
    pieces = collision_pieces(ring(), ValidationConfig(), tmp_path)
    assert measure_excess_m(pieces, ring()) <= 0.0011
    again = collision_pieces(ring(), ValidationConfig(), tmp_path)  # from the cache
    assert all(np.array_equal(a, b) for a, b in zip(pieces, again, strict=True))
    coarse = collision_pieces(ring(), ValidationConfig(collision_tolerance_m=0.0), tmp_path)
    assert len(coarse) < len(pieces)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_ring_released_10_deg_off_swings_into_balance_and_hangs(engine: str, tmp_path) -> None:
    """Released turned 10 deg about the peg's axis (as a detector's yaw-only pose can be), the
    ring swings back under the peg: hung (a Hang may settle 15 deg and 3 cm from its pose), and
    unstable under Place's 5 mm limit, which is what that looser limit is for. The peg's axis
    is the ring's own axis of symmetry, so the swing is no rotation of the ring, only a shift
    of its centre (the pose error is taken modulo the object's symmetry)."""
    from afford_sim.geometry.rotations import rpy_matrix

    T = _hung()
    contact = np.array([0.0, -0.06, PEG_Z + PEG_R + CLEARANCE])
    R = rpy_matrix(0.0, np.radians(10.0), 0.0)  # about y, the peg's axis
    turned = T.copy()
    turned[:3, :3] = R @ T[:3, :3]
    turned[:3, 3] = contact + R @ (T[:3, 3] - contact)
    scene = CollisionScene({**WALL, **PEG, **FLOOR})
    eng = make_engine(engine, ValidationConfig(), cache_dir=tmp_path)
    with eng.checker(scene, ring()) as checker:
        result = checker.check(turned, "Hang")
    assert result.stable, result.reason
    assert result.rotation_deg < 1.0  # turned about its own axis: no rotation of the ring
    assert 0.004 <= result.translation_m <= 0.015  # it swung back to hanging straight
    strict = ValidationConfig(max_hang_settle_translation_m=0.005)
    with make_engine(engine, strict, cache_dir=tmp_path).checker(scene, ring()) as checker:
        assert not checker.check(turned, "Hang").stable
