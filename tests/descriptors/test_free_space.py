"""The free-space check: blocked voxels of the object and scene points inside them."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest

from afford_sim.descriptors.free_space import (
    FreeSpaceConfig,
    blocked_reach_m,
    blocked_voxels,
    count_blocking_points,
    voxel_keys,
)
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.errors import ConfigError
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.sampling import sample_surface
from afford_sim.geometry.transforms import random_rigid_transform

H = 0.005  # voxel edge of these tests, metres


def _cells(points: np.ndarray) -> set[tuple[int, ...]]:
    return {tuple(c) for c in np.floor(points / H).astype(np.int64)}


@pytest.fixture
def box_on_plane(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A 6 cm box hovering 3 mm above a plane at z = 0 (anchor frame), both densely sampled."""
    box = sample_surface(box_mesh([-0.03, -0.03, 0.003], [0.03, 0.03, 0.063]), 30_000, rng).points
    plane = np.c_[rng.uniform(-0.2, 0.2, (40_000, 2)), np.zeros(40_000)]
    return box, plane


def test_voxel_keys_are_injective(rng: np.random.Generator) -> None:
    cells = np.array(list(itertools.product([-3, -1, 0, 1, 2**19], repeat=3)), dtype=np.int64)
    keys = voxel_keys(cells)
    assert keys.shape == (len(cells),) and keys.dtype == np.int64
    assert len(np.unique(keys)) == len(cells)
    np.testing.assert_array_equal(voxel_keys(cells.copy()), keys)


@pytest.mark.parametrize("dilation", [0, 1, 2])
def test_blocked_voxels_are_object_cells_away_from_the_contact(
    box_on_plane: tuple[np.ndarray, np.ndarray], dilation: int
) -> None:
    box, plane = box_on_plane
    config = FreeSpaceConfig(voxel_m=H, contact_dilation=dilation)
    blocked = blocked_voxels(box, plane, config)
    assert blocked.ndim == 2 and blocked.shape[1] == 3 and blocked.dtype == np.int64
    # Independent set computation: object cells minus the dilated cells of the scene near it.
    contact = _cells(plane[np.all(np.abs(plane[:, :2]) < 0.05, axis=1)])
    steps = range(-dilation, dilation + 1)
    allowed = {
        (x + i, y + j, z + k) for x, y, z in contact for i in steps for j in steps for k in steps
    }
    expected = _cells(box) - allowed
    assert {tuple(c) for c in blocked} == expected
    assert len(np.unique(blocked, axis=0)) == len(blocked)
    # Sorted by key, and no blocked cell lies in the contact band z < (dilation + 1) * H.
    assert np.all(np.diff(voxel_keys(blocked)) > 0)
    assert blocked[:, 2].min() == dilation + 1
    # The object's top face is blocked.
    assert blocked[:, 2].max() == int(np.floor(0.063 / H))


def test_no_scene_near_the_object_blocks_every_object_cell(
    box_on_plane: tuple[np.ndarray, np.ndarray],
) -> None:
    box, plane = box_on_plane
    blocked = blocked_voxels(box, plane - [0, 0, 1.0], FreeSpaceConfig(voxel_m=H))
    assert {tuple(c) for c in blocked} == _cells(box)


def test_count_blocking_points_counts_a_plane_through_the_object(
    box_on_plane: tuple[np.ndarray, np.ndarray], rng: np.random.Generator
) -> None:
    box, plane = box_on_plane
    blocked = blocked_voxels(box, plane, FreeSpaceConfig(voxel_m=H))
    blocked_set = {tuple(c) for c in blocked}
    point = np.array([1.0, 2.0, 0.5])  # the test point the anchor is put on, world frame
    # A shelf board through the box at 3.1 cm height, and the support plane itself.
    board = np.c_[rng.uniform(-0.1, 0.1, (5000, 2)), np.full(5000, 0.031)] + point
    support = plane + point
    n_board = count_blocking_points(blocked, board, point, np.eye(3), H)
    want = sum(tuple(c) in blocked_set for c in np.floor((board - point) / H).astype(int))
    assert n_board == want > 100
    assert count_blocking_points(blocked, support, point, np.eye(3), H) == 0
    far = board + np.array([0.0, 0.0, 1.0])
    assert count_blocking_points(blocked, far, point, np.eye(3), H) == 0


def test_count_blocking_points_follows_the_orientation(
    box_on_plane: tuple[np.ndarray, np.ndarray], rng: np.random.Generator
) -> None:
    box, plane = box_on_plane
    blocked = blocked_voxels(box, plane, FreeSpaceConfig(voxel_m=H))
    # A post along the box's +x face (x = 0.03), in the voxel column just outside it: found at
    # yaw 0 and missed 10 cm away; turning object and post together by 180 degrees finds it again.
    post = np.c_[np.full(500, 0.0325), np.full(500, 0.0021), rng.uniform(0.02, 0.05, 500)]
    point = np.zeros(3)
    r180 = yaw_matrix(np.pi)
    assert count_blocking_points(blocked, post, point, np.eye(3), H) > 0
    away = post + np.array([0.1, 0.0, 0.0])
    assert count_blocking_points(blocked, away, point, np.eye(3), H) == 0
    n_turned = count_blocking_points(blocked, post @ r180.T, point, r180, H)
    assert n_turned == count_blocking_points(blocked, post, point, np.eye(3), H)
    # Any rigid placement: moving object and scene points together keeps the count.
    pose = random_rigid_transform(rng)
    pts = np.concatenate([post, plane[:2000]])
    moved = pts @ pose[:3, :3].T + pose[:3, 3]
    n_moved = count_blocking_points(blocked, moved, pose[:3, 3], pose[:3, :3], H)
    assert n_moved == count_blocking_points(blocked, pts, point, np.eye(3), H)


def test_count_blocking_points_empty_inputs() -> None:
    blocked = np.array([[0, 0, 1]], dtype=np.int64)
    assert count_blocking_points(np.zeros((0, 3), np.int64), np.ones((4, 3)), np.zeros(3),
                                 np.eye(3), H) == 0  # fmt: skip
    assert count_blocking_points(blocked, np.zeros((0, 3)), np.zeros(3), np.eye(3), H) == 0
    assert count_blocking_points(blocked, np.array([[0.001, 0.001, 0.006]]), np.zeros(3),
                                 np.eye(3), H) == 1  # fmt: skip


@pytest.mark.parametrize(("voxel_m", "dilation"), [(0.0, 1), (-0.01, 1), (0.005, -1)])
def test_free_space_config_errors(voxel_m: float, dilation: int) -> None:
    with pytest.raises(ConfigError):
        FreeSpaceConfig(voxel_m=voxel_m, contact_dilation=dilation)


def test_blocked_reach_bounds_every_point_of_every_blocked_voxel() -> None:
    cells = np.array([[0, 0, 0], [-2, 0, 1], [3, -4, -1]])
    h = 0.01
    reach = blocked_reach_m(cells, h)
    assert reach == pytest.approx(np.linalg.norm([4, 5, 2]) * h)  # far corner of (3, -4, -1)
    inside = (cells[:, None, :] + np.random.default_rng(0).random((1, 500, 3))) * h
    assert np.linalg.norm(inside, axis=2).max() <= reach
    assert blocked_reach_m(np.zeros((0, 3), dtype=np.int64), h) == 0.0


# -- one blocking-point threshold, in code and docs --------------------------------------------

METHOD_NOTES = Path(__file__).resolve().parents[2] / "docs" / "method-notes.md"


def test_one_blocking_threshold_in_both_detectors_and_the_method_notes() -> None:
    from afford_sim.descriptors.detection import DetectionConfig
    from afford_sim.descriptors.free_space import FREE_SPACE_MIN_POINTS
    from afford_sim.descriptors.multi_detection import MultiDetectionConfig

    assert DetectionConfig().free_space_min_points == FREE_SPACE_MIN_POINTS
    assert MultiDetectionConfig().free_space_min_points == FREE_SPACE_MIN_POINTS
    if not METHOD_NOTES.is_file():
        pytest.skip(f"{METHOD_NOTES} is absent (an installed wheel has no docs)")
    row = next(
        line for line in METHOD_NOTES.read_text(encoding="utf-8").splitlines()
        if line.startswith("| free-space check |")
    )  # fmt: skip
    stated = {int(n) for n in re.findall(r"≥ (\d+) (?:blocking|scene) points", row)}
    assert stated == {FREE_SPACE_MIN_POINTS}, row


def test_single_detection_rejects_at_the_blocking_threshold_and_not_below(
    place_bowl_tensor: InteractionTensor,
) -> None:
    # A flat floor the bowl stands on freely, plus k points inside one blocked voxel of the bowl
    # placed at orientation 0: the placement is kept with k - 1 and rejected with k.
    from afford_sim.descriptors.detection import DetectionConfig, detect_affordance
    from afford_sim.descriptors.free_space import FREE_SPACE_MIN_POINTS

    tensor = place_bowl_tensor
    rng = np.random.default_rng(3)
    floor = np.c_[rng.uniform(-0.3, 0.3, (40_000, 2)), np.zeros(40_000)]
    point = np.zeros((1, 3))
    cell = tensor.blocked_voxels[np.argmax(tensor.blocked_voxels[:, 2])]  # a top rim cell
    centre = (cell + 0.5) * tensor.voxel_m
    R0 = tensor.orientation_rotations()[0]
    config = DetectionConfig(threshold=0.0, mode="all", normal_check=False)
    kept = {}
    for k in (FREE_SPACE_MIN_POINTS - 1, FREE_SPACE_MIN_POINTS):
        inside = centre + rng.uniform(-0.2, 0.2, (k, 3)) * tensor.voxel_m
        scene = SceneIndex(np.concatenate([floor, inside @ R0.T]))
        result = detect_affordance(scene, point, tensor, config)
        kept[k] = any(d.orientation == 0 for d in result.detections)
    assert kept == {FREE_SPACE_MIN_POINTS - 1: True, FREE_SPACE_MIN_POINTS: False}
