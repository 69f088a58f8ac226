"""Single-affordance detection (issue 2 §6): the trained example, rigid motions, a room, yaw.

The shared descriptor is Place-bowl trained on the demo table top at 20k + 60k points
(``tests/conftest.py``); the room is :class:`conftest.SmallRoom`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from afford_sim.descriptors.detection import (
    Detection,
    DetectionConfig,
    DetectionResult,
    detect_affordance,
    score_test_points,
    select_test_points,
)
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import ConfigError, ShapeError
from afford_sim.geometry.mesh import TriangleMesh, triangle_normals
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.primitives import box_mesh, merge_meshes
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.transforms import make_pose, random_rigid_transform, transform_points
from afford_sim.scenes.example import demo_query_object

if TYPE_CHECKING:
    from conftest import SmallRoom, TrainedExample

TAU = DetectionConfig().threshold
"""The acceptance threshold (the authors' 0.5): what "scores high enough to be detected" means."""
PERPENDICULAR_BOUND = float(np.exp(-1.0 / (8.0 * DetectionConfig().alpha ** 2)))
"""Highest score when every test vector is perpendicular to its provenance vector (0.458).

With ``t . v <= 0``, ``|t - v|^2 >= |v|^2``, so ``Delta >= 1`` and each term is at most
``w exp(-1 / (2 sigma^2))``; ``sigma = alpha (1 + w) <= 2 alpha`` gives the bound for the
normalised score (spec §2.4). It is below ``TAU``.
"""
NOISE_M = (0.0, 0.001, 0.003, 0.01)
"""Gaussian noise added to the training scene, metres."""
INVARIANCE_ATOL = 1e-6
"""Score change allowed when scene and descriptor move together (rounding only)."""


def _room_points(room: SmallRoom) -> tuple[np.ndarray, list[str]]:
    names = [name for name, pts in room.test_points.items() for _ in pts]
    return np.concatenate(list(room.test_points.values())), names


@pytest.fixture(scope="module")
def room_index(small_room: SmallRoom) -> SceneIndex:
    return SceneIndex(small_room.points)


# --- (a) the training configuration scores 1 at its own anchor -------------------------------


@pytest.mark.parametrize("sampler", ["uniform", "weighted"])
@pytest.mark.parametrize("score", ["code", "paper"])
def test_training_example_scores_one_at_its_anchor(
    place_bowl: TrainedExample, sampler: str, score: str
) -> None:
    tensor = place_bowl.tensor
    scene = SceneIndex(place_bowl.scene_points)
    config = DetectionConfig(sampler=sampler, score=score)
    scores = score_test_points(scene, tensor.anchor_scene[None], tensor, config)
    assert scores.shape == (1, 8)
    # Not exactly 1: a bisector point is a circumcentre, equidistant from the 3 scene vertices
    # of its tetrahedron, so its nearest scene point is a tie that rounding in p + (u - a) can
    # resolve differently from training (a handful of the 512 keypoints).
    assert scores[0, 0] >= 0.99
    assert scores[0, 0] == scores[0].max()
    assert np.all((scores >= 0) & (scores <= 1))


def test_fast_and_reference_paths_give_equal_scores(
    place_bowl_tensor: InteractionTensor, small_room: SmallRoom, room_index: SceneIndex
) -> None:
    pts, _ = _room_points(small_room)
    fast = score_test_points(room_index, pts, place_bowl_tensor, DetectionConfig(method="fast"))
    ref = score_test_points(room_index, pts, place_bowl_tensor, DetectionConfig(method="reference"))
    np.testing.assert_array_equal(fast, ref)
    small_batches = DetectionConfig(method="fast", batch_size=1)
    np.testing.assert_array_equal(
        score_test_points(room_index, pts, place_bowl_tensor, small_batches), fast
    )


# --- (b) invariance under rigid motion ---------------------------------------------------------


def _assert_detections_moved(
    before: DetectionResult, after: DetectionResult, T: np.ndarray
) -> None:
    assert len(after.detections) == len(before.detections)
    for d0, d1 in zip(before.detections, after.detections, strict=True):
        assert d1.orientation == d0.orientation
        assert d1.score == pytest.approx(d0.score, abs=INVARIANCE_ATOL)
        np.testing.assert_allclose(d1.point, transform_points(T, d0.point), atol=1e-9)
        np.testing.assert_allclose(d1.T_world_object, T @ d0.T_world_object, atol=1e-9)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_scores_and_poses_are_invariant_under_rigid_motion(
    place_bowl_tensor: InteractionTensor, small_room: SmallRoom, room_index: SceneIndex, seed: int
) -> None:
    # Test points in every region of the room, so detections, free-space rejections and
    # non-detections all have to survive the motion.
    pts, _ = _room_points(small_room)
    before = detect_affordance(room_index, pts, place_bowl_tensor)
    assert len(before.detections) > 0 and before.stats["n_rejected_free_space"] > 0

    T = random_rigid_transform(np.random.default_rng(seed), max_translation_m=2.0)
    moved_scene = SceneIndex(transform_points(T, small_room.points))
    after = detect_affordance(
        moved_scene, transform_points(T, pts), place_bowl_tensor.transformed(T)
    )
    np.testing.assert_allclose(after.scores, before.scores, atol=INVARIANCE_ATOL)
    assert after.stats["n_rejected_free_space"] == before.stats["n_rejected_free_space"]
    _assert_detections_moved(before, after, T)


@pytest.mark.parametrize("seed", [4, 5])
def test_training_scene_scores_are_invariant_under_rigid_motion(
    place_bowl: TrainedExample, seed: int
) -> None:
    # The training table itself, at random table points other than the anchor (at the anchor
    # the keypoints sit exactly on nearest-neighbour ties; see the next test).
    rng = np.random.default_rng(seed)
    tensor = place_bowl.tensor
    scene = place_bowl.scene_points
    pts = scene[select_test_points(len(scene), count=12, rng=rng)]
    before = score_test_points(SceneIndex(scene), pts, tensor)
    T = random_rigid_transform(rng, max_translation_m=1.0)
    after = score_test_points(
        SceneIndex(transform_points(T, scene)), transform_points(T, pts), tensor.transformed(T)
    )
    np.testing.assert_allclose(after, before, atol=INVARIANCE_ATOL)


@pytest.mark.parametrize("seed", [1, 2])
def test_anchor_score_stays_high_under_rigid_motion(place_bowl: TrainedExample, seed: int) -> None:
    # At the anchor, every placed keypoint is a Voronoi vertex of the scene, equidistant from
    # (usually 3) table points; a motion changes which of them rounding picks as nearest, so
    # about 8 % of the keypoints (the short, heavy ones under the bowl) flip to a neighbouring
    # scene point and the score drops from ~1 to ~0.96. Generic test points have no such ties
    # and are invariant to 1e-6 (tests above).
    tensor = place_bowl.tensor
    T = random_rigid_transform(np.random.default_rng(seed))
    moved = SceneIndex(transform_points(T, place_bowl.scene_points))
    scores = score_test_points(moved, transform_points(T, tensor.anchor_scene)[None],
                               tensor.transformed(T))  # fmt: skip
    assert scores[0].argmax() == 0
    assert scores[0, 0] >= 0.9


# --- (c) horizontal surfaces yes; walls and low overhangs no -----------------------------------


@pytest.fixture(scope="module")
def room_result(
    place_bowl_tensor: InteractionTensor, small_room: SmallRoom, room_index: SceneIndex
) -> tuple[DetectionResult, list[str]]:
    pts, names = _room_points(small_room)
    return detect_affordance(room_index, pts, place_bowl_tensor, DetectionConfig()), names


def _accepted(result: DetectionResult) -> set[int]:
    index = {tuple(p): i for i, p in enumerate(result.test_points)}
    return {index[tuple(d.point)] for d in result.detections}


def test_bowl_is_detected_on_free_horizontal_surfaces_only(
    room_result: tuple[DetectionResult, list[str]], small_room: SmallRoom
) -> None:
    result, names = room_result
    accepted = _accepted(result)
    for i, name in enumerate(names):
        if name in small_room.free_regions:
            assert i in accepted, f"{name} test point {result.test_points[i]} not detected"
        else:
            assert i not in accepted, f"{name} test point {result.test_points[i]} detected"
    assert result.stats["n_detections"] == len(result.detections)
    scores = [d.score for d in result.detections]
    assert scores == sorted(scores, reverse=True)


def test_raw_scores_separate_surfaces_from_walls(
    room_result: tuple[DetectionResult, list[str]],
) -> None:
    result, names = room_result
    best = result.scores.max(axis=1)
    by_region: dict[str, list[float]] = {}
    for name, s in zip(names, best, strict=True):
        by_region.setdefault(name, []).append(float(s))
    # Free horizontal surfaces: each crop holds one flat plane, like the training table top, so
    # they clear the threshold (the bowl is detected there, test above).
    for name in ("floor", "table top", "board top"):
        assert min(by_region[name]) >= TAU, (name, by_region[name])
    # A wall: every crop point lies on the vertical face, so each test vector is horizontal,
    # while Place's provenance vectors point down onto the table: perpendicular, so the score
    # stays under PERPENDICULAR_BOUND, whatever the sampling.
    assert PERPENDICULAR_BOUND < TAU
    assert max(by_region["wall"]) < PERPENDICULAR_BOUND, by_region["wall"]
    # Under the 2.5 cm overhang the floor still holds the dense, heavy keypoints between the
    # bowl's foot and the floor, so the score alone accepts it (which is why detection has a
    # free-space check, afford_sim/descriptors/free_space.py; next test). But the board takes
    # over the nearest neighbours of the light keypoints nearer to it (their test vectors point
    # up, away from their provenance vectors), so it scores below every free floor point.
    under = by_region["under overhang"]
    assert min(under) >= TAU, under
    assert max(under) < min(by_region["floor"]), (under, by_region["floor"])


def test_noise_on_the_training_scene_lowers_the_anchor_score(place_bowl: TrainedExample) -> None:
    # The training scene itself scores about 1 at its anchor (all Delta ~ 0); moving its points
    # by more and more noise (the same directions, scaled) moves the test vectors away from the
    # provenance vectors, so the score can only fall.
    tensor = place_bowl.tensor
    noise = np.random.default_rng(0).standard_normal(place_bowl.scene_points.shape)
    scores = [
        score_test_points(
            SceneIndex(place_bowl.scene_points + sigma * noise), tensor.anchor_scene[None], tensor
        )[0, 0]
        for sigma in NOISE_M
    ]
    assert scores[0] >= 0.99
    assert np.all(np.diff(scores) < 0), scores
    assert scores[-1] < TAU  # 1 cm of noise on 3 mm vectors: no longer the training interaction


def test_free_space_check_is_what_rejects_the_overhang(
    room_result: tuple[DetectionResult, list[str]],
    place_bowl_tensor: InteractionTensor,
    room_index: SceneIndex,
) -> None:
    result, names = room_result
    off = detect_affordance(
        room_index, result.test_points, place_bowl_tensor, DetectionConfig(free_space=False)
    )
    np.testing.assert_array_equal(off.scores, result.scores)  # the check never changes scores
    accepted_off = _accepted(off)
    under = {i for i, n in enumerate(names) if n == "under overhang"}
    assert under <= accepted_off  # accepted by score alone...
    assert not under & _accepted(result)  # ... and rejected by the check
    # every orientation above threshold is tried (best first), so each point counts >= once
    assert result.stats["n_rejected_free_space"] >= len(under)
    assert off.stats["n_rejected_free_space"] == 0
    assert not {i for i, n in enumerate(names) if n == "wall"} & accepted_off


def test_detected_pose_puts_the_bowl_on_the_surface(
    room_result: tuple[DetectionResult, list[str]],
) -> None:
    result, _ = room_result
    bowl = demo_query_object()
    for d in result.detections:
        placed = transform_points(d.T_world_object, bowl.vertices)
        # The anchor is a table-top point (z = 0) and the bowl was lifted 3 mm above it, so the
        # foot hovers 3 mm above the test point, whatever the yaw.
        assert placed[:, 2].min() - d.point[2] == pytest.approx(0.003, abs=1e-9)
        np.testing.assert_allclose(d.T_world_object[:3, :3], yaw_matrix(d.yaw_rad), atol=1e-12)
        assert d.yaw_rad == pytest.approx(d.orientation * np.pi / 4)
        assert isinstance(d, Detection)


def test_all_mode_accepts_every_orientation_above_threshold(
    room_result: tuple[DetectionResult, list[str]],
    place_bowl_tensor: InteractionTensor,
    room_index: SceneIndex,
) -> None:
    result, _ = room_result
    cfg = DetectionConfig(mode="all", free_space=False)
    every = detect_affordance(room_index, result.test_points, place_bowl_tensor, cfg)
    assert len(every.detections) == int((result.scores >= 0.5).sum())
    best = detect_affordance(room_index, result.test_points, place_bowl_tensor,
                             DetectionConfig(free_space=False))  # fmt: skip
    pairs = {(tuple(d.point), d.orientation) for d in every.detections}
    assert {(tuple(d.point), d.orientation) for d in best.detections} <= pairs
    # The threshold is inclusive: a threshold equal to a score accepts it.
    top = float(result.scores.max())
    at = detect_affordance(room_index, result.test_points, place_bowl_tensor,
                           DetectionConfig(threshold=top, free_space=False))  # fmt: skip
    assert len(at.detections) == 1 and at.detections[0].score == top


def _floating_slab(thickness_m: float) -> tuple[SceneIndex, np.ndarray, np.ndarray]:
    """A 60 x 60 cm slab floating at z = 0.3 m: its index, 5 top points, 5 underside points.

    The top points' outward normal is +z, the underside points' is -z.
    """
    slab = box_mesh([-0.3, -0.3, 0.3], [0.3, 0.3, 0.3 + thickness_m])
    pts = sample_surface(slab, int(66_000 * slab.area), np.random.default_rng(8)).points
    central = np.linalg.norm(pts[:, :2], axis=1) < 0.1
    top = pts[central & (np.abs(pts[:, 2] - 0.3 - thickness_m) < 1e-9)][:5]
    under = pts[central & (np.abs(pts[:, 2] - 0.3) < 1e-9)][:5]
    return SceneIndex(pts), top, under


@pytest.mark.parametrize("thickness_m", [0.08, 0.012])
def test_top_of_a_floating_slab_is_detected(
    place_bowl_tensor: InteractionTensor, thickness_m: float
) -> None:
    index, top, _ = _floating_slab(thickness_m)
    assert len(detect_affordance(index, top, place_bowl_tensor).detections) == len(top) == 5


@pytest.mark.parametrize("thickness_m", [0.08, 0.012])
def test_underside_of_a_floating_slab_is_not_detected(
    place_bowl_tensor: InteractionTensor, thickness_m: float
) -> None:
    index, top, under = _floating_slab(thickness_m)
    up, down = np.tile([0.0, 0.0, 1.0], (5, 1)), np.tile([0.0, 0.0, -1.0], (5, 1))
    assert len(under) == 5
    result = detect_affordance(index, under, place_bowl_tensor, test_normals=down)
    assert result.detections == []
    assert result.stats["n_rejected_normal"] >= 5
    # the same normal check keeps the tops
    assert len(detect_affordance(index, top, place_bowl_tensor, test_normals=up).detections) == 5


@pytest.mark.parametrize("thickness_m", [0.08, 0.012])
def test_underside_without_normals_is_a_known_limit(
    place_bowl_tensor: InteractionTensor, thickness_m: float
) -> None:
    # Surface samples carry no inside/outside: without normals the underside of a board looks
    # like a table top (the bowl would sit inside the board; no scene point lies there). The
    # detector documents this; callers with meshes pass normals (the CLI does).
    index, _, under = _floating_slab(thickness_m)
    assert len(detect_affordance(index, under, place_bowl_tensor).detections) > 0


# --- (d) a yaw-rotated scene is found at the matching orientation ------------------------------


@pytest.fixture(scope="module")
def bowl_by_wall(
    train_place_example: Callable[..., TrainedExample],
) -> tuple[TrainedExample, TriangleMesh]:
    """Place-bowl trained on a table with a wall 2 cm behind the bowl: the iT has a wall side."""
    table = box_mesh([-0.4, -0.4, -0.04], [0.4, 0.4, 0.0])
    wall = box_mesh([-0.4, 0.093, 0.0], [0.4, 0.113, 0.3])  # bowl radius 0.073 + 2 cm
    scene = merge_meshes(table, wall)
    return train_place_example(scene, 10_000, 30_000, seed=1, anchor=(0.0, 0.0, 0.0)), scene


@pytest.mark.parametrize("o", range(1, 8))
def test_rotated_scene_is_detected_at_the_matching_orientation(
    bowl_by_wall: tuple[TrainedExample, TriangleMesh], o: int
) -> None:
    example, _ = bowl_by_wall
    tensor = example.tensor
    T = make_pose(yaw_matrix(o * np.pi / 4), [0.3, -0.2, 0.1])
    scene = SceneIndex(transform_points(T, example.scene_points))
    point = transform_points(T, tensor.anchor_scene)
    result = detect_affordance(scene, point[None], tensor)
    scores = result.scores[0]
    assert scores.argmax() == o, scores.round(3)
    assert scores[o] >= 0.9
    assert scores[o] - np.delete(scores, o).max() > 0.1  # the wall side makes it unambiguous
    (d,) = result.detections
    assert d.orientation == o and d.yaw_rad == pytest.approx(o * np.pi / 4)
    np.testing.assert_allclose(d.T_world_object, T @ example.T_scene_object, atol=1e-12)


def test_unrotated_wall_example_prefers_orientation_zero(
    bowl_by_wall: tuple[TrainedExample, TriangleMesh],
) -> None:
    example, _ = bowl_by_wall
    scores = score_test_points(
        SceneIndex(example.scene_points), example.tensor.anchor_scene[None], example.tensor
    )
    assert scores[0].argmax() == 0 and scores[0, 0] >= 0.99


# --- (f) test-point selection, (j) empty input, config errors ----------------------------------


def test_select_test_points_fraction_and_count() -> None:
    rng = np.random.default_rng(0)
    idx = select_test_points(10_000, fraction=0.01, rng=rng)
    assert idx.shape == (100,) and len(np.unique(idx)) == 100
    assert idx.min() >= 0 and idx.max() < 10_000
    assert not np.all(np.diff(idx) > 0)  # random order, not sorted
    assert len(select_test_points(10_000, count=321, rng=rng)) == 321
    assert len(select_test_points(50, count=500, rng=rng)) == 50  # capped, all of them
    np.testing.assert_array_equal(
        np.sort(select_test_points(50, count=500, rng=rng)), np.arange(50)
    )
    assert len(select_test_points(50, fraction=0.001, rng=rng)) == 1  # at least one
    assert len(select_test_points(32_138, fraction=0.01, rng=rng)) == 321  # floor, as the authors


def test_select_test_points_is_seeded() -> None:
    a = select_test_points(1000, count=20, rng=np.random.default_rng(3))
    b = select_test_points(1000, count=20, rng=np.random.default_rng(3))
    c = select_test_points(1000, count=20, rng=np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"fraction": 0.1, "count": 5}, {"fraction": 0.0}, {"fraction": 1.5}, {"count": 0}],
)
def test_select_test_points_errors(kwargs: dict[str, float]) -> None:
    with pytest.raises(ConfigError):
        select_test_points(100, **kwargs)  # type: ignore[arg-type]


def test_no_test_points(place_bowl_tensor: InteractionTensor, room_index: SceneIndex) -> None:
    scores = score_test_points(room_index, np.zeros((0, 3)), place_bowl_tensor)
    assert scores.shape == (0, 8)
    for mode in ("best", "all"):
        result = detect_affordance(room_index, np.zeros((0, 3)), place_bowl_tensor,
                                   DetectionConfig(mode=mode))  # fmt: skip
        assert result.scores.shape == (0, 8) and result.detections == []
        assert result.stats["n_test_points"] == 0


def test_test_point_with_an_empty_crop_scores_zero(
    place_bowl_tensor: InteractionTensor, room_index: SceneIndex
) -> None:
    far = np.array([[10.0, 10.0, 10.0], [0.0, 0.0, 0.0]])  # far away; the origin is allowed
    scores = score_test_points(room_index, far, place_bowl_tensor)
    np.testing.assert_array_equal(scores[0], 0.0)
    assert scores[1].max() >= TAU  # (0, 0, 0) is free floor: scored (and accepted) like any other


def test_progress_reports_every_test_point(
    place_bowl_tensor: InteractionTensor, small_room: SmallRoom, room_index: SceneIndex
) -> None:
    pts, _ = _room_points(small_room)
    seen: list[int] = []
    for method in ("fast", "reference"):
        seen.clear()
        score_test_points(room_index, pts, place_bowl_tensor, DetectionConfig(method=method),
                          progress=seen.append)  # fmt: skip
        assert sum(seen) == len(pts)


def test_bad_test_points_are_errors(
    place_bowl_tensor: InteractionTensor, room_index: SceneIndex
) -> None:
    with pytest.raises(ShapeError):
        score_test_points(room_index, np.zeros((3, 2)), place_bowl_tensor)
    with pytest.raises(ShapeError, match="finite"):
        detect_affordance(room_index, np.full((1, 3), np.nan), place_bowl_tensor)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"threshold": 1.5}, {"threshold": -0.1}, {"alpha": 0.0}, {"score": "pdf"},
        {"mode": "first"}, {"sampler": "random"}, {"method": "gpu"}, {"batch_size": 0},
    ],
)  # fmt: skip
def test_detection_config_errors(kwargs: dict[str, object]) -> None:
    with pytest.raises(ConfigError):
        DetectionConfig(**kwargs)  # type: ignore[arg-type]


# --- (e) the authors' kitchen ------------------------------------------------------------------


KITCHEN_DENSE_POINTS = 2_000_000
KITCHEN_TEST_POINTS = 400
UP_NORMAL_MIN_Z = 0.9


@dataclass(frozen=True)
class KitchenRun:
    mesh: TriangleMesh
    result: DetectionResult
    face_index: np.ndarray
    """Face of each test point."""


def _on_upward_face(mesh: TriangleMesh, points: np.ndarray, tol_m: float = 1e-6) -> np.ndarray:
    """True where a point lies on some triangle with normal z > 0.9 (slabs are two-sided)."""
    normals = triangle_normals(mesh.vertices, mesh.faces)
    up = np.flatnonzero(normals[:, 2] > UP_NORMAL_MIN_Z)
    a, b, c = (mesh.vertices[mesh.faces[up, i]] for i in range(3))
    n = normals[up]
    out = np.zeros(len(points), dtype=bool)
    for k, p in enumerate(points):
        near = np.abs(np.einsum("ij,ij->i", p - a, n)) < tol_m
        if not near.any():
            continue
        e1, e2, r = b[near] - a[near], c[near] - a[near], p - a[near]
        d11, d12, d22 = (np.einsum("ij,ij->i", x, y) for x, y in ((e1, e1), (e1, e2), (e2, e2)))
        r1, r2 = np.einsum("ij,ij->i", r, e1), np.einsum("ij,ij->i", r, e2)
        den = d11 * d22 - d12 * d12
        v = (d22 * r1 - d12 * r2) / den
        w = (d11 * r2 - d12 * r1) / den
        out[k] = bool(np.any((v >= -1e-9) & (w >= -1e-9) & (v + w <= 1 + 1e-9)))
    return out


@pytest.fixture(scope="module")
def kitchen_run(
    real_data_dir: Path, train_place_example: Callable[..., TrainedExample]
) -> KitchenRun:
    from afford_sim.io import read_geometry
    from afford_sim.scenes.example import demo_training_table

    mesh = read_geometry(real_data_dir / "kitchen5.ply")
    assert isinstance(mesh, TriangleMesh)
    # The authors' training density (100k bowl + 300k table points).
    example = train_place_example(demo_training_table(), 100_000, 300_000, seed=0, anchor=(0, 0, 0))
    rng = np.random.default_rng(0)
    dense = sample_surface(mesh, KITCHEN_DENSE_POINTS, rng)
    sel = select_test_points(len(dense.points), count=KITCHEN_TEST_POINTS, rng=rng)
    normals = triangle_normals(mesh.vertices, mesh.faces)[dense.face_index[sel]]
    result = detect_affordance(
        SceneIndex(dense.points), dense.points[sel], example.tensor, test_normals=normals
    )
    return KitchenRun(mesh, result, dense.face_index[sel])


@pytest.mark.real_data
@pytest.mark.slow
def test_kitchen5_place_bowl_detections(kitchen_run: KitchenRun) -> None:
    result, mesh = kitchen_run.result, kitchen_run.mesh
    assert len(result.detections) >= 5
    on_up = _on_upward_face(mesh, np.array([d.point for d in result.detections]))
    # Most detections are on support surfaces (see the strict test below for the rest).
    assert on_up.mean() >= 0.6, on_up
    # Raw scores: test points on vertical faces score far below those on upward faces.
    normals = triangle_normals(mesh.vertices, mesh.faces)[kitchen_run.face_index]
    best = result.scores.max(axis=1)
    up, vertical = normals[:, 2] > UP_NORMAL_MIN_Z, np.abs(normals[:, 2]) < 0.1
    assert up.sum() >= 20 and vertical.sum() >= 100
    assert np.median(best[vertical]) < 0.3 < np.median(best[up])


@pytest.mark.real_data
@pytest.mark.slow
def test_kitchen5_every_detection_is_on_an_upward_face(kitchen_run: KitchenRun) -> None:
    points = np.array([d.point for d in kitchen_run.result.detections])
    on_up = _on_upward_face(kitchen_run.mesh, points)
    assert on_up.all(), points[~on_up].round(4).tolist()
