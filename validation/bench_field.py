"""The field path (nearest points looked up in a lazy field) against the exact search, side by side.

``MultiDetectionConfig(method="field")`` looks the nearest scene point of a cell whose vectors
are all long up among the nearest points of the 8 nodes of a lazily filled field around it
(:mod:`afford_sim.descriptors.multi_field`), instead of searching for it. Issue 16 accepts such
an approximation when, against the exact path on the same test points, the accepted (test
point, affordance, orientation) sets agree by >= 99.5 % (Jaccard), the 99th percentile of
``|score difference|`` is <= 0.01 and its largest <= 0.05. This script measures that rule and
the speed on the scenes users bring: ``kitchen`` (the default kitchen's simulated scan, as
``afford-sim demo``), ``kitchen5`` (the authors' kitchen mesh, 2M surface samples, its vertices
as test points) and every capture in ``../shared/data/real/sensor/`` (``--up auto``, the
default 2 mm thinning, as ``afford-sim demo --scene``); per descriptor ``library`` (the library
agglomerated at 1 cm, joint grid, 85 affordances x 8 orientations at 0.7) and ``demo`` (the
demo's two parts: the saliency descriptor's Place and Fill at 0.5, the library's other kinds at
0.7, one field shared by both as ``afford_sim.pipeline.detect_parts`` does).

The exact side is the compiled path unpruned (within 3.4e-4 of the reference and never above
it, :mod:`afford_sim.descriptors._multi_kernel`, item 3; ``validation/bench_multi.py`` compares
with the reference itself). The score differences are the unpruned field path's against it,
over every triple; the Jaccard is the pruned field path's accepted set (what ``afford-sim
detect`` and ``demo`` write) against the exact one. Speeds: the pruned compiled path (the
exact default before the field) and the pruned field path, in turn, ``--rounds`` times, each
field round on a fresh field so that filling its nodes is timed too. The last line is one JSON
object.

Usage::

    python validation/bench_field.py [--points 150] [--rounds 2] [--scenes kitchen learn3 ...]
        [--levels 0.05 0.01 0.1 0.02]

About five minutes on 2 cores with every scene.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from bench_prune import bench_descriptors, bench_parser, load_bench_scene, pick_scenes

from afford_sim.descriptors.multi_detection import MultiDetectionConfig, score_multi
from afford_sim.descriptors.multi_field import DEFAULT_FIELD_LEVELS, field_for
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.pipeline.detect import DescriptorPart


def _jaccard(a: np.ndarray, b: np.ndarray) -> float:
    union = int((a | b).sum())
    return 1.0 if union == 0 else float((a & b).sum()) / union


def _descriptor(
    parts: list[DescriptorPart],
    index: SceneIndex,
    points: np.ndarray,
    grid: Any,
    levels: tuple[tuple[float, float], ...],
    rounds: int,
) -> dict[str, Any]:
    """Fidelity and speed of one descriptor (its parts share one field, as in the demo)."""

    def config(part: DescriptorPart, method: str, prune: bool) -> MultiDetectionConfig:
        return MultiDetectionConfig(method=method, threshold=part.threshold, prune=prune,
                                    field_levels=levels)  # fmt: skip

    descs = [p.descriptor for p in parts]
    for p in parts:  # warm: numba load
        for method, prune in (("compiled", True), ("compiled", False), ("field", True)):
            score_multi(index, points[:2], p.descriptor, config(p, method, prune), grid=grid,
                        field=field_for(grid, descs, levels) if method == "field" else None)
    exact = [score_multi(index, points, p.descriptor, config(p, "compiled", False), grid=grid)
             for p in parts]  # fmt: skip
    field = field_for(grid, descs, levels)
    plain = [score_multi(index, points, p.descriptor, config(p, "field", False), grid=grid,
                         field=field) for p in parts]  # fmt: skip
    rates: dict[str, list[float]] = {"compiled_pruned": [], "field_pruned": []}
    pruned: list[np.ndarray] = []
    nodes = 0
    field_mb = 0.0
    for _ in range(rounds):
        t0 = time.perf_counter()
        for p in parts:
            score_multi(index, points, p.descriptor, config(p, "compiled", True), grid=grid)
        rates["compiled_pruned"].append(len(points) / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        field = field_for(grid, descs, levels)
        pruned = [score_multi(index, points, p.descriptor, config(p, "field", True), grid=grid,
                              field=field) for p in parts]  # fmt: skip
        rates["field_pruned"].append(len(points) / (time.perf_counter() - t0))
        nodes, field_mb = field.n_known, field.nbytes / 1e6
    rows = []
    for p, e, f, q in zip(parts, exact, plain, pruned, strict=True):
        diff = np.abs(f - e)
        a, b = e >= p.threshold, q >= p.threshold
        rows.append({"threshold": p.threshold, "accepted_share": float(a.mean()),
                     "jaccard": _jaccard(a, b), "p99": float(np.quantile(diff, 0.99)),
                     "max": float(diff.max()),
                     "pruned_equals_unpruned_accepted": bool(np.array_equal(
                         b, f >= p.threshold))})  # fmt: skip
    jac = min(r["jaccard"] for r in rows)
    p99 = max(r["p99"] for r in rows)
    mx = max(r["max"] for r in rows)
    ratio = [f / c for f, c in zip(rates["field_pruned"], rates["compiled_pruned"], strict=True)]
    return {"parts": rows, **{f"{k}_points_per_s": v for k, v in rates.items()},
            "ratio": ratio, "accepted_agreement_field": jac, "p99_score_diff_field": p99,
            "max_score_diff_field": mx, "field_nodes_filled": nodes, "field_mb": field_mb,
            "fidelity_rule_met": bool(jac >= 0.995 and p99 <= 0.01 and mx <= 0.05)}  # fmt: skip


def measure(name: str, source: Path | None, args: argparse.Namespace,
            descriptors: dict[str, list[DescriptorPart]]) -> dict[str, Any]:  # fmt: skip
    """Every descriptor of one scene."""
    index, points, grid, row, _ = load_bench_scene(name, source, args.points)
    for dname, parts in descriptors.items():
        r = _descriptor(parts, index, points, grid, args.levels, args.rounds)
        row[dname] = r
        print(f"  {dname:8s} compiled pruned "
              + ", ".join(f"{x:.1f}" for x in r["compiled_pruned_points_per_s"])
              + " | field pruned " + ", ".join(f"{x:.1f}" for x in r["field_pruned_points_per_s"])
              + " test points/s (" + ", ".join(f"{x:.2f}x" for x in r["ratio"])
              + f"); Jaccard {r['accepted_agreement_field']:.4f}, p99 "
              f"{r['p99_score_diff_field']:.4f}, max {r['max_score_diff_field']:.4f}: rule "
              f"{'met' if r['fidelity_rule_met'] else 'NOT met'}; {r['field_nodes_filled']:,} "
              f"nodes filled, {r['field_mb']:.0f} MB")  # fmt: skip
    return row


def main() -> None:
    ap = bench_parser(__doc__)
    ap.add_argument("--levels", type=float, nargs="+", default=None,
                    help="shortest vector and step of each level, metres (default "
                         f"{[x for lev in DEFAULT_FIELD_LEVELS for x in lev]})")  # fmt: skip
    args = ap.parse_args()
    if args.levels is None:
        args.levels = DEFAULT_FIELD_LEVELS
    else:
        if len(args.levels) % 2:
            ap.error("--levels: expected pairs of (shortest vector, step)")
        args.levels = tuple(zip(args.levels[::2], args.levels[1::2], strict=True))
    scenes = pick_scenes(ap, args.scenes)
    descriptors = bench_descriptors()
    out = {name: measure(name, src, args, descriptors) for name, src in scenes.items()}
    met = all(s[d]["fidelity_rule_met"] for s in out.values() for d in descriptors)
    print(json.dumps({"bench": "field", "points": args.points,
                      "levels": [list(x) for x in args.levels], "fidelity_rule_met": met,
                      "scenes": out}))  # fmt: skip


if __name__ == "__main__":
    main()
