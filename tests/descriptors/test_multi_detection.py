"""Multi-affordance detection: fast path = reference, detections, poses, invariances."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.descriptors.agglomeration import (
    AgglomeratedDescriptor,
    AgglomerationConfig,
    agglomerate,
)
from afford_sim.descriptors.multi_detection import (
    MultiDetectionConfig,
    detect_affordances,
    score_multi,
)
from afford_sim.descriptors.tensor import (
    InteractionTensor,
    TensorConfig,
    compute_interaction_tensor,
    place_on_anchor,
)
from afford_sim.errors import ConfigError
from afford_sim.geometry.bucket_grid import build_bucket_grid
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.primitives import bowl_mesh, box_mesh
from afford_sim.geometry.rotations import yaw_matrices
from afford_sim.geometry.sampling import sample_surface

TABLE = box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0])


def _train(
    query: TriangleMesh, n_query: int, obj: str, seed: int
) -> tuple[InteractionTensor, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = sample_surface(query, n_query, rng).points
    s = sample_surface(TABLE, 15_000, rng).points
    anchor = np.zeros(3)
    tensor = compute_interaction_tensor(
        q, s, place_on_anchor(q, anchor), anchor, affordance="Place", object_name=obj,
        config=TensorConfig(n_keypoints=64), rng=rng,
    )  # fmt: skip
    return tensor, s


@pytest.fixture(scope="module")
def trained() -> tuple[list[InteractionTensor], np.ndarray]:
    """Place-bowl and Place-box on a table top (anchor at its centre) and the table's points."""
    bowl, table_points = _train(bowl_mesh(), 5_000, "bowl", 1)
    box, _ = _train(box_mesh([-0.04, -0.03, 0.0], [0.04, 0.03, 0.05]), 3_000, "box", 2)
    return [bowl, box], table_points


@pytest.fixture(scope="module")
def desc(trained: tuple[list[InteractionTensor], np.ndarray]) -> AgglomeratedDescriptor:
    return agglomerate(trained[0], AgglomerationConfig(cell_m=0.01))


def _random_scene(seed: int, n_test: int = 8) -> tuple[SceneIndex, np.ndarray]:
    """A table-like slab with random boxes on it, and test points drawn from its points."""
    rng = np.random.default_rng(seed)
    meshes = [TABLE] + [
        box_mesh(lo, lo + rng.uniform(0.03, 0.12, 3))
        for lo in rng.uniform([-0.3, -0.3, 0.0], [0.2, 0.2, 0.0], size=(4, 3))
    ]
    pts = np.concatenate([sample_surface(m, 6_000, rng).points for m in meshes])
    tops = pts[pts[:, 2] > -1e-6]
    return SceneIndex(pts), tops[rng.choice(len(tops), n_test, replace=False)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fast_path_equals_reference(desc: AgglomeratedDescriptor, seed: int) -> None:
    scene, test_points = _random_scene(seed)
    fast = score_multi(scene, test_points, desc, MultiDetectionConfig(method="fast", batch_size=3))
    ref = score_multi(scene, test_points, desc, MultiDetectionConfig(method="reference"))
    assert fast.shape == (8, 2, 8)
    np.testing.assert_allclose(fast, ref, atol=1e-12, rtol=0)
    assert np.all((fast >= 0) & (fast <= 1 + 1e-12))
    assert fast.max() > 0.05


def test_paper_score_fast_equals_reference(desc: AgglomeratedDescriptor) -> None:
    scene, test_points = _random_scene(3)
    fast = score_multi(scene, test_points, desc, MultiDetectionConfig(score="paper"))
    ref = score_multi(
        scene, test_points, desc, MultiDetectionConfig(score="paper", method="reference")
    )
    np.testing.assert_allclose(fast, ref, atol=1e-12, rtol=0)


def _compiled_matches_reference(
    desc: AgglomeratedDescriptor, seed: int, score: str, bound_sigmas: float
) -> None:
    """The compiled path's claim: never above the reference, below it by < exp(-k^2 / 2)."""
    pytest.importorskip("numba")
    scene, test_points = _random_scene(seed)
    config = MultiDetectionConfig(method="compiled", score=score, bound_sigmas=bound_sigmas,
                                  bucket_m=0.03)  # fmt: skip
    got = score_multi(scene, test_points, desc, config)
    ref = score_multi(
        scene, test_points, desc, MultiDetectionConfig(score=score, method="reference")
    )
    assert got.shape == ref.shape == (8, 2, 8)
    assert ref.max() > 0.05
    assert np.all(got <= ref + 1e-12)
    assert np.all(ref - got < np.exp(-(bound_sigmas**2) / 2.0))
    for threshold in (0.3, 0.5, 0.7):
        np.testing.assert_array_equal(got >= threshold, ref >= threshold)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_path_within_its_bound_of_reference(
    desc: AgglomeratedDescriptor, seed: int
) -> None:
    _compiled_matches_reference(desc, seed, "code", 4.0)


def test_joint_layout_scores_alike_on_every_path(
    trained: tuple[list[InteractionTensor], np.ndarray], desc: AgglomeratedDescriptor
) -> None:
    """One grid over all orientations: fewer cells, same paths, scores close to the blocks'."""
    joint = agglomerate(trained[0], AgglomerationConfig(cell_m=0.01, layout="joint"))
    assert len(joint.counts) < len(desc.counts)
    scene, test_points = _random_scene(5)
    ref = score_multi(scene, test_points, joint, MultiDetectionConfig(method="reference"))
    fast = score_multi(scene, test_points, joint, MultiDetectionConfig(method="fast"))
    np.testing.assert_allclose(fast, ref, atol=1e-12, rtol=0)
    _compiled_matches_reference(joint, 5, "code", 4.0)
    blocks = score_multi(scene, test_points, desc, MultiDetectionConfig(method="reference"))
    # a different descriptor (keypoints move to other centroids), but within a 1 cm cell
    assert np.abs(ref - blocks).max() < 0.1
    assert not np.array_equal(ref, blocks)


def test_compiled_paper_score_and_loose_bound(desc: AgglomeratedDescriptor) -> None:
    _compiled_matches_reference(desc, 3, "paper", 4.0)
    _compiled_matches_reference(desc, 4, "code", 3.0)


def test_compiled_detections_equal_reference_detections(desc: AgglomeratedDescriptor) -> None:
    pytest.importorskip("numba")
    scene, test_points = _random_scene(5)
    ref = detect_affordances(scene, test_points, desc, MultiDetectionConfig(0.3, method="fast"))
    config = MultiDetectionConfig(0.3, method="compiled", bucket_m=0.03)
    grid = build_bucket_grid(scene.points, bucket_m=0.03)
    got = detect_affordances(scene, test_points, desc, config, grid=grid)
    assert ref.detections
    assert [(d.affordance, d.orientation) for d in got.detections] == [
        (d.affordance, d.orientation) for d in ref.detections
    ]
    for a, b in zip(got.detections, ref.detections, strict=True):
        np.testing.assert_array_equal(a.T_world_object, b.T_world_object)
        assert a.score == pytest.approx(b.score, abs=1e-3)
    done: list[int] = []
    small = MultiDetectionConfig(method="compiled", bucket_m=0.03, batch_size=0)
    score_multi(scene, test_points, desc, small, progress=done.append, grid=grid)
    assert sum(done) == len(test_points) and len(done) == 1
    assert score_multi(scene, np.zeros((0, 3)), desc, small, grid=grid).shape == (0, 2, 8)


def test_compiled_path_honours_the_crop() -> None:
    """A nearer point just outside the crop must not be used (the crop rule binds)."""
    pytest.importorskip("numba")
    rng = np.random.default_rng(9)
    box = box_mesh([-0.04, -0.03, 0.0], [0.04, 0.03, 0.05])
    tensor, table = _train(box, 3_000, "box", 2)
    one = agglomerate([tensor], AgglomerationConfig(cell_m=0.01))
    radius = one.crop_radius_m
    far = table + np.array([radius + 0.02, 0.0, 0.0])
    scene = SceneIndex(np.concatenate([table, far]))
    test_points = table[rng.choice(len(table), 6, replace=False)]
    test_points[:, 0] = np.clip(test_points[:, 0], 0.1, None)  # crops that reach ``far``
    ref = score_multi(scene, test_points, one, MultiDetectionConfig(method="reference"))
    got = score_multi(scene, test_points, one, MultiDetectionConfig(method="compiled"))
    assert np.all(got <= ref + 1e-12)
    assert np.all(ref - got < np.exp(-8.0))


def test_detections_carry_poses_best_orientation_and_threshold(
    desc: AgglomeratedDescriptor, trained: tuple[list[InteractionTensor], np.ndarray]
) -> None:
    _, table_points = trained
    rng = np.random.default_rng(4)
    scene = SceneIndex(table_points)
    near = table_points[np.linalg.norm(table_points[:, :2], axis=1) < 0.05]
    test_points = near[rng.choice(len(near), 10, replace=False)]
    config = MultiDetectionConfig(threshold=0.3, free_space=False)
    result = detect_affordances(scene, test_points, desc, config)
    assert result.scores.shape == (10, 2, 8)
    assert result.detections, "the table top around the anchor must afford placing"
    best = result.scores.max(axis=2)
    expected = {(i, a) for i, a in zip(*np.nonzero(best >= 0.3), strict=True)}
    found = set()
    for det in result.detections:
        i = int(np.flatnonzero((test_points == det.point).all(axis=1))[0])
        a = desc.names.index((det.affordance, det.object_name))
        found.add((i, a))
        assert det.score >= config.threshold
        assert det.orientation == int(result.scores[i, a].argmax())
        assert det.score == result.scores[i, a, det.orientation]
        assert det.yaw_rad == pytest.approx(det.orientation * np.pi / 4)
        np.testing.assert_array_equal(
            det.T_world_object, desc.object_pose(a, test_points[i], det.orientation)
        )
    assert found == expected  # one detection per accepted (test point, affordance)
    scores = [d.score for d in result.detections]
    assert scores == sorted(scores, reverse=True)
    assert result.stats["n_detections"] == len(result.detections)
    strict = detect_affordances(scene, test_points, desc, MultiDetectionConfig(threshold=1.0))
    assert all(d.score >= 1.0 for d in strict.detections)


def test_shared_free_space_check_counts_like_the_per_detection_one(
    desc: AgglomeratedDescriptor,
) -> None:
    """The per-test-point check (one crop, sorted, dense occupancy) equals the plain one."""
    from afford_sim.descriptors.free_space import blocked_reach_m, count_blocking_points
    from afford_sim.descriptors.multi_acceptance import blocked_placements

    scene, test_points = _random_scene(7)
    rng = np.random.default_rng(7)
    n = 40
    ii = rng.integers(0, len(test_points), n)
    aa = rng.integers(0, desc.n_affordances, n)
    oo = rng.integers(0, 8, n)
    rot = yaw_matrices(8)
    for min_points in (1, 5, 40):
        got = blocked_placements(scene, test_points, desc, (ii, aa, oo), rot, min_points)
        want = []
        for i, a, o in zip(ii, aa, oo, strict=True):
            cells, vox = desc.blocked_voxels[a], desc.voxel_m[a]
            reach = blocked_reach_m(cells, vox)
            crop = scene.points[scene.crop_indices(test_points[i], reach)]
            n_in = count_blocking_points(cells, crop, test_points[i], rot[o], vox)
            want.append(n_in >= min_points)
        np.testing.assert_array_equal(got, want)
        if min_points == 1:
            assert 0 < got.sum() < n  # both outcomes occur


def test_free_space_rejects_a_placement_inside_clutter(desc: AgglomeratedDescriptor) -> None:
    rng = np.random.default_rng(6)
    floor = sample_surface(TABLE, 15_000, rng).points
    # a dense block of points where the bowl's body would be
    block = rng.uniform([-0.06, -0.06, 0.005], [0.06, 0.06, 0.04], size=(4_000, 3))
    scene = SceneIndex(np.concatenate([floor, block]))
    test_points = np.zeros((1, 3))
    off = detect_affordances(scene, test_points, desc, MultiDetectionConfig(0.0, free_space=False))
    on = detect_affordances(scene, test_points, desc, MultiDetectionConfig(0.0, free_space=True))
    assert len(off.detections) == 2
    # the block fills both objects' bodies at every yaw: each of the 2 x 8 orientations is
    # checked (none hides behind a rejected better one) and rejected
    assert on.detections == []
    assert on.stats["n_rejected_free_space"] == 2 * 8


def test_scores_are_invariant_to_translation(desc: AgglomeratedDescriptor) -> None:
    scene, test_points = _random_scene(7)
    shift = np.random.default_rng(7).uniform(-2.0, 2.0, 3)
    moved = SceneIndex(scene.points + shift)
    before = score_multi(scene, test_points, desc)
    after = score_multi(moved, test_points + shift, desc)
    np.testing.assert_allclose(after, before, atol=1e-9)


def test_yawing_the_scene_45_degrees_shifts_the_orientation(desc: AgglomeratedDescriptor) -> None:
    scene, test_points = _random_scene(8)
    r = yaw_matrices(8)[1]
    turned = SceneIndex(scene.points @ r.T)
    before = score_multi(scene, test_points, desc)
    after = score_multi(turned, test_points @ r.T, desc)
    np.testing.assert_allclose(after, np.roll(before, 1, axis=2), atol=1e-9)


def test_no_test_points(desc: AgglomeratedDescriptor) -> None:
    scene, _ = _random_scene(0)
    result = detect_affordances(scene, np.zeros((0, 3)), desc)
    assert result.scores.shape == (0, 2, 8)
    assert result.detections == []


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"score": "x"}, "score"),
        ({"method": "gpu"}, "method"),
        ({"threshold": 1.5}, "threshold"),
        ({"bound_sigmas": 2.0}, "bound_sigmas"),
        ({"bucket_m": 0.0}, "bucket_m"),
    ],
)
def test_config_rejects_bad_values(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        MultiDetectionConfig(**kwargs)  # type: ignore[arg-type]


def test_a_blocked_best_orientation_does_not_hide_a_free_second_one(
    desc: AgglomeratedDescriptor, trained: tuple[list[InteractionTensor], np.ndarray]
) -> None:
    # The 8 x 6 cm box on the table at the anchor, and a little cluster of points just under
    # its top face at the (+x, +y) corner of orientation 0: the corner is inside the box's
    # footprint at yaw 0 and 180 degrees only, so those two orientations are blocked and the
    # others are free. The box must still be detected, at its best free orientation.
    from afford_sim.descriptors.free_space import FREE_SPACE_MIN_POINTS, count_blocking_points

    _, table_points = trained
    a = desc.names.index(("Place", "box"))
    corner = np.random.default_rng(5).uniform([0.036, 0.026, 0.051], [0.039, 0.029, 0.054], (30, 3))
    scene = SceneIndex(np.concatenate([table_points, corner]))
    point = np.zeros((1, 3))
    config = MultiDetectionConfig(threshold=0.5)
    rot = yaw_matrices(8)
    blocking = np.array([
        count_blocking_points(desc.blocked_voxels[a], corner, point[0], rot[o], desc.voxel_m[a])
        for o in range(8)
    ])  # fmt: skip
    assert blocking[0] == blocking[4] == 30 and (blocking[[1, 2, 3, 6, 7]] == 0).all()
    scores = score_multi(scene, point, desc, config)[0, a]
    free = (blocking < FREE_SPACE_MIN_POINTS) & (scores >= config.threshold)
    assert scores.argmax() in (0, 4) and free.any()  # the best one is blocked, another is free
    want = int(np.flatnonzero(free)[np.argmax(scores[free])])
    result = detect_affordances(scene, point, desc, config)
    boxes = [d for d in result.detections if d.object_name == "box"]
    assert [d.orientation for d in boxes] == [want]
    assert boxes[0].score == scores[want]
    off = detect_affordances(scene, point, desc, MultiDetectionConfig(0.5, free_space=False))
    assert [d.orientation for d in off.detections if d.object_name == "box"] == [scores.argmax()]


# --- the normal check (as in single detection) ---------------------------------------------------


def _board(rng: np.random.Generator) -> tuple[SceneIndex, np.ndarray, np.ndarray]:
    """A 60 x 60 x 8 cm board floating at z = 0.3 m: its index, 5 top and 5 underside points."""
    board = box_mesh([-0.3, -0.3, 0.3], [0.3, 0.3, 0.38])
    pts = sample_surface(board, int(66_000 * board.area), rng).points
    central = np.linalg.norm(pts[:, :2], axis=1) < 0.1
    top = pts[central & (np.abs(pts[:, 2] - 0.38) < 1e-9)][:5]
    under = pts[central & (np.abs(pts[:, 2] - 0.3) < 1e-9)][:5]
    return SceneIndex(pts), top, under


def test_normal_check_rejects_the_underside_of_a_board(desc: AgglomeratedDescriptor) -> None:
    # Surface samples have no inside: under a board thicker than the bowl, the bowl "hanging"
    # upside down below it sees a flat surface like a table top and scores as high. Only the
    # outward normal (-z there) says that the surface faces away from the table's (+z).
    index, top, under = _board(np.random.default_rng(8))
    config = MultiDetectionConfig()
    bowl = desc.names.index(("Place", "bowl"))
    scores = score_multi(index, under, desc, config)
    assert (scores[:, bowl].max(axis=1) >= config.threshold).all()  # high, facing the wrong way
    down, up = np.tile([0.0, 0.0, -1.0], (5, 1)), np.tile([0.0, 0.0, 1.0], (5, 1))
    checked = detect_affordances(index, under, desc, config, test_normals=down)
    assert checked.detections == [] and checked.stats["normal_check"] == 1.0
    # every orientation above the threshold was tried, and each faced the wrong way
    assert checked.stats["n_rejected_normal"] == int((scores >= config.threshold).sum())
    unchecked = detect_affordances(index, under, desc, config)
    assert unchecked.stats["normal_check"] == 0.0
    found = {tuple(d.point) for d in unchecked.detections if d.object_name == "bowl"}
    assert found == {tuple(p) for p in under}
    switched_off = MultiDetectionConfig(normal_check=False)
    off = detect_affordances(index, under, desc, switched_off, test_normals=down)
    assert off.stats["normal_check"] == 0.0 and len(off.detections) == len(unchecked.detections)
    # the same check keeps the top, which faces like the training table
    kept = detect_affordances(index, top, desc, config, test_normals=up)
    assert {tuple(d.point) for d in kept.detections if d.object_name == "bowl"} == {
        tuple(p) for p in top
    }
    assert kept.stats["n_rejected_normal"] == 0


def test_unknown_normals_are_not_checked(desc: AgglomeratedDescriptor) -> None:
    index, _, under = _board(np.random.default_rng(8))
    unknown = np.zeros((len(under), 3))
    result = detect_affordances(index, under, desc, test_normals=unknown)
    plain = detect_affordances(index, under, desc)
    assert len(result.detections) == len(plain.detections) > 0
    assert result.stats["n_rejected_normal"] == 0


def test_anchor_normals_are_the_its_and_estimated_alike_without_them(
    desc: AgglomeratedDescriptor, trained: tuple[list[InteractionTensor], np.ndarray]
) -> None:
    from dataclasses import replace

    from afford_sim.descriptors.detection import NORMAL_MIN_COS

    tensors, _ = trained
    np.testing.assert_array_equal(desc.anchor_normals, [t.anchor_normal for t in tensors])
    # A descriptor without them (the legacy format) estimates them from its own entries; both
    # examples are Place on a table top, whose outward normal is +z.
    bare = replace(desc, meta={k: v for k, v in desc.meta.items() if k != "anchor_normals"})
    estimated = bare.anchor_normals
    assert estimated.shape == (2, 3)
    np.testing.assert_allclose(np.linalg.norm(estimated, axis=1), 1.0)
    assert (estimated[:, 2] > NORMAL_MIN_COS).all()
    assert (desc.anchor_normals[:, 2] > NORMAL_MIN_COS).all()


def test_test_normals_must_match_the_test_points(desc: AgglomeratedDescriptor) -> None:
    from afford_sim.errors import ShapeError

    index, top, _ = _board(np.random.default_rng(8))
    with pytest.raises(ShapeError, match="test_normals"):
        detect_affordances(index, top, desc, test_normals=np.zeros((2, 3)))


# --- the approximate field path (issue 16) -------------------------------------------------------


def test_field_path_without_levels_is_the_compiled_path(desc: AgglomeratedDescriptor) -> None:
    pytest.importorskip("numba")
    scene, test_points = _random_scene(1)
    compiled = score_multi(scene, test_points, desc, MultiDetectionConfig(method="compiled"))
    none = MultiDetectionConfig(method="field", field_levels=())
    np.testing.assert_array_equal(score_multi(scene, test_points, desc, none), compiled)


@pytest.mark.parametrize("seed", [0, 2])
def test_field_path_meets_the_fidelity_rule(desc: AgglomeratedDescriptor, seed: int) -> None:
    """Issue 16's rule against the exact reference: p99 <= 0.01, max <= 0.05, borderline flips."""
    pytest.importorskip("numba")
    from afford_sim.descriptors.multi_field import cell_levels, field_for

    scene, test_points = _random_scene(seed, 32)  # 512 scores: a 99th percentile means something
    # steps a fifth of the shortest vector, as DEFAULT_FIELD_LEVELS (the scene's vectors are short)
    levels = ((0.01, 0.002), (0.03, 0.006))
    config = MultiDetectionConfig(method="field", field_levels=levels)
    grid = build_bucket_grid(scene.points, bucket_m=0.03)
    field = field_for(grid, desc, levels)
    assert field.dims.shape == (2, 3) and field.n_blocks == 0  # lazy: filled by the queries
    v_rot = np.einsum("eij,ej->ei", yaw_matrices(8)[desc.orientations], desc.vectors)
    assert (cell_levels(desc, v_rot, levels) >= 0).mean() > 0.15  # a share is looked up
    got = score_multi(scene, test_points, desc, config, grid=grid, field=field)
    assert 0 < field.n_known < field.n_blocks * 64 and field.nodes.max() < len(scene.points)
    ref = score_multi(scene, test_points, desc, MultiDetectionConfig(method="reference"))
    diff = np.abs(got - ref)
    assert ref.max() > 0.05 and not np.array_equal(got, ref)
    assert np.quantile(diff, 0.99) <= 0.01 and diff.max() <= 0.05
    for threshold in (0.3, 0.5):
        a, b = ref >= threshold, got >= threshold
        # a few dozen accepted triples cannot show a 99.5 % Jaccard (bench_multi measures it on
        # kitchen5): here a placement may only flip where its exact score is borderline
        assert (a & b).sum() >= 0.9 * (a | b).sum()
        assert np.all(np.abs(ref[a ^ b] - threshold) <= diff.max())
    result = detect_affordances(scene, test_points, desc, replace_threshold(config, 0.3))
    assert result.scores.shape == (32, 2, 8)


def replace_threshold(config: MultiDetectionConfig, threshold: float) -> MultiDetectionConfig:
    from dataclasses import replace

    return replace(config, threshold=threshold)


# --- pruning below the threshold (MultiDetectionConfig.prune) ---------------------------------


@pytest.mark.parametrize(("seed", "score"), [(0, "code"), (1, "code"), (2, "paper")])
def test_pruned_path_accepts_what_the_reference_accepts(
    desc: AgglomeratedDescriptor, seed: int, score: str
) -> None:
    """Pruned: the reference's accepted set at every threshold, its scores there within the
    compiled bound (equal to the unpruned compiled path's), and lower bounds elsewhere."""
    pytest.importorskip("numba")
    scene, test_points = _random_scene(seed)
    ref = score_multi(scene, test_points, desc, MultiDetectionConfig(score=score,
                                                                     method="reference"))
    compiled = score_multi(scene, test_points, desc,
                           MultiDetectionConfig(score=score, method="compiled"))  # fmt: skip
    pruned_any = False
    for threshold in (0.3, 0.5, 0.7):
        config = MultiDetectionConfig(threshold, score=score, method="compiled", prune=True)
        got = score_multi(scene, test_points, desc, config)
        accepted = ref >= threshold
        np.testing.assert_array_equal(got >= threshold, accepted)
        np.testing.assert_allclose(got[accepted], compiled[accepted], atol=1e-12, rtol=0)
        assert np.all(got <= compiled + 1e-12)  # a dropped group keeps its sum so far
        pruned_any |= bool(np.any(got < compiled - 1e-6))
    assert pruned_any, "nothing was pruned: the test scenes should have hopeless groups"


def test_pruned_path_at_threshold_zero_is_the_compiled_path(desc: AgglomeratedDescriptor) -> None:
    pytest.importorskip("numba")
    scene, test_points = _random_scene(4)
    compiled = score_multi(scene, test_points, desc, MultiDetectionConfig(method="compiled"))
    config = MultiDetectionConfig(0.0, method="compiled", prune=True)
    np.testing.assert_allclose(score_multi(scene, test_points, desc, config), compiled,
                               atol=1e-12, rtol=0)  # fmt: skip


def test_pruning_drops_a_hopeless_group_and_skips_its_cells() -> None:
    """Hand-made tables: group 0's first term is ~0, so with the other cell's amplitude it can
    reach at most 1 of its norm 2, below 0.7 x 2; its second cell is never searched. Group 1
    (one cell, a perfect match) is kept with its exact sum."""
    pytest.importorskip("numba")
    from afford_sim.descriptors._multi_kernel import score_cells_pruned

    points = np.array([[0.0, 0.0, 0.0]])
    grid = build_bucket_grid(points, bucket_m=0.03)
    test = np.zeros((1, 3))
    # cell centroids (offsets from the test point); the nearest point is the origin, so the
    # test vector of cell c is -offset_c
    offsets = np.array([[0.0, 0.0, 0.05], [0.0, 0.05, 0.0], [0.05, 0.0, 0.0]])
    vrot = np.array([[0.0, 0.0, 0.05],  # cell 0, group 0: opposite of -offset: term ~ 0
                     [0.0, -0.05, 0.0],  # cell 1, group 0: would match, but never searched
                     [-0.05, 0.0, 0.0]])  # cell 2, group 1: matches exactly (term = amp)
    inv_mag2 = 1.0 / np.full(3, 0.05**2)
    amp = np.ones(3)
    rate = np.full(3, 1.0 / (2 * 0.8**2))
    group = np.array([0, 0, 1])
    tables = (vrot, inv_mag2, amp, rate, group)
    norm = np.array([2.0, 1.0])
    bound = np.full(3, 1.0)
    sums, alive, n_found = score_cells_pruned(grid, test, offsets, bound, np.arange(3),
                                              np.ones(3, dtype=np.int64), tables, norm, 0.7,
                                              radius_m=1.0)  # fmt: skip
    u0 = (0.1**2) / 0.05**2 * rate[0]
    assert sums[0, 0] == pytest.approx(np.exp(-u0), rel=1e-12)  # its sum when dropped
    assert sums[0, 1] == pytest.approx(1.0, rel=1e-12)
    assert alive.tolist() == [[False, True]]
    assert n_found.tolist() == [2]  # cells 0 and 2; cell 1 held only the dropped group
    # at threshold 0.4 group 0 can still reach 1.0 / 2 = 0.5: nothing is dropped
    sums, alive, n_found = score_cells_pruned(grid, test, offsets, bound, np.arange(3),
                                              np.ones(3, dtype=np.int64), tables, norm, 0.4,
                                              radius_m=1.0)  # fmt: skip
    assert alive.tolist() == [[True, True]] and n_found.tolist() == [3]
    assert sums[0, 0] == pytest.approx(np.exp(-u0) + 1.0, rel=1e-12)


def test_pruned_detections_are_the_unpruned_ones(desc: AgglomeratedDescriptor) -> None:
    pytest.importorskip("numba")
    scene, test_points = _random_scene(5)
    grid = build_bucket_grid(scene.points, bucket_m=0.03)
    plain = detect_affordances(scene, test_points, desc,
                               MultiDetectionConfig(0.3, method="compiled"), grid=grid)  # fmt: skip
    pruned = detect_affordances(scene, test_points, desc,
                                MultiDetectionConfig(0.3, method="compiled", prune=True),
                                grid=grid)  # fmt: skip
    assert plain.detections
    assert [(d.affordance, d.orientation, d.point.tolist()) for d in pruned.detections] == [
        (d.affordance, d.orientation, d.point.tolist()) for d in plain.detections
    ]
    for a, b in zip(pruned.detections, plain.detections, strict=True):
        assert a.score == pytest.approx(b.score, abs=1e-12)
        np.testing.assert_array_equal(a.T_world_object, b.T_world_object)


@pytest.mark.parametrize("method", ["compiled", "field"])
def test_pruned_paths_skip_what_the_normal_check_rejects_and_detect_the_same(
    desc: AgglomeratedDescriptor, method: str
) -> None:
    """The pruned paths do not score a triple the normal check rejects (it can never be
    accepted); the detections stay those of the unpruned path with the check after scoring.

    The box's anchor normal is tilted 60 degrees off +z here, so that its orientations face
    differently and only some of them pass at a given normal; the test normals mix +z,
    sideways, tilted and unknown (zero) rows.
    """
    pytest.importorskip("numba")
    from dataclasses import replace

    from afford_sim.descriptors.multi_acceptance import normal_allowed

    tilted = np.array([[0.0, 0.0, 1.0], [np.sin(np.pi / 3), 0.0, np.cos(np.pi / 3)]])
    d = replace(desc, meta={**desc.meta, "anchor_normals": tilted.tolist()})
    scene, test_points = _random_scene(6, n_test=12)
    rng = np.random.default_rng(3)
    normals = np.array([[0, 0, 1], [1, 0, 0], [0, 0, 0], [0.6, 0, 0.8], [-0.6, 0, 0.8],
                        [0, 0.6, 0.8]] * 2, dtype=np.float64)  # fmt: skip
    normals[rng.permutation(12)] = normals  # mixed over the points
    allowed = normal_allowed(d, normals)
    assert allowed[:, 0].all(axis=1).sum() >= 4 and not allowed[:, 0].all()  # up: all or none
    some = allowed[:, 1].any(axis=1) & ~allowed[:, 1].all(axis=1)
    assert some.any()  # the tilted anchor: some orientations of a point pass, others not
    grid = build_bucket_grid(scene.points, bucket_m=0.03)
    levels = ((0.01, 0.004), (0.03, 0.008))
    plain = detect_affordances(scene, test_points, d, MultiDetectionConfig(
        0.3, method=method, field_levels=levels), test_normals=normals, grid=grid)  # fmt: skip
    pruned = detect_affordances(scene, test_points, d, MultiDetectionConfig(
        0.3, method=method, field_levels=levels, prune=True), test_normals=normals,
        grid=grid)  # fmt: skip
    assert plain.detections and plain.stats["n_rejected_normal"] > 0
    assert pruned.stats["n_skipped_normal"] == int((~allowed).sum()) > 0
    assert pruned.stats["n_rejected_normal"] == 0
    assert [(d.affordance, d.object_name, d.orientation, d.point.tolist())
            for d in pruned.detections] == [(d.affordance, d.object_name, d.orientation,
                                             d.point.tolist()) for d in plain.detections]
    for a, b in zip(pruned.detections, plain.detections, strict=True):
        assert a.score == pytest.approx(b.score, abs=1e-12)
    assert np.all(pruned.scores[~allowed] == 0.0)  # not scored


def test_normal_allowed_is_the_check_triple_by_triple(desc: AgglomeratedDescriptor) -> None:
    # over more points than one block of its loop, against the check written out per triple
    from afford_sim.descriptors.detection import NORMAL_MIN_COS
    from afford_sim.descriptors.multi_acceptance import normal_allowed
    from afford_sim.geometry.rotations import yaw_matrices

    rng = np.random.default_rng(4)
    normals = rng.normal(size=(2100, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    normals[::9] = 0.0  # unknown: every triple passes
    got = normal_allowed(desc, normals)
    rot = yaw_matrices(desc.n_orientations)
    for i in range(0, 2100, 97):
        for a in range(desc.n_affordances):
            for o in range(desc.n_orientations):
                turned = rot[o] @ desc.anchor_normals[a]
                want = not normals[i].any() or float(normals[i] @ turned) >= NORMAL_MIN_COS
                assert got[i, a, o] == want, (i, a, o)
    assert 0.2 < got.mean() < 0.8


def test_allowed_needs_pruning_and_the_scores_shape(desc: AgglomeratedDescriptor) -> None:
    from afford_sim.errors import ShapeError

    scene, test_points = _random_scene(1, n_test=3)
    shape = (3, desc.n_affordances, desc.n_orientations)
    with pytest.raises(ConfigError, match="allowed: skips scoring"):
        score_multi(scene, test_points, desc, MultiDetectionConfig(method="compiled"),
                    allowed=np.ones(shape, dtype=bool))  # fmt: skip
    with pytest.raises(ShapeError, match="allowed"):
        score_multi(scene, test_points, desc,
                    MultiDetectionConfig(method="compiled", prune=True),
                    allowed=np.ones((3, desc.n_affordances), dtype=bool))  # fmt: skip


def test_pruning_needs_a_numba_path() -> None:
    with pytest.raises(ConfigError, match='prune: needs method="compiled" or "field"'):
        MultiDetectionConfig(method="fast", prune=True)
    MultiDetectionConfig(method="field", prune=True)  # allowed


@pytest.mark.parametrize("seed", [0, 1])
def test_pruned_field_path_accepts_what_the_unpruned_field_path_accepts(
    desc: AgglomeratedDescriptor, seed: int
) -> None:
    """Pruning holds for looked-up terms too (each is at most its amplitude): the same accepted
    set and scores there as the unpruned field path, lower bounds below the threshold."""
    pytest.importorskip("numba")
    from afford_sim.descriptors.multi_field import field_for

    scene, test_points = _random_scene(seed)
    levels = ((0.01, 0.004), (0.03, 0.008))
    grid = build_bucket_grid(scene.points, bucket_m=0.03)
    plain_cfg = MultiDetectionConfig(0.4, method="field", field_levels=levels)
    plain = score_multi(scene, test_points, desc, plain_cfg, grid=grid,
                        field=field_for(grid, desc, levels))  # fmt: skip
    assert (plain >= 0.4).sum() > 5  # something to accept
    shared = field_for(grid, desc, levels)
    for threshold in (0.3, 0.4, 0.6):
        cfg = MultiDetectionConfig(threshold, method="field", field_levels=levels, prune=True)
        pruned = score_multi(scene, test_points, desc, cfg, grid=grid, field=shared)
        np.testing.assert_array_equal(pruned >= threshold, plain >= threshold)
        above = plain >= threshold
        np.testing.assert_allclose(pruned[above], plain[above], rtol=0, atol=1e-12)
        assert np.all(pruned[~above] <= plain[~above] + 1e-12)


def test_field_steps_must_match_the_config(desc: AgglomeratedDescriptor) -> None:
    pytest.importorskip("numba")
    from afford_sim.descriptors.multi_field import field_for

    scene, test_points = _random_scene(0)
    grid = build_bucket_grid(scene.points, bucket_m=0.03)
    other = field_for(grid, desc, ((0.02, 0.01),))
    with pytest.raises(ConfigError, match="field_levels"):
        score_multi(scene, test_points, desc, MultiDetectionConfig(method="field"), grid=grid,
                    field=other)  # fmt: skip


def test_seed_cells_group_offsets_by_cube() -> None:
    from afford_sim.descriptors._multi_kernel import seed_cells

    offsets = np.array([[0.001, 0.001, 0.001], [0.019, 0.015, 0.002],  # one 2 cm cube
                        [0.021, 0.001, 0.001],  # the next along x
                        [0.001, 0.001, 0.041], [0.0, 0.0, 0.0]])  # fmt: skip
    cube, n = seed_cells(offsets, 0.02)
    assert n == 3
    assert cube[0] == cube[1] == cube[4]
    assert len({int(cube[0]), int(cube[2]), int(cube[3])}) == 3
    assert cube.min() == 0 and cube.max() == n - 1
    assert seed_cells(np.zeros((0, 3)))[1] == 0


def test_kernel_plans_are_built_once_per_descriptor_and_dropped_with_it(
    desc: AgglomeratedDescriptor,
) -> None:
    import dataclasses
    import gc

    from afford_sim.descriptors import multi_detection as md

    config = MultiDetectionConfig(0.3, method="compiled", prune=True)
    first = md._kernel_plan(desc, config)
    assert md._kernel_plan(desc, config) is first  # reused
    other = md._kernel_plan(desc, dataclasses.replace(config, prune=False))
    assert other is not first and not np.array_equal(other.order, first.order)
    copy = dataclasses.replace(desc)  # equal, but another object: a plan of its own
    assert md._kernel_plan(copy, config) is not md._kernel_plan(desc, config)
    key = id(copy)
    del copy
    gc.collect()
    assert key not in md._PLANS
    # what a plan holds is what the kernels read, in visit order
    plan = md._kernel_plan(desc, config)
    assert np.array_equal(plan.offsets, desc.centroids[plan.order])
    assert np.array_equal(plan.counts, desc.counts[plan.order])
    assert len(plan.seed_cubes[0]) == len(plan.order)


def test_kernel_plans_can_be_shared_by_threads(desc: AgglomeratedDescriptor) -> None:
    import dataclasses
    from concurrent.futures import ThreadPoolExecutor

    from afford_sim.descriptors import multi_detection as md

    config = MultiDetectionConfig(0.3, method="compiled", prune=True)
    copies = [dataclasses.replace(desc) for _ in range(3 * md._MAX_PLANS)]

    def plan_of(k: int) -> np.ndarray:
        return md._kernel_plan(copies[k % len(copies)], config).order

    with ThreadPoolExecutor(max_workers=4) as pool:  # more descriptors than the cache keeps
        orders = list(pool.map(plan_of, range(6 * len(copies))))
    assert all(np.array_equal(o, orders[0]) for o in orders)
    assert len(md._PLANS) <= md._MAX_PLANS
