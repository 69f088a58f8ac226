"""``afford-sim train``: one interaction tensor from one example interaction.

Reads a query object and a scene object (PLY, PCD, OBJ, STL or NPZ; metres, z up), places the
object on an anchor (or at a given ``T_scene_object``), trains the iT
(:func:`afford_sim.descriptors.tensor.compute_interaction_tensor`) and writes it
(:func:`afford_sim.io.project.tensor.write_tensor`) with the provenance of its inputs.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim._version import __version__
from afford_sim.commands._output import add_allow_huge_option, check_output_file, positive_int
from afford_sim.errors import AffordSimError, InputFileError

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``train`` subcommand to the CLI's subparsers."""
    tr = subparsers.add_parser(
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
    tr.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    tr.add_argument("--object-points", type=positive_int, default=100_000, metavar="N",
                    help="points sampled on a query mesh (default 100000)")
    tr.add_argument("--scene-points", type=positive_int, default=300_000, metavar="N",
                    help="points sampled on a scene mesh (default 300000)")
    tr.add_argument("--clip-scale", type=float, default=2.0,
                    help="bisector clipping radius factor s (default 2.0)")
    tr.add_argument("--lift", type=float, default=0.003, help="lift above the anchor, m (0.003)")
    tr.add_argument("--source", nargs=3, type=float, metavar=("X", "Y", "Z"),
                    help="where the interaction's source is, scene frame, m (Fill: the tap "
                         "outlet): half the keypoints then face it; give --crop-radius and "
                         "--clip-scale that reach it")
    tr.add_argument("--crop-radius", type=float, metavar="M",
                    help="scene crop radius about the anchor, m (default: half the query "
                         "diagonal, the authors')")
    tr.add_argument("--force", action="store_true", help="overwrite an existing output file")
    tr.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    add_allow_huge_option(tr)
    tr.set_defaults(func=run)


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


def _placement(args: argparse.Namespace, query_points: np.ndarray, lift_m: float) -> Any:
    """Return ``(T_scene_object, anchor)`` of the example from ``--pose``/``--anchor``."""
    from afford_sim.descriptors.tensor import place_on_anchor

    if args.pose is None:
        anchor = np.array(args.anchor, dtype=np.float64)
        return place_on_anchor(query_points, anchor, lift_m), anchor
    T_scene_object = _read_pose(args.pose)
    if args.anchor is not None:
        return T_scene_object, np.array(args.anchor, dtype=np.float64)
    from afford_sim.geometry.transforms import transform_points

    return T_scene_object, transform_points(T_scene_object, query_points).mean(axis=0)


def _provenance(args: argparse.Namespace, anchor: np.ndarray, T_scene_object: Any) -> Any:
    """Meta of the trained tensor: seed, version, input files and placement."""
    from afford_sim.io import file_sha256

    return {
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


def run(args: argparse.Namespace) -> int:
    """Train and write the interaction tensor; return the exit code."""
    from afford_sim.descriptors.tensor import TensorConfig, compute_interaction_tensor
    from afford_sim.io import load_points
    from afford_sim.io.project.tensor import write_tensor

    check_output_file(args.output, ".npz", args.force)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    huge = args.allow_huge
    query = load_points(args.object, n_samples=args.object_points, rng=rng, min_points=4,
                        allow_huge=huge)  # fmt: skip
    scene = load_points(args.scene, n_samples=args.scene_points, rng=rng, min_points=4,
                        allow_huge=huge)  # fmt: skip
    config = TensorConfig(
        clip_scale=args.clip_scale, lift_m=args.lift, crop_radius_m=args.crop_radius
    )
    T_scene_object, anchor = _placement(args, query.points, config.lift_m)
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
        source=None if args.source is None else np.array(args.source, dtype=np.float64),
    )
    tensor.meta.update(_provenance(args, anchor, T_scene_object))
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
