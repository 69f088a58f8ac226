"""Benchmark of physics validation: pose checks per second on a generated kitchen.

Generates a kitchen (``afford_sim.scenes.rooms.generate_scene("kitchen", rng)``), draws
``--n`` Place poses of a box-like object (8 x 8 x 10 cm, 500 kg/m^3) uniformly over its annotated
support surfaces (random yaw, base on the surface), and validates them with one compiled model
per process (:func:`afford_sim.validation.validate_pose_in`, settle with early exit + hold),
first serially, then over ``--workers`` processes. Prints the figures and ends with one JSON
line.

Usage::

    python validation/bench_physics.py [--n 100] [--workers 0 (= all cores)] [--seed 0]
"""

from __future__ import annotations

import argparse
import collections
import json
import multiprocessing
import os
import platform
import time

import numpy as np

from afford_sim.geometry.primitives import box_mesh
from afford_sim.geometry.rotations import yaw_matrix
from afford_sim.geometry.transforms import make_pose
from afford_sim.scenes.rooms import generate_scene
from afford_sim.validation import PhysicsScene, build_physics_scene, scene_pieces, validate_pose_in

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


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=100)
    parser.add_argument("--workers", type=int, default=0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    workers = args.workers or os.cpu_count() or 1

    scene = generate_scene("kitchen", np.random.default_rng(args.seed))
    poses, supports = _poses(scene, args.n, np.random.default_rng(args.seed + 1))
    t0 = time.perf_counter()
    _init(args.seed)
    t_build = time.perf_counter() - t0
    print(f"kitchen: {scene.n_pieces} convex pieces; compile {t_build * 1e3:.0f} ms")

    t0 = time.perf_counter()
    serial = [_check(job) for job in zip(poses, supports, strict=True)]
    t_serial = time.perf_counter() - t0
    counts = collections.Counter(serial)
    print(f"serial: {args.n} checks in {t_serial:.2f} s = {args.n / t_serial:.0f} checks/s; "
          f"{dict(counts)}")  # fmt: skip

    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(workers, initializer=_init, initargs=(args.seed,)) as pool:
        parallel = pool.map(_check, list(zip(poses, supports, strict=True)), chunksize=4)
    t_parallel = time.perf_counter() - t0
    print(f"{workers} processes (incl. start + compile): {t_parallel:.2f} s = "
          f"{args.n / t_parallel:.0f} checks/s; same verdicts: {parallel == serial}")  # fmt: skip
    print(json.dumps({
        "bench": "physics", "machine": platform.machine(), "cpus": os.cpu_count(),
        "n_checks": args.n, "scene_pieces": scene.n_pieces, "compile_s": round(t_build, 4),
        "serial_checks_per_s": round(args.n / t_serial, 1),
        "parallel_checks_per_s": round(args.n / t_parallel, 1), "workers": workers,
        "verdicts": dict(counts), "parallel_equal": parallel == serial,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
