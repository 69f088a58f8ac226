"""Benchmark of multi-affordance detection with an agglomerated descriptor, side by side.

Measures, in one run and on the same test points: agglomeration (keypoint reduction), scene
preprocessing (surface sampling, the KD-tree of the fast and reference paths, the bucket grid of
the compiled path), throughput (test points/s for all affordances x 8 orientations) of the
faithful reference path (crop + KD-tree per test point, like the original), the fast path
(the same search in a thread pool), the compiled path (numba kernel over the bucket grid,
bounded searches), the same pruned below the threshold (compared with the reference where
either accepts, since its other scores are lower bounds), the pruned path with the normal check
before scoring (``pruned_normal``: what ``afford-sim detect`` and ``demo`` run; compared with
the reference after the same check) and the approximate field path, the speed-ups over the
reference, each path's score differences from the reference and the agreement of the accepted
(test point, affordance, orientation) sets, and peak memory. Both grid layouts of the
agglomeration are measured by default, each against its own reference: ``blocks``
(orientation 0 gridded and rotated, the published layout) and ``joint`` (all orientations in
one grid, as ``agglo_clean.m``: half the cells, so half the nearest-neighbour queries).

The scenes: kitchen5 (the authors' kitchen mesh, ``--dense-points`` surface samples, its
vertices as test points with the mesh's vertex normals) and every sensor capture of
``../shared/data/real/sensor/`` (``--captures``), read as ``afford-sim demo --scene`` reads
them; the field path runs on kitchen5 only. Ends with one JSON line: kitchen5's figures under
``layouts``, each capture's under ``captures``.

Usage::

    python validation/bench_multi.py [--library descriptors/library | --agglomerated M.npz]
        [--cell 0.01] [--layouts blocks joint] [--test-points 32]
        [--compiled-test-points 256] [--dense-points 2000000] [--seed 0] [--no-field]
        [--captures [NAME ...]]

Issue 16's target is >= 1,000 test points/s for 85 affordances x 8 orientations at 1 cm on
kitchen5 and on the captures, under its fidelity rule (accepted-set Jaccard >= 0.995, p99
|score difference| <= 0.01, largest <= 0.05); this script reports where we stand. The machine
may be shared: compare the ratios of one run, not absolute rates across runs.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.descriptors.agglomeration import (
    LAYOUTS,
    AgglomeratedDescriptor,
    AgglomerationConfig,
    agglomerate,
)
from afford_sim.descriptors.multi_acceptance import normal_allowed
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, scene_grid, score_multi
from afford_sim.descriptors.multi_field import field_for
from afford_sim.geometry.bucket_grid import BucketGrid
from afford_sim.geometry.mesh import vertex_normals
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.sampling import sample_surface
from afford_sim.io import read_geometry
from afford_sim.io.project.agglomerated import read_agglomerated
from afford_sim.io.project.tensor import read_tensor

_ROOT = Path(__file__).resolve().parents[1]
_KITCHEN = _ROOT.parent / "shared" / "data" / "real" / "kitchen5.ply"


def _agreement(a: np.ndarray, b: np.ndarray, threshold: float) -> float:
    acc_a, acc_b = a >= threshold, b >= threshold
    union = int((acc_a | acc_b).sum())
    return 1.0 if union == 0 else float((acc_a & acc_b).sum()) / union


def _measure_gpu(
    desc: AgglomeratedDescriptor,
    scene: SceneIndex,
    test_points: np.ndarray,
    ref: np.ndarray,
    threshold: float,
    device: str,
) -> dict[str, Any]:
    """The GPU path (afford_sim.gpu) on the reference's test points, if the device is there."""
    try:
        import torch

        from afford_sim.gpu import score_multi_torch
    except ImportError:
        print("gpu path: torch is not installed, not measured")
        return {"torch_device": None}
    if device.startswith("cuda") and not torch.cuda.is_available():
        print(f"gpu path: torch {torch.__version__} sees no CUDA device, not measured")
        return {"torch_device": None}
    score_multi_torch(scene, test_points[:1], desc, device=device)  # warm-up (kernels, memory)
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    got = score_multi_torch(scene, test_points, desc, device=device)
    dt = time.perf_counter() - t0
    diff = float(np.abs(got - ref).max())
    agree = _agreement(got, ref, threshold)
    name = torch.cuda.get_device_name(0) if device.startswith("cuda") else "CPU (torch)"
    print(f"    torch on {device} ({name}): {len(test_points) / dt:.2f} test points/s; max score "
          f"difference vs reference {diff:.2e}, accepted-set agreement {agree:.4f}")  # fmt: skip
    return {"torch_device": name, "torch_points_per_s": round(len(test_points) / dt, 3),
            "max_score_diff_torch": diff, "accepted_agreement_torch": round(agree, 4)}  # fmt: skip


def _measure(
    desc: AgglomeratedDescriptor,
    scene: SceneIndex,
    grid: BucketGrid,
    test_points: np.ndarray,
    extra: np.ndarray,
    threshold: float,
    device: str | None = None,
    with_field: bool = True,
    normals: np.ndarray | None = None,
    normals_extra: np.ndarray | None = None,
) -> dict[str, Any]:
    """Rates, score differences and agreement of the paths on one descriptor.

    ``normals`` / ``normals_extra`` ((n, 3), unit, world frame): the test points' surface
    normals; with them the ``pruned_normal`` path (what ``afford-sim detect`` and ``demo`` run)
    is measured too: pruned, and the triples the normal check rejects not scored (the time
    of :func:`normal_allowed` included).
    """
    m = desc.meta
    config_c = MultiDetectionConfig(method="compiled", threshold=threshold)
    config_p = MultiDetectionConfig(method="compiled", threshold=threshold, prune=True)
    config_f = MultiDetectionConfig(method="field", threshold=threshold)
    t0 = time.perf_counter()
    score_multi(scene, test_points[:1], desc, config_c, grid=grid)  # numba load / compile
    score_multi(scene, test_points[:1], desc, config_p, grid=grid)
    t_load = time.perf_counter() - t0
    print(f"compiled kernel load (compiles once per machine, then cached): {t_load:.2f} s")
    field = None
    t_field = float("nan")
    if with_field:
        t0 = time.perf_counter()
        field = field_for(grid, desc, config_f.field_levels)
        t_field = time.perf_counter() - t0
        score_multi(scene, test_points[:1], desc, config_f, grid=grid, field=field)  # load
        print(
            f"nearest-point field {config_f.field_levels}: set up in {t_field:.2f} s (lazy: "
            "its nodes are filled as the queries need them, timed with the field path)"
        )
    rates, scores = {}, {}
    configs = {"compiled": config_c, "pruned": config_p, "field": config_f}
    methods = ["reference", "fast", "compiled", "pruned"] + (["field"] if with_field else [])
    for method in methods:
        config = configs.get(method) or MultiDetectionConfig(method=method, threshold=threshold)
        t0 = time.perf_counter()
        scores[method] = score_multi(scene, test_points, desc, config, grid=grid, field=field)
        dt = time.perf_counter() - t0
        rates[method] = len(test_points) / dt
        print(
            f"{method:>9}: {len(test_points)} test points x {m['n_affordances']} affordances x "
            f"8 orientations in {dt:.2f} s = {rates[method]:.2f} test points/s"
        )
    if len(extra):
        t0 = time.perf_counter()
        score_multi(scene, extra, desc, config_c, grid=grid)
        dt = time.perf_counter() - t0
        rates["compiled_large"] = len(extra) / dt
        print(
            f" compiled: {len(extra)} more test points in {dt:.2f} s = "
            f"{rates['compiled_large']:.2f} test points/s"
        )
    if len(extra):
        t0 = time.perf_counter()
        score_multi(scene, extra, desc, config_p, grid=grid)
        dt = time.perf_counter() - t0
        rates["pruned_large"] = len(extra) / dt
        print(f"   pruned: {len(extra)} more test points = {rates['pruned_large']:.2f} points/s")
    if normals is not None:
        score_multi(scene, test_points[:1], desc, config_p, grid=grid,
                    allowed=normal_allowed(desc, normals[:1]))  # fmt: skip
        t0 = time.perf_counter()
        allowed = normal_allowed(desc, normals)
        scores["pruned_normal"] = score_multi(scene, test_points, desc, config_p, grid=grid,
                                              allowed=allowed)  # fmt: skip
        dt = time.perf_counter() - t0
        rates["pruned_normal"] = len(test_points) / dt
        print(f"pruned+normal: {len(test_points)} test points in {dt:.2f} s = "
              f"{rates['pruned_normal']:.2f} test points/s")  # fmt: skip
        if len(extra) and normals_extra is not None:
            t0 = time.perf_counter()
            score_multi(scene, extra, desc, config_p, grid=grid,
                        allowed=normal_allowed(desc, normals_extra))  # fmt: skip
            dt = time.perf_counter() - t0
            rates["pruned_normal_large"] = len(extra) / dt
            print(f"pruned+normal: {len(extra)} more test points = "
                  f"{rates['pruned_normal_large']:.2f} points/s")  # fmt: skip
    if len(extra) and with_field:
        t0 = time.perf_counter()
        score_multi(scene, extra, desc, config_f, grid=grid, field=field)
        dt = time.perf_counter() - t0
        rates["field_large"] = len(extra) / dt
        print(f"    field: {len(extra)} more test points = {rates['field_large']:.2f} points/s")
    ref = scores["reference"]
    # the pruned path reports exact scores only where it accepts: compare it there (on the
    # triples either it or the reference accepts), and its accepted set everywhere
    either = (scores["pruned"] >= threshold) | (ref >= threshold)
    pruned_diff = np.abs(scores["pruned"] - ref)[either]
    if not with_field:
        scores["field"] = np.full_like(ref, np.nan)
        rates["field"] = float("nan")
    gpu = {} if device is None else _measure_gpu(desc, scene, test_points, ref, threshold, device)
    diff = {k: float(np.abs(scores[k] - ref).max()) for k in ("fast", "compiled", "field")}
    p99 = {k: float(np.quantile(np.abs(scores[k] - ref), 0.99)) for k in ("compiled", "field")}
    low = float((ref - scores["compiled"]).max())
    high = float((scores["compiled"] - ref).max())
    agree = {k: _agreement(scores[k], ref, threshold) for k in ("fast", "compiled", "field")}
    bound = float(np.exp(-(config_c.bound_sigmas**2) / 2.0))
    speed = {k: rates[k] / rates["reference"] for k in ("fast", "compiled", "pruned", "field")}
    agree["pruned"] = _agreement(scores["pruned"], ref, threshold)
    if not with_field:
        agree["field"] = float("nan")
    diff["pruned"] = float(pruned_diff.max()) if pruned_diff.size else 0.0
    p99["pruned"] = float(np.quantile(pruned_diff, 0.99)) if pruned_diff.size else 0.0
    normal_row: dict[str, Any] = {}
    if normals is not None:
        # against the reference after the same normal check (single detection's rule): the
        # triples the check rejects are never accepted by either
        ref_n = np.where(allowed, ref, 0.0)
        pn = scores["pruned_normal"]
        either_n = (pn >= threshold) | (ref_n >= threshold)
        d_n = np.abs(pn - ref_n)[either_n]
        speed["pruned_normal"] = rates["pruned_normal"] / rates["reference"]
        agree["pruned_normal"] = _agreement(pn, ref_n, threshold)
        diff["pruned_normal"] = float(d_n.max()) if d_n.size else 0.0
        p99["pruned_normal"] = float(np.quantile(d_n, 0.99)) if d_n.size else 0.0
        print(
            f"pruned+normal: {rates['pruned_normal']:.2f} test points/s "
            f"({speed['pruned_normal']:.2f}x reference, "
            f"{rates['pruned_normal'] / rates['compiled']:.2f}x compiled; "
            f"{(1.0 - allowed.mean()) * 100:.0f} % of the triples skipped by the normal check); "
            f"vs reference after the same check: accepted-set Jaccard "
            f"{agree['pruned_normal']:.4f}, over the accepted triples p99 |score diff| "
            f"{p99['pruned_normal']:.2e}, max {diff['pruned_normal']:.2e}"
        )
        normal_row = {
            "pruned_normal_points_per_s": round(rates["pruned_normal"], 3),
            "pruned_normal_points_per_s_large": round(
                rates.get("pruned_normal_large", float("nan")), 3),
            "speedup_pruned_normal": round(speed["pruned_normal"], 2),
            "accepted_agreement_pruned_normal": round(agree["pruned_normal"], 4),
            "p99_score_diff_pruned_normal": p99["pruned_normal"],
            "max_score_diff_pruned_normal": diff["pruned_normal"],
            "skipped_share_normal": round(float(1.0 - allowed.mean()), 4),
        }  # fmt: skip
    print(
        f"side by side (test points/s): reference {rates['reference']:.2f} | fast "
        f"{rates['fast']:.2f} ({speed['fast']:.2f}x) | compiled {rates['compiled']:.2f} "
        f"({speed['compiled']:.2f}x); compiled / fast {rates['compiled'] / rates['fast']:.2f}x"
    )
    print(
        f"max score difference vs reference: fast {diff['fast']:.2e}, compiled "
        f"{diff['compiled']:.2e} (compiled at most {low:.2e} low, {high:.2e} high; claimed "
        f"bound {bound:.2e}); accepted-set agreement at {threshold}: fast "
        f"{agree['fast']:.4f}, compiled {agree['compiled']:.4f}"
    )
    print(
        f"pruned: {rates['pruned']:.2f} test points/s ({speed['pruned']:.2f}x reference, "
        f"{rates['pruned'] / rates['compiled']:.2f}x compiled); vs reference: accepted-set "
        f"Jaccard {agree['pruned']:.4f}, over the accepted triples p99 |score diff| "
        f"{p99['pruned']:.2e}, max {diff['pruned']:.2e} (the compiled path's own)"
    )
    fidelity = agree["field"] >= 0.995 and p99["field"] <= 0.01 and diff["field"] <= 0.05
    if with_field:
        print(
            f"field: {rates['field']:.2f} test points/s ({speed['field']:.2f}x reference, "
            f"{rates['field'] / rates['compiled']:.2f}x compiled); vs reference: accepted-set "
            f"Jaccard {agree['field']:.4f}, p99 |score diff| {p99['field']:.4f}, max "
            f"{diff['field']:.4f} (rule: >= 0.995, <= 0.01, <= 0.05: "
            f"{'met' if fidelity else 'NOT met'})"
        )
    return {
        "n_cells": m["n_cells"], "n_entries": m["n_entries"], "reduction": round(m["reduction"], 2),
        "kernel_load_s": round(t_load, 3),
        "reference_points_per_s": round(rates["reference"], 3),
        "fast_points_per_s": round(rates["fast"], 3),
        "compiled_points_per_s": round(rates["compiled"], 3),
        "compiled_points_per_s_large": round(rates.get("compiled_large", float("nan")), 3),
        "speedup_fast": round(speed["fast"], 2), "speedup_compiled": round(speed["compiled"], 2),
        "max_score_diff_fast": diff["fast"], "max_score_diff_compiled": diff["compiled"],
        "compiled_bound": bound, "accepted_agreement_fast": round(agree["fast"], 4),
        "accepted_agreement_compiled": round(agree["compiled"], 4),
        "pruned_points_per_s": round(rates["pruned"], 3),
        "pruned_points_per_s_large": round(rates.get("pruned_large", float("nan")), 3),
        "speedup_pruned": round(speed["pruned"], 2),
        "accepted_agreement_pruned": round(agree["pruned"], 4),
        "p99_score_diff_pruned": p99["pruned"], "max_score_diff_pruned": diff["pruned"],
        "field_points_per_s": round(rates["field"], 3),
        "field_points_per_s_large": round(rates.get("field_large", float("nan")), 3),
        "speedup_field": round(speed["field"], 2), "field_build_s": round(t_field, 3),
        "field_mb": round(field.nbytes / 2**20, 1) if field is not None else float("nan"),
        "accepted_agreement_field": round(agree["field"], 4),
        "p99_score_diff_field": p99["field"], "max_score_diff_field": diff["field"],
        "p99_score_diff_compiled": p99["compiled"],
        "field_fidelity_met": bool(fidelity) if with_field else None,
        **normal_row,
        **gpu,
    }  # fmt: skip


def _measure_captures(args: argparse.Namespace, descs: dict[str, AgglomeratedDescriptor],
                      n_all: int) -> dict[str, Any]:  # fmt: skip
    """Every path but the field on each sensor capture ``--captures`` names, per layout."""
    from bench_prune import load_bench_scene, sources

    found = {k: v for k, v in sources().items() if v is not None and v.suffix == ".pcd"}
    names = sorted(found) if args.captures is None else args.captures
    missing = sorted(set(names) - set(found))
    if missing:
        raise SystemExit(f"--captures: {missing} not found; there are {sorted(found)}")
    out: dict[str, Any] = {}
    for name in names:
        print(f"=== capture {name} ===")
        index, points, grid, row, normals = load_bench_scene(name, found[name], n_all)
        n = min(args.test_points, len(points))
        row["layouts"] = {}
        for layout, desc in descs.items():
            print(f"--- {name}, layout {layout} ---")
            row["layouts"][layout] = _measure(
                desc, index, grid, points[:n], points[n:], args.threshold, None,
                with_field=False, normals=normals[:n], normals_extra=normals[n:],
            )  # fmt: skip
        out[name] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--library", type=Path, default=_ROOT / "descriptors" / "library")
    ap.add_argument(
        "--agglomerated",
        type=Path,
        default=None,
        help="read this agglomerated descriptor instead of agglomerating --library",
    )
    ap.add_argument("--kitchen", type=Path, default=_KITCHEN)
    ap.add_argument("--cell", type=float, default=0.01)
    ap.add_argument(
        "--layouts",
        nargs="+",
        choices=LAYOUTS,
        default=list(LAYOUTS),
        help="grid layouts to agglomerate and measure (ignored with --agglomerated)",
    )
    ap.add_argument("--test-points", type=int, default=32)
    ap.add_argument(
        "--compiled-test-points",
        type=int,
        default=256,
        help="extra test points timed on the compiled path alone (steadier rate)",
    )
    ap.add_argument("--dense-points", type=int, default=2_000_000)
    ap.add_argument("--threshold", type=float, default=0.7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--captures", nargs="*", default=None, metavar="NAME",
        help="sensor captures of ../shared/data/real/sensor/ (file stems) measured like kitchen5, "
        "each read as `afford-sim demo --scene` reads it (--up auto, 2 mm thinning; test points "
        "on their fitted planes); default: all there are; --captures alone: none. The field "
        "path is skipped there (validation/bench_field.py measures it on the captures)",
    )
    ap.add_argument("--no-field", action="store_true",
                    help="skip the approximate field path (its build takes minutes)")
    ap.add_argument(
        "--device",
        default=None,
        help="also measure the GPU path (afford_sim.gpu) on this torch device: cuda, or cpu "
        "(torch on the CPU, slow; for the record)",
    )
    args = ap.parse_args()  # fmt: skip
    if not args.kitchen.exists():
        raise SystemExit(f"{args.kitchen}: not found; pass --kitchen PATH to kitchen5.ply")
    rng = np.random.default_rng(args.seed)
    descs: dict[str, AgglomeratedDescriptor] = {}
    if args.agglomerated is not None:
        d = read_agglomerated(args.agglomerated)
        descs[d.layout] = d
    else:
        files = sorted(args.library.glob("*.npz"))
        if not files:
            raise SystemExit(f"{args.library}: no descriptors; run `afford-sim build-descriptors`")
        tensors = [read_tensor(f) for f in files]
        for layout in args.layouts:
            t0 = time.perf_counter()
            descs[layout] = agglomerate(tensors, AgglomerationConfig(cell_m=args.cell,
                                                                     layout=layout))  # fmt: skip
            m = descs[layout].meta
            print(
                f"agglomerated {m['n_affordances']} iTs at {args.cell * 100:.1f} cm, layout "
                f"{layout}: {m['n_keypoints_in']:,} keypoints -> {m['n_cells']:,} cells "
                f"({m['reduction']:.1f}x), {m['n_entries']:,} entries, in "
                f"{time.perf_counter() - t0:.2f} s"
            )

    kitchen = read_geometry(args.kitchen)
    per_m = args.dense_points / 1e6
    t0 = time.perf_counter()
    dense = sample_surface(kitchen, args.dense_points, rng).points
    t_sample = time.perf_counter() - t0
    t0 = time.perf_counter()
    scene = SceneIndex(dense)
    t_tree = time.perf_counter() - t0
    t0 = time.perf_counter()
    grid = scene_grid(scene, MultiDetectionConfig())
    t_grid = time.perf_counter() - t0
    print(
        f"preprocess {args.dense_points:,} points: sampling {t_sample:.2f} s, KD-tree "
        f"{t_tree:.2f} s, bucket grid {t_grid:.2f} s ({grid.nbytes / 2**20:.0f} MB); per "
        f"million: fast/reference {(t_sample + t_tree) / per_m:.2f} s, compiled "
        f"{(t_sample + t_grid) / per_m:.2f} s"
    )

    n_all = args.test_points + args.compiled_test_points
    idx = rng.choice(len(kitchen.vertices), size=min(n_all, len(kitchen.vertices)), replace=False)
    test_points = kitchen.vertices[idx[: args.test_points]]
    extra = kitchen.vertices[idx[args.test_points :]]
    normals = vertex_normals(kitchen.vertices, kitchen.faces)[idx]
    results = {}
    for layout, desc in descs.items():
        print(f"--- layout {layout} ---")
        results[layout] = _measure(desc, scene, grid, test_points, extra, args.threshold,
                                   args.device, with_field=not args.no_field,
                                   normals=normals[: args.test_points],
                                   normals_extra=normals[args.test_points :])  # fmt: skip
    captures = _measure_captures(args, descs, n_all)
    if {"blocks", "joint"} <= results.keys():
        ratio = {k: results["joint"][k] / results["blocks"][k]
                 for k in ("compiled_points_per_s", "compiled_points_per_s_large")}  # fmt: skip
        print(
            f"joint / blocks, compiled path, same run: {ratio['compiled_points_per_s']:.2f}x "
            f"({len(test_points)} test points), {ratio['compiled_points_per_s_large']:.2f}x "
            f"({len(extra)} more)"
        )
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak memory {peak_mb:.0f} MB")
    first = next(iter(descs.values()))
    print(json.dumps({
        "bench": "multi", "n_affordances": first.n_affordances, "cell_m": args.cell,
        "dense_points": args.dense_points, "sample_s": round(t_sample, 3),
        "kdtree_s": round(t_tree, 3), "grid_s": round(t_grid, 3),
        "prepare_s_per_million_fast": round((t_sample + t_tree) / per_m, 3),
        "prepare_s_per_million_compiled": round((t_sample + t_grid) / per_m, 3),
        "layouts": results, "peak_memory_mb": round(peak_mb, 1),
        "test_points": args.test_points, "compiled_test_points": len(extra),
        "captures": captures, "target_points_per_s": 1000,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
