"""Agglomeration (Algorithm 1): grid cells, entry selection, block layout, centroid rules."""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np
import pytest

from afford_sim.descriptors.agglomeration import (
    AgglomeratedDescriptor,
    AgglomerationConfig,
    agglomerate,
)
from afford_sim.descriptors.detection import DetectionConfig, score_test_points
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, score_multi
from afford_sim.descriptors.tensor import (
    InteractionTensor,
    KeypointSet,
    TensorConfig,
    compute_interaction_tensor,
    place_on_anchor,
)
from afford_sim.errors import ConfigError
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.primitives import bowl_mesh, box_mesh, merge_meshes
from afford_sim.geometry.rotations import yaw_matrices
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.transforms import make_pose

N_KEYPOINTS = 64
CELL_M = 0.01


def _train(
    query: TriangleMesh, scene: TriangleMesh, n_query: int, aff: str, obj: str, seed: int
) -> InteractionTensor:
    rng = np.random.default_rng(seed)
    q = sample_surface(query, n_query, rng).points
    s = sample_surface(scene, 15_000, rng).points
    anchor = np.zeros(3)
    return compute_interaction_tensor(
        q, s, place_on_anchor(q, anchor), anchor, affordance=aff, object_name=obj,
        config=TensorConfig(n_keypoints=N_KEYPOINTS), rng=rng,
    )  # fmt: skip


@pytest.fixture(scope="module")
def table() -> TriangleMesh:
    return box_mesh([-0.3, -0.3, -0.04], [0.3, 0.3, 0.0])


@pytest.fixture(scope="module")
def tensors(table: TriangleMesh) -> list[InteractionTensor]:
    """Place-bowl and Place-box on a table, Fill-bowl under an overhead 'tap'."""
    tap = merge_meshes(table, box_mesh([-0.02, -0.02, 0.08], [0.02, 0.02, 0.1]))
    return [
        _train(bowl_mesh(), table, 5_000, "Place", "bowl", 1),
        _train(box_mesh([-0.04, -0.03, 0.0], [0.04, 0.03, 0.05]), table, 3_000, "Place", "box", 2),
        _train(bowl_mesh(), tap, 5_000, "Fill", "bowl", 3),
    ]


@pytest.fixture(scope="module")
def desc(tensors: list[InteractionTensor]) -> AgglomeratedDescriptor:
    return agglomerate(tensors, AgglomerationConfig(cell_m=CELL_M))


def _inputs(tensors: list[InteractionTensor]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All weighted keypoints (orientation 0), their affordance and keypoint ids."""
    x = np.concatenate([t.keypoints["weighted"].points for t in tensors])
    aff = np.concatenate([np.full(N_KEYPOINTS, a) for a in range(len(tensors))])
    kid = np.concatenate([np.arange(N_KEYPOINTS) for _ in tensors])
    return x, aff, kid


def _nodes(points: np.ndarray, lo: np.ndarray, hi: np.ndarray, cell: float) -> np.ndarray:
    """Nearest grid node (per-axis rounding from the minimum, clamped to the last node)."""
    span = np.floor((hi - lo) / cell + 1e-9)
    return np.minimum(np.rint((points - lo) / cell), span).astype(np.int64)


def _block0(desc: AgglomeratedDescriptor) -> tuple[int, int]:
    return desc.n_cells, int(desc.counts[: desc.n_cells].sum())


# --- smoke and shapes --------------------------------------------------------------------------


def test_shapes_and_names(desc: AgglomeratedDescriptor, tensors: list[InteractionTensor]) -> None:
    n_cells = len(desc.counts)
    n_e = len(desc.weights)
    assert desc.names == [("Place", "bowl"), ("Place", "box"), ("Fill", "bowl")]
    assert desc.centroids.shape == (n_cells, 3) and desc.starts.shape == (n_cells,)
    for arr in (desc.points, desc.vectors):
        assert arr.shape == (n_e, 3)
    for arr in (desc.affordance_ids, desc.orientations, desc.keypoint_ids):
        assert arr.shape == (n_e,) and arr.dtype == np.int64
    assert n_cells % 8 == 0 and n_e % 8 == 0
    assert desc.T_anchor_object.shape == (3, 4, 4)
    assert len(desc.blocked_voxels) == 3 and desc.voxel_m.shape == (3,)
    assert desc.crop_radius_m == pytest.approx(0.5 * max(t.query_diagonal_m for t in tensors))


def test_object_pose_matches_each_tensor(
    desc: AgglomeratedDescriptor, tensors: list[InteractionTensor]
) -> None:
    p = np.array([0.3, -1.2, 0.7])
    for a, t in enumerate(tensors):
        for o in (0, 3, 7):
            np.testing.assert_allclose(desc.object_pose(a, p, o), t.object_pose(p, o), atol=1e-12)


def test_object_poses_are_the_tensors_poses_row_by_row(
    desc: AgglomeratedDescriptor, tensors: list[InteractionTensor]
) -> None:
    rng = np.random.default_rng(3)
    aa = rng.integers(0, len(tensors), 40)
    oo = rng.integers(0, 8, 40)
    pts = rng.uniform(-2.0, 2.0, (40, 3))
    T = desc.object_poses(aa, pts, oo)
    assert T.shape == (40, 4, 4)
    for k in range(40):  # each against the single iT it came from, not the batch's own code
        np.testing.assert_allclose(T[k], tensors[aa[k]].object_pose(pts[k], int(oo[k])),
                                   atol=1e-12)  # fmt: skip
        assert np.array_equal(T[k], desc.object_pose(int(aa[k]), pts[k], int(oo[k])))  # bitwise
    assert desc.object_poses(aa[:0], pts[:0], oo[:0]).shape == (0, 4, 4)


# --- cells -------------------------------------------------------------------------------------


def test_every_entry_lies_in_its_cell(
    desc: AgglomeratedDescriptor, tensors: list[InteractionTensor]
) -> None:
    x, _, _ = _inputs(tensors)
    lo, hi = x.min(axis=0), x.max(axis=0)
    n_c, n_e = _block0(desc)
    entry_nodes = _nodes(desc.points[:n_e], lo, hi, CELL_M)
    cells = desc.entry_cells[:n_e]
    cell_node = {}
    for node, j in zip(map(tuple, entry_nodes), cells.tolist(), strict=True):
        assert cell_node.setdefault(j, node) == node  # all entries of a cell share its node
    assert len(set(cell_node.values())) == n_c  # distinct cells, distinct nodes
    # and every input keypoint falls in one of the cells
    assert {tuple(n) for n in _nodes(x, lo, hi, CELL_M)} == set(cell_node.values())


def test_one_entry_per_affordance_and_orientation_per_cell(
    desc: AgglomeratedDescriptor, tensors: list[InteractionTensor]
) -> None:
    triples = Counter(zip(desc.entry_cells, desc.affordance_ids, desc.orientations, strict=True))
    assert max(triples.values()) == 1
    # every affordance with a keypoint in a cell is represented there
    x, aff, _ = _inputs(tensors)
    lo, hi = x.min(axis=0), x.max(axis=0)
    _, n_e = _block0(desc)
    cells = desc.entry_cells[:n_e].tolist()
    entry_nodes = [tuple(n) for n in _nodes(desc.points[:n_e], lo, hi, CELL_M)]
    node_of_cell = dict(zip(cells, entry_nodes, strict=True))
    input_nodes = [tuple(n) for n in _nodes(x, lo, hi, CELL_M)]
    present = set(zip(input_nodes, aff.tolist(), strict=True))
    kept_aff = desc.affordance_ids[:n_e].tolist()
    kept = {(node_of_cell[j], a) for j, a in zip(cells, kept_aff, strict=True)}
    assert kept == present


def test_kept_entry_is_the_member_closest_to_the_centroid(
    desc: AgglomeratedDescriptor, tensors: list[InteractionTensor]
) -> None:
    x, aff, _ = _inputs(tensors)
    lo, hi = x.min(axis=0), x.max(axis=0)
    nodes = [tuple(n) for n in _nodes(x, lo, hi, CELL_M)]
    _, n_e = _block0(desc)
    for e in range(n_e):
        j = int(desc.entry_cells[e])
        node = tuple(_nodes(desc.points[e : e + 1], lo, hi, CELL_M)[0])
        a = desc.affordance_ids[e]
        members = [i for i, n in enumerate(nodes) if n == node and aff[i] == a]
        d_best = np.linalg.norm(x[members] - desc.centroids[j], axis=1).min()
        assert np.linalg.norm(desc.points[e] - desc.centroids[j]) <= d_best + 1e-15


def test_variant_all_keeps_every_keypoint(tensors: list[InteractionTensor]) -> None:
    d = agglomerate(tensors, AgglomerationConfig(cell_m=CELL_M, variant="all"))
    n_c, n_e = _block0(d)
    assert n_e == 3 * N_KEYPOINTS
    _, aff, kid = _inputs(tensors)
    got = Counter(zip(d.affordance_ids[:n_e].tolist(), d.keypoint_ids[:n_e].tolist(), strict=True))
    assert got == Counter(zip(aff.tolist(), kid.tolist(), strict=True))
    # with every member kept, both centroid rules give the mean of all members
    for j in range(n_c):
        rows = slice(d.starts[j], d.starts[j] + d.counts[j])
        np.testing.assert_allclose(d.centroids[j], d.points[rows].mean(axis=0), atol=1e-15)


@pytest.mark.parametrize("variant", ["agglomerated", "all"])
def test_counts_are_consistent(tensors: list[InteractionTensor], variant: str) -> None:
    d = agglomerate(tensors, AgglomerationConfig(cell_m=CELL_M, variant=variant))
    n_c, n_e = _block0(d)
    assert len(d.weights) == 8 * n_e
    for o in range(8):
        assert d.counts[o * n_c : (o + 1) * n_c].sum() == n_e
        assert np.all(d.orientations[o * n_e : (o + 1) * n_e] == o)
    np.testing.assert_array_equal(d.starts, np.concatenate([[0], np.cumsum(d.counts)[:-1]]))
    direct = Counter(zip(d.orientations.tolist(), d.affordance_ids.tolist(), strict=True))
    expected = np.zeros((8, 3), dtype=np.int64)
    for (o, a), n in direct.items():
        expected[o, a] = n
    np.testing.assert_array_equal(d.entry_counts(), expected)
    sums = np.zeros((3, 8))
    for a, o, w in zip(d.affordance_ids, d.orientations, d.weights, strict=True):
        sums[a, o] += w
    np.testing.assert_allclose(d.group_weight_sums(), sums, rtol=1e-12)
    np.testing.assert_array_equal(np.repeat(np.arange(len(d.counts)), d.counts), d.entry_cells)


def test_block_o_is_block_0_rotated(desc: AgglomeratedDescriptor) -> None:
    n_c, n_e = _block0(desc)
    for o, r in enumerate(yaw_matrices(8)):
        np.testing.assert_allclose(
            desc.centroids[o * n_c : (o + 1) * n_c], desc.centroids[:n_c] @ r.T, atol=1e-15
        )
        np.testing.assert_allclose(
            desc.points[o * n_e : (o + 1) * n_e], desc.points[:n_e] @ r.T, atol=1e-15
        )
        rows = slice(o * n_e, (o + 1) * n_e)
        np.testing.assert_array_equal(desc.vectors[rows], desc.vectors[:n_e])  # unrotated
        np.testing.assert_array_equal(desc.weights[rows], desc.weights[:n_e])
        np.testing.assert_array_equal(desc.affordance_ids[rows], desc.affordance_ids[:n_e])
        np.testing.assert_array_equal(desc.keypoint_ids[rows], desc.keypoint_ids[:n_e])
        np.testing.assert_array_equal(desc.counts[o * n_c : (o + 1) * n_c], desc.counts[:n_c])


def test_reduction_is_reported_in_meta(desc: AgglomeratedDescriptor) -> None:
    m = desc.meta
    assert m["n_keypoints_in"] == 3 * N_KEYPOINTS * 8
    assert m["n_cells"] == len(desc.counts)
    assert m["n_entries"] == len(desc.weights)
    assert m["reduction"] == pytest.approx(m["n_keypoints_in"] / m["n_cells"])
    assert m["reduction"] > 1.0  # 1 cm cells merge keypoints
    assert (m["cell_m"], m["centroid"], m["variant"]) == (CELL_M, "all", "agglomerated")


# --- joint layout (agglo_clean.m: all orientations in one grid) -------------------------------


@pytest.fixture(scope="module")
def joint(tensors: list[InteractionTensor]) -> AgglomeratedDescriptor:
    return agglomerate(tensors, AgglomerationConfig(cell_m=CELL_M, layout="joint"))


def _rotated_inputs(
    tensors: list[InteractionTensor],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 8 rotated copies of every weighted keypoint, their affordance and orientation."""
    x, aff, _ = _inputs(tensors)
    rot = yaw_matrices(8)
    xs = np.concatenate([x @ r.T for r in rot])
    return xs, np.tile(aff, 8), np.repeat(np.arange(8), len(x))


def test_joint_cells_partition_the_rotated_keypoints(
    joint: AgglomeratedDescriptor, desc: AgglomeratedDescriptor, tensors: list[InteractionTensor]
) -> None:
    xs, _, _ = _rotated_inputs(tensors)
    lo, hi = xs.min(axis=0), xs.max(axis=0)
    cell_node: dict[int, tuple[int, ...]] = {}
    for node, j in zip(map(tuple, _nodes(joint.points, lo, hi, CELL_M)), joint.entry_cells.tolist(),
                       strict=True):  # fmt: skip
        assert cell_node.setdefault(j, node) == node
    assert len(set(cell_node.values())) == len(joint.counts) == joint.n_cells
    assert {tuple(n) for n in _nodes(xs, lo, hi, CELL_M)} == set(cell_node.values())
    # orientations share cells, so there are fewer than in the 8 rotated blocks
    assert len(joint.counts) < len(desc.counts)
    assert joint.layout == "joint" and desc.layout == "blocks"
    assert joint.meta["reduction"] == pytest.approx(len(xs) / len(joint.counts))


def test_joint_keeps_one_member_per_affordance_and_orientation(
    joint: AgglomeratedDescriptor, tensors: list[InteractionTensor]
) -> None:
    xs, aff, ori = _rotated_inputs(tensors)
    lo, hi = xs.min(axis=0), xs.max(axis=0)
    cells = joint.entry_cells
    triples = Counter(zip(cells.tolist(), joint.affordance_ids.tolist(),
                          joint.orientations.tolist(), strict=True))  # fmt: skip
    assert max(triples.values()) == 1
    node_of = {j: tuple(n) for j, n in zip(cells.tolist(), _nodes(joint.points, lo, hi, CELL_M),
                                            strict=True)}  # fmt: skip
    present = set(zip(map(tuple, _nodes(xs, lo, hi, CELL_M)), aff.tolist(), ori.tolist(),
                      strict=True))  # fmt: skip
    kept = {(node_of[j], a, o) for j, a, o in triples}
    assert kept == present
    fullest = int(np.argmax(joint.counts))
    assert len(set(joint.orientations[cells == fullest].tolist())) > 1  # orientations share it
    # the kept member is the closest of its (affordance, orientation) to the centroid
    nodes = [tuple(n) for n in _nodes(xs, lo, hi, CELL_M)]
    for e in range(0, len(joint.weights), 7):
        j = int(cells[e])
        a, o = joint.affordance_ids[e], joint.orientations[e]
        members = [i for i, n in enumerate(nodes) if n == node_of[j] and (aff[i], ori[i]) == (a, o)]
        d_best = np.linalg.norm(xs[members] - joint.centroids[j], axis=1).min()
        assert np.linalg.norm(joint.points[e] - joint.centroids[j]) <= d_best + 1e-15


def test_joint_entries_keep_unrotated_vectors_and_counts(
    joint: AgglomeratedDescriptor, tensors: list[InteractionTensor]
) -> None:
    for e in range(0, len(joint.weights), 5):
        ks = tensors[int(joint.affordance_ids[e])].keypoints["weighted"]
        k = int(joint.keypoint_ids[e])
        r = yaw_matrices(8)[int(joint.orientations[e])]
        np.testing.assert_array_equal(joint.vectors[e], ks.vectors[k])
        np.testing.assert_allclose(joint.points[e], r @ ks.points[k], atol=1e-15)
        assert joint.weights[e] == ks.weights[k]
    np.testing.assert_array_equal(joint.starts, np.concatenate([[0], np.cumsum(joint.counts)[:-1]]))
    assert joint.entry_counts().sum() == len(joint.weights)


# --- centroid rules on a hand-made case -------------------------------------------------------


def _hand_tensor(name: str, points: list[list[float]]) -> InteractionTensor:
    pts = np.array(points, dtype=np.float64)
    n = len(pts)
    ks = KeypointSet(pts, np.tile([0.0, 0.0, -0.1], (n, 1)), np.linspace(1.0, 0.5, n), np.arange(n))
    return InteractionTensor(
        affordance="Place", object_name=name, field_points=pts, field_vectors=ks.vectors,
        keypoints={"weighted": ks, "uniform": ks}, T_anchor_object=np.eye(4),
        anchor_scene=np.zeros(3), query_diagonal_m=0.2,
    )  # fmt: skip


@pytest.fixture
def hand_made() -> list[InteractionTensor]:
    """Cell 0 holds a: (0, 0, 0), (0.1, 0, 0) and b: (0.3, 0, 0); cell 1 holds b: (2, 0, 0)."""
    return [
        _hand_tensor("a", [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]),
        _hand_tensor("b", [[0.3, 0.0, 0.0], [2.0, 0.0, 0.0]]),
    ]


def test_centroid_all_is_the_mean_of_all_members(hand_made: list[InteractionTensor]) -> None:
    d = agglomerate(hand_made, AgglomerationConfig(cell_m=1.0, centroid="all"))
    assert d.n_cells == 2
    np.testing.assert_allclose(d.centroids[:2], [[0.4 / 3, 0, 0], [2.0, 0, 0]], atol=1e-15)
    # kept in cell 0: a's member closest to the centroid (0.1, not 0), and b's only member
    assert d.counts[:2].tolist() == [2, 1]
    np.testing.assert_allclose(d.points[:3], [[0.1, 0, 0], [0.3, 0, 0], [2.0, 0, 0]])
    assert d.keypoint_ids[:3].tolist() == [1, 0, 1]


def test_centroid_selected_is_the_mean_of_kept_entries(hand_made: list[InteractionTensor]) -> None:
    d = agglomerate(hand_made, AgglomerationConfig(cell_m=1.0, centroid="selected"))
    np.testing.assert_allclose(d.centroids[:2], [[0.2, 0, 0], [2.0, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(d.points[:3], [[0.1, 0, 0], [0.3, 0, 0], [2.0, 0, 0]])


# --- equivalence with the single-affordance detector ------------------------------------------


@pytest.mark.parametrize("layout", ["blocks", "joint"])
def test_tiny_cells_score_like_the_single_detector(
    tensors: list[InteractionTensor], table: TriangleMesh, layout: str
) -> None:
    tensor = tensors[0]
    d = agglomerate([tensor], AgglomerationConfig(cell_m=1e-5, layout=layout))
    assert len(d.weights) == 8 * N_KEYPOINTS  # one keypoint per cell
    rng = np.random.default_rng(5)
    clutter = rng.uniform([-0.3, -0.3, 0.0], [0.3, 0.3, 0.2], size=(3_000, 3))
    scene_points = np.concatenate([sample_surface(table, 20_000, rng).points, clutter])
    scene = SceneIndex(scene_points)
    test_points = scene_points[rng.choice(len(scene_points), 12, replace=False)]
    single = score_test_points(scene, test_points, tensor, DetectionConfig(sampler="weighted"))
    multi = score_multi(scene, test_points, d, MultiDetectionConfig())
    assert multi.shape == (12, 1, 8)
    np.testing.assert_allclose(multi[:, 0, :], single, atol=1e-9)
    assert single.max() > 0.1  # the comparison is not between zeros


# --- errors ---------------------------------------------------------------------------------


def test_no_tensors_is_refused() -> None:
    with pytest.raises(ConfigError, match="at least one"):
        agglomerate([])


def test_mixed_orientation_counts_are_refused(tensors: list[InteractionTensor]) -> None:
    odd = dataclasses.replace(tensors[1], n_orientations=4)
    with pytest.raises(ConfigError, match="Place-box: has 4 orientations"):
        agglomerate([tensors[0], odd])


def test_rotated_descriptor_is_refused(tensors: list[InteractionTensor]) -> None:
    tilted = tensors[0].transformed(make_pose(yaw_matrices(8)[1]))
    with pytest.raises(ConfigError, match="rotated"):
        agglomerate([tilted])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"cell_m": 0.0}, "cell_m"),
        ({"centroid": "mean"}, "centroid"),
        ({"variant": "x"}, "variant"),
        ({"layout": "rows"}, "layout"),
    ],
)
def test_config_rejects_bad_values(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        AgglomerationConfig(**kwargs)  # type: ignore[arg-type]


def test_each_affordance_keeps_its_crop_radius(tensors: list[InteractionTensor]) -> None:

    wide = [*tensors[:2], dataclasses.replace(tensors[2], crop_override_m=0.45)]
    desc = agglomerate(wide, AgglomerationConfig(cell_m=CELL_M))
    expected = [0.5 * tensors[0].query_diagonal_m, 0.5 * tensors[1].query_diagonal_m, 0.45]
    np.testing.assert_allclose(desc.crop_radii_m, expected)
    assert desc.crop_radius_m == pytest.approx(0.45)  # the test crop holds every affordance's
    # an older file without the radii: the authors' half diagonals
    meta = {k: v for k, v in desc.meta.items() if k != "crop_radii_m"}
    old = dataclasses.replace(desc, meta=meta)
    np.testing.assert_allclose(old.crop_radii_m, 0.5 * desc.query_diagonal_m)


def test_crop_radii_survive_the_file(tensors: list[InteractionTensor], tmp_path) -> None:
    from afford_sim.io.project.agglomerated import read_agglomerated, write_agglomerated

    wide = [*tensors[:2], dataclasses.replace(tensors[2], crop_override_m=0.45)]
    write_agglomerated(tmp_path / "a.npz", agglomerate(wide, AgglomerationConfig(cell_m=CELL_M)))
    assert read_agglomerated(tmp_path / "a.npz").crop_radius_m == pytest.approx(0.45)


@pytest.mark.parametrize("layout", ["blocks", "joint"])
def test_selected_affordances_score_as_in_the_whole_descriptor(
    tensors: list[InteractionTensor], table: TriangleMesh, layout: str
) -> None:
    from afford_sim.descriptors.agglomeration import select_affordances

    whole = agglomerate(tensors, AgglomerationConfig(cell_m=CELL_M, layout=layout))
    part = select_affordances(whole, [("Fill", "bowl"), ("Place", "bowl")])
    assert part.names == [("Fill", "bowl"), ("Place", "bowl")]
    assert len(part.weights) < len(whole.weights) and len(part.counts) <= len(whole.counts)
    assert part.starts[-1] + part.counts[-1] == len(part.weights)
    rng = np.random.default_rng(4)
    scene = SceneIndex(sample_surface(table, 20_000, rng).points)
    tp = np.column_stack([rng.uniform(-0.1, 0.1, (6, 2)), np.zeros(6)])
    full = score_multi(scene, tp, whole, MultiDetectionConfig())
    sub = score_multi(scene, tp, part, MultiDetectionConfig())
    np.testing.assert_allclose(sub, full[:, [2, 0]], atol=1e-12)
    assert full[:, [2, 0]].max() > 0.1  # the comparison is not between zeros
    with pytest.raises(ConfigError, match="Sit-chair"):
        select_affordances(whole, [("Sit", "chair")])


def test_selection_subsets_only_per_affordance_meta(tensors: list[InteractionTensor]) -> None:
    from afford_sim.descriptors.agglomeration import select_affordances

    whole = agglomerate(tensors, AgglomerationConfig(cell_m=CELL_M))
    n = whole.n_affordances
    whole.meta["crop_radii_m"] = [0.1 * (a + 1) for a in range(n)]
    whole.meta["source_files"] = [f"file{a}.npz" for a in range(n)]  # a list, not per affordance
    part = select_affordances(whole, [whole.names[2], whole.names[0]])
    assert part.meta["crop_radii_m"] == pytest.approx([0.3, 0.1])
    np.testing.assert_allclose(part.crop_radii_m, [0.3, 0.1])
    assert part.meta["source_files"] == [f"file{a}.npz" for a in range(n)]
    assert part.meta["n_affordances"] == 2
