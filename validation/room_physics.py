"""Does physics agree with the scene's annotations? Detections on generated rooms, dropped.

Issue 11, item 5: on scanned generated rooms, the detections that the annotations call right
should hold in MuJoCo (Place >= 95 %, Hang >= 85 %, Fill >= 85 % stable) and the ones they call
wrong should not (<= 5 % stable): a physics check that passes everything is worthless.

For each room (kitchens, living rooms and offices in turn, seeds ``--seed`` on; scanned with the
simulated 8-view RGB-D scanner plus one view into each sink, as in ``eval_detection.py``), test
points are drawn uniformly and near the annotated targets, and every test point is labelled from
the annotations for each affordance (``afford_sim.evaluation``: the ground truth of
``eval_detection.py``, never the iT scores). The single-iT detector of each affordance scores
them; every accepted detection (best orientation, score >= 0.5) is put at its pose and checked
in MuJoCo against the room's exact convex pieces, with the room's tap outlets as the Fill
sources. The stable fraction is reported for right and for wrong detections, per kind.

Usage::

    python validation/room_physics.py [--rooms 12] [--seed 300] [--workers 2] [--hook-points 16]

Prints a table and ends with one JSON line; writes ``validation/results/room_physics.json``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(_ROOT / "validation"))

KINDS = ("kitchen", "living", "office")
AFFORDANCES = (
    "Place-bowl", "Place-book", "Place-mug", "Place-laptop",
    "Hang-mug", "Hang-handbag", "Fill-cup", "Fill-pitcher",
)  # fmt: skip
COUNTS = {"uniform": 30, "support": 30, "hook": 16, "tap": 12, "seat": 0}
THRESHOLD = 0.5

_DETECTORS: Any = None


def _detectors() -> Any:
    global _DETECTORS
    if _DETECTORS is None:
        import eval_detection as ed

        _DETECTORS = ed.load_models(_ROOT / "descriptors" / "library", AFFORDANCES, ["single"],
                                    log=lambda *a: None)  # fmt: skip
    return _DETECTORS


def room(job: tuple[str, int, int, dict[str, int]]) -> dict[str, Any]:
    """Scan, label, detect and check one room; return its tallies and verdict reasons."""
    from afford_sim.evaluation import TruthConfig, room_scene
    from afford_sim.evaluation.detectors import score_variants
    from afford_sim.scenes import build_object, object_spec
    from afford_sim.validation import ValidationConfig
    from afford_sim.validation.criteria import FillOpening
    from afford_sim.validation.engine import CollisionScene, make_engine

    kind, seed, views, counts = job
    t0 = time.perf_counter()
    detectors = _detectors()
    rng = np.random.default_rng([seed, 11])
    scene = room_scene(kind, seed, "dev", views, counts, detectors, rng, TruthConfig())
    scores = score_variants(scene, detectors, ["single"], rng)[0]["single"]
    from afford_sim.evaluation.truth import TruthScene, place_failure
    from afford_sim.scenes.rooms.generate import generate_scene

    truth_scene = TruthScene.from_scene(generate_scene(kind, np.random.default_rng(seed)))
    engine = make_engine("mujoco", ValidationConfig())
    tallies: Counter[str] = Counter()
    failures: list[dict[str, Any]] = []
    for j, name in enumerate(detectors.names):
        if name not in scene.labels:
            continue
        best, orient = scores[:, j].max(axis=1), scores[:, j].argmax(axis=1)
        accepted = np.flatnonzero(best >= THRESHOLD)
        if not len(accepted):
            continue
        tensor = detectors.tensors[j]
        poses = [tensor.object_pose(scene.test_points[i], int(orient[i])) for i in accepted]
        obj = tensor.object_name
        cavity = object_spec(obj).parts.get("cavity")
        opening = None if cavity is None else FillOpening(np.asarray(cavity.center), cavity.radius)
        with engine.checker(CollisionScene(scene.pieces), build_object(obj),
                            density_kg_m3=object_spec(obj).density_kg_m3) as checker:  # fmt: skip
            results = checker.check_many(poses, name, sources_world=scene.sources_world,
                                         fill_opening=opening)  # fmt: skip
        aff = name.split("-", 1)[0]
        for i, r in zip(accepted, results, strict=True):
            # judged at the detection's own orientation (the truth of that yaw, arm included)
            truth = "right" if scene.orientation_labels[name][i, orient[i]] else "wrong"
            tallies[f"{aff} {truth} n"] += 1
            tallies[f"{aff} {truth} stable"] += int(r.stable)
            tallies[f"{aff} {truth} not_checkable"] += int(r.verdict == "not_checkable")
            if (truth == "right") != r.stable:
                why = ""  # what the truth found wrong (Place), for reading the disagreements
                if truth == "wrong" and aff == "Place":
                    why = place_failure(truth_scene, scene.test_points[i],
                                        detectors.footprints[j], int(orient[i]))  # fmt: skip
                failures.append({"room": scene.name, "affordance": name, "truth": truth,
                                 "verdict": r.verdict, "reason": r.reason[:160],
                                 "truth_reason": why, "score": float(best[i]),
                                 "point": [round(float(v), 4) for v in scene.test_points[i]],
                                 "contacts": list(r.contacts)[:6]})  # fmt: skip
    return {"room": scene.name, "tallies": dict(tallies), "disagreements": failures,
            "wall_s": time.perf_counter() - t0}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", type=int, default=12)
    ap.add_argument("--seed", type=int, default=300, help="first room seed (the evaluation's "
                    "dev rooms are 0-29, its held-out ones 2000+)")
    ap.add_argument("--views", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--hook-points", type=int, default=COUNTS["hook"],
                    help=f"test points near hooks per room ({COUNTS['hook']}; more for a finer "
                    "Hang figure)")  # fmt: skip
    ap.add_argument("--out", type=Path, default=_ROOT / "validation" / "results")
    args = ap.parse_args()
    t0 = time.perf_counter()
    counts = COUNTS | {"hook": args.hook_points}
    jobs = [(KINDS[k % 3], args.seed + k, args.views, counts) for k in range(args.rooms)]
    if args.workers > 1:
        with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
            rows = pool.map(room, jobs, chunksize=1)
    else:
        rows = [room(j) for j in jobs]
    total: Counter[str] = Counter()
    for r in rows:
        total.update(r["tallies"])
        print(f"{r['room']:16s} {r['wall_s']:5.0f} s  {r['tallies']}", flush=True)
    summary: dict[str, Any] = {}
    print(f"\n{'kind':6s} {'right: n':>9s} {'stable':>8s} {'wrong: n':>9s} {'stable':>8s}")
    for aff in ("Place", "Hang", "Fill"):
        row = {}
        for truth in ("right", "wrong"):
            n, st = total[f"{aff} {truth} n"], total[f"{aff} {truth} stable"]
            row[truth] = {"n": n, "stable": st, "stable_fraction": st / n if n else None,
                          "not_checkable": total[f"{aff} {truth} not_checkable"]}  # fmt: skip
        summary[aff] = row
        fr = {t: (f"{row[t]['stable_fraction']:.3f}" if row[t]["n"] else "-") for t in row}
        print(f"{aff:6s} {row['right']['n']:9d} {fr['right']:>8s} {row['wrong']['n']:9d} "
              f"{fr['wrong']:>8s}")  # fmt: skip
    doc = {"summary": summary, "rooms": rows, "config": vars(args) | {"out": str(args.out)},
           "threshold": THRESHOLD, "affordances": AFFORDANCES, "counts": counts,
           "wall_s": time.perf_counter() - t0}  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    from afford_sim.io.atomic import atomic_open

    with atomic_open(args.out / "room_physics.json") as fh:
        fh.write(json.dumps(doc, indent=1).encode("utf-8"))
    print(json.dumps({"summary": summary, "wall_s": doc["wall_s"]}))


if __name__ == "__main__":
    main()
