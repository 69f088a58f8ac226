"""``eval_detection.py``'s scenes as resumable job units (local processes or Ray).

One unit per scene (:func:`afford_sim.evaluation.runs.evaluate_scene`), keyed by the scene's
identity (room kind and seed, or the capture's sha256), the variants, the physics k, the truth
tolerances, the library's content and the code version.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from afford_sim.evaluation import TruthConfig
from afford_sim.evaluation.detectors import DetectorSet
from afford_sim.evaluation.runs import EvalShared, evaluate_scene, read_labelled_pcd, scene_result
from afford_sim.io import file_sha256, files_sha256

ROOM_KINDS = ("kitchen", "living", "office")
_SENSOR = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "sensor"
ROOM_POINTS = {
    "quick": {"uniform": 14, "support": 10, "hook": 6, "tap": 5, "seat": 5},
    "full": {"uniform": 60, "support": 30, "hook": 16, "tap": 12, "seat": 12},
}
SENSOR_POINTS = {
    "quick": {"uniform": 10, "table": 8, "top": 6},
    "full": {"uniform": 40, "table": 24, "top": 16},
}


def unit_specs(args: argparse.Namespace, mode: str, n_dev: int, n_held: int,
           skipped: list[str]) -> list[dict[str, Any]]:  # fmt: skip
    """Parameters of every scene unit: rooms by seed, then the labelled captures."""
    specs: list[dict[str, Any]] = []
    base = 10_000 * args.seed
    for split, n, offset in (("dev", n_dev, 0), ("held_out", n_held, 2000)):
        for i in range(n):
            seed = base + offset + i
            specs.append({"type": "room", "kind": ROOM_KINDS[i % len(ROOM_KINDS)], "seed": seed,
                          "split": split, "views": args.views, "counts": ROOM_POINTS[mode],
                          "rng": [args.seed, seed]})  # fmt: skip
    if not args.no_sensor and _SENSOR.is_dir():
        for k, path in enumerate(sorted(_SENSOR.glob("*.pcd"))):
            if read_labelled_pcd(path)[1] is None:
                skipped.append(f"{path.name}: no label field")
                continue
            specs.append({"type": "capture", "name": path.stem, "path": str(path),
                          "split": "dev", "counts": SENSOR_POINTS[mode],
                          "sha256": file_sha256(path), "rng": [args.seed, 1, k]})  # fmt: skip
    elif not args.no_sensor:
        skipped.append(f"{_SENSOR}: absent")
    return specs


def run_scenes(args: argparse.Namespace, specs: list[dict[str, Any]], detectors: DetectorSet,
               config: TruthConfig, suffix: str) -> list[Any]:  # fmt: skip
    """Run one job unit per scene (resumable, local or Ray) and read the results back."""
    from tqdm import tqdm

    from afford_sim._version import __version__
    from afford_sim.jobs import ResultStore, Unit, content_key, make_runner, run_units

    library = files_sha256(sorted(args.library.glob("*.npz")))
    common = {"variants": list(args.variants), "physics_k": args.physics_k,
              "truth": str(config), "library": library, "afford_sim": __version__}  # fmt: skip
    named = [*getattr(args, "saliency", []), *getattr(args, "network", [])]
    extra = [spec.partition("=") for spec in named]
    if extra:  # descriptors and models named on the command line: their bytes key the units
        common["files"] = {name: file_sha256(Path(path)) for name, _, path in extra}
    units = []
    for p in specs:
        label = f"{p['kind']}-seed{p['seed']}" if p["type"] == "room" else str(p["name"])
        identity = {k: v for k, v in p.items() if k != "path"}  # a capture: by its sha256
        units.append(Unit(content_key({**identity, **common}), label, p))
    folder = args.units or args.out / f"eval_detection_units{suffix}"
    store = ResultStore(folder, "eval_detection", common)
    shared = EvalShared(detectors, tuple(args.variants), args.physics_k, config)
    bar = tqdm(total=len(units), desc="scenes", unit="scene", dynamic_ncols=True)
    try:
        run_units(units, evaluate_scene, store, runner=make_runner(args.runner, args.workers,
                                                                   args.address),
                  shared=shared, progress=bar.update)  # fmt: skip
    finally:
        bar.close()
    results = [scene_result(store.read(u, "scores.npz"), store.read(u, "scene.json"))
               for u in units]  # fmt: skip
    for r in results:
        print(f"  {r.name} ({r.split}): {r.n_test_points} test points, scores "
              f"{r.row['score_s']:.0f} s, physics {r.row['physics_s']:.0f} s")
    return results
