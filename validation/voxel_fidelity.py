"""What thinning a dense capture (``--voxel``) does to detection: scores, accepted sets, speed.

On real sensor captures (organized Kinect clouds in the camera frame, turned z-up with the
estimated up), the same random test points are scored by single-iT descriptors of the library
against the full cloud and against the cloud thinned to each voxel size (one real sample per
voxel, :func:`afford_sim.scenes.depth.voxel_downsample`), side by side in one run. Reported per
capture, descriptor and voxel: points kept, mean and 99th-percentile score change, the Jaccard
agreement of the accepted test points (score >= 0.5, best orientation) and the detection time
ratio. No free-space check (it is the same geometry test on both).

Usage::

    python validation/voxel_fidelity.py [--captures learn3.pcd learn36.pcd] [--points 150]

Needs ``../shared/data/real/sensor/``. Ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from afford_sim.descriptors.detection import DetectionConfig, detect_affordance
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.io.project.catalogue import default_library_dir
from afford_sim.io.project.tensor import read_tensor
from afford_sim.io.scene_frame import SceneOptions, read_scene
from afford_sim.scenes.depth import voxel_downsample

_SENSOR = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "sensor"


def _best_scores(points: np.ndarray, test: np.ndarray, tensor: object) -> tuple[np.ndarray, float]:
    t0 = time.perf_counter()
    result = detect_affordance(SceneIndex(points), test, tensor, DetectionConfig(free_space=False))
    return result.scores.max(axis=1), time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--captures", nargs="+", default=["learn3.pcd", "learn36.pcd"])
    ap.add_argument("--descriptors", nargs="+", default=["Place-bowl", "Place-book", "Place-mug"])
    ap.add_argument("--voxels", nargs="+", type=float, default=[0.002, 0.003, 0.004, 0.006])
    ap.add_argument("--points", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rows = []
    for capture in args.captures:
        path = _SENSOR / capture
        if not path.exists():
            raise SystemExit(f"{path}: not found; ../shared/data/real/sensor/ must be beside")
        rng = np.random.default_rng(args.seed)
        scene = read_scene(path, SceneOptions(up="auto", voxel_m=0), rng)
        points = scene.geometry.points
        test = points[rng.choice(len(points), args.points, replace=False)]
        thinned = {v: points[voxel_downsample(points, v)] for v in args.voxels}
        for name in args.descriptors:
            tensor = read_tensor(default_library_dir() / f"{name}.npz")
            ref, t_ref = _best_scores(points, test, tensor)
            for v, pts in thinned.items():
                s, t = _best_scores(pts, test, tensor)
                diff = s - ref
                a, b = ref >= 0.5, s >= 0.5
                jaccard = float((a & b).sum() / max(1, (a | b).sum()))
                row = {
                    "capture": capture, "descriptor": name, "voxel_m": v,
                    "points": len(pts), "full_points": len(points),
                    "mean_diff": float(diff.mean()),
                    "p99_abs_diff": float(np.percentile(np.abs(diff), 99)),
                    "max_abs_diff": float(np.abs(diff).max()),
                    "accepted_full": int(a.sum()), "jaccard": jaccard,
                    "time_ratio": t / t_ref,
                }  # fmt: skip
                rows.append(row)
                print(f"{capture:12s} {name:12s} voxel {v * 1000:3.0f} mm: {len(pts):7,d} of "
                      f"{len(points):,} points, mean {row['mean_diff']:+.3f}, p99 |d| "
                      f"{row['p99_abs_diff']:.3f}, max {row['max_abs_diff']:.3f}, Jaccard "
                      f"{jaccard:.3f} ({int(a.sum())} accepted), time x{row['time_ratio']:.2f}")
    print(json.dumps({"rows": rows, "points": args.points, "seed": args.seed}))


if __name__ == "__main__":
    main()
