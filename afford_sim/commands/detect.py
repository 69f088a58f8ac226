"""``afford-sim detect``: a trained descriptor's affordances in a scene cloud or mesh.

Reads a single iT or an agglomerated descriptor (:func:`afford_sim.io.project.agglomerated.
read_any_descriptor`) and a scene (:func:`afford_sim.io.scene_frame.read_scene`, any up axis),
picks test points, detects (:func:`afford_sim.descriptors.detection.detect_affordance` or
:func:`afford_sim.descriptors.multi_detection.detect_affordances`) and writes the detections in
the file's frame (:func:`afford_sim.io.project.detections.write_detections`).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from afford_sim._version import __version__
from afford_sim.commands._output import (
    add_rerun_options,
    add_scene_options,
    check_output_file,
    device_choice,
    fraction,
    log_run_to_rerun,
    positive_int,
    scene_options,
)
from afford_sim.errors import InputFileError

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``detect`` subcommand to the CLI's subparsers."""
    de = subparsers.add_parser(
        "detect",
        help="detect a trained affordance in a scene",
        description="Detect the affordance of a single iT, or every affordance of an "
        "agglomerated descriptor, in a scene cloud or mesh. Mesh scenes: test points are the "
        "vertices and nearest neighbours are searched in a dense surface sample.",
    )
    de.add_argument("scene", metavar="SCENE", help="scene point cloud or mesh")
    de.add_argument("--descriptor", required=True, metavar="D.npz", help="trained descriptor")
    amount = de.add_mutually_exclusive_group()
    amount.add_argument("--sample", type=fraction, default=0.01, metavar="FRACTION",
                        help="fraction of scene points to test (default 0.01, as the authors)")
    amount.add_argument("--points", type=positive_int, metavar="N", help="number of test points")
    de.add_argument("--threshold", type=float, default=None,
                    help="score threshold (default 0.5 for one iT, 0.7 for an agglomerated one, "
                    "or the descriptor's own: 0.5 for the saliency descriptor)")
    de.add_argument("--mode", choices=("best", "all"), default="best",
                    help="single iT: best orientation per point, or all above threshold")
    de.add_argument("--score", choices=("code", "paper"), default="code",
                    help="score formula: the authors' code (default) or the paper's Eq. 1")
    de.add_argument("--sampler", choices=("uniform", "weighted"), default="uniform",
                    help="keypoint set (default uniform, as the authors' test)")
    de.add_argument("--method", choices=("fast", "reference", "exact", "compiled", "field"),
                    default=None,
                    help="nearest-neighbour path: fast (default for one iT) and reference "
                    "(alias exact: a crop and KD-tree per test point, as the authors) give the "
                    "same scores; compiled (numba, default for an agglomerated descriptor, about "
                    "16x faster, and pruned below the threshold: the same detections) is within "
                    "4e-4 of them; field (numba, agglomerated only, pruned too) looks nearest "
                    "points up in a lazily filled field for long vectors (approximate: "
                    "validation/bench_field.py measures it against issue 16's rule)")  # fmt: skip
    de.add_argument("--device", type=device_choice, default="cpu", metavar="cpu|cuda",
                    help="where to score an agglomerated descriptor: cpu (default, the compiled "
                    "numba path) or cuda[:N] (the torch GPU path, the same scores; falls back to "
                    "the CPU, saying why, without torch or a GPU)")
    de.add_argument("--no-free-space", action="store_true",
                    help="accept by score alone, as the authors (skip the free-space check)")
    de.add_argument("--no-normal-check", action="store_true",
                    help="single iT on a mesh: do not require the surface to face like the "
                    "training anchor's")
    de.add_argument("--dense-points", type=positive_int, default=2_000_000, metavar="N",
                    help="surface samples of a mesh scene for nearest neighbours (2000000)")
    de.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    de.add_argument("-o", "--output", required=True, metavar="DET.json", help="detections file")
    de.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_rerun_options(de)
    de.add_argument("--test-points", choices=("vertices", "surface"), default="vertices",
                    help="mesh scenes: test at the vertices (default, as the authors) or at "
                    "area-uniform surface samples (CAD-like meshes, whose vertices sit at "
                    "corners and edges)")  # fmt: skip
    add_scene_options(de)
    de.set_defaults(func=run)


def _progress(
    total: int, desc: str, quiet: bool
) -> tuple[Callable[[int], None], Callable[[], None]]:
    """Return ``(update, close)`` of a tqdm bar on stderr (no-ops when quiet)."""
    if quiet:
        return (lambda n: None), (lambda: None)
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="pt", file=sys.stderr, dynamic_ncols=True)
    return bar.update, bar.close


def _threshold(args: argparse.Namespace, descriptor: Any, multi: bool) -> float:
    """``--threshold``, or the descriptor's own default (0.7 agglomerated, 0.5 single iT)."""
    from afford_sim.pipeline.detect import descriptor_threshold

    if args.threshold is not None:
        return float(args.threshold)
    # a descriptor may carry its own threshold (the saliency descriptor's is 0.5)
    return descriptor_threshold(descriptor, str(args.descriptor)) if multi else 0.5


def _meta(
    args: argparse.Namespace, kind: str, frame: Any, n_scene_points: int, n_test_points: int,
    params: dict[str, Any], t_prep: float, stats: dict[str, Any],
) -> dict[str, Any]:  # fmt: skip
    """Return the ``meta`` of the detections file: inputs, parameters and timings."""
    from afford_sim.io import file_sha256

    return {
        "afford_sim_version": __version__,
        "scene": {
            "path": str(args.scene), "sha256": file_sha256(args.scene), "kind": kind,
            "test_points": args.test_points if kind == "mesh" else "points",
            **frame.meta(),
        },
        "descriptor": {"path": str(args.descriptor), "sha256": file_sha256(args.descriptor)},
        "n_scene_points": n_scene_points,
        "n_test_points": n_test_points,
        "seed": args.seed,
        "params": params,
        "timings_s": {
            "preprocess": t_prep,
            "detect": stats["score_time_s"],
            "free_space": stats.get("free_space_time_s", 0.0),
        },
        "units": "m",
        "pose_convention": "T_world_object, 4x4 row-major, column vectors",
    }  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Detect and write the detections; return the exit code."""
    from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
    from afford_sim.descriptors.detection import select_test_points
    from afford_sim.geometry.neighbours import SceneIndex
    from afford_sim.io.project.agglomerated import read_any_descriptor
    from afford_sim.io.project.detections import write_detections
    from afford_sim.pipeline.detect_file import DetectSettings, detect_any, scene_candidates

    check_output_file(args.output, ".json", True)
    descriptor = read_any_descriptor(args.descriptor)
    multi = isinstance(descriptor, AgglomeratedDescriptor)
    threshold = _threshold(args, descriptor, multi)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    sc = scene_candidates(args.scene, args.dense_points, rng, scene_options(args),
                          args.test_points)  # fmt: skip
    nn_points, candidates, cand_normals, kind, frame = (sc.nn_points, sc.candidates, sc.normals,
                                                         sc.kind, sc.frame)  # fmt: skip
    scene = SceneIndex(nn_points)
    t_prep = time.perf_counter() - t0
    fraction = None if args.points is not None else args.sample
    idx = select_test_points(len(candidates), fraction=fraction, count=args.points, rng=rng)
    test_points = candidates[idx]
    test_normals = None if cand_normals is None or args.no_normal_check else cand_normals[idx]
    method = args.method or ("compiled" if multi else "fast")
    if method == "exact":  # the faithful path every faster one is tested against
        method = "reference"
    if method in ("compiled", "field") and not multi:
        raise InputFileError(
            f"{args.descriptor}: --method {method} is for agglomerated (multi-affordance) "
            "descriptors; use fast or reference for a single iT",
            path=str(args.descriptor),
        )
    params: dict[str, Any] = {
        "threshold": threshold,
        "score": args.score,
        "method": method,
        "free_space": not args.no_free_space,
        "normal_check": test_normals is not None,
        "crop_radius_m": descriptor.crop_radius_m,
        "dense_points": args.dense_points if kind == "mesh" else None,
    }
    gpu = None
    if args.device != "cpu":
        from afford_sim.gpu import resolve_device

        if not multi:
            print(f"note: --device {args.device} scores agglomerated descriptors; a single iT "
                  "detects on the CPU", file=sys.stderr)  # fmt: skip
        else:
            gpu, note = resolve_device(args.device)
            if note:
                print(f"note: {note}", file=sys.stderr)
            if gpu is not None:
                method = "compiled"  # the checks' grid; the scores come from the GPU
                params["method"] = f"torch on {gpu}"
    settings = DetectSettings(threshold=threshold, score=args.score, method=method,
                              free_space=not args.no_free_space, mode=args.mode,
                              sampler=args.sampler,
                              gpu=gpu)  # fmt: skip
    result, label, ran = detect_any(scene, test_points, test_normals, descriptor, settings,
                                    lambda n, desc: _progress(n, desc, args.quiet))  # fmt: skip
    params.update(ran)
    params["normal_check"] = bool(result.stats["normal_check"])  # what ran, not what was asked
    meta = _meta(args, kind, frame, len(nn_points), len(test_points), params, t_prep,
                 result.stats)  # fmt: skip
    detections = frame.detections_to_file(result.detections)
    write_detections(args.output, detections, meta)
    log_run_to_rerun(args, "afford-sim-detect", scene_points=frame.points_to_file(nn_points),
                     test_points=frame.points_to_file(test_points),
                     detections=detections)  # fmt: skip
    rate = result.stats["test_points_per_s"]
    print(
        f"wrote {args.output}: {len(result.detections)} detections of {label} at "
        f"{len(test_points):,} test points ({rate:,.1f} test points/s; scene prepared in "
        f"{t_prep:.1f} s)"
    )
    return 0
