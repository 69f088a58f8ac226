"""Small detection calls: the descriptor's kernel plan kept between calls against built per call.

A gym env or a robot asks many small queries of one descriptor. Since the twelfth session
:func:`~afford_sim.descriptors.multi_detection.score_multi` keeps, per descriptor, the tables
its compiled kernels read (entry tables, visit order, seed cubes); before, every call built
them. This script times, on one scene and the 85-affordance library at 0.7 (pruned, the
normal check before scoring: what ``afford-sim detect`` runs), calls of ``--sizes`` test points
with the plan dropped before each call (as before) and kept (as now), interleaved,
``--rounds`` times, and prints the medians. The scores are the same either way (checked).

Usage::

    python validation/bench_calls.py [--scene kitchen5] [--sizes 8 32 256] [--rounds 5]

About a minute on 2 cores. Ends with one JSON line.
"""

from __future__ import annotations

import json
import time

import numpy as np
from bench_prune import bench_descriptors, bench_parser, load_bench_scene, pick_scenes

from afford_sim.descriptors import multi_detection as md
from afford_sim.descriptors.multi_acceptance import normal_allowed


def main() -> None:
    ap = bench_parser(__doc__)
    ap.add_argument("--scene", default="kitchen5")
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 32, 256])
    args = ap.parse_args()
    source = pick_scenes(ap, [args.scene])[args.scene]
    index, points, grid, _, normals = load_bench_scene(args.scene, source, max(args.sizes))
    part = bench_descriptors()["library"][0]
    config = md.MultiDetectionConfig(method="compiled", threshold=part.threshold, prune=True)
    allowed = normal_allowed(part.descriptor, normals)

    def call(n: int, keep: bool) -> tuple[float, np.ndarray]:
        if not keep:
            md._PLANS.clear()
        t0 = time.perf_counter()
        scores = md.score_multi(index, points[:n], part.descriptor, config, grid=grid,
                                allowed=allowed[:n])  # fmt: skip
        return time.perf_counter() - t0, scores

    call(2, True)  # kernel load
    t0 = time.perf_counter()
    md._PLANS.clear()
    md._kernel_plan(part.descriptor, config)
    build_s = time.perf_counter() - t0
    print(f"plan of the library: built in {build_s * 1e3:.1f} ms")
    rows = {}
    for n in args.sizes:
        times: dict[str, list[float]] = {"built": [], "kept": []}
        for _ in range(args.rounds):
            for name, keep in (("built", False), ("kept", True)):
                dt, scores = call(n, keep)
                times[name].append(dt)
                if name == "built":
                    reference = scores
                elif not np.array_equal(scores, reference):
                    raise SystemExit("kept plan: scores differ from a plan built for the call")
        med = {k: float(np.median(v)) for k, v in times.items()}
        rows[n] = {"built_ms": round(med["built"] * 1e3, 2), "kept_ms": round(med["kept"] * 1e3, 2),
                   "built_points_per_s": round(n / med["built"], 1),
                   "kept_points_per_s": round(n / med["kept"], 1)}  # fmt: skip
        print(f"{n:5d} test points: plan built per call {rows[n]['built_ms']:.1f} ms "
              f"({rows[n]['built_points_per_s']:.0f} test points/s), kept "
              f"{rows[n]['kept_ms']:.1f} ms ({rows[n]['kept_points_per_s']:.0f}/s)")  # fmt: skip
    print(json.dumps({"bench": "calls", "scene": args.scene,
                      "plan_build_ms": round(build_s * 1e3, 2), "sizes": rows}))  # fmt: skip


if __name__ == "__main__":
    main()
