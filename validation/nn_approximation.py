"""How far approximate nearest neighbours move multi-affordance scores (issue 4's speed target).

The only way we know to answer 88,816 nearest-neighbour queries per test point in the ~22 ns each
that 1,000 test points/s on two cores needs is a precomputed field: the answer of the nearest
grid node instead of the query's own. This script measures what that does to the scores, the
issue's accuracy rule being "within 0.01 of the exact reference". For each grid step ``h`` it
replaces the exact nearest scene point of every query (placed cell centroid) by the exact
nearest point of the query's grid node, optionally keeping the exact answer for cells with a
short provenance vector (``|v| < L``, where scores are most sensitive), and reports the largest
score difference over every (test point, affordance, orientation).

Usage::

    python validation/nn_approximation.py [--test-points 24] [--dense-points 2000000] [--seed 0]

Ends with one JSON line. Crops are ignored on both sides (exact and approximate), which makes the
comparison fair and slightly favours the approximation.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, kernel_tables
from afford_sim.geometry.mesh import TriangleMesh
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io import read_geometry
from afford_sim.io.project.tensor import read_tensor

_ROOT = Path(__file__).resolve().parents[1]
_KITCHEN = _ROOT.parent / "shared" / "data" / "real" / "kitchen5.ply"
STEPS_M = (0.002, 0.004, 0.01)
EXACT_BELOW_M = (0.0, 0.01, 0.02, 0.05)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--library", type=Path, default=_ROOT / "descriptors" / "library")
    ap.add_argument("--kitchen", type=Path, default=_KITCHEN)
    ap.add_argument("--test-points", type=int, default=24)
    ap.add_argument("--dense-points", type=int, default=2_000_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if not args.kitchen.exists():
        raise SystemExit(f"{args.kitchen}: not found; pass --kitchen PATH to kitchen5.ply")
    t_start = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    tensors = [read_tensor(f) for f in sorted(args.library.glob("*.npz"))]
    desc = agglomerate(tensors, AgglomerationConfig(cell_m=0.01))
    kitchen = read_geometry(args.kitchen)
    if not isinstance(kitchen, TriangleMesh):
        raise SystemExit(f"{args.kitchen}: expected a mesh (its triangles are sampled)")
    dense = sample_surface(kitchen, args.dense_points, rng).points
    tree = cKDTree(dense)
    test_points = kitchen.vertices[rng.choice(len(kitchen.vertices), args.test_points, False)]
    (v_rot, inv_mag2, amp, rate, group), bound, norm = kernel_tables(
        desc, MultiDetectionConfig(method="compiled")
    )
    cells = desc.entry_cells
    shortest = np.full(len(desc.counts), np.inf)
    np.minimum.at(shortest, cells, 1.0 / np.sqrt(inv_mag2))
    safe = np.where(norm > 0, norm, 1.0)

    def scores(t: np.ndarray) -> np.ndarray:
        found = np.linalg.norm(t, axis=1) < bound  # the compiled path's bounded search
        d = t[cells] - v_rot
        u = np.einsum("ij,ij->i", d, d) * inv_mag2 * rate
        term = np.where(found[cells] & (u < 40.0), amp * np.exp(-u), 0.0)
        s = np.bincount(group, weights=term, minlength=len(norm))
        return np.where(norm > 0, s / safe, 0.0)

    worst = {(h, L): 0.0 for h in STEPS_M for L in EXACT_BELOW_M}
    changed = {(h, L): 0 for h in STEPS_M for L in EXACT_BELOW_M}
    for p in test_points:
        q = p + desc.centroids
        _, k = tree.query(q, workers=-1)
        exact = scores(dense[k] - q)
        for h in STEPS_M:
            _, kn = tree.query((np.floor(q / h) + 0.5) * h, workers=-1)
            for L in EXACT_BELOW_M:
                ka = np.where(shortest >= L, kn, k)
                diff = np.abs(scores(dense[ka] - q) - exact)
                worst[(h, L)] = max(worst[(h, L)], float(diff.max()))
                changed[(h, L)] += int((diff > 0.01).sum())
    n = args.test_points * len(norm)
    print(f"{args.test_points} kitchen5 vertices, {desc.meta['n_cells']:,} cells, "
          f"{len(norm)} (affordance, orientation) groups; largest |score - exact|:")
    print("grid step | exact below |v| < L | max diff | share of scores off by > 0.01")
    for (h, L), w in worst.items():
        print(f"{h * 1e3:6.0f} mm | {L * 1e2:4.0f} cm (cells {np.mean(shortest < L):.2f}) | "
              f"{w:.4f} | {changed[(h, L)] / n:.4f}")
    print(f"({time.perf_counter() - t_start:.0f} s)")
    print(json.dumps({
        "bench": "nn_approximation", "test_points": args.test_points,
        "dense_points": args.dense_points, "accuracy_rule": 0.01,
        "rows": [{"step_m": h, "exact_below_m": L, "exact_cells": float(np.mean(shortest < L)),
                  "max_diff": w, "share_over_0_01": changed[(h, L)] / n}
                 for (h, L), w in worst.items()],
    }))  # fmt: skip


if __name__ == "__main__":
    main()
