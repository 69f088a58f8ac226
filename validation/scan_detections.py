"""Physics of the detector's own Place detections on real scans, in MuJoCo and PyBullet.

Issue 11, item 5, first bullet: on the real sensor captures and kitchen5, the best Place
detection of each affordance should be stable (>= 85 %) when it lies on a free upward surface,
in both engines, which agree (>= 95 %). ``validation/scan_physics.py`` drops objects at random
free points as a detector would; this script takes what the detector really returns.

Per scene, the main job's pipeline as ``afford-sim demo --scene S --points N`` runs it
(:func:`afford_sim.pipeline.scene.load_scene` with ``--up auto`` for the camera-frame captures,
the committed library agglomerated at 1 cm, :func:`afford_sim.pipeline.detect.detect` with its
free-space and normal checks): every Place affordance's best detection
(:func:`~afford_sim.pipeline.detect.choose_checks`) is checked on the scan's height-field
patches (:func:`afford_sim.pipeline.verify.verify`) in MuJoCo and in PyBullet.

Which detections lie on a *free upward surface* is decided independently of the detector and of
physics, from the scan points alone, by the test of ``scan_physics.py``
(:func:`scan_physics.free_surface`): around the object's footprint centre the points within its
radius + 1 cm and 2 cm of its base fit a plane within 10 deg of up (RMS <= 3 mm) that covers
>= 90 % of the footprint's 1 cm cells, with at most 3 points between 1 cm and the object's height
+ 2 cm above the plane; and the detection's base is within 1 cm of that plane.

Usage::

    python validation/scan_detections.py [--points 300] [--seed 0] [--scenes learn3 ...]

Prints a table per scene and ends with one JSON line; writes
``validation/results/scan_detections.json``.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(_ROOT / "validation"))

from scan_physics import REAL, SCENES, free_surface  # noqa: E402

RESULTS = _ROOT / "validation" / "results" / "scan_detections.json"
ENGINES = ("mujoco", "bullet")
BASE_TOL_M = 0.01
"""The detection's base must be this close to the free plane found under it, metres."""


def scene_path(name: str) -> Path:
    """File of a scene name (a sensor capture or kitchen5)."""
    return REAL / "kitchen5.ply" if name == "kitchen5" else REAL / "sensor" / f"{name}.pcd"


def on_free_surface(points: np.ndarray, tree: Any, T: np.ndarray, vertices: np.ndarray) -> bool:
    """Whether a pose's base lies on a free upward surface of the scan (module docstring)."""
    placed = vertices @ T[:3, :3].T + T[:3, 3]
    lo, hi = placed.min(axis=0), placed.max(axis=0)
    centre = 0.5 * (lo[:2] + hi[:2])
    radius = float(np.linalg.norm(placed[:, :2] - centre, axis=1).max())
    z_plane = free_surface(points, tree, np.r_[centre, lo[2]], radius, float(hi[2] - lo[2]))
    return z_plane is not None and abs(z_plane - float(lo[2])) <= BASE_TOL_M


def run_scene(name: str, n_points: int, seed: int) -> dict[str, Any]:
    """Detect on one scene, check every Place affordance's best detection in both engines."""
    from scipy.spatial import cKDTree

    from afford_sim.io.scene_frame import SceneOptions
    from afford_sim.kinds import kind_of
    from afford_sim.pipeline.detect import choose_checks, detect, library_descriptor, prepare
    from afford_sim.pipeline.scene import load_scene
    from afford_sim.pipeline.verify import verify
    from afford_sim.resources import seeded_collision_cache
    from afford_sim.scenes import build_object
    from afford_sim.validation.engine import make_engine

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    options = SceneOptions(up=None if name == "kitchen5" else "auto")
    scene = load_scene(scene_path(name), rng, n_points, options=options)
    prepared = prepare(scene)
    result = detect(prepared, library_descriptor(None))
    t_detect = time.perf_counter() - t0
    detections = [result.detections[i] for i in choose_checks(result.detections, 1, 10_000)]
    place = [d for d in detections if kind_of(d.affordance).name == "Place"]
    cloud = np.asarray(scene.cloud, dtype=np.float64)
    tree = cKDTree(cloud[:, :2])
    free = [on_free_surface(cloud, tree, d.T_world_object, build_object(d.object_name).vertices)
            for d in place]  # fmt: skip
    collision = scene.collision()
    verdicts: dict[str, list[dict[str, Any]]] = {}
    check_s: dict[str, float] = {}
    for engine in ENGINES:
        t1 = time.perf_counter()
        found = verify(place, collision, make_engine(engine, cache_dir=seeded_collision_cache()),
                       threads=0)  # fmt: skip
        check_s[engine] = round((time.perf_counter() - t1) / max(1, len(place)), 3)
        verdicts[engine] = [v.to_dict() for v in found]
    return {"scene": name, "n_points": len(cloud), "test_points": len(scene.test_points),
            "detect_s": round(t_detect, 1), "check_s": check_s,
            "detections": [{"affordance": f"{d.affordance}-{d.object_name}",
                            "score": round(float(d.score), 4), "free_surface": f,
                            **{e: verdicts[e][k]["verdict"] for e in ENGINES},
                            **{f"{e}_reason": verdicts[e][k]["reason"] for e in ENGINES}}
                           for k, (d, f) in enumerate(zip(place, free, strict=True))]}  # fmt: skip


def figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Stable fractions of the free-surface detections, agreement, per scene and over all."""
    table, total = [], collections.Counter()
    for r in rows:
        ds = r["detections"]
        on = [d for d in ds if d["free_surface"]]
        c = {"scene": r["scene"], "detections": len(ds), "free": len(on),
             **{f"stable_{e}": sum(d[e] == "stable" for d in on) for e in ENGINES},
             "agree": sum(d["mujoco"] == d["bullet"] for d in ds),
             "stable_off_free_mujoco": sum(d["mujoco"] == "stable" for d in ds
                                           if not d["free_surface"])}  # fmt: skip
        table.append(c)
        total.update({k: v for k, v in c.items() if k != "scene"})
    free = max(1, total["free"])
    return {"table": table,
            "stable_fraction_free": {e: total[f"stable_{e}"] / free for e in ENGINES},
            "agreement": total["agree"] / max(1, total["detections"]),
            "detections": total["detections"], "free": total["free"]}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=300, help="test points per scene (300)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    args = parser.parse_args()
    missing = [s for s in args.scenes if not scene_path(s).exists()]
    if missing:
        raise SystemExit(f"{REAL}: missing {', '.join(missing)} (the shared real data)")
    t0 = time.perf_counter()
    rows = []
    for name in args.scenes:
        row = run_scene(name, args.points, args.seed)
        rows.append(row)
        print(f"{name}: {len(row['detections'])} Place detections checked, detect "
              f"{row['detect_s']} s, a check {row['check_s']} s", flush=True)  # fmt: skip
        for d in row["detections"]:
            if d["free_surface"] and not (d["mujoco"] == d["bullet"] == "stable"):
                print(f"  {d['affordance']:<24} {d['mujoco']:<11} {d['bullet']:<11} "
                      f"{d['mujoco_reason'][:90]}")  # fmt: skip
    fig = figures(rows)
    print("\nscene      detections  on free surface  stable MuJoCo  stable PyBullet  agree")
    for c in fig["table"]:
        print(f"{c['scene']:<10} {c['detections']:>10}  {c['free']:>15}  {c['stable_mujoco']:>13}"
              f"  {c['stable_bullet']:>15}  {c['agree']:>5}")  # fmt: skip
    doc = {"config": vars(args), "rows": rows, "figures": fig,
           "wall_s": round(time.perf_counter() - t0, 1)}  # fmt: skip
    from afford_sim.io.atomic import atomic_open

    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(RESULTS) as fh:
        fh.write((json.dumps(doc, indent=1) + "\n").encode("utf-8"))
    print(json.dumps({"stable_fraction_free": fig["stable_fraction_free"],
                      "agreement": fig["agreement"], "detections": fig["detections"],
                      "free": fig["free"], "wall_s": doc["wall_s"]}))  # fmt: skip


if __name__ == "__main__":
    main()
