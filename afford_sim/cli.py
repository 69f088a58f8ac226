"""Command-line interface: ``afford-sim train | detect``; the rest in :mod:`afford_sim.commands`.

The only module that prints. User errors (any :class:`~afford_sim.errors.AffordSimError`) end
with one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from afford_sim._version import __version__
from afford_sim.commands._output import (
    add_allow_huge_option,
    add_rerun_options,
    add_scene_options,
    fraction,
    log_run_to_rerun,
    scene_options,
)
from afford_sim.commands._output import positive_int as _positive_int
from afford_sim.errors import AffordSimError, InputFileError

__all__ = ["main"]

log = logging.getLogger(__name__)

_DEFAULT_SEED = 0


def _progress(
    total: int, desc: str, quiet: bool
) -> tuple[Callable[[int], None], Callable[[], None]]:
    """Return ``(update, close)`` of a tqdm bar on stderr (no-ops when quiet)."""
    if quiet:
        return (lambda n: None), (lambda: None)
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="pt", file=sys.stderr, dynamic_ncols=True)
    return bar.update, bar.close


def _read_pose(path: str) -> np.ndarray:
    """Read a 4x4 ``T_scene_object`` from JSON (bare matrix or under a key)."""
    from afford_sim._checks import check_pose
    from afford_sim.io._files import require_file
    from afford_sim.io._json import read_json

    p = require_file(path)
    doc = read_json(
        p, what="a pose",
        remedy='write the pose as {"T_scene_object": [[r00, r01, r02, tx], ..., [0, 0, 0, 1]]}',
    )  # fmt: skip
    if isinstance(doc, dict):
        for key in ("T_scene_object", "pose"):
            if key in doc:
                doc = doc[key]
                break
    try:
        return check_pose(doc, f"{p} (T_scene_object)")
    except AffordSimError as err:
        raise InputFileError(f"{p}: {err}", path=str(p)) from err


def _cmd_train(args: argparse.Namespace) -> int:
    from afford_sim.descriptors.tensor import (
        TensorConfig,
        compute_interaction_tensor,
        place_on_anchor,
    )
    from afford_sim.io import file_sha256, load_points
    from afford_sim.io.project.tensor import write_tensor

    _check_output(args.output, ".npz", args.force)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    huge = args.allow_huge
    query = load_points(args.object, n_samples=args.object_points, rng=rng, min_points=4,
                        allow_huge=huge)  # fmt: skip
    scene = load_points(args.scene, n_samples=args.scene_points, rng=rng, min_points=4,
                        allow_huge=huge)  # fmt: skip
    config = TensorConfig(clip_scale=args.clip_scale, lift_m=args.lift)
    if args.pose is not None:
        T_scene_object = _read_pose(args.pose)
        if args.anchor is not None:
            anchor = np.array(args.anchor, dtype=np.float64)
        else:
            from afford_sim.geometry.transforms import transform_points

            anchor = transform_points(T_scene_object, query.points).mean(axis=0)
    else:
        anchor = np.array(args.anchor, dtype=np.float64)
        T_scene_object = place_on_anchor(query.points, anchor, config.lift_m)
    name = args.name or Path(args.object).stem
    if not args.quiet:
        print(
            f"training {args.affordance}-{name}: {len(query):,} query points, "
            f"{len(scene):,} scene points",
            file=sys.stderr,
        )
    tensor = compute_interaction_tensor(
        query.points,
        scene.points,
        T_scene_object,
        anchor,
        affordance=args.affordance,
        object_name=name,
        config=config,
        rng=rng,
    )
    tensor.meta.update(
        {
            "seed": args.seed,
            "afford_sim_version": __version__,
            "sources": {
                "object": {"path": str(args.object), "sha256": file_sha256(args.object)},
                "scene": {"path": str(args.scene), "sha256": file_sha256(args.scene)},
            },
            "placement": {
                "mode": "pose" if args.pose else "anchor",
                "anchor_requested": [float(x) for x in anchor],
                "T_scene_object": T_scene_object.tolist(),
            },
        }
    )
    tensor.meta["params"].update(
        {"n_object_points": args.object_points, "n_scene_points": args.scene_points}
    )
    write_tensor(args.output, tensor)
    stats = tensor.meta["stats"]
    print(
        f"wrote {args.output}: {stats['n_field_points']:,} bisector points, "
        f"{len(tensor.keypoints['uniform'].weights)} keypoints x {tensor.n_orientations} "
        f"orientations, trained in {time.perf_counter() - t0:.1f} s"
    )
    return 0


def _check_output(path: str, suffix: str, force: bool = True) -> None:
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise InputFileError(f"{p}: output must end in {suffix}", path=str(p))
    if p.is_dir():
        raise InputFileError(f"{p}: is a folder; give a file name ending in {suffix}", path=str(p))
    if not p.parent.exists():
        raise InputFileError(
            f"{p}: folder {p.parent} does not exist; create it first", path=str(p)
        )
    if p.exists() and not force:
        raise InputFileError(
            f"{p}: exists; pass --force to overwrite it or choose another name", path=str(p)
        )


def _load_scene(
    path: str,
    dense_points: int,
    rng: np.random.Generator,
    options: Any = None,
    test_points: str = "vertices",
) -> tuple[Any, Any, Any, str, Any]:
    """Return (nn_points, test_candidates, candidate_normals or None, kind, frame) for a scene.

    Everything is in the z-up frame of ``frame`` (an
    :class:`afford_sim.io.scene_frame.OrientedScene`), which maps results back to the file's.
    Mesh test candidates are its vertices (the authors') or ``test_points="surface"``:
    ``dense_points`` area-uniform surface samples with their faces' normals.
    """
    from afford_sim.geometry.mesh import TriangleMesh, triangle_normals, vertex_normals
    from afford_sim.geometry.sampling import sample_surface
    from afford_sim.io.scene_frame import read_scene

    frame = read_scene(path, options, rng)
    geometry = frame.geometry
    if isinstance(geometry, TriangleMesh):
        if len(geometry.faces) == 0:
            return geometry.vertices, geometry.vertices, None, "points", frame
        sample = sample_surface(geometry, dense_points, rng)
        if test_points == "surface":
            normals = triangle_normals(geometry.vertices, geometry.faces)[sample.face_index]
            return sample.points, sample.points, normals, "mesh", frame
        normals = vertex_normals(geometry.vertices, geometry.faces)
        return sample.points, geometry.vertices, normals, "mesh", frame
    if len(geometry) < 2:
        raise InputFileError(
            f"{path}: expected a scene cloud of at least 2 points, found {len(geometry)}",
            path=str(path),
        )
    return geometry.points, geometry.points, geometry.normals, "points", frame


def _cmd_detect(args: argparse.Namespace) -> int:
    from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
    from afford_sim.descriptors.detection import (
        DetectionConfig,
        detect_affordance,
        select_test_points,
    )
    from afford_sim.descriptors.multi_detection import MultiDetectionConfig, detect_affordances
    from afford_sim.geometry.neighbours import SceneIndex
    from afford_sim.io import file_sha256
    from afford_sim.io.project.agglomerated import read_any_descriptor
    from afford_sim.io.project.detections import write_detections

    _check_output(args.output, ".json")
    descriptor = read_any_descriptor(args.descriptor)
    multi = isinstance(descriptor, AgglomeratedDescriptor)
    # a descriptor may carry its own threshold (the saliency descriptor's is 0.5)
    default = descriptor.meta.get("detection_threshold", 0.7) if multi else 0.5
    if isinstance(default, bool) or not isinstance(default, int | float) or not 0 < default <= 1:
        raise InputFileError(
            f"{args.descriptor}: meta.detection_threshold must be a number in (0, 1], found "
            f"{default!r}; pass --threshold or rebuild the descriptor",
            path=str(args.descriptor),
        )
    threshold = args.threshold if args.threshold is not None else float(default)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    nn_points, candidates, cand_normals, kind, frame = _load_scene(
        args.scene, args.dense_points, rng, scene_options(args), args.test_points
    )
    scene = SceneIndex(nn_points)
    t_prep = time.perf_counter() - t0
    fraction = None if args.points is not None else args.sample
    idx = select_test_points(len(candidates), fraction=fraction, count=args.points, rng=rng)
    test_points = candidates[idx]
    test_normals = None if cand_normals is None or args.no_normal_check else cand_normals[idx]
    method = args.method or ("compiled" if multi else "fast")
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
    if multi:
        assert isinstance(descriptor, AgglomeratedDescriptor)
        mconfig = MultiDetectionConfig(
            threshold=threshold, score=args.score, method=method,
            free_space=not args.no_free_space,
        )  # fmt: skip
        label = f"{descriptor.n_affordances} affordances"
        params.update({"descriptor_kind": "agglomerated", "alpha": mconfig.alpha})
        update, close = _progress(len(test_points), label, args.quiet)
        try:
            result = detect_affordances(
                scene, test_points, descriptor, mconfig, test_normals=test_normals,
                progress=update,
            )  # fmt: skip
        finally:
            close()
    else:
        assert not isinstance(descriptor, AgglomeratedDescriptor)
        config = DetectionConfig(
            threshold=threshold, score=args.score, mode=args.mode, sampler=args.sampler,
            method=method, free_space=not args.no_free_space,
        )  # fmt: skip
        label = f"{descriptor.affordance}-{descriptor.object_name}"
        params.update(
            {"descriptor_kind": "single", "alpha": config.alpha, "mode": config.mode,
             "sampler": config.sampler}
        )  # fmt: skip
        update, close = _progress(len(test_points), label, args.quiet)
        try:
            result = detect_affordance(
                scene, test_points, descriptor, config, test_normals=test_normals,
                progress=update,
            )  # fmt: skip
        finally:
            close()
    params["normal_check"] = bool(result.stats["normal_check"])  # what ran, not what was asked
    meta = {
        "afford_sim_version": __version__,
        "scene": {
            "path": str(args.scene), "sha256": file_sha256(args.scene), "kind": kind,
            "test_points": args.test_points if kind == "mesh" else "points",
            **frame.meta(),
        },
        "descriptor": {"path": str(args.descriptor), "sha256": file_sha256(args.descriptor)},
        "n_scene_points": len(nn_points),
        "n_test_points": len(test_points),
        "seed": args.seed,
        "params": params,
        "timings_s": {
            "preprocess": t_prep,
            "detect": result.stats["score_time_s"],
            "free_space": result.stats.get("free_space_time_s", 0.0),
        },
        "units": "m",
        "pose_convention": "T_world_object, 4x4 row-major, column vectors",
    }
    detections = [frame.detection_to_file(d) for d in result.detections]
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


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr (exit code 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="afford-sim",
        description="Interaction-tensor affordance detection: what can I do here?",
    )
    parser.add_argument("--version", action="version", version=f"afford-sim {__version__}")
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=_Parser
    )

    tr = sub.add_parser(
        "train",
        help="train one interaction tensor from one example interaction",
        description="Train an interaction tensor (iT) from one example: a query object placed "
        "on/under/at a scene object. Files: PLY, PCD, OBJ, STL, NPZ (metres, z up).",
    )
    tr.add_argument("--affordance", required=True, help="affordance name, e.g. Place, Fill, Hang")
    tr.add_argument("--object", required=True, metavar="OBJ", help="query object mesh or cloud")
    tr.add_argument("--scene", required=True, metavar="SCENE", help="scene object mesh or cloud")
    place = tr.add_mutually_exclusive_group(required=True)
    place.add_argument(
        "--anchor",
        nargs=3,
        type=float,
        metavar=("X", "Y", "Z"),
        help="scene point (m) under the query's bottom-mid; the object is lifted by --lift",
    )
    place.add_argument("--pose", metavar="P.json", help="4x4 T_scene_object of the example")
    tr.add_argument(
        "--pose-anchor",
        nargs=3,
        type=float,
        metavar=("X", "Y", "Z"),
        dest="anchor_with_pose",
        help="with --pose: the anchor (default: scene point nearest the placed object's centroid)",
    )
    tr.add_argument("-o", "--output", required=True, metavar="D.npz", help="descriptor file")
    tr.add_argument("--name", help="object name stored in the descriptor (default: file stem)")
    tr.add_argument("--seed", type=int, default=_DEFAULT_SEED, help="random seed (default 0)")
    tr.add_argument("--object-points", type=_positive_int, default=100_000, metavar="N",
                    help="points sampled on a query mesh (default 100000)")
    tr.add_argument("--scene-points", type=_positive_int, default=300_000, metavar="N",
                    help="points sampled on a scene mesh (default 300000)")
    tr.add_argument("--clip-scale", type=float, default=2.0,
                    help="bisector clipping radius factor s (default 2.0)")
    tr.add_argument("--lift", type=float, default=0.003, help="lift above the anchor, m (0.003)")
    tr.add_argument("--force", action="store_true", help="overwrite an existing output file")
    tr.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    add_allow_huge_option(tr)
    tr.set_defaults(func=_cmd_train)

    de = sub.add_parser(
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
    amount.add_argument("--points", type=_positive_int, metavar="N", help="number of test points")
    de.add_argument("--threshold", type=float, default=None,
                    help="score threshold (default 0.5 for one iT, 0.7 for an agglomerated one, "
                    "or the descriptor's own: 0.5 for the saliency descriptor)")
    de.add_argument("--mode", choices=("best", "all"), default="best",
                    help="single iT: best orientation per point, or all above threshold")
    de.add_argument("--score", choices=("code", "paper"), default="code",
                    help="score formula: the authors' code (default) or the paper's Eq. 1")
    de.add_argument("--sampler", choices=("uniform", "weighted"), default="uniform",
                    help="keypoint set (default uniform, as the authors' test)")
    de.add_argument("--method", choices=("fast", "reference", "compiled", "field"), default=None,
                    help="nearest-neighbour path: fast (default for one iT) and reference give "
                    "the same scores; compiled (numba, default for an agglomerated descriptor, "
                    "about 16x faster) is within 4e-4 of them; field (numba, agglomerated only) "
                    "looks nearest points up for long vectors (approximate, issue 16)")
    de.add_argument("--no-free-space", action="store_true",
                    help="accept by score alone, as the authors (skip the free-space check)")
    de.add_argument("--no-normal-check", action="store_true",
                    help="single iT on a mesh: do not require the surface to face like the "
                    "training anchor's")
    de.add_argument("--dense-points", type=_positive_int, default=2_000_000, metavar="N",
                    help="surface samples of a mesh scene for nearest neighbours (2000000)")
    de.add_argument("--seed", type=int, default=_DEFAULT_SEED, help="random seed (default 0)")
    de.add_argument("-o", "--output", required=True, metavar="DET.json", help="detections file")
    de.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_rerun_options(de)
    de.add_argument("--test-points", choices=("vertices", "surface"), default="vertices",
                    help="mesh scenes: test at the vertices (default, as the authors) or at "
                    "area-uniform surface samples (CAD-like meshes, whose vertices sit at "
                    "corners and edges)")  # fmt: skip
    add_scene_options(de)
    de.set_defaults(func=_cmd_detect)

    import importlib

    from afford_sim.commands import COMMAND_MODULES

    for name in COMMAND_MODULES:
        importlib.import_module(f"afford_sim.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; return the exit code (0 success, 2 bad input)."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "anchor_with_pose", None) is not None:
        if args.pose is None:
            parser.error("--pose-anchor needs --pose")
        args.anchor = args.anchor_with_pose
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        code: int = args.func(args)
        return code
    except AffordSimError as err:
        print(f"afford-sim: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("afford-sim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `afford-sim catalogue | head`: the reader left
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
