"""Compiled detection speed against the bucket edge, on a dense capture and on the default kitchen.

Backs :func:`afford_sim.geometry.bucket_grid.bucket_edge_for` (2 cm buckets for clouds with at
least 30 points within 1 cm of the median point, else 3 cm). Per scene (``learn3``: the Kinect
capture turned z-up with ``--up auto`` and thinned at 2 mm, as ``afford-sim demo --scene`` reads
it; ``kitchen``: the default kitchen's simulated scan, as ``afford-sim demo``), ``--points``
test points of the scene are scored with the library agglomerated at 1 cm (joint grid, 85
affordances x 8 orientations, compiled path) on grids of each ``--buckets`` edge, in turn and
``--rounds`` times, after one warm-up call. Printed per scene: the median points within 1 cm,
the median bucket occupancy and test points/s per edge, the edge ``bucket_edge_for`` picks, and
the largest score difference between edges (0: the edge changes only the speed). The last
line is one JSON object.

Usage::

    python validation/bench_bucket.py [--points 150] [--buckets 0.02 0.025 0.03] [--rounds 2]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.descriptors.multi_detection import MultiDetectionConfig, score_multi
from afford_sim.geometry.bucket_grid import bucket_edge_for, build_bucket_grid
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.io.scene_frame import SceneOptions
from afford_sim.pipeline.detect import library_descriptor
from afford_sim.pipeline.scene import load_scene

_LEARN3 = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "sensor" / "learn3.pcd"


def measure(name: str, source: Path | None, args: argparse.Namespace, desc: Any) -> dict[str, Any]:
    """Speeds of one scene for every bucket edge."""
    options = SceneOptions(up="auto") if source is not None else None
    scene = load_scene(source, np.random.default_rng(0), args.points, options=options)
    index = SceneIndex(scene.cloud, tree=scene.tree)
    sample = scene.cloud[:: max(1, len(scene.cloud) // 500)]
    near = float(np.median(index.tree.query_ball_point(sample, 0.01, return_length=True)))
    rates: dict[str, list[float]] = {}
    occupancy: dict[str, float] = {}
    first: np.ndarray | None = None
    diff = 0.0
    for _ in range(args.rounds):
        for b in args.buckets:
            grid = build_bucket_grid(scene.cloud, bucket_m=b)
            counts = np.diff(grid.bucket_start)
            occupancy[f"{b:g}"] = float(np.median(counts[counts > 0]))
            config = MultiDetectionConfig(method="compiled", bucket_m=b)
            score_multi(index, scene.test_points[:2], desc, config, grid=grid)  # warm
            t0 = time.perf_counter()
            scores = score_multi(index, scene.test_points, desc, config, grid=grid)
            rates.setdefault(f"{b:g}", []).append(len(scores) / (time.perf_counter() - t0))
            first = scores if first is None else first
            diff = max(diff, float(np.abs(scores - first).max()))
    row = {"points": len(scene.cloud), "median_within_1cm": near, "occupancy": occupancy,
           "points_per_s": rates, "chosen_bucket_m": bucket_edge_for(scene.cloud, index.tree),
           "max_score_diff": diff}  # fmt: skip
    print(f"{name}: {len(scene.cloud):,} points, median {near:.0f} within 1 cm; picks "
          f"{row['chosen_bucket_m'] * 100:g} cm; largest score difference {diff:.1e}")
    for b in rates:
        print(f"  {float(b) * 100:4.1f} cm buckets (median {occupancy[b]:.0f} points): "
              + ", ".join(f"{r:.1f}" for r in rates[b]) + " test points/s")
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=150)
    ap.add_argument("--buckets", type=float, nargs="+", default=[0.02, 0.025, 0.03])
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    desc = library_descriptor()
    scenes: dict[str, Path | None] = {"kitchen": None}
    if _LEARN3.is_file():
        scenes = {"learn3": _LEARN3, **scenes}
    else:
        print(f"{_LEARN3}: absent, learn3 skipped")
    out = {name: measure(name, src, args, desc) for name, src in scenes.items()}
    print(json.dumps({"bench": "bucket", "points": args.points, "scenes": out}))


if __name__ == "__main__":
    main()
