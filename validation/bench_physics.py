"""Benchmark of physics validation: pose checks per second on a generated kitchen.

Generates a kitchen (``afford_sim.scenes.rooms.generate.generate_scene("kitchen", rng)``), draws
``--n`` Place poses of a box-like object (8 x 8 x 10 cm, 500 kg/m^3) uniformly over its annotated
support surfaces (random yaw, base on the surface), and validates them with one compiled model
(:func:`afford_sim.validation.validate_pose_in`, settle with early exit + hold) three ways, in
interleaved rounds so that a change in the machine's load hits all three alike:

- ``serial``: one thread, one compiled model;
- ``threads``: :func:`afford_sim.validation.validate_poses_in` with ``--workers`` threads sharing
  the compiled model (MuJoCo releases the GIL in ``mj_step``), nothing to start;
- ``processes``: a persistent pool of ``--workers`` forked processes, each with its own model,
  started and warmed before the timing (its start + compile time is printed apart).

Prints the median checks/s of ``--repeat`` rounds per mode, checks that every mode gives the same
verdicts (and prints a digest of the verdict list, to compare versions on the same seed), the
load average before and after, and ends with one JSON line.

Usage::

    python validation/bench_physics.py [--n 100] [--workers 0 (= all cores)] [--repeat 3] [--seed 0]
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import multiprocessing
import os
import platform
import time

import numpy as np

from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms.generate import generate_scene
from afford_sim.validation import (
    PhysicsScene,
    build_physics_scene,
    scene_pieces,
    validate_pose_in,
    validate_poses_in,
)

_OBJECT = box_mesh([-0.04, -0.04, 0.0], [0.04, 0.04, 0.1])
_PHYSICS: PhysicsScene | None = None


def _poses(scene: object, n: int, rng: np.random.Generator) -> tuple[np.ndarray, list[str]]:
    supports = [s for s in scene.annotations.supports if s.area_m2 > 0.02]  # type: ignore[attr-defined]
    weights = np.array([s.area_m2 for s in supports])
    poses: list[np.ndarray] = []
    names: list[str] = []
    while len(poses) < n:
        s = supports[rng.choice(len(supports), p=weights / weights.sum())]
        lo, hi = s.polygon_xy.min(axis=0), s.polygon_xy.max(axis=0)
        xy = rng.uniform(lo, hi)
        if not s.contains_xy(xy[None])[0]:
            continue
        poses.append(make_pose(yaw_matrix(rng.uniform(0, 2 * np.pi)), np.r_[xy, s.height_m]))
        names.append(s.part)
    return np.stack(poses), names


def _init(seed: int) -> None:
    global _PHYSICS
    scene = generate_scene("kitchen", np.random.default_rng(seed))
    _PHYSICS = build_physics_scene(scene_pieces(scene), _OBJECT)


def _check(args: tuple[np.ndarray, str]) -> str:
    assert _PHYSICS is not None
    return validate_pose_in(_PHYSICS, args[0], "Place", support=args[1]).verdict


def _digest(verdicts: list[str]) -> str:
    return hashlib.sha256(json.dumps(verdicts).encode()).hexdigest()[:16]


def _footprint_ray_ms(poses: list[np.ndarray]) -> float:
    """Milliseconds per pose of the Place "support under the footprint" rays, on its own."""
    from afford_sim.validation import ValidationConfig
    from afford_sim.validation.criteria import footprint_origins
    from afford_sim.validation.settle import _MujocoEngine

    assert _PHYSICS is not None
    engine, config = _MujocoEngine(_PHYSICS), ValidationConfig()
    placed = [_PHYSICS.points_object @ T[:3, :3].T + T[:3, 3] for T in poses]
    t0 = time.perf_counter()
    for T, points in zip(poses, placed, strict=True):
        engine.set_pose(T)
        engine.scene_below(footprint_origins(points, config), 2.0 * config.max_support_gap_m)
    return (time.perf_counter() - t0) * 1e3 / max(1, len(poses))


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=100)
    parser.add_argument("--workers", type=int, default=0, help="threads / processes (0: cores)")
    parser.add_argument("--repeat", type=int, default=3, help="rounds; medians are reported")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    workers = args.workers or os.cpu_count() or 1
    load_before = os.getloadavg()

    scene = generate_scene("kitchen", np.random.default_rng(args.seed))
    poses, supports = _poses(scene, args.n, np.random.default_rng(args.seed + 1))
    jobs = list(zip(poses, supports, strict=True))
    t0 = time.perf_counter()
    _init(args.seed)
    t_build = time.perf_counter() - t0
    assert _PHYSICS is not None
    print(f"kitchen: {scene.n_pieces} convex pieces; compile {t_build * 1e3:.0f} ms; "
          f"load average {load_before[0]:.2f} on {os.cpu_count()} cores")  # fmt: skip

    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("fork")
    pool = ctx.Pool(workers, initializer=_init, initargs=(args.seed,))
    pool.map(_check, jobs[:workers], chunksize=1)  # every worker has compiled its model
    t_pool = time.perf_counter() - t0

    rates: dict[str, list[float]] = {"serial": [], "threads": [], "processes": []}
    results: dict[str, list[str]] = {}
    try:
        for _ in range(args.repeat):  # interleaved, so a change in load hits all three alike
            for mode in rates:
                t0 = time.perf_counter()
                if mode == "processes":
                    verdicts = pool.map(_check, jobs, chunksize=4)
                else:
                    out = validate_poses_in(_PHYSICS, poses, "Place", supports=supports,
                                            threads=1 if mode == "serial" else workers)  # fmt: skip
                    verdicts = [v.verdict for v in out]
                rates[mode].append(args.n / (time.perf_counter() - t0))
                results.setdefault(mode, verdicts)
                if verdicts != results[mode]:
                    raise SystemExit(f"{mode}: verdicts changed between rounds")
    finally:
        pool.close()
        pool.join()
    load_after = os.getloadavg()
    ray_ms = _footprint_ray_ms(poses)
    med = {m: float(np.median(r)) for m, r in rates.items()}
    equal = results["threads"] == results["serial"] == results["processes"]
    counts = collections.Counter(results["serial"])
    for mode, r in rates.items():
        extra = f"{workers} " if mode != "serial" else ""
        print(f"{extra + mode:<12} {med[mode]:7.1f} checks/s (median of {len(r)}: "
              f"{', '.join(f'{x:.0f}' for x in r)}); {med[mode] / med['serial']:.2f}x serial")
    cold = args.n / (args.n / med["processes"] + t_pool)
    print(f"processes incl. pool start + compile ({t_pool:.2f} s): {cold:.1f} checks/s")
    digest = _digest(results["serial"])
    print(f"verdicts {dict(counts)}; equal across modes: {equal}; digest {digest}")
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f}")
    print(f"the Place footprint rays (footprint_origins + scene_below) at the {args.n} poses: "
          f"{ray_ms:.2f} ms per check, {ray_ms * med['serial'] / 10:.1f} % of a serial check")
    print(json.dumps({
        "bench": "physics", "machine": platform.machine(), "cpus": os.cpu_count(),
        "n_checks": args.n, "scene_pieces": scene.n_pieces, "compile_s": round(t_build, 4),
        "serial_checks_per_s": round(med["serial"], 1),
        "threads_checks_per_s": round(med["threads"], 1),
        "processes_checks_per_s": round(med["processes"], 1),
        "processes_incl_start_checks_per_s": round(cold, 1), "pool_start_s": round(t_pool, 3),
        "workers": workers, "repeat": args.repeat, "verdicts": dict(counts),
        "verdicts_digest": digest, "modes_equal": equal,
        "load_avg_before": round(load_before[0], 2), "load_avg_after": round(load_after[0], 2),
        "footprint_rays_ms_per_check": round(ray_ms, 3),
        "target_checks_per_s": 100, "meets_target": med["threads"] >= 100,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
