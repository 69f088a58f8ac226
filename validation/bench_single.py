"""Benchmark of the single-affordance iT: training time and detection throughput on kitchen5.

Measures, in one run on this machine:

- training time of Place-bowl on the demo table top at the authors' densities (100k query
  points, 300k scene points);
- scene preparation (dense sampling of kitchen5's triangles + KD-tree);
- detection throughput (test points/s) of the fast path and of the faithful reference path
  (crop + KD-tree per test point, like the original), on the same test points (1 % of the
  kitchen's vertices, as the authors sample), and the speed-up between them;
- the largest score difference between the two paths (they must agree).

Usage::

    python validation/bench_single.py [--dense-points 2000000] [--seed 0]

Needs ``../shared/data/real/kitchen5.ply`` (or ``--kitchen PATH``). Ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from afford_sim.descriptors.detection import DetectionConfig, score_test_points, select_test_points
from afford_sim.descriptors.tensor import compute_interaction_tensor, place_on_anchor
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io import read_geometry
from afford_sim.scenes.example import demo_query_object, demo_training_table

_DEFAULT_KITCHEN = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "kitchen5.ply"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kitchen", type=Path, default=_DEFAULT_KITCHEN)
    ap.add_argument("--dense-points", type=int, default=2_000_000)
    ap.add_argument("--sample", type=float, default=0.01)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if not args.kitchen.exists():
        raise SystemExit(f"{args.kitchen}: not found; pass --kitchen PATH to kitchen5.ply")
    rng = np.random.default_rng(args.seed)

    query = sample_surface(demo_query_object(), 100_000, rng).points
    table = sample_surface(demo_training_table(), 300_000, rng).points
    t0 = time.perf_counter()
    tensor = compute_interaction_tensor(
        query, table, place_on_anchor(query, np.zeros(3)), np.zeros(3),
        affordance="Place", object_name="bowl", rng=rng,
    )  # fmt: skip
    t_train = time.perf_counter() - t0
    print(f"train Place-bowl (100k + 300k points): {t_train:.2f} s "
          f"({tensor.meta['stats']['n_field_points']:,} bisector points)")

    kitchen = read_geometry(args.kitchen)
    t0 = time.perf_counter()
    dense = sample_surface(kitchen, args.dense_points, rng).points
    scene = SceneIndex(dense)
    t_prep = time.perf_counter() - t0
    print(f"prepare kitchen5 ({args.dense_points:,} surface samples + KD-tree): {t_prep:.2f} s")

    idx = select_test_points(len(kitchen.vertices), fraction=args.sample, rng=rng)
    test_points = kitchen.vertices[idx]
    rates, scores = {}, {}
    for method in ("fast", "reference"):
        t0 = time.perf_counter()
        config = DetectionConfig(method=method)
        scores[method] = score_test_points(scene, test_points, tensor, config)
        dt = time.perf_counter() - t0
        rates[method] = len(test_points) / dt
        print(f"detect {method:>9}: {len(test_points)} test points in {dt:.2f} s "
              f"= {rates[method]:.0f} test points/s (8 orientations x 512 keypoints)")
    max_diff = float(np.abs(scores["fast"] - scores["reference"]).max())
    speedup = rates["fast"] / rates["reference"]
    print(f"speed-up fast/reference: {speedup:.2f}x; max score difference {max_diff:.2e}")
    print(json.dumps({
        "bench": "single", "train_s": round(t_train, 3), "prepare_s": round(t_prep, 3),
        "dense_points": args.dense_points, "test_points": len(test_points),
        "fast_points_per_s": round(rates["fast"], 1),
        "reference_points_per_s": round(rates["reference"], 1),
        "speedup": round(speedup, 2), "max_score_diff": max_diff,
        "cpus": os.cpu_count(), "python": platform.python_version(),
    }))  # fmt: skip


if __name__ == "__main__":
    main()
