"""The lazy nearest-point field of the field path: what it fills is the exact nearest point."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from afford_sim.errors import ConfigError
from afford_sim.geometry.bucket_grid import build_bucket_grid
from afford_sim.geometry.nearest_field import UNKNOWN, build_nearest_field


def _scene(rng: np.random.Generator) -> np.ndarray:
    """A noisy table top with a box on it, metres."""
    top = np.c_[rng.uniform(-0.4, 0.4, (6000, 2)), rng.normal(0.0, 0.002, 6000)]
    box = rng.uniform([0.0, 0.0, 0.0], [0.1, 0.08, 0.12], (1500, 3))
    return np.concatenate([top, box])


def test_empty_field_has_no_memory_and_refuses_bad_steps() -> None:
    grid = build_bucket_grid(_scene(np.random.default_rng(0)), bucket_m=0.03)
    field = build_nearest_field(grid, (0.01, 0.02), margin_m=0.1)
    assert field.n_levels == 2 and field.n_blocks == 0 and field.n_known == 0
    lo = grid.points.min(axis=0) - 0.1
    np.testing.assert_allclose(field.origin, [lo, lo])
    hi = grid.points.max(axis=0) + 0.1
    assert np.all(field.origin[0] + (field.dims[0] - 1) * 0.01 >= hi)  # the box is covered
    with pytest.raises(ConfigError, match="positive metres"):
        build_nearest_field(grid, (0.0,), margin_m=0.1)
    with pytest.raises(ConfigError, match="margin_m"):
        build_nearest_field(grid, (0.01,), margin_m=-1.0)
    far = build_bucket_grid(np.array([[0.0, 0.0, 0.0], [40.0, 40.0, 10.0]]), bucket_m=1.0)
    with pytest.raises(ConfigError, match="field_levels"):  # 1.6e11 nodes at 1 cm: refused
        build_nearest_field(far, (0.01,), margin_m=0.0)


def test_the_kernel_reads_the_layout_this_module_writes() -> None:
    pytest.importorskip("numba")
    from afford_sim.descriptors import _multi_field_jit as jit
    from afford_sim.geometry.nearest_field import BLOCK_SHIFT

    assert (jit._SHIFT, jit._UNKNOWN) == (BLOCK_SHIFT, UNKNOWN)


def test_reserve_gives_memory_once_per_block() -> None:
    grid = build_bucket_grid(_scene(np.random.default_rng(1)), bucket_m=0.03)
    field = build_nearest_field(grid, (0.02,), margin_m=0.05)
    mark = np.zeros(len(field.block_of), dtype=bool)
    mark[[3, 7, 11]] = True
    assert field.reserve(mark) == 3 and field.n_blocks == 3
    assert np.all(field.nodes == UNKNOWN)
    mark[[7, 20]] = True
    assert field.reserve(mark) == 1 and field.n_blocks == 4  # 3, 7, 11 kept their memory
    assert sorted(field.block_of[[3, 7, 11, 20]].tolist()) == [0, 1, 2, 3]


def test_filled_nodes_hold_the_exact_nearest_point() -> None:
    """After a field-path pass, every node the queries filled holds a nearest scene point of
    the node (checked against a KD-tree), and nodes nobody needed stay unknown."""
    pytest.importorskip("numba")
    from afford_sim.descriptors.multi_field import score_field

    rng = np.random.default_rng(2)
    pts = _scene(rng)
    grid = build_bucket_grid(pts, bucket_m=0.03)
    field = build_nearest_field(grid, (0.01, 0.02), margin_m=0.3)
    # two cells, one per level, each with one entry of a long vector straight down
    offsets = np.array([[0.0, 0.0, 0.15], [0.05, 0.0, 0.25]])
    vrot = np.array([[0.0, 0.0, -0.15], [0.0, 0.0, -0.25]])
    mag = np.linalg.norm(vrot, axis=1)
    tables = (vrot, 1.0 / mag**2, np.ones(2), np.full(2, 3.0), np.array([0, 1]))
    tests = pts[rng.choice(6000, 40, replace=False)]
    sums, alive, n_exact = score_field(
        grid, field, tests, offsets, np.full(2, 1.0), np.array([0, 1]), np.array([0, 1]),
        np.array([1, 1]), tables, np.ones(2), 0.6,
    )  # fmt: skip
    assert alive.all() and sums.shape == (40, 2) and np.all(sums > 0)
    assert n_exact.sum() == 0  # every query was looked up (all inside the field and the crop)
    known = np.flatnonzero(field.nodes != UNKNOWN)
    assert 0 < len(known) < len(field.nodes)
    # node positions of the known slots
    side = 4
    tree = cKDTree(grid.points)
    for lev in range(2):
        lo, hi = field.block_start[lev], field.block_start[lev + 1]
        bd = field.block_dims[lev]
        for slot_block in np.flatnonzero(field.block_of[lo:hi] >= 0):
            blk = field.block_of[lo + slot_block]
            bx, rest = divmod(int(slot_block), int(bd[1] * bd[2]))
            by, bz = divmod(rest, int(bd[2]))
            for local in range(64):
                k = field.nodes[blk * 64 + local]
                if k == UNKNOWN:
                    continue
                ix, rem = divmod(local, side * side)
                iy, iz = divmod(rem, side)
                node = field.origin[lev] + field.step_m[lev] * np.array(
                    [bx * side + ix, by * side + iy, bz * side + iz]
                )
                d_true, _ = tree.query(node)
                assert np.linalg.norm(grid.points[k] - node) == pytest.approx(d_true, abs=1e-12)
    # a second pass over the same points fills nothing new and gives the same sums
    before = field.nodes.copy()
    again, _, _ = score_field(
        grid, field, tests, offsets, np.full(2, 1.0), np.array([0, 1]), np.array([0, 1]),
        np.array([1, 1]), tables, np.ones(2), 0.6,
    )  # fmt: skip
    np.testing.assert_array_equal(field.nodes, before)
    np.testing.assert_array_equal(again, sums)
    # groups a test point may not accept are not scored, with or without a threshold
    allowed = np.ones((40, 2), dtype=bool)
    allowed[::2, 1] = False
    for threshold in (None, 0.0):
        masked, _, _ = score_field(
            grid, field, tests, offsets, np.full(2, 1.0), np.array([0, 1]), np.array([0, 1]),
            np.array([1, 1]), tables, np.ones(2), 0.6, threshold=threshold, allowed=allowed,
        )  # fmt: skip
        np.testing.assert_array_equal(masked[allowed], sums[allowed])
        assert np.all(masked[~allowed] == 0.0)
