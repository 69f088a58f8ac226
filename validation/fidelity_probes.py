"""Two approximations of multi-affordance detection measured against issue 16's fidelity rule.

Both would make detection faster; both break the rule, which is why neither is a detection
path. Kept so that the figures in ``validation/RESULTS.md`` can be re-run and the next idea can
be measured the same way.

1. **Thinning the scene** (one point per voxel of ``v`` metres) before the exact search: fewer
   points per bucket. Scores on the thinned cloud against the exact scores on the cloud as
   captured (and on the demo's default 2 mm thinning), same test points.
2. **Coarse query cells**: 1 cm cells whose provenance vectors are all at least ``L`` long are
   merged into cells of step ``h`` (the relative tolerance of a term is ``sigma |v|``, so long
   vectors seem to need less spatial resolution); one exact nearest-point search per merged
   cell, each entry's test vector moved back to its own cell along the found direction
   (exact for a plane). Fewer searches, against the exact compiled path.

The rule (issue 16): accepted (test point, affordance, orientation) sets at 0.7 agree by
>= 99.5 % (Jaccard), p99 of |score difference| <= 0.01, largest <= 0.05.

Usage::

    python validation/fidelity_probes.py [--capture ../shared/data/real/sensor/learn3.pcd]
        [--test-points 96] [--probe thinning coarse]

About 3 minutes on 2 cores. Ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.descriptors._multi_kernel import _grid_args
from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
from afford_sim.descriptors.multi_detection import (
    MultiDetectionConfig,
    _morton_order,
    kernel_tables,
    scene_grid,
    score_multi,
)
from afford_sim.geometry.neighbours import SceneIndex
from afford_sim.io.scene_frame import SceneOptions
from afford_sim.pipeline.detect import library_descriptor
from afford_sim.pipeline.scene import load_default_kitchen, load_scene_file

_ROOT = Path(__file__).resolve().parents[1]
_CAPTURE = _ROOT.parent / "shared" / "data" / "real" / "sensor" / "learn3.pcd"
THRESHOLD = 0.7


def _compare(ref: np.ndarray, got: np.ndarray) -> dict[str, float]:
    d = np.abs(got - ref)
    a, b = ref >= THRESHOLD, got >= THRESHOLD
    union = int((a | b).sum())
    return {"p99": float(np.quantile(d, 0.99)), "max": float(d.max()),
            "jaccard": 1.0 if union == 0 else float((a & b).sum()) / union}  # fmt: skip


def _rule(m: dict[str, float]) -> str:
    met = m["jaccard"] >= 0.995 and m["p99"] <= 0.01 and m["max"] <= 0.05
    return f"p99 {m['p99']:.4f} max {m['max']:.4f} Jaccard {m['jaccard']:.4f} " + (
        "(rule met)" if met else "(rule NOT met)"
    )


def probe_thinning(capture: Path, desc: AgglomeratedDescriptor, n: int) -> dict[str, Any]:
    config = MultiDetectionConfig(method="compiled")
    scores: dict[float, np.ndarray] = {}
    out: dict[str, Any] = {}
    test_points = None
    for voxel in (0.0, 0.002, 0.003, 0.004, 0.005):
        options = SceneOptions(up="auto", voxel_m=voxel or None)
        scene = load_scene_file(capture, np.random.default_rng(0), n, options=options)
        if test_points is None:  # the same test points (from the cloud as captured) throughout
            test_points = scene.test_points
        index = SceneIndex(scene.cloud)
        grid = scene_grid(index, config)
        score_multi(index, test_points[:1], desc, config, grid=grid)  # numba load
        t0 = time.perf_counter()
        scores[voxel] = score_multi(index, test_points, desc, config, grid=grid)
        rate = len(test_points) / (time.perf_counter() - t0)
        row: dict[str, Any] = {"points": len(scene.cloud), "points_per_s": round(rate, 2)}
        line = (f"thinning {voxel * 1000:.0f} mm: {len(scene.cloud):,} points, {rate:.1f} test "
                "points/s")
        for ref in (0.0, 0.002):
            if ref in scores and ref != voxel:
                m = _compare(scores[ref], scores[voxel])
                row[f"vs_{ref * 1000:.0f}mm"] = m
                line += f" | vs {ref * 1000:.0f} mm: {_rule(m)}"
        print(line, flush=True)
        out[f"{voxel * 1000:.0f}mm"] = row
    return out


def _coarse_tables(
    desc: AgglomeratedDescriptor,
    config: MultiDetectionConfig,
    levels: tuple[tuple[float, float], ...],
) -> tuple[Any, ...]:
    tables, _, norm = kernel_tables(desc, config)
    vrot, inv_mag2, amp, rate, group = tables
    cells = desc.entry_cells
    mag = np.linalg.norm(vrot, axis=1)
    shortest = np.full(len(desc.counts), np.inf)
    np.minimum.at(shortest, cells, mag)
    reach = (1.0 + config.bound_sigmas * config.alpha * (1.0 + desc.weights)) * mag
    level = np.full(len(desc.counts), -1)
    for k, (min_vector, _) in enumerate(levels):
        level[shortest >= min_vector] = k
    keys: dict[tuple[int, ...], int] = {}
    label = np.zeros(len(desc.counts), dtype=np.int64)
    for j, c in enumerate(desc.centroids):
        key = (-1, j) if level[j] < 0 else (
            int(level[j]), *np.floor(c / levels[level[j]][1]).astype(int).tolist())
        label[j] = keys.setdefault(key, len(keys))
    n = len(keys)
    size = np.bincount(label, minlength=n).astype(float)
    centre = np.stack([np.bincount(label, weights=desc.centroids[:, a], minlength=n)
                       for a in range(3)], axis=1) / size[:, None]  # fmt: skip
    entry_label = label[cells]
    perm = np.argsort(entry_label, kind="stable")
    disp = centre[entry_label] - desc.centroids[cells]
    counts = np.bincount(entry_label, minlength=n)
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    bound = np.zeros(n)
    np.maximum.at(bound, entry_label, reach + np.linalg.norm(disp, axis=1))
    order = _morton_order(centre)
    entries = (vrot[perm].copy(), (inv_mag2 * rate)[perm].copy(), amp[perm].copy(),
               group[perm].copy(), np.ascontiguousarray(disp[perm]))  # fmt: skip
    return (np.ascontiguousarray(centre[order]), bound[order] ** 2, starts[order].astype(np.int64),
            counts[order].astype(np.int64), entries, norm)  # fmt: skip


def _coarse_kernel() -> Any:
    from numba import njit, prange

    from afford_sim.descriptors._multi_jit import nearest

    @njit(parallel=True, nogil=True)
    def score(tests, offsets, bound2, cstart, ccount, vrot, coef, amp, group, disp, r2,
              origin, b, dims, sf, sdims, pts, bucket_of, bstart, blo, bhi, sstart, sbuckets,
              slo, shi, out):  # type: ignore[no-untyped-def]  # fmt: skip
        for i in prange(tests.shape[0]):
            px, py, pz = tests[i, 0], tests[i, 1], tests[i, 2]
            seed = -1
            for j in range(offsets.shape[0]):
                yx, yy, yz = px + offsets[j, 0], py + offsets[j, 1], pz + offsets[j, 2]
                best2 = bound2[j]
                best_k = -1
                if seed >= 0:
                    s2 = ((pts[seed, 0] - yx) ** 2 + (pts[seed, 1] - yy) ** 2
                          + (pts[seed, 2] - yz) ** 2)
                    if s2 < best2:
                        best2, best_k = s2, seed
                best2, best_k = nearest(yx, yy, yz, px, py, pz, r2, best2, best_k, origin, b,
                                        dims, sf, sdims, pts, bucket_of, bstart, blo, bhi,
                                        sstart, sbuckets, slo, shi)  # fmt: skip
                if best_k < 0:
                    continue
                seed = best_k
                tx, ty, tz = pts[best_k, 0] - yx, pts[best_k, 1] - yy, pts[best_k, 2] - yz
                nt = np.sqrt(tx * tx + ty * ty + tz * tz)
                ux = tx / nt if nt > 0 else 0.0
                uy = ty / nt if nt > 0 else 0.0
                uz = tz / nt if nt > 0 else 0.0
                for e in range(cstart[j], cstart[j] + ccount[j]):
                    s = disp[e, 0] * ux + disp[e, 1] * uy + disp[e, 2] * uz
                    dx = tx - s * ux - vrot[e, 0]
                    dy = ty - s * uy - vrot[e, 1]
                    dz = tz - s * uz - vrot[e, 2]
                    u = (dx * dx + dy * dy + dz * dz) * coef[e]
                    if u < 40.0:
                        out[i, group[e]] += amp[e] * np.exp(-u)

    return score


LEVEL_SETS: tuple[tuple[tuple[float, float], ...], ...] = (
    ((0.05, 0.02),),
    ((0.05, 0.02), (0.1, 0.03)),
    ((0.03, 0.015), (0.06, 0.02), (0.1, 0.03), (0.2, 0.05)),
    ((0.02, 0.015), (0.05, 0.03), (0.1, 0.05), (0.2, 0.1)),
)
"""(shortest vector L, merged cell step h) per level, metres."""


def probe_coarse(desc: AgglomeratedDescriptor, n: int) -> dict[str, Any]:
    scene = load_default_kitchen(np.random.default_rng(0), n)
    config = MultiDetectionConfig(method="compiled")
    test_points = scene.test_points[:n]
    index = SceneIndex(scene.cloud)
    grid = scene_grid(index, config)
    score_multi(index, test_points[:1], desc, config, grid=grid)
    t0 = time.perf_counter()
    ref = score_multi(index, test_points, desc, config, grid=grid)
    t_ref = time.perf_counter() - t0
    print(f"coarse cells, default kitchen: exact compiled {len(test_points) / t_ref:.1f} test "
          f"points/s, {len(desc.counts):,} searches per test point")  # fmt: skip
    kernel = _coarse_kernel()
    out: dict[str, Any] = {"exact_points_per_s": round(len(test_points) / t_ref, 2)}
    for levels in LEVEL_SETS:
        centre, bound2, starts, counts, entries, norm = _coarse_tables(desc, config, levels)
        sums = np.zeros((len(test_points), len(norm)))
        args = (centre, bound2, starts, counts, *entries, desc.crop_radius_m**2, *_grid_args(grid))
        kernel(test_points[:1].copy(), *args, sums[:1])  # compile
        sums[:] = 0.0
        t0 = time.perf_counter()
        kernel(test_points, *args, sums)
        dt = time.perf_counter() - t0
        got = np.where(norm > 0, sums / np.where(norm > 0, norm, 1.0), 0.0).reshape(ref.shape)
        m = _compare(ref, got)
        print(f"  levels {levels}: {len(centre):,} searches, {len(test_points) / dt:.1f} test "
              f"points/s ({t_ref / dt:.2f}x exact): {_rule(m)}", flush=True)  # fmt: skip
        out[str(levels)] = {"searches": len(centre), "speedup": round(t_ref / dt, 3), **m}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--capture", type=Path, default=_CAPTURE)
    ap.add_argument("--test-points", type=int, default=96)
    ap.add_argument("--probe", nargs="+", choices=("thinning", "coarse"),
                    default=["thinning", "coarse"])  # fmt: skip
    args = ap.parse_args()
    desc = library_descriptor()
    result: dict[str, Any] = {"bench": "fidelity_probes", "test_points": args.test_points}
    if "thinning" in args.probe:
        if not args.capture.exists():
            raise SystemExit(f"{args.capture}: not found; pass --capture PATH to a sensor capture")
        result["thinning"] = probe_thinning(args.capture, desc, args.test_points)
    if "coarse" in args.probe:
        result["coarse"] = probe_coarse(desc, args.test_points)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
