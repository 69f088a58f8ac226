"""``afford-sim batch SCENE_OR_DIR... --descriptor D --out DIR``: detection over many scenes.

One unit of work per chunk of each scene's test points (:mod:`afford_sim.pipeline.batch`), run
by :mod:`afford_sim.jobs` in this process, in local worker processes (``--workers K``) or on Ray
(``--runner ray``, ``--address ray://...`` for a cluster). Each finished unit is written at once,
atomically, under ``DIR/units/``; rerunning the same command after an interruption (even
``kill -9``) finishes the remaining units and redoes nothing. At the end, per scene,
``DIR/<scene>.detections.json`` (the ``detect`` schema, each detection with its
``point_index``) and with ``--validate`` ``DIR/<scene>.verdicts.json``, plus ``DIR/index.json``
(scenes, their content hashes, files and counts). The merged files are bit-identical whatever
the runner, the number of workers or the interruptions, for the same seed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from afford_sim.commands._output import add_scene_options, positive_int, scene_options

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``batch`` command to the CLI's subparsers."""
    p = subparsers.add_parser(
        "batch",
        help="detect (and validate) in many scenes, resumably, locally or on Ray",
        description="Run detection on every scene given (scan or mesh files, folders of them, "
        "or folders written by `afford-sim scene generate`), one unit per chunk of test "
        "points. Interrupted runs resume where they stopped; results do not depend on the "
        "runner or the number of workers.",
    )
    p.add_argument("scenes", nargs="+", metavar="SCENE_OR_DIR", help="scenes or folders")
    p.add_argument("--descriptor", required=True, metavar="D",
                   help="agglomerated descriptor (.npz) or a folder of single-iT descriptors "
                   "(agglomerated at 1 cm, one grid)")  # fmt: skip
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (resumable)")
    p.add_argument("--points", type=positive_int, default=800, help="test points per scene")
    p.add_argument("--chunk", type=positive_int, default=200, help="test points per unit")
    p.add_argument("--seed", type=int, default=0, help="seed of samples and test points")
    p.add_argument("--validate", action="store_true",
                   help="physics-check each chunk's best detection per checkable affordance")
    p.add_argument("--engine", choices=("mujoco", "bullet"), default="mujoco")
    p.add_argument("--max-checks", type=positive_int, default=24, help="checks per chunk")
    p.add_argument("--dense-points", type=positive_int, default=2_000_000,
                   help="surface samples of a mesh scene for neighbour searches (2,000,000)")
    p.add_argument("--runner", choices=("local", "ray"), default="local")
    p.add_argument("--workers", type=positive_int, default=1, help="worker processes or CPUs")
    p.add_argument("--address", default=None, help="Ray cluster address (ray://host:10001)")
    add_scene_options(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_batch)


def _cmd_batch(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from afford_sim.jobs import ResultStore, make_runner, run_units
    from afford_sim.pipeline.batch import (
        BatchSettings,
        batch_units,
        find_scenes,
        load_descriptor,
        prepare_scene,
        work_chunk,
    )

    t0 = time.perf_counter()
    scenes = find_scenes(args.scenes)
    options = scene_options(args)
    settings = BatchSettings(n_points=args.points, chunk=args.chunk, seed=args.seed,
                             validate=args.validate, engine=args.engine,
                             max_checks=args.max_checks, dense_points=args.dense_points,
                             up=options.up, voxel_m=options.voxel_m or 0.0,
                             allow_huge=options.allow_huge)  # fmt: skip
    descriptor, descriptor_sha = load_descriptor(args.descriptor)
    units = batch_units(scenes, descriptor_sha, settings)
    out = Path(args.out)
    store = ResultStore(out, "afford-sim batch", {"settings": asdict(settings),
                                                  "descriptor": descriptor_sha})  # fmt: skip
    runner = make_runner(args.runner, args.workers, args.address)
    bar = tqdm(total=len(units), desc="batch", unit="unit", file=sys.stderr,
               disable=args.quiet, dynamic_ncols=True)  # fmt: skip
    try:
        report = run_units(units, work_chunk, store, runner=runner, shared=descriptor,
                           prepare_group=prepare_scene, progress=bar.update)  # fmt: skip
    finally:
        bar.close()
    index = _merge(out, store, scenes, units, settings, args.descriptor, descriptor_sha)
    n_det = sum(s["n_detections"] for s in index["scenes"])
    print(f"wrote {out}: {len(scenes)} scenes, {n_det} detections; {report.n_run} units run, "
          f"{report.n_already_done} already done, {report.n_retried} retried; "
          f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
    return 0


def _merge(out: Path, store: Any, scenes: list[Any], units: list[Any], settings: Any,
           descriptor: str, descriptor_sha: str) -> dict[str, Any]:  # fmt: skip
    from afford_sim.pipeline.batch import merge_scene
    from afford_sim.pipeline.report import write_json

    rows = []
    for scene in scenes:
        mine = [u for u in units if u.group == scene.sha256]
        chunks = [(json.loads(store.read(u, "detections.json")),
                   json.loads(store.read(u, "verdicts.json")) if settings.validate else None)
                  for u in mine]  # fmt: skip
        detections, verdicts = merge_scene(chunks)
        meta = {"scene": str(scene.path), "scene_sha256": scene.sha256,
                "descriptor": descriptor, "descriptor_sha256": descriptor_sha,
                "settings": asdict(settings), "units": [u.key for u in mine], "units_m": "m",
                "pose_convention": "T_world_object, 4x4 row-major, column vectors"}  # fmt: skip
        files = {"detections": f"{scene.name}.detections.json"}
        write_json(out / files["detections"], {"detections": detections, "meta": meta})
        if verdicts is not None:
            files["verdicts"] = f"{scene.name}.verdicts.json"
            write_json(out / files["verdicts"], {"verdicts": verdicts, "meta": meta})
        rows.append({"scene": str(scene.path), "sha256": scene.sha256, "files": files,
                     "n_detections": len(detections),
                     "n_verdicts": 0 if verdicts is None else len(verdicts)})  # fmt: skip
    index = {"schema": "afford_sim.batch/1", "settings": asdict(settings),
             "descriptor": descriptor, "descriptor_sha256": descriptor_sha,
             "scenes": rows}  # fmt: skip
    write_json(out / "index.json", index)
    return index
