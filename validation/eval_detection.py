"""Detection judged by independent ground truth: AP, precision/recall and physics precision.

``validation/eval_pr.py`` scores the agglomerated descriptor against single iTs built from the
same keypoints, which says how close the approximation is, not whether detections are right.
Here the truth comes from the scenes themselves (:mod:`afford_sim.evaluation`):

- *Generated rooms* (kitchens, living rooms, offices; seeded; scanned with the simulated RGB-D
  scanner, 8 views: with 4 the hooks are often unseen): labels from the annotations and the
  rooms' exact convex pieces (:func:`afford_sim.evaluation.affordance_labels`: Place on a
  support, footprint inside its edges, free cylinder above; Hang near a hook, object clear of
  the scene; Fill: the vessel in the basin under a tap; Sit on a seat with room above). Dev
  rooms use seeds ``10000 S + i``, the *held-out* rooms ``10000 S + 2000 + i``, reported
  separately: no tolerance, affordance or setting was chosen by looking at them (seeds
  1000-1001 were looked at while the scan's view count was chosen, so they are not used).
- *Real captures* (``../shared/data/real/sensor/learn*.pcd``, Kinect, per-point object labels):
  the table plane fitted by RANSAC on the background, Place truth from the plane, the objects'
  top faces and the object points above the footprint
  (:func:`afford_sim.evaluation.real_place_labels`). Only Place is judged there. The capture
  without labels (``milk_cartoon_all_small_clorox.pcd``) is skipped.

Test points (:mod:`afford_sim.evaluation.test_points`): per room a seeded mix of uniform scan
points and points near the annotated targets (furniture supports, hooks, tap outlets, seats), so
that every kind has positives; per capture a mix of uniform points, table-plane points and
object top-face points. Per room (full run / ``--quick``) 60 / 14 uniform, 30 / 10 on furniture
supports, 16 / 6 within 5 cm of a hook, 12 / 5 within 6 cm of a tap outlet, 12 / 5 on a seat
within 12 cm of its centre; per capture 40 / 10 uniform, 24 / 8 on the table plane, 16 / 6 on
object tops. A tag with too few candidates (no tap outside kitchens) gives its share to
uniform. The labels, never the tags, decide positives. Each point is moved onto the plane of
its 32 nearest scan points and gets a camera-facing normal, as in ``afford-sim demo``.

Variants, all scored raw (no free-space or normal acceptance step), scores max over the 8
orientations: ``single`` (one iT per affordance), ``agglomeration_0.5cm``, ``agglomeration_1cm``
(blocks layout), ``agglomeration_1cm_joint``, ``it_all_1cm`` (built over the whole library of 85
descriptors with ``eval_pr.VARIANTS``' configurations, compiled path), ``saliency_1cm`` (the
shipped saliency descriptor of issue 13, threshold 0.5; trained on rooms 0-3), ``icp`` (inlier
fraction of the example aligned by ICP; for time ``IcpConfig(max_points=200, max_iterations=10)``
onto the cloud thinned to 1 cm voxels),
``random`` and ``normal_up`` (the normal's z component).

Figures per variant and kind (Place, Hang, Fill, Sit): average precision per affordance
(``eval_pr.pr_curve``: step sum over distinct thresholds) averaged over the kind's affordances
that have a positive (``<kind>_ap``; ``<kind>_ap_pooled`` pools the pairs), precision and recall
at the variant's threshold (0.5 single, 0.7 agglomerated, 0.5 ICP and random, 0.9 normal_up), and
the physics-validated precision of the top-8 detections per (scene, affordance) of kinds Place,
Hang and Fill: each dropped in MuJoCo at its pose (``validate_poses_in``, default
``ValidationConfig``, support inferred; rooms: their convex pieces; captures: the table slab and
the objects' hulls), stable / validated.

Usage::

    python validation/eval_detection.py [--quick] [--seed S] [--out validation/results]

Writes ``eval_detection[_quick].json`` and three PNGs to ``--out``; the last stdout line is one
JSON object ``{"variants": {...}, "scenes": {...}, "held_out": {...}}``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import struct
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from afford_sim import resources
from afford_sim.descriptors.agglomeration import agglomerate
from afford_sim.descriptors.icp_baseline import IcpConfig
from afford_sim.evaluation import TruthConfig
from afford_sim.evaluation.detectors import (
    PHYSICS_KINDS,
    DetectorSet,
    EvaluationScene,
    score_variants,
    top_k_verdicts,
)
from afford_sim.evaluation.scenes import capture_scene, room_scene
from afford_sim.io.project.agglomerated import read_agglomerated

_ROOT = Path(__file__).resolve().parents[1]
_SENSOR = _ROOT.parent / "shared" / "data" / "real" / "sensor"


def _script(name: str) -> ModuleType:
    """Import a sibling validation script by path (its functions are reused, not copied)."""
    spec = importlib.util.spec_from_file_location(f"_{name}", _ROOT / "validation" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ep = _script("eval_pr")
AFFORDANCES = (
    "Place-bowl",
    "Place-book",
    "Place-mug",
    "Place-laptop",
    "Hang-mug",
    "Hang-handbag",
    "Fill-cup",
    "Fill-pitcher",
    "Sit-human-sitting",
)
KINDS = ("Place", "Hang", "Fill", "Sit")
ROOM_KINDS = ("kitchen", "living", "office")
AGGLOMERATED = {
    "agglomeration_0.5cm": ep.VARIANTS["agglomeration 0.5 cm"],
    "agglomeration_1cm": ep.VARIANTS["agglomeration 1 cm"],
    "agglomeration_1cm_joint": ep.VARIANTS["joint 1 cm"],
    "it_all_1cm": ep.VARIANTS["iT-All 1 cm"],
}
SALIENCY = {"saliency_1cm": "saliency/saliency-1cm.npz"}
"""The shipped saliency descriptor (issue 13), relative to the shipped descriptors/ folder; its
network was trained on rooms of seeds 0-3, so only the held-out rooms judge it fairly."""
VARIANTS = ("single", *AGGLOMERATED, *SALIENCY, "icp", "random", "normal_up")
THRESHOLDS = {
    "single": 0.5,
    **{v: 0.7 for v in AGGLOMERATED},
    **{v: 0.5 for v in SALIENCY},
    "icp": 0.5,
    "random": 0.5,
    "normal_up": 0.9,
}
ICP = IcpConfig(max_points=200, max_iterations=10)
ROOM_POINTS = {
    "quick": {"uniform": 14, "support": 10, "hook": 6, "tap": 5, "seat": 5},
    "full": {"uniform": 60, "support": 30, "hook": 16, "tap": 12, "seat": 12},
}
SENSOR_POINTS = {
    "quick": {"uniform": 10, "table": 8, "top": 6},
    "full": {"uniform": 40, "table": 24, "top": 16},
}


# ---------------------------------------------------------------------------------------- scenes
def read_labelled_pcd(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Points and ``label`` field of a PCD capture, NaN pixels dropped.

    A small workaround, removable once :func:`afford_sim.io.read_pcd` returns extra fields:
    the reader keeps only ``x y z`` (and refused NaN pixels before the change that drops them),
    so the label field is decoded here from the same header parser and LZF decoder.
    """
    from afford_sim.io.formats._pcd_header import parse_header
    from afford_sim.io.formats.lzf import lzf_decompress

    data = path.read_bytes()
    h = parse_header(data, path)
    if h.data == "binary_compressed":
        size, raw_size = struct.unpack_from("<II", data, h.body_offset)
        raw = lzf_decompress(data[h.body_offset + 8 : h.body_offset + 8 + size], raw_size)
        starts = np.cumsum([0] + [h.points * s * c for s, c in zip(h.sizes, h.counts, strict=True)])
        col = {
            f: np.frombuffer(raw, h.dtype(i), h.points, int(starts[i]))
            for i, f in enumerate(h.fields)
            if h.counts[i] == 1
        }
    elif h.data == "binary":
        dtype = np.dtype([(f"f{i}", h.dtype(i), (c,)) for i, c in enumerate(h.counts)])
        rec = np.frombuffer(data, dtype, h.points, h.body_offset)
        col = {f: rec[f"f{i}"][:, 0] for i, f in enumerate(h.fields)}
    else:
        raise SystemExit(f"{path}: DATA {h.data} captures are not supported here")
    xyz = np.stack([col[a] for a in "xyz"], axis=1).astype(np.float64)
    ok = np.isfinite(xyz).all(axis=1)
    labels = col["label"][ok].astype(np.int64) if "label" in col else None
    return xyz[ok], labels


# --------------------------------------------------------------------------------------- figures
def _nan_none(x: float) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def summarise(
    scenes: Sequence[EvaluationScene],
    scores: Sequence[dict[str, np.ndarray]],
    verdicts: Sequence[dict[str, dict[str, list[str]]]],
    names: Sequence[str],
    variants: Sequence[str],
) -> dict[str, Any]:
    """Figures of every variant over a set of scenes (see the module docstring)."""
    out: dict[str, Any] = {"variants": {}, "per_affordance": {}, "curves": {}}
    for v in variants:
        fig: dict[str, Any] = {"threshold": THRESHOLDS[v]}
        per_aff: dict[str, Any] = {}
        curves: dict[str, Any] = {}
        for kind in KINDS:
            pooled_s, pooled_l, aps, sources = [], [], [], {"generated": [], "real": []}
            for j, name in enumerate(names):
                if not name.startswith(kind + "-"):
                    continue
                rows = [
                    (sc[v][:, j].max(axis=1), scene.labels[name], scene.kind == "sensor")
                    for scene, sc in zip(scenes, scores, strict=True)
                    if name in scene.labels
                ]
                if not rows:
                    continue
                s = np.concatenate([r[0] for r in rows])
                lab = np.concatenate([r[1] for r in rows])
                ap = ep.pr_curve(s, lab, int(lab.sum()))["ap"]
                per_aff[name] = {"ap": _nan_none(ap), "n_pos": int(lab.sum()), "n": len(lab)}
                if lab.any():
                    aps.append(ap)
                for src, real in (("generated", False), ("real", True)):
                    sel = [r for r in rows if r[2] == real]
                    ls = np.concatenate([r[1] for r in sel]) if sel else np.zeros(0, bool)
                    if ls.any():
                        ss = np.concatenate([r[0] for r in sel])
                        sources[src].append(ep.pr_curve(ss, ls, int(ls.sum()))["ap"])
                pooled_s.append(s)
                pooled_l.append(lab)
            key = kind.lower()
            if not pooled_s:
                fig[f"{key}_ap"] = None
                continue
            s, lab = np.concatenate(pooled_s), np.concatenate(pooled_l)
            c = ep.pr_curve(s, lab, int(lab.sum()))
            sel = s >= THRESHOLDS[v]
            tp = int((sel & lab).sum())
            fig[f"{key}_ap"] = _nan_none(float(np.mean(aps))) if aps else None
            fig[f"{key}_ap_pooled"] = _nan_none(c["ap"])
            fig[f"{key}_precision"] = tp / int(sel.sum()) if sel.any() else None
            fig[f"{key}_recall"] = tp / int(lab.sum()) if lab.any() else None
            fig[f"{key}_positives"] = int(lab.sum())
            fig[f"{key}_pairs"] = len(lab)
            if kind == "Place":
                for src, vals in sources.items():
                    fig[f"place_ap_{src}"] = float(np.mean(vals)) if vals else None
            curves[kind] = ep._thin(c, 200)
        stable = {kind: [0, 0] for kind in PHYSICS_KINDS}
        for ver in verdicts:
            for name, vs in ver.get(v, {}).items():
                cell = stable[name.split("-", 1)[0]]
                cell[0] += sum(x == "stable" for x in vs)
                cell[1] += len(vs)
        n_ok, n_all = sum(c[0] for c in stable.values()), sum(c[1] for c in stable.values())
        fig["physics_precision_at_8"] = n_ok / n_all if n_all else None
        fig["physics_checks"] = n_all
        for kind, (a, b) in stable.items():
            fig[f"physics_precision_at_8_{kind.lower()}"] = a / b if b else None
        out["variants"][v] = fig
        out["per_affordance"][v] = per_aff
        out["curves"][v] = curves
    return out


def evaluate(
    scenes: Sequence[EvaluationScene],
    detectors: DetectorSet,
    variants: Sequence[str],
    *,
    physics_k: int,
    rng: np.random.Generator,
    log: Callable[..., None] = print,
) -> dict[str, Any]:
    """Score, validate and summarise; the dev and held-out splits are summarised apart."""
    all_scores, all_verdicts = [], []
    times = {v: 0.0 for v in variants}
    rows = []
    for scene in scenes:
        t0 = time.perf_counter()
        sc, dt = score_variants(scene, detectors, variants, rng)
        t1 = time.perf_counter()
        ver = top_k_verdicts(scene, sc, detectors, physics_k)
        all_scores.append(sc)
        all_verdicts.append(ver)
        for v in variants:
            times[v] += dt[v]
        pos = {n: int(lab.sum()) for n, lab in scene.labels.items()}
        rows.append(
            {
                "scene": scene.name,
                "kind": scene.kind,
                "split": scene.split,
                "n_points": len(scene.cloud),
                "n_test_points": len(scene.test_points),
                "positives": pos,
                "score_s": t1 - t0,
                "physics_s": time.perf_counter() - t1,
            }
        )
        log(
            f"  {scene.name} ({scene.split}): {len(scene.test_points)} test points, positives "
            + " ".join(f"{n}={c}" for n, c in pos.items() if c)
            + f"; scores {t1 - t0:.0f} s ("
            + ", ".join(f"{v} {dt[v]:.0f}" for v in variants)
            + f"), physics {time.perf_counter() - t1:.0f} s"
        )
    res: dict[str, Any] = {"scenes": rows, "affordances": list(detectors.names)}
    n_tp = sum(len(s.test_points) for s in scenes)
    res["s_per_test_point"] = {v: t / max(n_tp, 1) for v, t in times.items()}
    for split in ("dev", "held_out"):
        sel = [i for i, s in enumerate(scenes) if s.split == split]
        if sel:
            res[split] = summarise(
                [scenes[i] for i in sel],
                [all_scores[i] for i in sel],
                [all_verdicts[i] for i in sel],
                detectors.names,
                variants,
            )
    return res


# ----------------------------------------------------------------------------------------- plots
def plot_all(res: dict[str, Any], out: Path, suffix: str) -> list[str]:
    """PR curves per kind, per-affordance AP and physics precision bars (dev split)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dev = res["dev"]
    variants = list(dev["variants"])
    paths = []
    fig, axes = plt.subplots(1, len(KINDS), figsize=(5 * len(KINDS), 4.5), sharey=True)
    for ax, kind in zip(axes, KINDS, strict=True):
        for v in variants:
            c = dev["curves"][v].get(kind)
            if c:
                ap = dev["variants"][v].get(f"{kind.lower()}_ap")
                ax.step(
                    c["recall"],
                    c["precision"],
                    where="post",
                    label=f"{v} ({'-' if ap is None else f'{ap:.2f}'})",
                )
        ax.set_title(f"{kind} (pooled pairs; legend: mean AP)")
        ax.set_xlabel("recall")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("precision")
    fig.tight_layout()
    paths.append(str(out / f"eval_detection_pr{suffix}.png"))
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    names = res["affordances"]
    fig, ax = plt.subplots(figsize=(12, 4.5))
    w = 0.8 / len(variants)
    x = np.arange(len(names))
    for k, v in enumerate(variants):
        vals = [dev["per_affordance"][v].get(n, {}).get("ap") for n in names]
        ax.bar(
            x + (k - (len(variants) - 1) / 2) * w,
            [np.nan if a is None else a for a in vals],
            w,
            label=v,
        )
    ax.set_xticks(x, names, rotation=30, fontsize=8)
    ax.set_ylabel("average precision")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, ncol=4)
    ax.set_title("AP per affordance against independent ground truth (dev split)")
    fig.tight_layout()
    paths.append(str(out / f"eval_detection_ap{suffix}.png"))
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(10, 4))
    keys = [
        "physics_precision_at_8",
        *(f"physics_precision_at_8_{k.lower()}" for k in PHYSICS_KINDS),
    ]
    w = 0.8 / len(keys)
    x = np.arange(len(variants))
    for k, key in enumerate(keys):
        vals = [dev["variants"][v].get(key) for v in variants]
        ax.bar(
            x + (k - (len(keys) - 1) / 2) * w,
            [np.nan if a is None else a for a in vals],
            w,
            label="all" if key == keys[0] else key.rsplit("_", 1)[-1],
        )
    ax.set_xticks(x, variants, rotation=20, fontsize=8)
    ax.set_ylabel("stable / validated, top 8")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=8)
    ax.set_title("Physics-validated precision of the top-8 detections (MuJoCo, dev split)")
    fig.tight_layout()
    paths.append(str(out / f"eval_detection_physics{suffix}.png"))
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths


# ------------------------------------------------------------------------------------------ main
def load_models(
    library: Path, names: Sequence[str], variants: Sequence[str], log: Callable[..., None] = print
) -> DetectorSet:
    """Read the library, build the agglomerated variants, footprints and ICP examples."""
    from afford_sim.evaluation import footprint_from_entry
    from afford_sim.io.project.catalogue import default_catalogue_path, read_catalogue
    from afford_sim.io.project.tensor import read_tensor

    pp = _script("physics_precision")
    files = sorted(library.glob("*.npz"))
    if not files:
        raise SystemExit(f"{library}: no descriptors; run `afford-sim build-descriptors`")
    by_name = {f.stem: f for f in files}
    missing = [n for n in names if n not in by_name]
    if missing:
        raise SystemExit(f"{library}: missing {', '.join(missing)}; build them first")
    all_tensors = (
        [read_tensor(f) for f in files] if any(v in AGGLOMERATED for v in variants) else []
    )
    tensors = [read_tensor(by_name[n]) for n in names]
    descs = {}
    for v in variants:
        if v in AGGLOMERATED:
            t0 = time.perf_counter()
            descs[v] = agglomerate(all_tensors, AGGLOMERATED[v])
            log(f"{v}: {descs[v].meta['n_cells']:,} cells ({time.perf_counter() - t0:.1f} s)")
        elif v in SALIENCY:
            descs[v] = read_agglomerated(resources.data_folder("descriptors") / SALIENCY[v])
            log(f"{v}: {descs[v].n_cells:,} cells (shipped)")
    entries = {e.name: e for e in read_catalogue(default_catalogue_path()).entries}
    footprints = [footprint_from_entry(entries[n]) for n in names]
    examples = [
        pp._example_anchor(n, t, 0) if "icp" in variants else np.zeros((1, 3))
        for n, t in zip(names, tensors, strict=True)
    ]
    return DetectorSet(list(names), tensors, footprints, descs, examples, ICP)


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 + 2 rooms, few test points")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rooms", type=int, default=None, help="dev rooms (default 30, quick 3)")
    ap.add_argument("--held-out", type=int, default=None, help="held-out rooms (12, quick 2)")
    ap.add_argument("--views", type=int, default=8, help="simulated depth views per room")
    ap.add_argument("--physics-k", type=int, default=8)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS))
    ap.add_argument("--no-sensor", action="store_true", help="skip the real captures")
    ap.add_argument("--library", type=Path, default=_ROOT / "descriptors" / "library")
    ap.add_argument("--out", type=Path, default=_ROOT / "validation" / "results")
    args = ap.parse_args(argv)
    mode = "quick" if args.quick else "full"
    n_dev = args.rooms if args.rooms is not None else (3 if args.quick else 30)
    n_held = args.held_out if args.held_out is not None else (2 if args.quick else 12)
    t_start = time.perf_counter()
    config = TruthConfig()
    detectors = load_models(args.library, AFFORDANCES, args.variants)
    rng = np.random.default_rng(args.seed)
    scenes: list[EvaluationScene] = []
    base = 10_000 * args.seed
    for split, n, offset in (("dev", n_dev, 0), ("held_out", n_held, 2000)):
        for i in range(n):
            kind = ROOM_KINDS[i % len(ROOM_KINDS)]
            t0 = time.perf_counter()
            scenes.append(
                room_scene(
                    kind,
                    base + offset + i,
                    split,
                    args.views,
                    ROOM_POINTS[mode],
                    detectors,
                    rng,
                    config,
                )
            )
            print(
                f"{scenes[-1].name} ({split}): {len(scenes[-1].cloud):,} points, "
                f"{time.perf_counter() - t0:.1f} s",
                flush=True,
            )
    skipped = []
    if not args.no_sensor and _SENSOR.is_dir():
        for path in sorted(_SENSOR.glob("*.pcd")):
            points, labels = read_labelled_pcd(path)
            if labels is None:
                skipped.append(f"{path.name}: no label field")
                continue
            scenes.append(
                capture_scene(
                    path.stem, points, labels, SENSOR_POINTS[mode], detectors, rng, config
                )
            )
    elif not args.no_sensor:
        skipped.append(f"{_SENSOR}: absent")
    res = evaluate(
        scenes,
        detectors,
        args.variants,
        physics_k=args.physics_k,
        rng=rng,
        log=lambda *a: print(*a, flush=True),
    )
    res["config"] = {
        "mode": mode,
        "seed": args.seed,
        "dev_rooms": n_dev,
        "held_out_rooms": n_held,
        "views": args.views,
        "physics_k": args.physics_k,
        "room_points": ROOM_POINTS[mode],
        "sensor_points": SENSOR_POINTS[mode],
        "thresholds": THRESHOLDS,
        "icp": str(ICP),
        "truth": str(config),
        "skipped": skipped,
        "machine": f"{os.cpu_count()} cores, CPU",
    }
    res["wall_s"] = time.perf_counter() - t_start
    args.out.mkdir(parents=True, exist_ok=True)
    suffix = "_quick" if args.quick else ""
    res["plots"] = plot_all(res, args.out, suffix)
    (args.out / f"eval_detection{suffix}.json").write_text(json.dumps(res) + "\n", encoding="utf-8")
    print(
        f"\n{'variant':>24} "
        + " ".join(f"{k:>7}" for k in ("place", "hang", "fill", "sit", "phys@8"))
    )
    for split in ("dev", "held_out"):
        print(f"[{split}] average precision per kind, physics precision of the top 8")
        for v, f in res.get(split, {}).get("variants", {}).items():
            vals = [
                f.get(k)
                for k in ("place_ap", "hang_ap", "fill_ap", "sit_ap", "physics_precision_at_8")
            ]
            print(f"{v:>24} " + " ".join("      -" if x is None else f"{x:7.3f}" for x in vals))
    print(f"wall {res['wall_s']:.0f} s; wrote {args.out / f'eval_detection{suffix}.json'}")
    kinds: dict[str, int] = {}
    for r in res["scenes"]:
        kinds[f"{r['kind']}/{r['split']}"] = kinds.get(f"{r['kind']}/{r['split']}", 0) + 1
    summary = {
        "variants": res["dev"]["variants"],
        "scenes": {
            "count": kinds,
            "n_test_points": sum(r["n_test_points"] for r in res["scenes"]),
            "skipped": skipped,
            "mode": mode,
            "wall_s": round(res["wall_s"], 1),
        },
        "held_out": res.get("held_out", {}).get("variants", {}),
    }
    print(json.dumps(summary))
    return res


if __name__ == "__main__":
    main()
