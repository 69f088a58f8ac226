"""Cells and detection time of the saliency descriptor against agglomeration at the same cell size.

Usage::

    python validation/bench_saliency.py SCAN.ply [--saliency descriptors/saliency/saliency-1cm.npz]
        [--library descriptors/library] [--cell 0.01] [--test-points 60] [--seed 7]

Scores the same seeded test points of a scanned room with both descriptors on the compiled path
(after a numba warm-up) and prints cells and entries per orientation, ms per test point and the
accepted (test point, affordance) pairs at 0.5 and 0.7; ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, score_multi
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.io import read_geometry
from afford_sim.io.project.agglomerated import read_agglomerated
from afford_sim.io.project.tensor import read_tensor


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run the benchmark; return the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scan")
    ap.add_argument("--saliency", default="descriptors/saliency/saliency-1cm.npz")
    ap.add_argument("--library", default="descriptors/library")
    ap.add_argument("--cell", type=float, default=0.01)
    ap.add_argument("--test-points", type=int, default=60)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)
    pts = np.asarray(read_geometry(args.scan).points)
    scene = SceneIndex(pts)
    rng = np.random.default_rng(args.seed)
    tp = pts[rng.choice(len(pts), args.test_points, replace=False)]
    tensors = [read_tensor(f) for f in sorted(Path(args.library).glob("*.npz"))]
    descs = {
        "saliency": read_agglomerated(args.saliency),
        f"agglomeration {args.cell} m": agglomerate(tensors, AgglomerationConfig(cell_m=args.cell)),
    }
    cfg = MultiDetectionConfig(method="compiled")
    score_multi(scene, tp[:4], descs["saliency"], cfg)  # numba warm-up
    out: dict[str, Any] = {}
    for name, d in descs.items():
        t0 = time.perf_counter()
        s = score_multi(scene, tp, d, cfg)
        dt = time.perf_counter() - t0
        best = s.max(axis=2)
        out[name] = {
            "cells_per_orientation": d.n_cells,
            "entries_per_orientation": len(d.weights) // d.n_orientations,
            "ms_per_test_point": 1000.0 * dt / len(tp),
            "accepted_pairs_at_0.5": int((best > 0.5).sum()),
            "accepted_pairs_at_0.7": int((best > 0.7).sum()),
        }
        print(f"{name}: {out[name]}")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
