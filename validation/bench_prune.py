"""Pruned multi-affordance detection against the unpruned compiled path, side by side.

``MultiDetectionConfig(prune=True)`` drops, per test point, every (affordance, orientation)
that provably cannot reach the threshold and searches a cell only while one of its groups can
(:mod:`afford_sim.descriptors._multi_kernel`, item 5). It is exact for what is accepted; this
script measures the speed it buys and checks that claim on the scenes users bring. Per scene
(``kitchen``: the default kitchen's simulated scan, as ``afford-sim demo``; ``kitchen5``: the
authors' kitchen mesh, 2M surface samples, its vertices as test points; every capture in
``../shared/data/real/sensor/`` read with ``--up auto`` and the default 2 mm thinning, as
``afford-sim demo --scene``) and per descriptor (``library``: the library agglomerated at 1 cm,
joint grid, 85 affordances x 8 orientations at 0.7; ``demo``: the demo's two parts, the
saliency descriptor's Place and Fill at 0.5 and the library's other kinds at 0.7), the same
``--points`` test points are scored unpruned and pruned in turn, ``--rounds`` times, after a
warm-up call. Printed: test points/s of each and their ratio, the accepted (test point,
affordance, orientation) sets' Jaccard, the largest score difference over the triples either
accepts (issue 16's fidelity rule asks >= 0.995 and <= 0.05; pruning should give 1 and about
1e-15) and the share of groups accepted (what pruning cannot skip). A third column,
``pruned+normal``, is what ``afford-sim detect`` and ``demo`` run: pruned, and the (test point,
affordance, orientation) triples the normal check rejects not scored at all (their surface
faces away from the affordance's anchor, so they can never be accepted); its Jaccard compares
its accepted set with the unpruned path's after the same normal check. The last line is one
JSON object.

Usage::

    python validation/bench_prune.py [--points 150] [--rounds 2] [--scenes kitchen learn3 ...]

About four minutes on 2 cores with every scene.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.descriptors.multi_acceptance import normal_allowed
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, scene_grid, score_multi
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.io.scene_frame import SceneOptions
from afford_sim.pipeline.detect import (
    DescriptorPart,
    best_descriptors,
    descriptor_threshold,
    library_descriptor,
)
from afford_sim.pipeline.scene import load_scene

_REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"


def sources() -> dict[str, Path | None]:
    """The benchmark scenes that are here: the default kitchen, kitchen5, the sensor captures."""
    scenes: dict[str, Path | None] = {"kitchen": None}
    if (_REAL / "kitchen5.ply").is_file():
        scenes["kitchen5"] = _REAL / "kitchen5.ply"
    for path in sorted((_REAL / "sensor").glob("*.pcd")):
        scenes[path.stem] = path
    return scenes


def _jaccard(a: np.ndarray, b: np.ndarray) -> float:
    union = int((a | b).sum())
    return 1.0 if union == 0 else float((a & b).sum()) / union


def _part_pair(part: DescriptorPart, index: SceneIndex, points: np.ndarray, grid: Any,
               rounds: int, normals: np.ndarray) -> dict[str, Any]:  # fmt: skip
    """Rates and agreement of one descriptor part: unpruned, pruned, pruned+normal in turn."""
    plain = MultiDetectionConfig(method="compiled", threshold=part.threshold)
    pruned = MultiDetectionConfig(method="compiled", threshold=part.threshold, prune=True)
    allowed = normal_allowed(part.descriptor, normals)
    runs = (("compiled", plain, None), ("pruned", pruned, None),
            ("pruned_normal", pruned, allowed))  # fmt: skip
    rates: dict[str, list[float]] = {name: [] for name, _, _ in runs}
    scores: dict[str, np.ndarray] = {}
    for _, config, mask in runs:  # warm
        score_multi(index, points[:2], part.descriptor, config, grid=grid,
                    allowed=None if mask is None else mask[:2])  # fmt: skip
    for _ in range(rounds):
        for name, config, mask in runs:
            t0 = time.perf_counter()
            scores[name] = score_multi(index, points, part.descriptor, config, grid=grid,
                                       allowed=mask)  # fmt: skip
            rates[name].append(len(points) / (time.perf_counter() - t0))
    a, b = scores["compiled"] >= part.threshold, scores["pruned"] >= part.threshold
    diff = np.abs(scores["compiled"] - scores["pruned"])[a | b]
    c = scores["pruned_normal"] >= part.threshold
    diff_n = np.abs(scores["compiled"] - scores["pruned_normal"])[(a & allowed) | c]
    return {"threshold": part.threshold, "groups": int(a[0].size), "rates": rates,
            "accepted_share": float(a.mean()), "jaccard": _jaccard(a, b),
            "max_score_diff_accepted": float(diff.max()) if diff.size else 0.0,
            "skipped_share": float(1.0 - allowed.mean()),
            "jaccard_normal": _jaccard(a & allowed, c),
            "max_score_diff_normal": float(diff_n.max()) if diff_n.size else 0.0}  # fmt: skip


def load_bench_scene(
    name: str, source: Path | None, n_points: int
) -> tuple[SceneIndex, np.ndarray, Any, dict[str, Any], np.ndarray]:
    """A scene as the demo reads it: index, test points, bucket grid, a report row, normals."""
    is_mesh = source is not None and source.suffix == ".ply"
    options = SceneOptions(up="auto") if source is not None and not is_mesh else None
    scene = load_scene(source, np.random.default_rng(0), n_points, options=options)
    index = SceneIndex(scene.cloud, tree=scene.tree)
    points = np.ascontiguousarray(scene.test_points)
    grid = scene_grid(index, MultiDetectionConfig(method="compiled"))
    print(f"{name}: {len(scene.cloud):,} points, {len(points)} test points")
    row = {"points": len(scene.cloud), "test_points": len(points)}
    return index, points, grid, row, np.asarray(scene.test_normals, dtype=np.float64)


def bench_descriptors() -> dict[str, list[DescriptorPart]]:
    """``library`` (85 affordances at 0.7) and ``demo`` (the demo's two parts)."""
    library = library_descriptor()
    return {"library": [DescriptorPart("library", library,
                                       descriptor_threshold(library, "the library"))],
            "demo": best_descriptors()}  # fmt: skip


def bench_parser(doc: str | None) -> argparse.ArgumentParser:
    """The options the scene benchmarks share: ``--points``, ``--rounds``, ``--scenes``."""
    ap = argparse.ArgumentParser(description=doc,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=150)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--scenes", nargs="+", default=None, help="default: all there are")
    return ap


def pick_scenes(ap: argparse.ArgumentParser, wanted: list[str] | None) -> dict[str, Path | None]:
    """The scenes ``--scenes`` names (all there are by default); a usage error for one missing."""
    found = sources()
    if wanted:
        missing = sorted(set(wanted) - set(found))
        if missing:
            ap.error(f"--scenes: {missing} not found; there are {sorted(found)}")
        found = {k: v for k, v in found.items() if k in wanted}
    return found


def measure(name: str, source: Path | None, args: argparse.Namespace,
            descriptors: dict[str, list[DescriptorPart]]) -> dict[str, Any]:  # fmt: skip
    """Every descriptor of one scene."""
    index, points, grid, row, normals = load_bench_scene(name, source, args.points)
    for dname, parts in descriptors.items():
        rows = [_part_pair(p, index, points, grid, args.rounds, normals) for p in parts]
        # a descriptor of several parts: each round's time is the sum of its parts' times
        per_round = {k: [len(points) / sum(len(points) / r[k][i] for r in
                                           (x["rates"] for x in rows))
                         for i in range(args.rounds)]
                     for k in ("compiled", "pruned", "pruned_normal")}  # fmt: skip
        ratio = [p / c for p, c in zip(per_round["pruned"], per_round["compiled"], strict=True)]
        ratio_n = [p / c for p, c in zip(per_round["pruned_normal"], per_round["compiled"],
                                         strict=True)]  # fmt: skip
        jaccard = min(x["jaccard"] for x in rows)
        diff = max(x["max_score_diff_accepted"] for x in rows)
        jaccard_n = min(x["jaccard_normal"] for x in rows)
        diff_n = max(x["max_score_diff_normal"] for x in rows)
        row[dname] = {"parts": rows, "compiled_points_per_s": per_round["compiled"],
                      "pruned_points_per_s": per_round["pruned"], "ratio": ratio,
                      "accepted_agreement_pruned": jaccard,
                      "max_score_diff_pruned": diff,
                      "pruned_normal_points_per_s": per_round["pruned_normal"],
                      "ratio_pruned_normal": ratio_n,
                      "accepted_agreement_pruned_normal": jaccard_n,
                      "max_score_diff_pruned_normal": diff_n}  # fmt: skip
        shares = ", ".join(f"{x['accepted_share'] * 100:.1f} %" for x in rows)
        skipped = ", ".join(f"{x['skipped_share'] * 100:.1f} %" for x in rows)
        print(f"  {dname:8s} compiled " + ", ".join(f"{r:.1f}" for r in per_round["compiled"])
              + " | pruned " + ", ".join(f"{r:.1f}" for r in per_round["pruned"])
              + " (" + ", ".join(f"{r:.2f}x" for r in ratio)
              + ") | pruned+normal " + ", ".join(f"{r:.1f}" for r in per_round["pruned_normal"])
              + " test points/s (" + ", ".join(f"{r:.2f}x" for r in ratio_n)
              + f"); accepted Jaccard {jaccard:.4f} / {jaccard_n:.4f}, max score diff "
              f"{diff:.1e} / {diff_n:.1e}; groups accepted {shares}, skipped by the normal "
              f"check {skipped}")  # fmt: skip
    return row


def main() -> None:
    ap = bench_parser(__doc__)
    args = ap.parse_args()
    scenes = pick_scenes(ap, args.scenes)
    descriptors = bench_descriptors()
    out = {name: measure(name, src, args, descriptors) for name, src in scenes.items()}
    print(json.dumps({"bench": "prune", "points": args.points, "scenes": out}))


if __name__ == "__main__":
    main()
