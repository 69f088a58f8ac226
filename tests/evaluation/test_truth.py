"""Ground-truth labels of generated rooms, on the hand-built room of conftest.py."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.errors import ConfigError, ShapeError
from afford_sim.evaluation import (
    TruthConfig,
    affordance_labels,
    footprint_from_points,
    orientation_labels,
)
from afford_sim.evaluation.solids import ConvexSolids
from afford_sim.evaluation.truth import TruthScene, place_failure
from afford_sim.scenes.rooms.assembly import box_vertices

T = 0.75  # table top height of the tiny room


def _labels(room, points, fp, **kw):
    return affordance_labels(room, np.asarray(points, dtype=float), fp, TruthConfig(**kw)).tolist()


def test_place_middle_of_table_edge_and_shelf(tiny_room, can) -> None:
    pts = [
        (1.6, 1.3, T),  # middle of the table
        (1.99, 1.3, T),  # 1 cm from the edge, radius 5 cm
        (1.15, 1.3, T),  # under the board 3 cm above the top; the can is 10 cm tall
        (0.5, 1.5, 0.0),  # free floor
        (1.6, 1.3, T + 0.05),  # 5 cm above the table: on nothing
    ]
    assert _labels(tiny_room, pts, can) == [True, False, False, True, False]


def test_place_failure_says_which_rule_failed(tiny_room, can) -> None:
    def why(p):  # type: ignore[no-untyped-def]
        return place_failure(tiny_room, np.array(p), can, 0)

    assert why((1.6, 1.3, T)) == "" and why((0.5, 1.5, 0.0)) == ""
    assert "reaches 4.0 cm past" in why((1.99, 1.3, T))  # radius 5 cm, 1 cm from the edge
    assert "free prism" in why((1.15, 1.3, T))  # under the board
    assert why((1.6, 1.3, T + 0.05)) == "no support under the base"


def test_place_under_the_board_fits_a_flat_object(tiny_room) -> None:
    a = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
    disc = np.column_stack([0.05 * np.cos(a), 0.05 * np.sin(a), np.full(32, 0.02)])
    flat = footprint_from_points("Place-coaster", np.vstack([disc, disc * [1, 1, 0]]))
    assert flat.height_m == pytest.approx(0.02)
    assert _labels(tiny_room, [(1.15, 1.3, T)], flat) == [True]


def test_place_judges_the_footprint_not_its_disc(tiny_room) -> None:
    """A 30 x 4 cm book lying along x, its centre 3 cm from the table's edge at y = 1.6: every
    corner is on the table (the disc of its 15 cm half-length is not); turned 90 degrees it
    reaches 12 cm past the edge, turned 45 degrees (15 + 2) / sqrt(2) - 3 = 9.0 cm."""
    book = footprint_from_points(
        "Place-book", box_vertices([-0.15, -0.02, 0.0], [0.15, 0.02, 0.03])
    )
    assert book.radius_m == pytest.approx(np.hypot(0.15, 0.02))
    point = np.array([[1.6, 1.57, T]])
    yaws = orientation_labels(tiny_room, point, book)[0]
    assert yaws[0] and yaws[4] and not yaws[2] and not yaws[6]
    assert not yaws[1] and not yaws[3]
    assert place_failure(tiny_room, point[0], book, 0) == ""
    assert "reaches 12.0 cm past table/top's edge" in place_failure(tiny_room, point[0], book, 2)
    assert "reaches 9.0 cm past" in place_failure(tiny_room, point[0], book, 1)


def test_place_over_a_hole_in_the_floor_is_wrong(tiny_room) -> None:
    """A 1.3 x 2 m rug-like slab on the floor, its centre on free floor beside the table: its
    whole outline is on the free floor, but the floor's hole round the table's foot lies inside
    the outline; a 60 cm one in the free corner is placed."""
    big = footprint_from_points(
        "Place-slab", box_vertices([-0.65, -1.0, 0.0], [0.65, 1.0, 0.005])
    )
    small = footprint_from_points("Place-mat", box_vertices([-0.3, -0.3, 0.0], [0.3, 0.3, 0.005]))
    assert _labels(tiny_room, [(1.5, 1.9, 0.0)], big) == [False]
    assert _labels(tiny_room, [(0.5, 2.2, 0.0)], small) == [True]
    why = place_failure(tiny_room, np.array([1.5, 1.9, 0.0]), big, 0)
    assert why == "a hole of floor/free lies under the footprint"


def test_the_floor_under_a_table_is_free_between_its_legs(can) -> None:
    """The annotation's free floor has a hole the size of the whole coffee table; the truth's
    floor has holes only where pieces stand on it. A 10 cm can fits under the 45 cm top."""
    from afford_sim.scenes.rooms.generate import generate_scene

    scene = generate_scene("living", np.random.default_rng(300))
    top = next(s for s in scene.annotations.supports if s.name == "coffee_table_0/top")
    middle = np.r_[top.polygon_xy.mean(axis=0), 0.0]
    as_annotated = TruthScene(scene.annotations, TruthScene.from_scene(scene).solids)
    assert _labels(as_annotated, [middle], can) == [False]
    truth = TruthScene.from_scene(scene)
    assert _labels(truth, [middle], can) == [True]
    floor = next(s for s in truth.annotations.supports if s.kind == "floor")
    legs = [h for h in floor.holes_xy if top.contains_xy(h.mean(axis=0)[None])[0]]
    assert len(legs) == 4  # the table's legs, each a hole of its own
    assert _labels(truth, [np.r_[legs[0].mean(axis=0), 0.0]], can) == [False]


def test_place_height_tolerance(tiny_room, can) -> None:
    assert _labels(tiny_room, [(1.6, 1.3, T + 0.009)], can) == [True]
    assert _labels(tiny_room, [(1.6, 1.3, T + 0.009)], can, height_tol_m=0.005) == [False]


def test_hang_within_reach_of_the_hook(tiny_room, hanging_ring) -> None:
    pts = [
        (0.5, 2.92, 1.502),  # the ring's top 2 mm over the arm's top (the saddle): hangs
        (0.5, 2.92, 1.52),  # 2 cm above it, the arm inside the loop: drops onto it
        (0.5, 2.92, 1.498),  # 2 mm too low, 3.7 mm into the arm: a 4 mm lift frees it
        (0.5, 2.92, 1.49),  # 1 cm too low: beyond the 6 mm lift
        (0.51, 2.93, 1.49),  # 1 cm into the arm: the ring would cut through it
        (0.56, 2.92, 1.5),  # beside the arm: it falls past
        (0.5, 2.8, 1.5),  # out of reach
        (1.5, 1.5, 1.5),  # nowhere near a hook
    ]
    assert _labels(tiny_room, pts, hanging_ring) == [
        True, True, True, False, False, False, False, False
    ]  # fmt: skip


def test_hang_is_judged_per_orientation(tiny_room, hanging_ring) -> None:
    """The ring's plane across the arm hangs; turned 90 degrees, along it, it cuts the arm."""
    yaws = orientation_labels(tiny_room, np.array([[0.5, 2.92, 1.502]]), hanging_ring)[0]
    assert yaws.shape == (8,)
    assert yaws[0] and yaws[4] and not yaws[2] and not yaws[6]


def test_fill_wants_the_outlet_over_the_opening_not_the_base(tiny_room) -> None:
    """A jug whose handle widens its bounding box: its bottom-mid is 6 cm beside its opening."""
    a = np.linspace(0.0, 2.0 * np.pi, 48, endpoint=False)
    body = np.concatenate([np.column_stack([0.04 * np.cos(a), 0.04 * np.sin(a), np.full(48, z)])
                           for z in np.linspace(-0.347, -0.252, 6)])  # fmt: skip
    a = np.linspace(0.04, 0.16, 25)
    handle = np.concatenate([np.column_stack([a, np.zeros(25), np.full(25, z)])
                             for z in (-0.327, -0.287)])  # fmt: skip
    jug = footprint_from_points("Fill-jug", np.vstack([body, handle]))
    assert jug.base_anchor[0] == pytest.approx(0.06) and abs(jug.opening_anchor[0]) < 1e-9
    assert jug.opening_radius_m == pytest.approx(0.04, abs=1e-3)
    # the opening under the outlet: fills; the bottom-mid under it instead: the water misses
    assert _labels(tiny_room, [(2.5, 0.4, 0.95), (2.44, 0.4, 0.95)], jug) == [True, False]
    given = footprint_from_points("Fill-jug", jug.points_anchor, (np.array([0.1, 0, -0.25]), 0.02))
    assert given.opening_anchor[0] == 0.1 and given.opening_radius_m == 0.02


def test_hang_needs_clearance(tiny_room, hanging_ring) -> None:
    # the same hook with a block just under its arm: the ring cannot hang in any orientation
    pieces = {n: np.asarray(e) for n, e in _pieces(tiny_room).items()}
    pieces["shelf/0"] = _box((0.3, 2.7, 1.40), (0.7, 3.0, 1.47))
    blocked = TruthScene(tiny_room.annotations, ConvexSolids.from_pieces(pieces))
    assert _labels(blocked, [(0.5, 2.92, 1.502)], hanging_ring) == [False]


def test_fill_in_basin_under_tap(tiny_room, cup_under_tap) -> None:
    pts = [
        (2.5, 0.4, 0.95),  # the outlet: the cup stands in the basin right under it
        (2.5, 0.55, 0.95),  # cup in the basin but 15 cm from under the outlet
        (1.5, 1.3, T),  # a bare table: the cup 35 cm below it, in no basin
        (1.5, 1.3, T + 0.347),  # the cup standing on the bare table: no tap, no basin
    ]
    assert _labels(tiny_room, pts, cup_under_tap) == [True, False, False, False]


def test_sit_on_seat(tiny_room) -> None:
    human = footprint_from_points("Sit-human", np.array([[0, 0, -0.45], [0.3, 0.2, 0.8]]))
    pts = [(0.4, 0.4, 0.45), (0.25, 0.4, 0.45), (1.6, 1.3, T)]
    assert _labels(tiny_room, pts, human) == [True, False, False]


def test_labels_move_with_the_room(tiny_room, can, cup_under_tap, hanging_ring) -> None:
    shift = np.array([1.3, -0.7, 0.2])
    moved = _moved(tiny_room, shift)
    pts = np.array(
        [
            (1.6, 1.3, T),
            (1.99, 1.3, T),
            (1.15, 1.3, T),
            (0.5, 2.92, 1.5),
            (2.5, 0.4, 0.95),
            (0.5, 1.5, 0.0),
        ]
    )
    for fp in (can, cup_under_tap, hanging_ring):
        a = affordance_labels(tiny_room, pts, fp)
        b = affordance_labels(moved, pts + shift, fp)
        assert a.tolist() == b.tolist()


def test_empty_and_errors(tiny_room, can) -> None:
    assert affordance_labels(tiny_room, np.zeros((0, 3)), can).shape == (0,)
    with pytest.raises(ShapeError):
        affordance_labels(tiny_room, np.zeros((3, 2)), can)
    with pytest.raises(ConfigError, match="kind"):
        affordance_labels(tiny_room, np.zeros((1, 3)), footprint_from_points("Push-box", np.eye(3)))
    with pytest.raises(ConfigError, match="min_coverage"):
        TruthConfig(min_coverage=1.5)


# helpers ----------------------------------------------------------------------------------------
def _box(lo, hi):
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])],
        dtype=float,
    )


def _pieces(room: TruthScene) -> dict[str, np.ndarray]:
    s = room.solids
    return {n: _box(lo, hi) for n, lo, hi in zip(s.names, s.lo, s.hi, strict=True)}


def _moved(room: TruthScene, shift: np.ndarray) -> TruthScene:
    from dataclasses import replace

    from afford_sim.scenes.rooms.annotations import SceneAnnotations

    a = room.annotations
    supports = tuple(
        replace(
            s,
            height_m=s.height_m + shift[2],
            polygon_xy=s.polygon_xy + shift[:2],
            holes_xy=tuple(h + shift[:2] for h in s.holes_xy),
        )
        for s in a.supports
    )
    hooks = tuple(replace(h, point=h.point + shift) for h in a.hooks)
    taps = tuple(replace(t, point=t.point + shift) for t in a.taps)
    pieces = {n: p + shift for n, p in _pieces(room).items()}
    return TruthScene(
        SceneAnnotations(supports, hooks, taps, a.seats), ConvexSolids.from_pieces(pieces)
    )
