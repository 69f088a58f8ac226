"""``afford-sim validate DET.json --scene SCENE -o VERDICTS.json``: physics verdicts of detections.

Each detection of a detections file (``afford-sim detect``; see
:mod:`afford_sim.io.project.detections`) is settled in a physics engine and judged by
the pipeline's verify stage (:func:`afford_sim.pipeline.verify`, in MuJoCo or, with
``--engine bullet``, PyBullet: :func:`afford_sim.validation.engine.make_engine`),
with the tolerances of :class:`~afford_sim.validation.ValidationConfig`.

**The scene.** ``SCENE`` is either

- a folder written by ``afford-sim scene generate``: the static convex pieces are read back from
  its ``scene.xml`` (one mesh geom per convex piece, named ``"<part>/<k>"``, vertices printed to
  1 micrometre). Reading the MJCF rather than regenerating the room from ``annotations.json``'s
  kind and seed keeps the verdicts tied to the files on disk: a later generator version that
  lays out the same seed differently cannot change them. ``annotations.json`` must be there too
  (it marks the folder as a generated scene); its tap outlets are the Fill sources; or
- a mesh file (``.ply``, ``.obj``, ``.stl``, ...): a closed scene mesh, split into static convex
  pieces ``"scene/<k>"`` with CoACD (cached by content hash in ``--cache-dir``; a room can take
  a minute). A convex mesh stays one piece; or
- a scan: a point-cloud file (``.ply``/``.pcd`` without faces, ``.npz`` points) or an open scan
  mesh (kitchen5; 2M seeded surface samples): each pose is checked on a height-field patch of
  the scan fitted around it (:mod:`afford_sim.validation.scan_check`, in either engine).

**Fill** needs a source of liquid: the scene's tap outlets, or a detection's own ``"source": [x,
y, z]``; without one a Fill's verdict is ``"not_checkable"``.

Reading the scene lives in :mod:`afford_sim.validation.scene_input` (for envs and the demo too);
this command passes it the :mod:`afford_sim.io` reader. Entries are parsed by
:mod:`afford_sim.commands._requests`.

**The object.** A detection's ``"object"`` names a library object
(:func:`afford_sim.scenes.build_object`; its object-table density is used), or the detection carries
``"object_mesh": PATH`` (relative paths are relative to the detections file), a closed mesh read
with :func:`afford_sim.io.read_geometry`, and optionally ``"density_kg_m3"``. One model is
compiled per distinct object and reused for all its detections.

**The output.** ``VERDICTS.json`` (schema ``afford_sim.verdicts/1``) holds ``verdicts``: one entry
per detection, in order, ``{"index", "affordance", "object", **PoseValidation.to_dict()}``;
``summary``: ``{"n", "by_verdict": {verdict: count}, "by_affordance": {affordance: {verdict:
count}}}``; ``complete``; ``engine``, ``detections``, ``scene``, ``seed``, ``timings_s`` and, when
the run stopped early, ``error``.

**Bad input** (a malformed entry, a non-finite or non-rigid pose, an unknown object or
affordance, an object mesh with no volume) raises the matching
:class:`~afford_sim.errors.AffordSimError` naming the detection index. The verdicts computed
before it are first written to ``VERDICTS.json`` atomically with ``"complete": false``, so no
simulation is lost; the CLI then prints one line and exits with code 2.

The physics is deterministic; ``--seed`` is recorded in the output and seeds the surface samples
of an open scan mesh (nothing else in the check draws random numbers).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from afford_sim.commands._output import (
    add_rerun_options,
    add_scene_options,
    check_output_file,
    log_run_to_rerun,
    nonnegative_int,
    scene_options,
)
from afford_sim.errors import AffordSimError, FileFormatError
from afford_sim.io.project.verdicts import SCHEMA
from afford_sim.validation.engine import ENGINES

if TYPE_CHECKING:
    from afford_sim._typing import Points3
    from afford_sim.geometry.mesh import PointCloud, TriangleMesh
    from afford_sim.validation import ValidationConfig

__all__ = ["ENGINES", "SCHEMA", "read_scene_pieces", "register"]


def read_scene_pieces(
    scene: str | Path | TriangleMesh | PointCloud,
    config: ValidationConfig,
    cache_dir: str | Path | None = None,
) -> dict[str, Points3]:
    """:func:`afford_sim.validation.scene_input.read_scene_pieces` with the io readers.

    The validation layer may not import :mod:`afford_sim.io` (an edge), so this command hands
    it :func:`afford_sim.io.read_geometry` for scene files.
    """
    from afford_sim.io import read_geometry
    from afford_sim.validation.scene_input import read_scene_pieces as read_pieces

    return read_pieces(scene, config, cache_dir, read_geometry=read_geometry)


def _scene_options(args: argparse.Namespace, doc: dict[str, Any]) -> Any:
    """Return the scene's options: ``--up`` if given, else the detections' recorded frame."""
    options = scene_options(args)
    frame = doc.get("meta", {}).get("scene", {}) if isinstance(doc.get("meta"), dict) else {}
    T = frame.get("T_up_file") if isinstance(frame, dict) else None
    if options.up is None and T is not None:
        try:
            up = np.asarray(T, dtype=np.float64)[2, :3]
            options = dataclasses.replace(options, up=(float(up[0]), float(up[1]), float(up[2])))
        except (ValueError, TypeError, IndexError) as err:
            raise FileFormatError(
                f"{args.detections}: meta.scene.T_up_file: expected a 4 x 4 rotation, found "
                f"{T!r}; pass --up, or remove it from the file"
            ) from err
    return options


def _pose_to_up(entry: Any, T_up_file: Any) -> Any:
    """Move one detection's pose (file frame) into the scene's z-up frame; leave bad ones be."""
    if not isinstance(entry, dict) or np.array_equal(T_up_file, np.eye(4)):
        return entry
    try:
        pose = np.asarray(entry.get("pose"), dtype=np.float64)
    except (ValueError, TypeError):
        return entry  # reported with its index by the verify stage
    if pose.shape != (4, 4):
        return entry
    return {**entry, "pose": (T_up_file @ pose).tolist()}


def _collision_scene(args: argparse.Namespace, doc: dict[str, Any], config: Any) -> Any:
    """Return the scene to collide with (z up); a file scene moves the detections to z up."""
    from afford_sim.validation.engine import CollisionScene
    from afford_sim.validation.scene_input import tap_outlets

    scene: Any = Path(args.scene)
    if scene.is_dir():
        return CollisionScene(pieces=read_scene_pieces(scene, config, args.cache_dir),
                              sources_world=tap_outlets(scene))  # fmt: skip
    from afford_sim.io.scene_frame import read_scene
    from afford_sim.validation.scan_check import ScanCloud
    from afford_sim.validation.scene_input import scan_points

    # read once (a scan is checked on patches of its points), turned z-up
    frame = read_scene(scene, _scene_options(args, doc), np.random.default_rng(args.seed))
    doc["detections"] = [_pose_to_up(e, frame.T_up_file) for e in doc["detections"]]
    scan = scan_points(frame.geometry, np.random.default_rng(args.seed))
    if scan is not None:
        return CollisionScene(scan=ScanCloud(scan))
    return CollisionScene(pieces=read_scene_pieces(frame.geometry, config, args.cache_dir))


def _cmd_validate(args: argparse.Namespace) -> int:
    from afford_sim.commands._requests import check_requests
    from afford_sim.io.project.detections import read_detections
    from afford_sim.io.project.verdicts import write_verdicts
    from afford_sim.pipeline.verify import Verdict, retyped, summarise, verify
    from afford_sim.validation import ValidationConfig
    from afford_sim.validation.engine import make_engine

    t0 = time.perf_counter()
    output = check_output_file(args.output, ".json", args.force)
    config = ValidationConfig()
    engine = make_engine(args.engine, config, cache_dir=args.cache_dir)  # fails before any work
    det_path = Path(args.detections)
    doc = read_detections(det_path)
    collision = _collision_scene(args, doc, config)
    t_scene = time.perf_counter() - t0
    verdicts: list[Verdict] = []

    def document(complete: bool, error: str = "") -> dict[str, Any]:
        entries = [v.to_dict() for v in verdicts]
        out: dict[str, Any] = {
            "schema": SCHEMA, "complete": complete, "engine": args.engine,
            "detections": str(det_path), "scene": str(args.scene), "seed": args.seed,
            "n_detections": len(doc["detections"]), "verdicts": entries,
            "summary": summarise(entries),
            "timings_s": {"scene": round(t_scene, 3), "total": round(time.perf_counter() - t0, 3)},
        }  # fmt: skip
        if error:
            out["error"] = error
        return out

    trajectories: dict[int, Any] | None = {} if args.rrd is not None or args.spawn else None
    try:
        verify(check_requests(doc["detections"], det_path.parent), collision, engine,
               on_verdict=verdicts.append, trajectories=trajectories,
               threads=args.threads)  # fmt: skip
    except AffordSimError as err:
        write_verdicts(output, document(False, str(err)))
        note = f"{err}; the {len(verdicts)} verdicts before it are in {output} (complete: false)"
        raise retyped(err, note) from err
    except KeyboardInterrupt:
        write_verdicts(output, document(False, "interrupted"))
        raise
    write_verdicts(output, document(True))
    if trajectories is not None:
        _log(args, collision, doc, verdicts, trajectories)
    counts = summarise(verdicts)["by_verdict"]
    shown = ", ".join(f"{n} {v}" for v, n in counts.items() if n)
    per = (time.perf_counter() - t0 - t_scene) / max(1, len(verdicts))
    print(
        f"wrote {output}: {len(verdicts)} detections ({shown or 'none'}) with {args.engine}, "
        f"{collision.description}; "
        f"{time.perf_counter() - t0:.1f} s ({per:.2f} s each)"
    )
    return 0


def _log(args: argparse.Namespace, collision: Any, doc: dict[str, Any], verdicts: list[Any],
         trajectories: dict[int, Any]) -> None:  # fmt: skip
    scan = None if collision.scan is None else collision.scan.points_world
    thinned = [] if scan is None else [scan[:: max(1, len(scan) // 500_000)]]
    parts = [*collision.pieces.values(), *thinned]
    scene_points = np.concatenate(parts) if parts else np.zeros((0, 3))
    log_run_to_rerun(
        args, "afford-sim-validate", scene_points=scene_points,
        test_points=np.zeros((0, 3)), detections=_as_detections(doc["detections"]),
        verdicts={v.index: v.to_dict() for v in verdicts}, trajectories=trajectories,
    )  # fmt: skip


def _as_detections(entries: list[Any]) -> list[dict[str, Any]]:
    """Detections-file entries in the form the rerun log reads (point from the pose if absent)."""
    out = []
    for e in entries:
        pose = e["pose"]
        out.append({"affordance": e["affordance"], "object": e.get("object", "object"),
                    "point": e.get("point", [row[3] for row in pose[:3]]),
                    "orientation": e.get("orientation", 0), "yaw": e.get("yaw", 0.0),
                    "score": e.get("score", 0.0), "pose": pose})  # fmt: skip
    return out


def _finite_seed(text: str) -> int:
    try:
        return int(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected an integer seed, found {text!r}") from err


def register(subparsers: Any) -> None:
    """Add the ``validate`` command to the CLI's subparsers."""
    v = subparsers.add_parser(
        "validate",
        help="settle each detection in physics and judge it stable, unstable or penetrating",
        description="Drop each detected object pose of DET.json into the scene by "
        "a few millimetres, let it settle and hold, and write one "
        "verdict per detection (stable, unstable, penetrating, invalid) with counts per verdict "
        "and per affordance to VERDICTS.json. On bad input the verdicts computed so far are "
        "written with complete: false before the error.",
    )
    v.add_argument("detections", metavar="DET.json", help="detections file (afford-sim detect)")
    v.add_argument("--scene", required=True, metavar="SCENE",
                   help="folder written by `afford-sim scene generate`, a mesh or a scan file")
    v.add_argument("--engine", choices=ENGINES, default="mujoco",
                   help="physics engine (default mujoco; bullet needs afford-sim[bullet])")
    v.add_argument("-o", "--output", required=True, metavar="VERDICTS.json", help="output file")
    v.add_argument("--seed", type=_finite_seed, default=0,
                   help="recorded in the output; the check itself is deterministic (0)")
    v.add_argument("--cache-dir", default=None, metavar="DIR",
                   help="cache of convex decompositions (default: the system temp folder)")
    v.add_argument("--threads", type=nonnegative_int, default=0, metavar="N",
                   help="checks run at once with MuJoCo (default 0: one per core; same verdicts)")
    v.add_argument("--force", action="store_true", help="overwrite an existing output file")
    add_scene_options(v)  # without --up: the frame recorded in DET.json's meta, else z-up
    add_rerun_options(v)
    v.set_defaults(func=_cmd_validate)

