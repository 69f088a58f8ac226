"""``afford-sim batch`` on real captures: 1 vs 2 workers, local vs Ray, side by side in one run.

The real sensor captures (``../shared/data/real/sensor/*.pcd``: organized Kinect clouds with NaN
pixels, camera frame, ``--up auto``), the full library (85 affordances x 8 orientations at 1 cm,
joint grid), ``--points`` test points per capture in chunks of ``--chunk``. Every variant runs in
a fresh output folder; the merged files must be the same bytes (checked). Prints a table and, last
line, one JSON object: wall seconds per variant, the speed-up over one worker, the unit cost
(seconds of one chunk in the serial run) and the driver's per-run fixed cost (descriptor and
hashing, from a rerun with every unit done).

``--sizes`` prints instead what a cluster run ships (the paper plan in RESULTS): the pickled
size of the descriptor and, per scene, the time to prepare it and the size of the prepared
scene Ray moves between nodes (cloudpickle, as Ray does).

Usage::

    python validation/bench_batch.py [--points 400] [--chunk 100] [--no-ray]
    python validation/bench_batch.py --sizes
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from afford_sim.cli import main as cli

_ROOT = Path(__file__).resolve().parents[1]
_SENSOR = _ROOT.parent / "shared" / "data" / "real" / "sensor"


def _run(argv: list[str]) -> float:
    t0 = time.perf_counter()
    assert cli(argv) == 0, argv
    return time.perf_counter() - t0


def _merged(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.glob("*.json")) if p.name != "manifest.json"}


def sizes(points: int) -> None:
    """Print the descriptor's and each prepared scene's shipped size and preparation time."""
    from ray import cloudpickle

    from afford_sim.pipeline.batch import (
        BatchSettings,
        batch_units,
        find_scenes,
        load_descriptor,
        prepare_scene,
    )

    descriptor, sha = load_descriptor(_ROOT / "descriptors" / "library")
    out = {"descriptor_mb": len(cloudpickle.dumps(descriptor)) / 1e6, "scenes": {}}
    print(f"descriptor (library at 1 cm, joint grid): {out['descriptor_mb']:.1f} MB pickled")
    kitchen = _SENSOR.parent / "kitchen5.ply"
    for path in [*sorted(_SENSOR.glob("*.pcd")), *([kitchen] if kitchen.is_file() else [])]:
        up = "auto" if path.suffix == ".pcd" else None
        unit = batch_units(find_scenes([path]), sha, BatchSettings(n_points=points, up=up))[0]
        t0 = time.perf_counter()
        group = prepare_scene(unit.group_params, None)
        dt = time.perf_counter() - t0
        mb = len(cloudpickle.dumps(group)) / 1e6
        n = len(group.prepared.scene.cloud)
        out["scenes"][path.name] = {"prepare_s": dt, "prepared_mb": mb, "cloud_points": n}
        print(f"{path.name}: prepared in {dt:.1f} s, {mb:.1f} MB pickled, {n:,} cloud points")
    print(json.dumps(out))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=400)
    ap.add_argument("--chunk", type=int, default=100)
    ap.add_argument("--no-ray", action="store_true")
    ap.add_argument("--sizes", action="store_true", help="what a cluster run ships, then stop")
    args = ap.parse_args()
    if args.sizes:
        sizes(args.points)
        return
    scenes = sorted(str(p) for p in _SENSOR.glob("*.pcd"))
    if not scenes:
        raise SystemExit(f"{_SENSOR}: no captures (the real data is absent)")
    base = ["batch", *scenes, "--descriptor", str(_ROOT / "descriptors" / "library"), "--up",
            "auto", "--points", str(args.points), "--chunk", str(args.chunk), "-q"]  # fmt: skip
    variants = {"local_1": ["--workers", "1"], "local_2": ["--workers", "2"]}
    if not args.no_ray:
        variants["ray_2"] = ["--runner", "ray", "--workers", "2"]
    root = Path(tempfile.mkdtemp(prefix="bench-batch-"))
    walls: dict[str, float] = {}
    try:
        for name, extra in variants.items():
            walls[name] = _run([*base, "--out", str(root / name), *extra])
        rerun = _run([*base, "--out", str(root / "local_1"), "--workers", "1"])
        ref = _merged(root / "local_1")
        same = {n: _merged(root / n) == ref for n in variants}
        n_units = len(list((root / "local_1" / "units").glob("*/.done.json")))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    fixed = rerun
    unit_s = (walls["local_1"] - fixed) / max(1, n_units)
    print(f"{len(scenes)} captures x {args.points} test points, chunks of {args.chunk}: "
          f"{n_units} units; {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")  # fmt: skip
    print(f"{'variant':>10} {'wall s':>8} {'speed-up':>9} {'same bytes':>11}")
    for n, w in walls.items():
        print(f"{n:>10} {w:8.1f} {walls['local_1'] / w:9.2f} {same[n]!s:>11}")
    print(f"driver fixed cost (rerun, all done) {fixed:.1f} s; serial unit cost {unit_s:.1f} s "
          f"({unit_s / args.chunk * 1e3:.0f} ms per test point)")  # fmt: skip
    print(json.dumps({"captures": len(scenes), "points": args.points, "chunk": args.chunk,
                      "units": n_units, "wall_s": walls,
                      "speedup": {n: walls["local_1"] / w for n, w in walls.items()},
                      "same_bytes": same, "driver_fixed_s": fixed, "unit_s": unit_s,
                      "cpus": os.cpu_count()}))  # fmt: skip


if __name__ == "__main__":
    main()
