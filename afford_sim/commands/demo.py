"""``afford-sim demo``: the main job on the default kitchen (or ``--scene PATH``), with a table.

See :mod:`afford_sim.pipeline.demo` for what it does; this module parses the options, shows progress
bars and prints the summary table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from afford_sim.commands._output import (
    add_scene_options,
    device_choice,
    positive_int,
    scene_options,
)

__all__ = ["register"]


def _progress(quiet: bool) -> Any:
    def factory(total: int, desc: str) -> Any:
        if quiet:
            return (lambda n: None), (lambda: None)
        from tqdm import tqdm

        bar = tqdm(total=total, desc=f"      {desc}", file=sys.stderr, dynamic_ncols=True)
        return bar.update, bar.close

    return factory


def _cmd_demo(args: argparse.Namespace) -> int:
    import ctypes.util
    import os

    # Headless MuJoCo renders the simulated scan through EGL. Set it only where libEGL exists:
    # with the variable set and the library missing, even `import mujoco` fails, and the demo
    # can still run without a scan (it samples the kitchen mesh instead, and says so).
    if "MUJOCO_GL" not in os.environ and ctypes.util.find_library("EGL"):
        os.environ["MUJOCO_GL"] = "egl"
    from afford_sim.pipeline.demo import run_demo

    def say(text: str) -> None:
        if not args.quiet:
            print(text, file=sys.stderr)

    summary = run_demo(
        out=Path(args.out), seed=args.seed, force=args.force, scene=args.scene,
        n_points=args.points, per_affordance=args.per_affordance, max_checks=args.max_checks,
        descriptor=args.descriptor,
        scene_options=scene_options(args), device=args.device, say=say,
        progress=_progress(args.quiet),
    )  # fmt: skip
    t = summary["timings_s"]
    print(f"afford-sim demo: what can I do here? {summary['scene']} (seed {summary['seed']})")
    thresholds = ", ".join(f"{t:g}" for t in summary["thresholds"].values())
    print(f"  descriptor: {summary['descriptor']} (thresholds {thresholds})")
    for note in summary["notes"]:
        print(f"  note: {note}")
    rows = [(k, r) for k, r in summary["affordances"].items()]
    print(f"  {'affordance':<24}{'detections':>11}{'best score':>11}{'checked':>9}{'stable':>8}")
    for name, r in rows[: args.table_rows]:
        print(f"  {name:<24}{r['detections']:>11}{r['best_score']:>11.3f}{r['checked']:>9}"
              f"{r['stable']:>8}")  # fmt: skip
    if len(rows) > args.table_rows:
        print(f"  ... {len(rows) - args.table_rows} more affordances in summary.json")
    print(
        f"  {summary['n_detections']} detections of {len(rows)} of {summary['n_affordances']} "
        f"affordances at {summary['n_test_points']} test points; {summary['n_stable']} of "
        f"{summary['n_checked']} checked placements stable in "
        f"{'PyBullet' if summary['physics_engine'] == 'pybullet' else 'MuJoCo'}"
    )
    print(
        f"  time: scene {t['scene']:.1f} s, descriptor {t['descriptor']:.1f} s, detect "
        f"{t['detect']:.1f} s ({summary['test_points_per_s']:.1f} test points/s), free-space "
        f"check {t.get('free_space', 0.0):.1f} s, physics "
        f"{t['validate']:.1f} s, files {t['write']:.1f} s"
    )
    print(f"  files: {', '.join(summary['files'])} in {summary['out']}/ (open the recording with "
          f"`rerun {Path(summary['out']) / 'demo.rrd'}`)")  # fmt: skip
    return 0


def register(subparsers: Any) -> None:
    """Add ``demo`` to the CLI's subparsers."""
    dm = subparsers.add_parser(
        "demo",
        help="the main job: detect every affordance in the default kitchen and check it in MuJoCo",
        description="Scan the embedded default kitchen with the simulated RGB-D scanner (or "
        "read --scene), detect all 85 affordances of the committed library at once, drop the "
        "best detections of each Place/Hang/Fill affordance in MuJoCo, print a summary table "
        "and write detections.json, verdicts.json, demo.rrd (rerun), demo.png and "
        "summary.json into --out.",
    )
    dm.add_argument("--out", default="afford-sim-out", help="output folder (./afford-sim-out)")
    dm.add_argument("--scene", default=None, metavar="PATH",
                    help="a scan or mesh file instead of the default kitchen (e.g. kitchen5.ply)")
    dm.add_argument("--descriptor", default=None, metavar="DESC.npz",
                    help="one built multi-affordance descriptor for every affordance, e.g. "
                    "descriptors/saliency/saliency-1cm.npz (its own threshold: 0.5 for "
                    "saliency); by default each kind comes from the descriptor the independent "
                    "evaluation ranks best (saliency for Place/Fill/Sit, agglomeration at 1 cm "
                    "for Hang)")
    dm.add_argument("--points", type=positive_int, default=800, metavar="N",
                    help="test points (800)")
    dm.add_argument("--per-affordance", type=positive_int, default=1, metavar="K",
                    help="best detections of each affordance checked in MuJoCo (1)")
    dm.add_argument("--max-checks", type=positive_int, default=24, metavar="N",
                    help="most physics checks (24)")
    dm.add_argument("--table-rows", type=positive_int, default=20, metavar="N",
                    help="affordances shown in the table (20)")
    add_scene_options(dm)
    dm.add_argument("--device", type=device_choice, default="cpu", metavar="cpu|cuda",
                    help="where to score: cpu (default, the compiled numba path) or cuda[:N] "
                    "(the torch GPU path, the same scores; falls back to the CPU, saying why, "
                    "without torch or a GPU)")
    dm.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    dm.add_argument("--force", action="store_true", help="overwrite files the demo did not write")
    dm.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    dm.set_defaults(func=_cmd_demo)
