"""``afford-sim scene generate | scan``: procedural rooms with ground truth, simulated scans.

``afford-sim scene generate --kind kitchen|living|office --seed S --out DIR`` writes

- ``DIR/scene.ply``: the room's merged, watertight triangle mesh (binary PLY, metres, z up,
  floor at z = 0, interior ``[0, W] x [0, D]``);
- ``DIR/scene.xml``: MJCF with every convex piece of every part as a static mesh geom named
  ``"<part>/<k>"`` (exact: the scenes are built from convex pieces only);
- ``DIR/annotations.json``: the ground truth, schema ``afford_sim.scene/1``, units m. Top-level
  keys ``schema, units, up_axis, frame, kind, room_size_m, meta, parts, support_surfaces,
  hooks, tap_outlets, seats``; each support surface has ``name, part, kind, height_m,
  polygon_xy, holes_xy, area_m2, clear_above_m``, each hook ``point, direction``, each tap
  outlet ``point, flow_direction, basin``, each seat ``point, height_m``. The full schema is
  in the docstring of :mod:`afford_sim.scenes.rooms.annotations`.

All three are written atomically. An existing non-empty ``DIR`` is refused unless ``--force``.

``afford-sim scene scan DIR --views K --seed S -o scan.ply`` renders ``K`` depth views of
``DIR/scene.xml`` with MuJoCo (setting ``MUJOCO_GL=egl`` when it is unset), applies the
Kinect-style sensor model of :mod:`afford_sim.scenes.depth` and writes the fused cloud as a
binary PLY (see :mod:`afford_sim.sensing.scan`).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import time
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from afford_sim.commands._output import positive_int as _positive_int
from afford_sim.errors import InputFileError

__all__ = ["SCENE_KINDS", "register"]

SCENE_KINDS = ("kitchen", "living", "office")
"""Kinds offered on the command line (= ``afford_sim.scenes.rooms.generate.SCENE_KINDS``)."""

_SCENE_FILES = ("scene.ply", "scene.xml", "annotations.json")


_NUMBER_LIST = re.compile(r"\[\s+([-+0-9.eE,\s]*?)\s+\]")


def _dumps(doc: dict[str, Any]) -> str:
    """JSON with one object per line block but every list of numbers on one line."""
    text = json.dumps(doc, indent=1)
    return _NUMBER_LIST.sub(lambda m: "[" + " ".join(m.group(1).split()) + "]", text) + "\n"


def _write_text(path: Path, text: str) -> None:
    from afford_sim.io.atomic import atomic_write

    data = text.encode("utf-8")

    def write(handle: BinaryIO) -> None:
        handle.write(data)

    atomic_write(path, write)


def _cmd_generate(args: argparse.Namespace) -> int:
    from afford_sim._version import __version__
    from afford_sim.io import write_mesh
    from afford_sim.scenes.mjcf import scene_to_mjcf
    from afford_sim.scenes.rooms.annotations import annotations_to_dict
    from afford_sim.scenes.rooms.generate import generate_scene

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputFileError(f"{out}: exists and is not a folder; choose a folder", path=str(out))
    if out.is_dir() and any(out.iterdir()) and not args.force:
        raise InputFileError(
            f"{out}: folder exists and is not empty; pass --force to overwrite "
            f"{', '.join(_SCENE_FILES)} in it, or choose another --out",
            path=str(out),
        )
    t0 = time.perf_counter()
    scene = generate_scene(args.kind, np.random.default_rng(args.seed))
    meta = {"seed": args.seed, "generator": f"afford_sim {__version__}"}
    doc = annotations_to_dict(scene, meta)
    out.mkdir(parents=True, exist_ok=True)
    write_mesh(out / "scene.ply", scene.mesh)
    _write_text(out / "scene.xml", scene_to_mjcf(scene))
    _write_text(out / "annotations.json", _dumps(doc))
    w, d, h = scene.room_size_m
    a = scene.annotations
    print(
        f"wrote {out}/: {args.kind} {w:.2f} x {d:.2f} x {h:.2f} m (seed {args.seed}), "
        f"{len(scene.furniture)} pieces of furniture, {scene.n_pieces} MJCF geoms, "
        f"{len(scene.mesh.faces):,} triangles; {len(a.supports)} support surfaces, "
        f"{len(a.hooks)} hooks, {len(a.taps)} tap outlets, {len(a.seats)} seats "
        f"({time.perf_counter() - t0:.1f} s)"
    )
    return 0


def _read_scene_dir(folder: Path) -> tuple[str, dict[str, Any]]:
    xml_path, ann_path = folder / "scene.xml", folder / "annotations.json"
    for p in (xml_path, ann_path):
        if not p.is_file():
            raise InputFileError(
                f"{p}: missing; scan a folder written by `afford-sim scene generate`",
                path=str(p),
            )
    try:
        doc = json.loads(ann_path.read_text(encoding="utf-8"))
        size = [float(x) for x in doc["room_size_m"]]
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
        raise InputFileError(
            f"{ann_path}: not an afford_sim scene annotation file ({err}); regenerate it with "
            "`afford-sim scene generate`",
            path=str(ann_path),
        ) from err
    if len(size) != 3:
        raise InputFileError(f"{ann_path}: room_size_m must hold 3 numbers", path=str(ann_path))
    return xml_path.read_text(encoding="utf-8"), doc


def _cmd_scan(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from afford_sim.geometry.mesh import PointCloud
    from afford_sim.io import write_points
    from afford_sim.scenes.depth import DepthNoiseModel
    from afford_sim.sensing.scan import ScanConfig, obstacles_from_annotations, simulate_scan

    output = Path(args.output)
    if output.suffix.lower() != ".ply":
        raise InputFileError(f"{output}: output must end in .ply", path=str(output))
    if output.exists() and not args.force:
        raise InputFileError(
            f"{output}: exists; pass --force to overwrite it or choose another name",
            path=str(output),
        )
    if not output.parent.is_dir():
        raise InputFileError(
            f"{output}: folder {output.parent} does not exist; create it first", path=str(output)
        )
    xml, doc = _read_scene_dir(Path(args.dir))
    config = ScanConfig(
        n_views=args.views,
        width=args.width,
        height=args.height,
        fovy_rad=float(np.deg2rad(args.fovy_deg)),
        noise=DepthNoiseModel(dropout=args.dropout, max_range_m=args.max_range),
        voxel_m=args.voxel if args.voxel > 0 else None,
    )
    scan = simulate_scan(
        xml, doc["room_size_m"], obstacles_from_annotations(doc), config,
        np.random.default_rng(args.seed),
    )  # fmt: skip
    if len(scan.points_world) == 0:
        raise InputFileError(
            f"{args.dir}: the scan saw nothing within {args.max_range} m; raise --max-range",
            path=str(args.dir),
        )
    normals = None
    if args.normals:  # camera-facing local-plane normals: what the detector's normal check needs
        from afford_sim.geometry.normals import estimate_normals

        cameras = np.stack([v.T_world_camera[:3, 3] for v in scan.views])
        normals = estimate_normals(scan.points_world, scan.points_world,
                                   cameras[scan.view_index], k=16)  # fmt: skip
    write_points(output, PointCloud(scan.points_world, normals))
    st = scan.stats
    thinned = (
        f"{st['n_points_raw']:,} before the {args.voxel:g} m voxel grid"
        if args.voxel > 0
        else "no voxel grid"
    )
    print(
        f"wrote {output}: {st['n_points']:,} points from {st['n_views']} views of "
        f"{args.width} x {args.height} px ({thinned}; {st['n_dropped']:,} dropouts, "
        f"{st['n_out_of_range']:,} pixels out of range); rendered at {st['views_per_s']:.1f} "
        f"views/s, fused in {st['fuse_s']:.1f} s"
    )
    return 0


def register(subparsers: Any) -> None:
    """Add the ``scene`` command (``generate`` and ``scan``) to the CLI's subparsers."""
    sc = subparsers.add_parser(
        "scene",
        help="generate procedural rooms with ground truth, or scan them",
        description="Procedural kitchens, living rooms and offices (metres, z up, floor at "
        "z = 0) with annotated support surfaces, hooks, tap outlets and seats, and simulated "
        "RGB-D scans of them.",
    )
    sub = sc.add_subparsers(dest="scene_command", metavar="ACTION", required=True)
    g = sub.add_parser(
        "generate",
        help="write scene.ply, scene.xml and annotations.json for one room",
        description="Generate one room from a seed and write its mesh (scene.ply), its MJCF "
        "(scene.xml) and its ground truth (annotations.json, units m) into --out.",
    )
    g.add_argument("--kind", required=True, choices=SCENE_KINDS, help="kind of room")
    g.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    g.add_argument("--out", required=True, metavar="DIR", help="output folder")
    g.add_argument("--force", action="store_true", help="write into a non-empty folder")
    g.set_defaults(func=_cmd_generate)
    s = sub.add_parser(
        "scan",
        help="simulate an RGB-D scan of a generated room",
        description="Render K depth views of DIR/scene.xml with MuJoCo from cameras around the "
        "room at about 1.5 m height, add Kinect-like noise (sigma = 1.2 mm + 1.9 mm/m^2 "
        "(z - 0.4 m)^2), dropouts and the 0.4-4.5 m range, and fuse them into one cloud.",
    )
    s.add_argument("dir", metavar="DIR", help="folder written by `afford-sim scene generate`")
    s.add_argument("--views", type=_positive_int, default=8, metavar="K",
                   help="number of cameras (default 8)")
    s.add_argument("--seed", type=int, default=0, help="seed of the cameras and noise (0)")
    s.add_argument("-o", "--output", required=True, metavar="SCAN.ply", help="output cloud")
    s.add_argument("--width", type=_positive_int, default=640, help="image width, px (640)")
    s.add_argument("--height", type=_positive_int, default=480, help="image height, px (480)")
    s.add_argument("--fovy-deg", type=float, default=43.0, help="vertical field of view (43)")
    s.add_argument("--voxel", type=float, default=0.005, metavar="M",
                   help="voxel grid spacing, m; 0 keeps every point (0.005)")
    s.add_argument("--dropout", type=float, default=0.02, help="dropout probability (0.02)")
    s.add_argument("--max-range", type=float, default=4.5, metavar="M",
                   help="no return beyond this depth, m (4.5)")
    s.add_argument("--normals", action="store_true",
                   help="also write nx ny nz: local-plane normals turned toward the camera that "
                   "saw each point (lets `afford-sim detect` refuse board undersides)")
    s.add_argument("--force", action="store_true", help="overwrite an existing output file")
    s.set_defaults(func=_cmd_scan)
