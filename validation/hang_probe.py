"""What limits Hang detection: hook-zone test points, scored on the scan and on a noise-free scan.

The full evaluation (``eval_detection.py``) has about 7 Hang positives per dev room, too few to
iterate on, and its Hang AP mixes two questions: do hook points outrank the rest of the room, and,
near a hook, does the score pick the spots where the object really hangs. This probe answers the
second one fast. Per dev room (seeds ``0 .. --rooms - 1``, the evaluation's kinds in turn, 8
views) it draws ``--points`` test points within 5 cm of the annotated hooks (the evaluation's
``hook`` tag), moves each onto its local plane as the evaluation does, labels them per yaw with
the evaluation's Hang truth (:func:`afford_sim.evaluation.orientation_labels`: within 3 cm of the
hook point, clear of the scene, lands on the arm) and scores them with the single iTs of
``Hang-mug`` and ``Hang-handbag`` (max over the 8 yaws) twice:

- ``scan``: against the room as the simulated RGB-D scanner sees it (the evaluation's cloud);
- ``noise_free``: the same test points and labels against a scan of the same room and cameras
  with no depth noise (``DepthNoiseModel(axial_a_m=0, axial_b_per_m=0)``, same dropout).

Printed per affordance: positives, the base rate (the AP of a random score), AP, and AP within
3 cm of a hook point (where every positive is). The gap between ``scan`` and ``noise_free`` is
what the sensor's noise costs; the gap between ``noise_free`` and 1 is the descriptor's own limit.

With ``--physics K`` the truth itself is checked against MuJoCo: per room and affordance, ``K``
random test points of each group (``positive``: a truth-positive point at one of its positive
yaws; ``negative_within_3cm`` and ``beyond_3cm``: truth-negative points at a random yaw) are
released at the single iT's pose there (``validate_poses_in`` through the evaluation's checker,
the room's exact convex pieces) and the verdicts counted per group.

The last line is one JSON object; it is also written to ``--out``.

Usage::

    python validation/hang_probe.py [--rooms 12] [--points 80] [--workers 2] [--physics 0]
        [--out validation/results/hang_probe.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("MUJOCO_GL", "egl")

AFFORDANCES = ("Hang-mug", "Hang-handbag")
KINDS = ("kitchen", "living", "office")
_LIBRARY = Path(__file__).resolve().parents[1] / "descriptors" / "library"


def _scan(scene: Any, seed: int, noise: Any) -> tuple[np.ndarray, np.ndarray]:
    """Cloud and per-point camera position of the evaluation's scan of ``scene``."""
    from afford_sim.evaluation.rooms import basin_views
    from afford_sim.scenes.mjcf import scene_to_mjcf
    from afford_sim.scenes.rooms.annotations import annotations_to_dict
    from afford_sim.sensing.scan import ScanConfig, obstacles_from_annotations, simulate_scan

    doc = annotations_to_dict(scene, {"seed": seed})
    size = doc["room_size_m"]
    scan = simulate_scan(scene_to_mjcf(scene), size, obstacles_from_annotations(doc),
                         ScanConfig(n_views=8, noise=noise), np.random.default_rng(seed),
                         extra_poses=basin_views(scene.annotations, size))  # fmt: skip
    cameras = np.stack([v.T_world_camera[:3, 3] for v in scan.views])
    return np.asarray(scan.points_world, dtype=np.float64), cameras[scan.view_index]


def _physics(scene: Any, points: np.ndarray, labels: np.ndarray, near_m: np.ndarray, det: Any,
             k: int, seed: int) -> dict[str, dict[str, list[str]]]:  # fmt: skip
    """MuJoCo verdicts of ``k`` placements per (affordance, truth group) of one room."""
    from afford_sim.scenes import build_object
    from afford_sim.validation import scene_pieces
    from afford_sim.validation.engine import CollisionScene, make_engine

    rng = np.random.default_rng([seed, 1])
    collision = CollisionScene(pieces=scene_pieces(scene))
    out: dict[str, dict[str, list[str]]] = {}
    for a, (name, tensor) in enumerate(zip(det.names, det.tensors, strict=True)):
        pos = labels[:, a].any(axis=1)
        groups = {"positive": np.flatnonzero(pos),
                  "negative_within_3cm": np.flatnonzero(~pos & (near_m <= 0.03)),
                  "beyond_3cm": np.flatnonzero(near_m > 0.03)}  # fmt: skip
        jobs: list[tuple[str, np.ndarray]] = []
        for group, rows in groups.items():
            for i in rng.permutation(rows)[:k].tolist():
                yaws = np.flatnonzero(labels[i, a]) if group == "positive" else np.arange(8)
                jobs.append((group, tensor.object_pose(points[i], int(rng.choice(yaws)))))
        checker = make_engine("mujoco").checker(collision, build_object(tensor.object_name))
        results = checker.check_many([T for _, T in jobs], name, threads=1)
        verdicts: dict[str, list[str]] = {g: [] for g in groups}
        for (group, _), r in zip(jobs, results, strict=True):
            verdicts[group].append(r.verdict)
        out[name] = verdicts
    return out


def probe_room(seed: int, n_points: int, physics_k: int = 0) -> dict[str, Any]:
    """Labels and both scores of one room's hook-zone test points (one worker's job)."""
    from eval_detection import load_models

    from afford_sim.evaluation import TruthConfig
    from afford_sim.evaluation.scoring import score_single
    from afford_sim.evaluation.test_points import sample_test_points
    from afford_sim.evaluation.truth import TruthScene, orientation_labels
    from afford_sim.geometry.neighbours import SceneIndex
    from afford_sim.geometry.normals import fit_local_planes
    from afford_sim.scenes.depth import DepthNoiseModel
    from afford_sim.scenes.rooms.generate import generate_scene

    det = load_models(_LIBRARY, list(AFFORDANCES), ["single"], log=lambda *a: None)
    scene = generate_scene(KINDS[seed % len(KINDS)], np.random.default_rng(seed))
    if not scene.annotations.hooks:
        return {"seed": seed, "n": 0}
    cloud, cameras = _scan(scene, seed, DepthNoiseModel())
    idx, _ = sample_test_points(cloud, scene.annotations, {"hook": n_points},
                                np.random.default_rng(seed))  # fmt: skip
    _, points = fit_local_planes(cloud, cloud[idx], cameras[idx], k=32)
    truth = TruthScene.from_scene(scene)
    per_yaw = np.stack([orientation_labels(truth, points, fp, TruthConfig())
                        for fp in det.footprints], axis=1)  # fmt: skip
    hooks = np.array([h.point for h in scene.annotations.hooks])
    near = np.linalg.norm(points[:, None] - hooks[None], axis=2).min(axis=1)
    clean, _ = _scan(scene, seed, DepthNoiseModel(axial_a_m=0.0, axial_b_per_m=0.0))
    scores = {name: score_single(SceneIndex(c), points, det.tensors).max(axis=2)
              for name, c in (("scan", cloud), ("noise_free", clean))}  # fmt: skip
    physics = _physics(scene, points, per_yaw, near, det, physics_k, seed) if physics_k else {}
    return {"seed": seed, "n": len(points), "labels": per_yaw.any(axis=2), "hook_distance_m": near,
            "physics": physics, **{f"score_{k}": v for k, v in scores.items()}}  # fmt: skip


def summarise(rooms: list[dict[str, Any]], reach_m: float = 0.03) -> dict[str, Any]:
    """AP per affordance and cloud, over all rooms' points and within ``reach_m`` of a hook."""
    from eval_detection import ep

    done = [r for r in rooms if r["n"]]
    y = np.concatenate([r["labels"] for r in done])
    near = np.concatenate([r["hook_distance_m"] for r in done]) <= reach_m
    out: dict[str, Any] = {"rooms": len(done), "test_points": len(y)}
    for a, name in enumerate(AFFORDANCES):
        row: dict[str, Any] = {"positives": int(y[:, a].sum()), "base_rate": float(y[:, a].mean()),
                               "base_rate_within_3cm": float(y[near, a].mean())}  # fmt: skip
        for cloud in ("scan", "noise_free"):
            s = np.concatenate([r[f"score_{cloud}"] for r in done])[:, a]
            row[f"ap_{cloud}"] = float(ep.pr_curve(s, y[:, a], int(y[:, a].sum()))["ap"])
            row[f"ap_{cloud}_within_3cm"] = float(
                ep.pr_curve(s[near], y[near, a], int(y[near, a].sum()))["ap"])
        verdicts = [r.get("physics", {}).get(name, {}) for r in done]
        if any(verdicts):
            groups = ("positive", "negative_within_3cm", "beyond_3cm")
            row["physics"] = {g: dict(Counter(v for room in verdicts for v in room.get(g, [])))
                              for g in groups}  # fmt: skip
        out[name] = row
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rooms", type=int, default=12)
    ap.add_argument("--points", type=int, default=80, help="hook-zone test points per room")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--physics", type=int, default=0, metavar="K",
                    help="MuJoCo checks per (room, affordance, truth group); 0: none")
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).parent / "results" / "hang_probe.json")
    args = ap.parse_args(argv)
    from afford_sim.io.atomic import atomic_write

    t0 = time.perf_counter()
    seeds = list(range(args.rooms))
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            rooms = list(pool.map(probe_room, seeds, [args.points] * len(seeds),
                                  [args.physics] * len(seeds)))  # fmt: skip
    else:
        rooms = [probe_room(s, args.points, args.physics) for s in seeds]
    result = {**summarise(rooms), "points_per_room": args.points,
              "wall_s": time.perf_counter() - t0}  # fmt: skip
    print(f"{result['rooms']} rooms with hooks, {result['test_points']} hook-zone test points "
          f"({result['wall_s']:.0f} s)")
    print(f"{'affordance':14s} {'pos':>4s} {'base':>5s}  {'AP scan':>8s} {'noise-free':>10s}  "
          f"{'within 3 cm: base':>17s} {'scan':>5s} {'noise-free':>10s}")
    for name in AFFORDANCES:
        r = result[name]
        print(f"{name:14s} {r['positives']:4d} {r['base_rate']:5.3f}  {r['ap_scan']:8.3f} "
              f"{r['ap_noise_free']:10.3f}  {r['base_rate_within_3cm']:17.3f} "
              f"{r['ap_scan_within_3cm']:5.3f} {r['ap_noise_free_within_3cm']:10.3f}")
        for group, counts in r.get("physics", {}).items():
            print(f"  physics, {group}: {counts}")
    text = json.dumps(result)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out, lambda f: f.write((json.dumps(result, indent=1) + "\n").encode()))
    print(text)
    return result


if __name__ == "__main__":
    main()
