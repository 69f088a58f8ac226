"""The compiled free-space pass counts exactly what count_blocking_points counts (capped)."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.descriptors.free_space import (
    FreeSpaceConfig,
    blocked_voxels,
    count_blocking_points,
)
from afford_sim.descriptors.free_space_compiled import blocked_tables, count_blocked_compiled
from afford_sim.geometry.bucket_grid import build_bucket_grid
from afford_sim.geometry.primitives import bowl_mesh, box_mesh
from afford_sim.geometry.rotations import yaw_matrices
from afford_sim.geometry.sampling import sample_surface

pytest.importorskip("numba")


@pytest.fixture(scope="module")
def objects() -> tuple[list[np.ndarray], np.ndarray]:
    """Blocked voxels of a box and a bowl on a plane (5 mm and 7 mm voxels), and one empty."""
    rng = np.random.default_rng(3)
    plane = np.c_[rng.uniform(-0.3, 0.3, (30_000, 2)), np.zeros(30_000)]
    box = sample_surface(box_mesh([-0.05, -0.03, 0.003], [0.05, 0.03, 0.083]), 20_000, rng).points
    bowl = sample_surface(bowl_mesh(), 20_000, rng).points + np.array([0.0, 0.0, 0.003])
    cells = [
        blocked_voxels(box, plane, FreeSpaceConfig(voxel_m=0.005)),
        blocked_voxels(bowl, plane, FreeSpaceConfig(voxel_m=0.007)),
        np.zeros((0, 3), dtype=np.int64),
    ]
    return cells, np.array([0.005, 0.007, 0.005])


def _cluttered_scene(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A floor with random boxes, and test points on the floor among them."""
    rng = np.random.default_rng(seed)
    meshes = [box_mesh([-0.5, -0.5, -0.02], [0.5, 0.5, 0.0])] + [
        box_mesh(lo, lo + rng.uniform(0.02, 0.15, 3))
        for lo in rng.uniform([-0.4, -0.4, -0.01], [0.3, 0.3, 0.05], size=(12, 3))
    ]
    pts = np.concatenate([sample_surface(m, 8_000, rng).points for m in meshes])
    test = np.c_[rng.uniform(-0.4, 0.4, (25, 2)), np.zeros(25)]
    return pts, test


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("bucket_m", [0.01, 0.03])
def test_counts_equal_the_reference_up_to_the_cap(
    objects: tuple[list[np.ndarray], np.ndarray], seed: int, bucket_m: float
) -> None:
    cells, voxel_m = objects
    scene, test = _cluttered_scene(seed)
    grid = build_bucket_grid(scene, bucket_m=bucket_m)
    tables = blocked_tables(cells, voxel_m)
    rot = yaw_matrices(8)
    rng = np.random.default_rng(seed)
    k = 120
    ii, aa, oo = rng.integers(0, len(test), k), rng.integers(0, 3, k), rng.integers(0, 8, k)
    want = np.array([
        count_blocking_points(cells[a], scene, test[i], rot[o], float(voxel_m[a]))
        for i, a, o in zip(ii, aa, oo, strict=True)
    ])  # fmt: skip
    assert (want == 0).any() and (want >= 5).sum() > 10  # both verdicts occur
    for cap in (1, 5, 10**9):  # 10**9: no early stop, the full count
        got = count_blocked_compiled(grid, test, tables, (ii, aa, oo), rot, cap)
        np.testing.assert_array_equal(got, np.minimum(want, cap))


def test_any_rotation_and_far_or_empty_cases(objects: tuple[list[np.ndarray], np.ndarray]) -> None:
    cells, voxel_m = objects
    scene, test = _cluttered_scene(2)
    rng = np.random.default_rng(2)
    angles = rng.uniform(0, 2 * np.pi, 6)
    c, s = np.cos(angles), np.sin(angles)
    rot = np.zeros((6, 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    grid = build_bucket_grid(scene, bucket_m=0.03)
    tables = blocked_tables(cells, voxel_m)
    far = np.array([[5.0, 5.0, 5.0]])  # outside the grid: nothing to count
    pts = np.concatenate([test, far])
    ii = np.repeat(np.arange(len(pts)), 6 * 3)
    aa = np.tile(np.repeat(np.arange(3), 6), len(pts))
    oo = np.tile(np.arange(6), 3 * len(pts))
    got = count_blocked_compiled(grid, pts, tables, (ii, aa, oo), rot, 10**9)
    want = [
        count_blocking_points(cells[a], scene, pts[i], rot[o], float(voxel_m[a]))
        for i, a, o in zip(ii, aa, oo, strict=True)
    ]
    np.testing.assert_array_equal(got, want)
    assert got[ii == len(pts) - 1].sum() == 0 and got[aa == 2].sum() == 0
    none = count_blocked_compiled(grid, pts, tables, (ii[:0], aa[:0], oo[:0]), rot, 5)
    assert none.shape == (0,)


def test_blocked_tables_pack_each_affordance(objects: tuple[list[np.ndarray], np.ndarray]) -> None:
    cells, voxel_m = objects
    tables = blocked_tables(cells, voxel_m)
    assert tables.dims[2].tolist() == [0, 0, 0] and tables.start[3] == tables.start[2]
    for a in (0, 1):
        occ = tables.occupied[tables.start[a] : tables.start[a + 1]].reshape(tables.dims[a])
        back = np.argwhere(occ) + tables.lo[a]
        np.testing.assert_array_equal(back, cells[a][np.lexsort(cells[a].T[::-1])])
