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
``random`` and ``normal_up`` (the normal's z component). ``--free-space V`` adds ``V_free``
for an agglomerated or saliency variant ``V``: its scores after the detector's own free-space
check (a placement with 5 scene points inside the placed object scores 0, as ``afford-sim
detect`` rejects it).

Figures per variant and kind (Place, Hang, Fill, Sit): average precision per affordance
(``eval_pr.pr_curve``: step sum over distinct thresholds) averaged over the kind's affordances
that have a positive (``<kind>_ap``; ``<kind>_ap_pooled`` pools the pairs), precision and recall
at the variant's threshold (0.5 single, 0.7 agglomerated, 0.5 ICP and random, 0.9 normal_up), and
the physics-validated precision of the top-8 detections per (scene, affordance) of kinds Place,
Hang and Fill: each dropped in MuJoCo at its pose (``validate_poses_in``, default
``ValidationConfig``, support inferred; rooms: their convex pieces; captures: the table slab and
the objects' hulls), stable / validated.

Every scene is one unit of a resumable job (:mod:`afford_sim.jobs`, work in
:func:`afford_sim.evaluation.runs.evaluate_scene`): its files land in ``--units`` (default
``OUT/eval_detection_units[_quick]/``) as soon as it is done, a rerun of the same command skips
finished scenes (an interrupted full run loses at most the scenes in flight), and ``--runner
ray`` (``--address`` for a cluster) or ``--workers K`` spread the scenes. Each scene draws its
test points and random baseline from its own stream (run seed, scene seed), so its figures do
not depend on the other scenes or on where it ran.

Usage::

    python validation/eval_detection.py [--quick] [--seed S] [--out validation/results]
        [--runner local|ray] [--workers K] [--address ray://...] [--units DIR]
        [--free-space agglomeration_1cm saliency_1cm]

Writes ``eval_detection[_quick].json`` and three PNGs to ``--out``; the last stdout line is one
JSON object ``{"variants": {...}, "scenes": {...}, "held_out": {...}}``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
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
    DetectorSet,
    EvaluationScene,
    score_variants,
    top_k_verdicts,
)
from afford_sim.io.project.agglomerated import read_agglomerated

_ROOT = Path(__file__).resolve().parents[1]
_SENSOR = _ROOT.parent / "shared" / "data" / "real" / "sensor"

# sibling scripts import as plain modules, also when this one is loaded by path (tests)
sys.path.insert(0, str(Path(__file__).resolve().parent))

from eval_detection_figures import plot_all, summarise  # noqa: E402
from eval_detection_jobs import ROOM_POINTS, SENSOR_POINTS, run_scenes, unit_specs  # noqa: E402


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
FREE = "_free"
"""Suffix of a variant that ranks an agglomerated or saliency descriptor's scores after the
detector's free-space check (``--free-space``): ``agglomeration_1cm_free``."""



# ---------------------------------------------------------------------------------------- scenes
def evaluate(
    scenes: Sequence[EvaluationScene],
    detectors: DetectorSet,
    variants: Sequence[str],
    *,
    physics_k: int,
    rng: np.random.Generator,
    log: Callable[..., None] = print,
) -> dict[str, Any]:
    """Score, validate and summarise scenes in this process (the job path: :func:`report`)."""
    all_scores, all_verdicts, rows = [], [], []
    for scene in scenes:
        t0 = time.perf_counter()
        poses: dict[str, np.ndarray] = {}
        sc, dt = score_variants(scene, detectors, variants, rng, poses=poses)
        t1 = time.perf_counter()
        all_verdicts.append(top_k_verdicts(scene, sc, detectors, physics_k, poses=poses))
        all_scores.append(sc)
        rows.append({"scene": scene.name, "kind": scene.kind, "split": scene.split,
                     "n_points": len(scene.cloud), "n_test_points": len(scene.test_points),
                     "positives": {n: int(lab.sum()) for n, lab in scene.labels.items()},
                     "score_s": t1 - t0, "physics_s": time.perf_counter() - t1,
                     "variant_s": dt})  # fmt: skip
        _log_row(rows[-1], variants, log)
    return report(scenes, all_scores, all_verdicts, rows, detectors.names, variants)


def _log_row(row: dict[str, Any], variants: Sequence[str], log: Callable[..., None]) -> None:
    log(
        f"  {row['scene']} ({row['split']}): {row['n_test_points']} test points, positives "
        + " ".join(f"{n}={c}" for n, c in row["positives"].items() if c)
        + f"; scores {row['score_s']:.0f} s ("
        + ", ".join(f"{v} {row['variant_s'][v]:.0f}" for v in variants)
        + f"), physics {row['physics_s']:.0f} s"
    )


def report(
    scenes: Sequence[Any],
    all_scores: Sequence[dict[str, np.ndarray]],
    all_verdicts: Sequence[dict[str, dict[str, list[str]]]],
    rows: list[dict[str, Any]],
    names: Sequence[str],
    variants: Sequence[str],
) -> dict[str, Any]:
    """Figures of every variant per split, from per-scene scores, verdicts and rows."""
    res: dict[str, Any] = {"scenes": rows, "affordances": list(names)}
    n_tp = sum(r["n_test_points"] for r in rows)
    res["s_per_test_point"] = {
        v: sum(r["variant_s"][v] for r in rows) / max(n_tp, 1) for v in variants
    }
    for split in ("dev", "held_out"):
        sel = [i for i, s in enumerate(scenes) if s.split == split]
        if sel:
            res[split] = summarise(
                THRESHOLDS,
                [scenes[i] for i in sel],
                [all_scores[i] for i in sel],
                [all_verdicts[i] for i in sel],
                names,
                variants,
            )
    return res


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
        [read_tensor(f) for f in files]
        if any(v.removesuffix(FREE) in AGGLOMERATED for v in variants) else []
    )
    tensors = [read_tensor(by_name[n]) for n in names]
    descs: dict[str, Any] = {}
    built: dict[str, Any] = {}
    for v in variants:
        base = v.removesuffix(FREE)
        if base in built:
            descs[v] = built[base]
        elif base in AGGLOMERATED:
            t0 = time.perf_counter()
            descs[v] = built[base] = agglomerate(all_tensors, AGGLOMERATED[base])
            log(f"{v}: {descs[v].meta['n_cells']:,} cells ({time.perf_counter() - t0:.1f} s)")
        elif base in SALIENCY:
            path = Path(SALIENCY[base])
            if not path.is_absolute():
                path = resources.data_folder("descriptors") / path
            descs[v] = built[base] = read_agglomerated(path)
            log(f"{v}: {descs[v].n_cells:,} cells ({path})")
    entries = {e.name: e for e in read_catalogue(default_catalogue_path()).entries}
    footprints = [footprint_from_entry(entries[n]) for n in names]
    examples = [
        pp._example_anchor(n, t, 0) if "icp" in variants else np.zeros((1, 3))
        for n, t in zip(names, tensors, strict=True)
    ]
    checked = frozenset(v for v in descs if v.endswith(FREE))
    return DetectorSet(list(names), tensors, footprints, descs, examples, ICP, free_space=checked)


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
    ap.add_argument("--network", nargs="+", default=[], metavar="NAME=MODEL.pt",
                    help="saliency networks scored alone as detectors (the paper's m-PointNet++ "
                    "row; threshold 0.5), e.g. m_pointnet2_truth=model.pt")
    ap.add_argument("--saliency", nargs="+", default=[], metavar="NAME=DESC.npz",
                    help="more saliency descriptors to evaluate beside the shipped one, as "
                    "variants named NAME (threshold 0.5), e.g. saliency_1cm_truth=s.npz")
    ap.add_argument("--free-space", nargs="+", default=[], metavar="VARIANT",
                    help="also evaluate these agglomerated / saliency variants after the "
                    "detector's free-space check (5 blocking points reject a placement, as "
                    "`afford-sim detect` does), as VARIANT_free, e.g. agglomeration_1cm")
    ap.add_argument("--no-sensor", action="store_true", help="skip the real captures")
    ap.add_argument("--library", type=Path, default=_ROOT / "descriptors" / "library")
    ap.add_argument("--out", type=Path, default=_ROOT / "validation" / "results")
    ap.add_argument("--units", type=Path, default=None,
                    help="resumable per-scene results (default OUT/eval_detection_units[_quick])")
    ap.add_argument("--runner", choices=("local", "ray"), default="local")
    ap.add_argument("--workers", type=int, default=1, help="worker processes (local) or CPUs")
    ap.add_argument("--address", default=None, help="Ray cluster address (ray://host:10001)")
    args = ap.parse_args(argv)
    for spec in args.saliency:
        name, sep, path = spec.partition("=")
        if not sep or not name.startswith("saliency") or not Path(path).is_file():
            ap.error(f"--saliency {spec!r}: expected NAME=PATH with NAME starting with "
                     "'saliency' and PATH an existing descriptor file")  # fmt: skip
        SALIENCY[name] = str(Path(path).resolve())
        THRESHOLDS[name] = 0.5
        if name not in args.variants:
            args.variants.append(name)
    networks = {}
    for spec in args.network:
        name, sep, path = spec.partition("=")
        if not sep or not Path(path).is_file():
            ap.error(f"--network {spec!r}: expected NAME=PATH with PATH an existing model file")
        from afford_sim.io.project.saliency import read_model_file

        networks[name] = read_model_file(path)
        THRESHOLDS[name] = 0.5
        if name not in args.variants:
            args.variants.append(name)
    for base in args.free_space:
        if base not in AGGLOMERATED and base not in SALIENCY:
            ap.error(f"--free-space {base!r}: expected an agglomerated or saliency variant, one "
                     f"of {', '.join([*AGGLOMERATED, *SALIENCY])}")  # fmt: skip
        THRESHOLDS[base + FREE] = THRESHOLDS[base]
        if base + FREE not in args.variants:
            args.variants.append(base + FREE)
    mode = "quick" if args.quick else "full"
    n_dev = args.rooms if args.rooms is not None else (3 if args.quick else 30)
    n_held = args.held_out if args.held_out is not None else (2 if args.quick else 12)
    t_start = time.perf_counter()
    config = TruthConfig()
    detectors = load_models(args.library, AFFORDANCES,
                            [v for v in args.variants if v not in networks])  # fmt: skip
    detectors.networks = networks
    skipped: list[str] = []
    suffix = "_quick" if args.quick else ""
    specs = unit_specs(args, mode, n_dev, n_held, skipped)
    results = run_scenes(args, specs, detectors, config, suffix)
    res = report(results, [r.scores for r in results], [r.verdicts for r in results],
                 [r.row for r in results], detectors.names, args.variants)  # fmt: skip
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
