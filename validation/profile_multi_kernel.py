"""Where the compiled multi-affordance kernel spends its time: search against scoring.

Issue 16's 1,000 test points/s leaves about 45 ns per cell; this script shows where the time goes
today, on the default kitchen's simulated scan (1M points) and the demo's test points, joint grid
at 1 cm. The kernel itself with no entries to score (search only; also split by the cells'
shortest provenance vector), and a copy of its scoring loop over given nearest points, in one
process. Figures in ``validation/RESULTS.md`` (issue 16, third session).

Usage::

    python validation/profile_multi_kernel.py [--test-points 128]

About a minute on 2 cores. Ends with one JSON line.
"""

# mypy: disable-error-code="no-untyped-def"

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from numba import njit, prange

from afford_sim.descriptors._multi_kernel import nearest_in_crops_compiled, score_cells_compiled
from afford_sim.descriptors.multi_detection import (
    MultiDetectionConfig,
    _morton_order,
    kernel_tables,
    score_multi,
)
from afford_sim.geometry.bucket_grid import build_bucket_grid
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.pipeline.detect import library_descriptor
from afford_sim.pipeline.scene import load_default_kitchen


@njit(parallel=True, nogil=True)
def _score(tests, offsets, nn, cstart, ccount, vrot, coef, amp, group, pts, out):
    # the kernel's scoring loop, for nearest points found beforehand
    for i in prange(tests.shape[0]):
        for j in range(offsets.shape[0]):
            k = nn[i, j]
            if k < 0:
                continue
            tx = pts[k, 0] - tests[i, 0] - offsets[j, 0]
            ty = pts[k, 1] - tests[i, 1] - offsets[j, 1]
            tz = pts[k, 2] - tests[i, 2] - offsets[j, 2]
            for e in range(cstart[j], cstart[j] + ccount[j]):
                dx, dy, dz = tx - vrot[e, 0], ty - vrot[e, 1], tz - vrot[e, 2]
                u = (dx * dx + dy * dy + dz * dz) * coef[e]
                if u < 40.0:
                    out[i, group[e]] += amp[e] * np.exp(-u)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--test-points", type=int, default=128)
    args = ap.parse_args()
    scene = load_default_kitchen(np.random.default_rng(0), 800)
    desc = library_descriptor()
    config = MultiDetectionConfig(method="compiled")
    tp = np.ascontiguousarray(scene.test_points[: args.test_points])
    n = len(tp)
    grid = build_bucket_grid(scene.cloud, bucket_m=config.bucket_m)
    index = SceneIndex(scene.cloud)
    score_multi(index, tp[:2], desc, config, grid=grid)  # numba load
    t0 = time.perf_counter()
    score_multi(index, tp, desc, config, grid=grid)
    t_full = time.perf_counter() - t0
    (vrot, inv_mag2, amp, rate, group), bound, norm = kernel_tables(desc, config)
    order = _morton_order(desc.centroids)
    off = np.ascontiguousarray(desc.centroids[order])
    bound = bound[order]
    tables = (vrot, inv_mag2, amp, rate, group)

    def search(cells: np.ndarray) -> float:
        """The kernel itself (same seeds, same bounds) with no entries to score."""
        none = np.zeros(int(cells.sum()), dtype=np.int64)
        t = time.perf_counter()
        score_cells_compiled(grid, tp, off[cells], bound[cells], none, none, tables, len(norm),
                             desc.crop_radius_m)  # fmt: skip
        return time.perf_counter() - t

    t_search = search(np.ones(len(off), dtype=bool))
    # every cell's nearest crop point (index into the cloud), for the scoring loop alone
    queries = (tp[:, None, :] + off[None, :, :]).reshape(-1, 3)
    nn, _ = nearest_in_crops_compiled(grid, queries, np.repeat(tp, len(off), axis=0),
                                      desc.crop_radius_m, np.tile(bound, n))  # fmt: skip
    nn = nn.reshape(n, len(off))
    del queries
    coef = inv_mag2 * rate
    cs, cc = desc.starts[order], desc.counts[order]
    out = np.zeros((n, len(norm)))
    _score(tp[:1].copy(), off, nn[:1].copy(), cs, cc, vrot, coef, amp, group, scene.cloud,
           out[:1].copy())  # fmt: skip
    t = time.perf_counter()
    _score(tp, off, nn, cs, cc, vrot, coef, amp, group, scene.cloud, out)
    t_score = time.perf_counter() - t
    print(f"default kitchen, {len(scene.cloud):,} points, {n} test points, {len(off):,} cells")
    print(f"whole kernel {n / t_full:.1f} test points/s; search only {n / t_search:.1f}; "
          f"scoring only {n / t_score:.0f}")  # fmt: skip
    mag = np.linalg.norm(vrot, axis=1)
    shortest = np.full(len(desc.counts), np.inf)
    np.minimum.at(shortest, desc.entry_cells, mag)
    shortest = shortest[order]
    classes = {}
    for lo, hi in ((0.0, 0.02), (0.02, 0.05), (0.05, np.inf)):
        cells = (shortest >= lo) & (shortest < hi)
        dt = search(cells)
        ms = dt / n * 1e3
        ns = dt / n / cells.sum() * 2e9  # two threads: core time per search
        print(f"  shortest vector [{lo * 100:.0f}, {hi * 100:.0f}) cm: {cells.mean():.0%} of "
              f"cells, {ms:.2f} ms per test point, {ns:.0f} ns of core per search")  # fmt: skip
        classes[f"{lo}-{hi}"] = {"share": float(cells.mean()), "ms_per_test_point": ms,
                                 "ns_per_search": ns}  # fmt: skip
    print(json.dumps({"bench": "profile_multi_kernel", "test_points": n, "cells": len(off),
                      "kernel_points_per_s": n / t_full, "search_points_per_s": n / t_search,
                      "scoring_points_per_s": n / t_score,
                      "by_shortest_vector": classes}))  # fmt: skip


if __name__ == "__main__":
    main()
