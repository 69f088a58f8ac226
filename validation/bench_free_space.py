"""Cost of the free-space check of multi-affordance detection, against detection itself.

For each scene (by default the Kinect table top ``sensor/learn3.pcd`` and kitchen5), in one run
and on the same test points: detection with the agglomerated library (85 affordances, 1 cm,
joint grid, as the demo), then the acceptance of its placements (normal check where the scene
has normals, free-space check) twice, with the numpy shared path (one crop per test point) and
with the compiled pass over the scene's bucket grid (:mod:`afford_sim.descriptors.
free_space_compiled`). Reports the times, free-space time / detection time for both, whether the
two accepted sets and rejection counts are identical, and how many placements were checked
against the exact reference :func:`~afford_sim.descriptors.free_space.count_blocking_points`
(a random subset of every checked triple) with identical verdicts. Ends with one JSON line.

Usage::

    python validation/bench_free_space.py [--scenes learn3 kitchen5] [--test-points 300]
        [--dense-points 2000000] [--reference-checks 300] [--seed 0]

The machine may be shared: compare the ratios of one run, not absolute times across runs.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
from afford_sim.descriptors.free_space import (
    FREE_SPACE_MIN_POINTS,
    blocked_reach_m,
    count_blocking_points,
)
from afford_sim.descriptors.multi_acceptance import accept_placements, blocked_placements
from afford_sim.descriptors.multi_detection import MultiDetectionConfig, scene_grid, score_multi
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.geometry.rotations import yaw_matrices
from afford_sim.io.project.tensor import read_tensor
from afford_sim.io.scene_frame import SceneOptions
from afford_sim.pipeline.detect_file import scene_candidates

_ROOT = Path(__file__).resolve().parents[1]
_REAL = _ROOT.parent / "shared" / "data" / "real"
SCENES = {"learn3": _REAL / "sensor" / "learn3.pcd", "kitchen5": _REAL / "kitchen5.ply"}


def _measure(name: str, desc: Any, args: argparse.Namespace) -> dict[str, Any]:
    rng = np.random.default_rng(args.seed)
    path = SCENES[name]
    up = "auto" if path.suffix == ".pcd" else None
    found = scene_candidates(str(path), args.dense_points, rng, SceneOptions(up=up))
    nn_points, cand, normals = found.nn_points, found.candidates, found.normals
    idx = rng.choice(len(cand), size=min(args.test_points, len(cand)), replace=False)
    pts, nrm = cand[idx], (None if normals is None else normals[idx])
    scene = SceneIndex(nn_points)
    config = MultiDetectionConfig(method="compiled")
    t0 = time.perf_counter()
    grid = scene_grid(scene, config)
    t_grid = time.perf_counter() - t0
    score_multi(scene, pts[:1], desc, config, grid=grid)  # numba load
    t0 = time.perf_counter()
    scores = score_multi(scene, pts, desc, config, grid=grid)
    t_detect = time.perf_counter() - t0
    out: dict[str, Any] = {}
    times = {}
    for label, compiled in (("compiled", True), ("numpy", False)):
        if compiled:  # kernel load outside the timing
            blocked_placements(scene, pts, desc, (np.zeros(1, np.int64),) * 3, yaw_matrices(8),
                               1, grid=grid, compiled=True)  # fmt: skip
        t0 = time.perf_counter()
        out[label] = accept_placements(
            scene, pts, desc, scores, config.threshold,
            free_space_min_points=FREE_SPACE_MIN_POINTS, normals=nrm, grid=grid,
            compiled=compiled,
        )  # fmt: skip
        times[label] = time.perf_counter() - t0
    (a_c, r_c), (a_n, r_n) = out["compiled"], out["numpy"]
    same = r_c == r_n and all(np.array_equal(x, y) for x, y in zip(a_c, a_n, strict=True))
    # exact reference on a random subset of checked placements: every (test point, affordance,
    # orientation) at or above the threshold
    ii, aa, oo = np.nonzero(scores >= config.threshold)
    pick = rng.choice(len(ii), size=min(args.reference_checks, len(ii)), replace=False)
    rot = yaw_matrices(desc.n_orientations)
    got = blocked_placements(scene, pts, desc, (ii[pick], aa[pick], oo[pick]), rot,
                             FREE_SPACE_MIN_POINTS, grid=grid, compiled=True)  # fmt: skip
    want = np.array([
        count_blocking_points(
            desc.blocked_voxels[a],
            scene.points[scene.crop_indices(pts[i], blocked_reach_m(desc.blocked_voxels[a],
                                                                    float(desc.voxel_m[a])))],
            pts[i], rot[o], float(desc.voxel_m[a]),
        ) >= FREE_SPACE_MIN_POINTS
        for i, a, o in zip(ii[pick], aa[pick], oo[pick], strict=True)
    ], dtype=bool)  # fmt: skip
    ref_same = bool(np.array_equal(got, want))
    ratio = {k: v / t_detect for k, v in times.items()}
    print(
        f"{name}: {len(nn_points):,} scene points, {len(pts)} test points, detection "
        f"{t_detect:.2f} s ({len(pts) / t_detect:.1f} test points/s), grid {t_grid:.2f} s; "
        f"acceptance of {int((scores.max(axis=2) >= config.threshold).sum())} (test point, "
        f"affordance) pairs: numpy {times['numpy']:.2f} s ({ratio['numpy']:.1%} of detection), "
        f"compiled {times['compiled']:.2f} s ({ratio['compiled']:.1%}); "
        f"{times['numpy'] / times['compiled']:.1f}x; identical: {same}; "
        f"{len(pick)} placements vs count_blocking_points identical: {ref_same} "
        f"({int(want.sum())} blocked); detections {len(a_c[0])}, rejected {r_c}"
    )
    return {
        "scene_points": len(nn_points), "test_points": len(pts), "detect_s": round(t_detect, 3),
        "grid_s": round(t_grid, 3), "free_space_numpy_s": round(times["numpy"], 3),
        "free_space_compiled_s": round(times["compiled"], 3),
        "ratio_numpy": round(ratio["numpy"], 4), "ratio_compiled": round(ratio["compiled"], 4),
        "identical": bool(same), "reference_checks": len(pick),
        "reference_identical": ref_same, "n_detections": len(a_c[0]), **r_c,
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--library", type=Path, default=_ROOT / "descriptors" / "library")
    ap.add_argument("--scenes", nargs="+", choices=sorted(SCENES), default=["learn3", "kitchen5"])
    ap.add_argument("--test-points", type=int, default=300)
    ap.add_argument("--dense-points", type=int, default=2_000_000)
    ap.add_argument("--reference-checks", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    tensors = [read_tensor(f) for f in sorted(args.library.glob("*.npz"))]
    desc = agglomerate(tensors, AgglomerationConfig(cell_m=0.01, layout="joint"))
    results = {name: _measure(name, desc, args) for name in args.scenes}
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps({"bench": "free_space", "seed": args.seed, "scenes": results,
                      "peak_memory_mb": round(peak_mb, 1), "target_ratio": 0.2}))  # fmt: skip


if __name__ == "__main__":
    main()
