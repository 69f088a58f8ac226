"""Benchmark of multi-affordance detection with an agglomerated descriptor on kitchen5.

Measures, in one run: agglomeration (keypoint reduction), scene preprocessing time, throughput
(test points/s for all affordances x 8 orientations) of the fast path and of the faithful
reference path (crop + KD-tree per test point, like the original) on the same test points, the
speed-up, the largest score difference, the agreement of the accepted (test point, affordance,
orientation) sets, and peak memory. Ends with one JSON line.

Usage::

    python validation/bench_multi.py [--library descriptors/library] [--cell 0.01]
        [--test-points 64] [--dense-points 2000000] [--seed 0]

Issue 4's target is >= 1,000 test points/s for 84+ affordances x 8 orientations with
preprocessing <= 2 s per million points; this script reports where we stand.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np

from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, score_multi
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io import read_geometry
from afford_sim.io.tensor_file import read_tensor

_ROOT = Path(__file__).resolve().parents[1]
_KITCHEN = _ROOT.parent / "shared" / "data" / "real" / "kitchen5.ply"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--library", type=Path, default=_ROOT / "descriptors" / "library")
    ap.add_argument("--kitchen", type=Path, default=_KITCHEN)
    ap.add_argument("--cell", type=float, default=0.01)
    ap.add_argument("--test-points", type=int, default=64)
    ap.add_argument("--dense-points", type=int, default=2_000_000)
    ap.add_argument("--threshold", type=float, default=0.7)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    files = sorted(args.library.glob("*.npz"))
    if not files:
        raise SystemExit(f"{args.library}: no descriptors; run `afford-sim build-descriptors`")
    if not args.kitchen.exists():
        raise SystemExit(f"{args.kitchen}: not found; pass --kitchen PATH to kitchen5.ply")
    rng = np.random.default_rng(args.seed)
    tensors = [read_tensor(f) for f in files]
    t0 = time.perf_counter()
    desc = agglomerate(tensors, AgglomerationConfig(cell_m=args.cell))
    t_agg = time.perf_counter() - t0
    m = desc.meta
    print(f"agglomerated {m['n_affordances']} iTs at {args.cell * 100:.1f} cm: "
          f"{m['n_keypoints_in']:,} keypoints -> {m['n_cells']:,} cells "
          f"({m['reduction']:.1f}x), {m['n_entries']:,} entries, in {t_agg:.2f} s")

    kitchen = read_geometry(args.kitchen)
    t0 = time.perf_counter()
    dense = sample_surface(kitchen, args.dense_points, rng).points
    scene = SceneIndex(dense)
    t_prep = time.perf_counter() - t0
    per_million = t_prep / (args.dense_points / 1e6)
    print(f"preprocess {args.dense_points:,} points: {t_prep:.2f} s "
          f"({per_million:.2f} s per million)")

    idx = rng.choice(len(kitchen.vertices), size=args.test_points, replace=False)
    test_points = kitchen.vertices[idx]
    rates, scores = {}, {}
    for method in ("fast", "reference"):
        config = MultiDetectionConfig(method=method, threshold=args.threshold)
        t0 = time.perf_counter()
        scores[method] = score_multi(scene, test_points, desc, config)
        dt = time.perf_counter() - t0
        rates[method] = len(test_points) / dt
        print(f"{method:>9}: {len(test_points)} test points x {m['n_affordances']} affordances x "
              f"8 orientations in {dt:.2f} s = {rates[method]:.1f} test points/s")
    diff = float(np.abs(scores["fast"] - scores["reference"]).max())
    acc_f = scores["fast"] >= args.threshold
    acc_r = scores["reference"] >= args.threshold
    union = int((acc_f | acc_r).sum())
    agree = 1.0 if union == 0 else float((acc_f & acc_r).sum()) / union
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    speedup = rates["fast"] / rates["reference"]
    print(f"speed-up {speedup:.2f}x; max score difference {diff:.2e}; accepted-set agreement "
          f"{agree:.4f}; peak memory {peak_mb:.0f} MB")
    print(json.dumps({
        "bench": "multi", "n_affordances": m["n_affordances"], "cell_m": args.cell,
        "n_cells": m["n_cells"], "n_entries": m["n_entries"], "reduction": round(m["reduction"], 2),
        "prepare_s": round(t_prep, 3), "prepare_s_per_million": round(per_million, 3),
        "fast_points_per_s": round(rates["fast"], 2),
        "reference_points_per_s": round(rates["reference"], 2), "speedup": round(speedup, 2),
        "max_score_diff": diff, "accepted_agreement": round(agree, 4),
        "peak_memory_mb": round(peak_mb, 1), "test_points": args.test_points,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
