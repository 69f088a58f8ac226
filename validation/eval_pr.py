"""The paper's precision-recall evaluation of multi-affordance descriptors, in small.

Ground truth = single-affordance detections: for every (test point, affordance) the single iT's
score at its best orientation (weighted keypoint sampler, the one agglomeration uses) decides the
label, positive when ``>= --gt-threshold`` (0.5, the authors' PredictionT), and its argmax is the
ground-truth orientation. Predictions: the agglomerated descriptor's score ``S(a, o)`` at the same
test points, for agglomeration 1 cm, agglomeration 0.5 cm and iT-All 1 cm; a prediction
``(p, a)`` is ``max_o S(a, o)``. Sweeping a threshold over the prediction scores gives the PR
curve; a prediction is a true positive when the ground truth of ``(p, a)`` is positive, and in
the "orientation" variant also when its argmax orientation equals the ground truth's. Area under
the PR curve = average precision (step sum ``sum (R_k - R_{k-1}) P_k`` over distinct
thresholds). Both sides are raw scores: no free-space or normal check.

Scenes: kitchen5 (``--dense-points`` surface samples) plus ``--scenes`` generated rooms (kinds
cycling kitchen/living/office, seeds 0.., ``--views`` simulated depth views each; the fused scan
cloud is the scene). ``--test-points`` seeded test points are drawn from each scene cloud.

Usage::

    python validation/eval_pr.py [--scenes 10] [--test-points 20] [--views 4]
        [--dense-points 2000000] [--seed 0] [--out validation/results]

Writes ``eval_pr.json`` (all figures + config) and four PNGs (drawn by ``eval_pr_plots.py``) to
``--out``; prints a summary and ends with one JSON line. Paper (§8 of it-method.md):
agglomeration 0.5 cm 0.5467, 1 cm 0.3043, iT-All 0.3102.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.descriptors.agglomeration import (
    AgglomeratedDescriptor,
    AgglomerationConfig,
    agglomerate,
)
from afford_sim.descriptors.detection import DetectionConfig, score_test_points
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, score_multi
from afford_sim.descriptors.tensor import InteractionTensor
from afford_sim.geometry.neighbours import SceneIndex

# sibling scripts import as plain modules, also when this one is loaded by path (tests)
sys.path.insert(0, str(Path(__file__).resolve().parent))

from eval_pr_plots import plot_all

_ROOT = Path(__file__).resolve().parents[1]
_KITCHEN = _ROOT.parent / "shared" / "data" / "real" / "kitchen5.ply"
KINDS = ("kitchen", "living", "office")
VARIANTS: dict[str, AgglomerationConfig] = {
    "agglomeration 1 cm": AgglomerationConfig(cell_m=0.01),
    "agglomeration 0.5 cm": AgglomerationConfig(cell_m=0.005),
    "iT-All 1 cm": AgglomerationConfig(cell_m=0.01, variant="all"),
    "joint 1 cm": AgglomerationConfig(cell_m=0.01, layout="joint"),
    "joint 0.5 cm": AgglomerationConfig(cell_m=0.005, layout="joint"),
}
PAPER_AUC = {"agglomeration 1 cm": 0.3043, "agglomeration 0.5 cm": 0.5467, "iT-All 1 cm": 0.3102,
             "saliency 1 cm": 0.4588}


# ------------------------------------------------------------------------------------------ core
def pr_curve(scores: np.ndarray, hits: np.ndarray, n_pos: int) -> dict[str, Any]:
    """Precision-recall curve and average precision of ranked predictions.

    Parameters
    ----------
    scores : (m,) float64
        Prediction scores.
    hits : (m,) bool
        Whether each prediction is a true positive.
    n_pos : int
        Number of ground-truth positives (recall denominator).

    Returns
    -------
    dict with ``thresholds``, ``precision``, ``recall`` (one entry per distinct score, descending)
    and ``ap`` (NaN when there are no positives).
    """
    scores = np.asarray(scores, dtype=np.float64).ravel()
    hits = np.asarray(hits, dtype=bool).ravel()
    order = np.argsort(-scores, kind="stable")
    s, h = scores[order], hits[order]
    tp = np.cumsum(h)
    fp = np.cumsum(~h)
    last = np.r_[np.flatnonzero(np.diff(s) != 0), len(s) - 1] if len(s) else np.zeros(0, int)
    tp, fp = tp[last], fp[last]
    precision = tp / np.maximum(tp + fp, 1)
    recall = tp / n_pos if n_pos > 0 else np.zeros(len(tp))
    ap = float(np.sum(np.diff(np.r_[0.0, recall]) * precision)) if n_pos > 0 else float("nan")
    return {"thresholds": s[last], "precision": precision, "recall": recall, "ap": ap}


def score_scene(
    scene: SceneIndex,
    test_points: np.ndarray,
    tensors: Sequence[InteractionTensor],
    descs: dict[str, AgglomeratedDescriptor],
) -> dict[str, Any]:
    """Single-affordance ground-truth scores and every variant's scores at the test points.

    Returns ``gt`` (n, n_aff, n_o), ``pred`` {variant: (n, n_aff, n_o)} and ``time_s``
    {"single (all iTs)" and each variant: seconds}.
    """
    cfg = DetectionConfig(sampler="weighted")
    t0 = time.perf_counter()
    gt = np.stack([score_test_points(scene, test_points, t, cfg) for t in tensors], axis=1)
    times = {"single (all iTs)": time.perf_counter() - t0}
    pred = {}
    for name, desc in descs.items():
        t0 = time.perf_counter()
        # the compiled path: within 3.4e-4 of the reference, never above it (RESULTS.md)
        pred[name] = score_multi(scene, test_points, desc, MultiDetectionConfig(method="compiled"))
        times[name] = time.perf_counter() - t0
    return {"gt": gt, "pred": pred, "time_s": times}


def figures(
    gt: np.ndarray,
    pred: dict[str, np.ndarray],
    names: Sequence[str],
    *,
    gt_threshold: float = 0.5,
    precision_threshold: float = 0.7,
) -> dict[str, Any]:
    """PR curves, AUCs and per-affordance precision from pooled (n, n_aff, n_o) score arrays."""
    gt_best = gt.max(axis=2)
    gt_o = gt.argmax(axis=2)
    pos = gt_best >= gt_threshold
    n_pos = int(pos.sum())
    out: dict[str, Any] = {
        "n_pairs": int(pos.size),
        "n_gt_positive": n_pos,
        "gt_positive_per_affordance": {
            n: int(c) for n, c in zip(names, pos.sum(axis=0), strict=True)
        },
        "variants": {},
    }
    for variant, p in pred.items():
        s = p.max(axis=2)
        o_match = p.argmax(axis=2) == gt_o
        v: dict[str, Any] = {}
        for key, hits in (("any_orientation", pos), ("orientation_match", pos & o_match)):
            c = pr_curve(s.ravel(), hits.ravel(), n_pos)
            sel = s >= precision_threshold
            n_sel = sel.sum(axis=0)
            tp = (sel & hits).sum(axis=0)
            per_aff = {
                n: (float(t / k) if k else None) for n, t, k in zip(names, tp, n_sel, strict=True)
            }
            tot = int(n_sel.sum())
            v[key] = {
                "auc": c["ap"],
                "curve": _thin(c),
                "precision_at_threshold": float(tp.sum() / tot) if tot else None,
                "recall_at_threshold": float(tp.sum() / n_pos) if n_pos else None,
                "per_affordance_precision": per_aff,
                "per_affordance_predicted": {n: int(k) for n, k in zip(names, n_sel, strict=True)},
            }
        v["orientation_agreement_on_positives"] = float(o_match[pos].mean()) if n_pos else None
        out["variants"][variant] = v
    return out


def _thin(c: dict[str, Any], n_max: int = 300) -> dict[str, list[float]]:
    """At most ``n_max`` points of a curve (always keeping the last), JSON-ready."""
    m = len(c["recall"])
    idx = np.unique(np.r_[np.linspace(0, m - 1, min(m, n_max)).astype(int)]) if m else []
    return {
        k: [round(float(x), 6) for x in c[k][idx]] for k in ("thresholds", "precision", "recall")
    }


def _agglomerate_variants(
    tensors: Sequence[InteractionTensor], variants: dict[str, AgglomerationConfig], log: Any
) -> tuple[dict[str, AgglomeratedDescriptor], dict[str, dict[str, Any]]]:
    """Every variant's descriptor and its keypoint reduction (JSON-ready)."""
    descs, reduction = {}, {}
    for name, cfg in variants.items():
        t0 = time.perf_counter()
        d = agglomerate(tensors, cfg)
        m = d.meta
        descs[name] = d
        reduction[name] = {
            "n_keypoints_in": int(m["n_keypoints_in"]), "n_cells": int(m["n_cells"]),
            "n_entries": int(m["n_entries"]), "reduction": float(m["reduction"]),
            "agglomerate_s": time.perf_counter() - t0,
        }  # fmt: skip
        log(f"{name}: {m['n_keypoints_in']:,} keypoints -> {m['n_cells']:,} cells "
            f"({m['reduction']:.2f}x), {m['n_entries']:,} entries")  # fmt: skip
    return descs, reduction


def evaluate(
    scenes: Sequence[tuple[str, np.ndarray]],
    tensors: Sequence[InteractionTensor],
    variants: dict[str, AgglomerationConfig],
    *,
    n_test_points: int,
    seed: int = 0,
    gt_threshold: float = 0.5,
    precision_threshold: float = 0.7,
    log: Any = print,
    prebuilt: dict[str, AgglomeratedDescriptor] | None = None,
) -> dict[str, Any]:
    """Run the whole evaluation on (name, cloud) scenes; returns the JSON-ready result dict.

    ``prebuilt`` descriptors (the saliency descriptor) are scored beside the agglomerated
    variants; they must hold the tensors' affordances in the same order.
    """
    names = [f"{t.affordance}-{t.object_name}" for t in tensors]
    descs, reduction = _agglomerate_variants(tensors, variants, log)
    for name, d in (prebuilt or {}).items():
        if [f"{a}-{o}" for a, o in d.names] != names:
            raise SystemExit(f"{name}: its affordances are not the library's, in its order")
        n_in = next(iter(reduction.values()))["n_keypoints_in"] if reduction else 0
        descs[name] = d
        n_cells = len(d.counts)  # all orientation blocks, as agglomeration's meta counts them
        reduction[name] = {"n_keypoints_in": n_in, "n_cells": n_cells,
                           "n_entries": len(d.weights), "reduction": n_in / max(n_cells, 1),
                           "agglomerate_s": 0.0}  # fmt: skip
        log(f"{name}: {d.n_cells:,} cells per orientation (prebuilt)")
    variants = {**variants, **dict.fromkeys(prebuilt or {}, AgglomerationConfig())}
    rng = np.random.default_rng(seed)
    gts, preds = [], {n: [] for n in variants}
    times = {k: 0.0 for k in ["single (all iTs)", *variants]}
    per_scene = []
    n_total = 0
    for scene_name, cloud in scenes:
        t0 = time.perf_counter()
        index = SceneIndex(cloud)
        prep = time.perf_counter() - t0
        k = min(n_test_points, len(cloud))
        tp = cloud[rng.choice(len(cloud), size=k, replace=False)]
        r = score_scene(index, tp, tensors, descs)
        gts.append(r["gt"])
        for n in variants:
            preds[n].append(r["pred"][n])
        for key, dt in r["time_s"].items():
            times[key] += dt
        n_total += k
        n_pos = int((r["gt"].max(axis=2) >= gt_threshold).sum())
        per_scene.append({"scene": scene_name, "n_points": len(cloud), "n_test_points": k,
                          "index_s": prep, "n_gt_positive": n_pos,
                          "time_s": r["time_s"]})  # fmt: skip
        log(
            f"  {scene_name}: {len(cloud):,} points, {k} test points, {n_pos} GT positives; "
            + ", ".join(f"{key} {dt / k * 1e3:.0f} ms/pt" for key, dt in r["time_s"].items())
        )
    gt = np.concatenate(gts)
    pred = {n: np.concatenate(v) for n, v in preds.items()}
    res = figures(gt, pred, names, gt_threshold=gt_threshold,
                  precision_threshold=precision_threshold)  # fmt: skip
    res["affordances"] = names
    res["n_test_points"] = n_total
    res["n_scenes"] = len(scenes)
    res["scenes"] = per_scene
    res["keypoint_reduction"] = reduction
    res["time_per_test_point_s"] = {k: v / max(n_total, 1) for k, v in times.items()}
    return res


# ---------------------------------------------------------------------------------------- scenes
def kitchen5_cloud(path: Path, n_points: int, rng: np.random.Generator) -> np.ndarray:
    """``n_points`` area-uniform samples of kitchen5's triangles."""
    from afford_sim.geometry.sampling import sample_surface
    from afford_sim.io import read_geometry

    return sample_surface(read_geometry(path), n_points, rng).points


def scanned_room(kind: str, seed: int, n_views: int) -> np.ndarray:
    """A generated room scanned like ``afford-sim scene scan`` (default sensor and voxel grid)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from afford_sim.scenes.mjcf import scene_to_mjcf
    from afford_sim.scenes.rooms.annotations import annotations_to_dict
    from afford_sim.scenes.rooms.generate import generate_scene
    from afford_sim.sensing.scan import ScanConfig, obstacles_from_annotations, simulate_scan

    scene = generate_scene(kind, np.random.default_rng(seed))
    doc = annotations_to_dict(scene, {"seed": seed})
    scan = simulate_scan(
        scene_to_mjcf(scene), doc["room_size_m"], obstacles_from_annotations(doc),
        ScanConfig(n_views=n_views), np.random.default_rng(seed),
    )  # fmt: skip
    return np.asarray(scan.points_world)


# ------------------------------------------------------------------------------------------ main
def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--library", type=Path, default=_ROOT / "descriptors" / "library")
    ap.add_argument("--kitchen", type=Path, default=_KITCHEN)
    ap.add_argument("--no-kitchen", action="store_true", help="skip kitchen5")
    ap.add_argument("--dense-points", type=int, default=2_000_000)
    ap.add_argument(
        "--scenes", type=int, default=10, help="generated rooms (kitchen/living/office)"
    )
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--test-points", type=int, default=20, help="test points per scene")
    ap.add_argument("--gt-threshold", type=float, default=0.5)
    ap.add_argument("--precision-threshold", type=float, default=0.7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--saliency", type=Path, default=None, metavar="DESC.npz",
                    help="also score this saliency descriptor (e.g. "
                    "descriptors/saliency/saliency-1cm.npz), the paper's saliency rows")
    ap.add_argument("--out", type=Path, default=_ROOT / "validation" / "results")
    return ap


def _run_config(args: argparse.Namespace, n_files: int) -> dict[str, Any]:
    """The run's settings as written to ``eval_pr.json``."""
    return {
        "library": str(args.library), "n_affordances": n_files,
        "kitchen": None if args.no_kitchen else str(args.kitchen),
        "dense_points": args.dense_points, "scenes": args.scenes, "views": args.views,
        "test_points_per_scene": args.test_points, "gt_threshold": args.gt_threshold,
        "precision_threshold": args.precision_threshold, "seed": args.seed,
        "gt": "single iT, weighted sampler, best orientation, raw score (no free-space check)",
        "prediction": "score_multi raw score, max over orientations (no free-space check)",
        "variants": {
            k: {"cell_m": v.cell_m, "variant": v.variant, "layout": v.layout}
            for k, v in VARIANTS.items()
        },
        "machine": f"{os.cpu_count()} cores, CPU",
    }  # fmt: skip


def _scenes(args: argparse.Namespace) -> list[tuple[str, np.ndarray]]:
    """Kitchen5 (unless ``--no-kitchen``) and the scanned generated rooms, as (name, cloud)."""
    rng = np.random.default_rng(args.seed)
    scenes: list[tuple[str, np.ndarray]] = []
    if not args.no_kitchen:
        if not args.kitchen.exists():
            raise SystemExit(f"{args.kitchen}: not found; pass --kitchen or --no-kitchen")
        scenes.append(("kitchen5", kitchen5_cloud(args.kitchen, args.dense_points, rng)))
    for i in range(args.scenes):
        kind = KINDS[i % len(KINDS)]
        t0 = time.perf_counter()
        cloud = scanned_room(kind, i, args.views)
        print(f"scanned {kind} seed {i}: {len(cloud):,} points ({time.perf_counter() - t0:.1f} s)")
        scenes.append((f"{kind}-seed{i}", cloud))
    return scenes


def _summary(res: dict[str, Any], precision_threshold: float) -> dict[str, Any]:
    """Print one line per variant; return the summary that ends the output as JSON."""
    print(
        f"\n{res['n_test_points']} test points in {res['n_scenes']} scenes, "
        f"{res['n_pairs']:,} (point, affordance) pairs, {res['n_gt_positive']} GT positive"
    )
    summary: dict[str, Any] = {"n_test_points": res["n_test_points"], "n_scenes": res["n_scenes"],
                               "n_gt_positive": res["n_gt_positive"], "variants": {}}  # fmt: skip
    for v, d in res["variants"].items():
        a, o = d["any_orientation"], d["orientation_match"]
        t = res["time_per_test_point_s"][v]
        red = res["keypoint_reduction"][v]["reduction"]
        print(
            f"{v:>22}: AUC {a['auc']:.4f} (orientation match {o['auc']:.4f}; paper "
            f"{PAPER_AUC.get(v, '-')}), precision@{precision_threshold} "
            f"{a['precision_at_threshold']}, reduction {red:.2f}x, {t * 1e3:.0f} ms/test point"
        )
        summary["variants"][v] = {"auc": a["auc"], "auc_orientation": o["auc"],
                                  "precision_at_0.7": a["precision_at_threshold"],
                                  "reduction": red, "s_per_test_point": t}  # fmt: skip
    summary["single_s_per_test_point"] = res["time_per_test_point_s"]["single (all iTs)"]
    summary["wall_s"] = res["wall_s"]
    return summary


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Command line entry point."""
    from afford_sim.io.project.tensor import read_tensor

    args = _parser().parse_args(argv)
    files = sorted(args.library.glob("*.npz"))
    if not files:
        raise SystemExit(f"{args.library}: no descriptors; run `afford-sim build-descriptors`")
    config = _run_config(args, len(files))
    print("config:", json.dumps(config))
    t_start = time.perf_counter()
    tensors = [read_tensor(f) for f in files]
    scenes = _scenes(args)
    prebuilt = {}
    if args.saliency is not None:
        from afford_sim.io.project.agglomerated import read_agglomerated

        prebuilt["saliency 1 cm"] = read_agglomerated(args.saliency)
    res = evaluate(
        scenes, tensors, VARIANTS, n_test_points=args.test_points, seed=args.seed,
        gt_threshold=args.gt_threshold, precision_threshold=args.precision_threshold,
        prebuilt=prebuilt,
    )  # fmt: skip
    res["config"] = config
    res["wall_s"] = time.perf_counter() - t_start
    args.out.mkdir(parents=True, exist_ok=True)
    res["plots"] = plot_all(res, args.out, PAPER_AUC)
    (args.out / "eval_pr.json").write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")
    summary = _summary(res, args.precision_threshold)
    print(f"wrote {args.out / 'eval_pr.json'} and {len(res['plots'])} plots")
    print(json.dumps(summary))
    return res


if __name__ == "__main__":
    main()
