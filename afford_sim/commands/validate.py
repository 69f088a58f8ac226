"""``afford-sim validate DET.json --scene SCENE -o VERDICTS.json``: physics verdicts of detections.

Each detection of a detections file (``afford-sim detect``; see
:mod:`afford_sim.io.project.detections`) is settled in a physics engine and judged by
:func:`afford_sim.validation.validate_pose_in` (or its PyBullet twin with ``--engine bullet``),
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
this command passes it the :mod:`afford_sim.io` reader.

**The object.** A detection's ``"object"`` names a library object
(:func:`afford_sim.scenes.build_object`; its catalogue density is used), or the detection carries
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
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from afford_sim.commands._output import (
    add_rerun_options,
    add_scene_options,
    check_output_file,
    log_run_to_rerun,
    scene_options,
)
from afford_sim.errors import AffordSimError, FileFormatError, InputFileError

if TYPE_CHECKING:
    from afford_sim._typing import Points3, Pose
    from afford_sim.geometry.mesh import PointCloud, TriangleMesh
    from afford_sim.validation import PoseValidation, ValidationConfig

__all__ = ["ENGINES", "read_scene_pieces", "register", "summarise", "validate_detections"]

MAX_DENSITY_KG_M3 = 25_000.0
"""Largest density a detection may give its object, kg/m^3 (osmium is 22,600)."""

ENGINES = ("mujoco", "bullet")
"""Physics engines offered by ``--engine``."""

SCHEMA = "afford_sim.verdicts/1"
"""Schema tag of the verdicts file."""

Checker = Callable[["Pose", str, Any, Any], "PoseValidation"]
"""``checker(T_world_object, affordance, trajectory_or_None, sources_or_None)``."""
"""Validates one pose (world frame) for one affordance in a compiled model."""


# -- the scene ---------------------------------------------------------------------------------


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


def _read_mesh(path: Path, what: str) -> TriangleMesh:
    from afford_sim.geometry.mesh import TriangleMesh
    from afford_sim.io import read_geometry

    geometry = read_geometry(path)
    if not isinstance(geometry, TriangleMesh):
        raise InputFileError(
            f"{path}: {what} holds a point cloud; pass a closed triangle mesh",
            path=str(path),
        )
    return geometry


# -- detections --------------------------------------------------------------------------------


def _entry_fields(entry: object, base: Path) -> tuple[str, str, object, Path | None, float | None]:
    """(affordance, object label, pose, mesh path, density) of one detection; FileFormatError."""
    if not isinstance(entry, dict):
        raise FileFormatError(f"expected a JSON object, found {type(entry).__name__}")
    missing = [k for k in ("affordance", "pose") if k not in entry]
    if "object" not in entry and "object_mesh" not in entry:
        missing.append("object or object_mesh")
    if missing:
        raise FileFormatError(
            f"missing {', '.join(missing)}; each detection needs affordance, pose (4x4 "
            "row-major T_world_object) and object (a library name) or object_mesh (a path)"
        )
    affordance = entry["affordance"]
    if not isinstance(affordance, str):
        raise FileFormatError(f"affordance: expected a string, found {affordance!r}")
    mesh_path: Path | None = None
    if "object_mesh" in entry:
        raw = entry["object_mesh"]
        if not isinstance(raw, str) or not raw:
            raise FileFormatError(f"object_mesh: expected a file path, found {raw!r}")
        mesh_path = Path(raw) if Path(raw).is_absolute() else base / raw
        label = str(entry.get("object", raw))
    else:
        label = entry["object"]
        if not isinstance(label, str):
            raise FileFormatError(f"object: expected a library object name, found {label!r}")
    density = entry.get("density_kg_m3")
    if density is not None and (
        isinstance(density, bool)
        or not isinstance(density, int | float)
        or not 0.0 < float(density) <= MAX_DENSITY_KG_M3
    ):
        raise FileFormatError(
            f"density_kg_m3: expected a number in (0, {MAX_DENSITY_KG_M3:g}] kg/m^3, found "
            f"{density!r}; give the object's density (water is 1000) or leave it out"
        )
    pose = entry["pose"]
    try:
        pose = np.array(pose, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise FileFormatError(
            f"pose: expected a 4x4 list of numbers (row-major T_world_object), found {pose!r}"
        ) from err
    return affordance, label, pose, mesh_path, None if density is None else float(density)


def _object_mesh(label: str, mesh_path: Path | None) -> tuple[TriangleMesh, float | None]:
    """Mesh and catalogue density (None for a file) of a detection's object."""
    if mesh_path is not None:
        return _read_mesh(mesh_path, "object_mesh"), None
    from afford_sim.scenes import build_object, object_spec

    return build_object(label), object_spec(label).density_kg_m3


def _make_checker(
    engine: str,
    pieces: dict[str, Points3],
    mesh: TriangleMesh,
    config: ValidationConfig,
    density: float | None,
    cache_dir: str | Path | None,
    concave_pieces: dict[str, TriangleMesh] | None = None,
    scan: Any = None,
    opening: Any = None,
) -> Checker:
    if scan is not None:  # a scan: each pose on its own height-field patch
        from afford_sim.validation.scan_check import ScanChecker

        checker = ScanChecker(scan, mesh, config, engine=engine, density_kg_m3=density,
                              cache_dir=cache_dir)  # fmt: skip
        return lambda T, aff, tr, src: checker.check(T, aff, sources_world=src,
                                                     fill_opening=opening, trajectory=tr)
    if engine == "bullet":
        from afford_sim.validation.bullet import build_bullet_scene, validate_pose_bullet_in

        scene = build_bullet_scene(pieces, mesh, config, density_kg_m3=density,
                                   cache_dir=cache_dir, concave_pieces=concave_pieces)  # fmt: skip
        return lambda T, aff, tr, src: validate_pose_bullet_in(
            scene, T, aff, config, sources_world=src, fill_opening=opening, trajectory=tr)
    from afford_sim.validation import build_physics_scene, validate_pose_in

    physics = build_physics_scene(pieces, mesh, config, density_kg_m3=density, cache_dir=cache_dir)
    return lambda T, aff, tr, src: validate_pose_in(physics, T, aff, config, sources_world=src,
                                                    fill_opening=opening, trajectory=tr)


def _cavity(label: str, mesh_path: Path | None) -> Any:
    """Return a library object's opening (its ``"cavity"`` part); None: estimate the rim."""
    if mesh_path is not None:
        return None
    from afford_sim.scenes import object_spec
    from afford_sim.validation.criteria import FillOpening

    part = object_spec(label).parts.get("cavity")
    return None if part is None else FillOpening(np.asarray(part.center, float), part.radius)


def summarise(verdicts: list[dict[str, Any]]) -> dict[str, Any]:
    """Count verdict entries per verdict and per affordance."""
    from afford_sim.validation.result import VERDICTS

    by_verdict = dict.fromkeys(VERDICTS, 0)
    by_affordance: dict[str, dict[str, int]] = {}
    for v in verdicts:
        by_verdict[v["verdict"]] += 1
        counts = by_affordance.setdefault(v["affordance"], dict.fromkeys(VERDICTS, 0))
        counts[v["verdict"]] += 1
    return {"n": len(verdicts), "by_verdict": by_verdict, "by_affordance": by_affordance}


def _retyped(err: AffordSimError, message: str) -> AffordSimError:
    """Return an error of the type of ``err`` with a new message, on one line."""
    message = " ".join(message.split())
    new: AffordSimError
    try:
        if isinstance(err, InputFileError):
            new = type(err)(message, path=err.path)
        else:
            new = type(err)(message)
    except TypeError:  # an unusual constructor: fall back on the base class
        new = AffordSimError(message)
    return new


def validate_detections(
    detections: list[object],
    pieces: dict[str, Points3],
    config: ValidationConfig,
    *,
    engine: str = "mujoco",
    base: Path = Path("."),
    cache_dir: str | Path | None = None,
    on_verdict: Callable[[dict[str, Any]], None] | None = None,
    trajectories: dict[int, Any] | None = None,
    concave_pieces: dict[str, TriangleMesh] | None = None,
    scan_points: Points3 | None = None,
    sources_world: Points3 | None = None,
) -> list[dict[str, Any]]:
    """Validate detections in order; ``on_verdict`` sees each verdict entry as it is computed.

    With ``trajectories`` (a dict), the object's pose over simulation time of detection ``i`` is
    recorded into ``trajectories[i]`` (an :class:`~afford_sim.validation.Trajectory`).
    ``concave_pieces`` (PyBullet only) are static triangle meshes collided as they are.
    ``scan_points`` (a scan's points, world frame) replace the pieces: each pose is checked on a
    height-field patch of them (:class:`~afford_sim.validation.scan_check.ScanChecker`).
    ``sources_world`` are the scene's tap outlets (Fill); a detection's own ``"source": [x, y,
    z]`` takes their place.

    Raises
    ------
    AffordSimError
        Of the type of the underlying problem, its message naming the detection index; the
        verdicts already passed to ``on_verdict`` stay valid.
    """
    from afford_sim._checks import check_pose
    from afford_sim.validation.settle import affordance_kind

    checkers: dict[tuple[str, str], Checker] = {}
    verdicts: list[dict[str, Any]] = []
    scan: Any = None
    if scan_points is not None:  # one search tree for every object's checker
        from afford_sim.validation.scan_check import ScanCloud

        scan = ScanCloud(scan_points)
    for i, entry in enumerate(detections):
        label = "?"
        try:
            affordance, label, raw_pose, mesh_path, density = _entry_fields(entry, base)
            T = check_pose(raw_pose, "pose")
            affordance_kind(affordance)
            key = ("file", str(mesh_path)) if mesh_path is not None else ("name", label)
            if key not in checkers:
                mesh, catalogue_density = _object_mesh(label, mesh_path)
                rho = density if density is not None else catalogue_density
                checkers[key] = _make_checker(engine, pieces, mesh, config, rho, cache_dir,
                                              concave_pieces, scan,
                                              _cavity(label, mesh_path))  # fmt: skip
            trajectory = None
            if trajectories is not None:
                from afford_sim.validation import Trajectory

                trajectory = trajectories[i] = Trajectory()
            source = entry.get("source") if isinstance(entry, dict) else None
            result = checkers[key](T, affordance, trajectory,
                                   sources_world if source is None else source)  # fmt: skip
        except AffordSimError as err:
            raise _retyped(err, f"detection {i} ({label}): {err}") from err
        verdict = {"index": i, "affordance": affordance, "object": label, **result.to_dict()}
        verdicts.append(verdict)
        if on_verdict is not None:
            on_verdict(verdict)
    return verdicts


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
        return entry  # reported with its index by validate_detections
    if pose.shape != (4, 4):
        return entry
    return {**entry, "pose": (T_up_file @ pose).tolist()}


def _cmd_validate(args: argparse.Namespace) -> int:
    from afford_sim.io.project.detections import read_detections
    from afford_sim.io.project.verdicts import write_verdicts
    from afford_sim.validation import ValidationConfig
    from afford_sim.validation.scene_input import tap_outlets

    t0 = time.perf_counter()
    output = check_output_file(args.output, ".json", args.force)
    if args.engine == "bullet":  # fail before any work when the extra is missing
        from afford_sim.validation.bullet import require_pybullet

        require_pybullet()
    det_path = Path(args.detections)
    doc = read_detections(det_path)
    config = ValidationConfig()
    scene: Any = Path(args.scene)
    scan = None
    sources = tap_outlets(scene) if scene.is_dir() else None
    if scene.is_file():  # read once (a scan is checked on patches of its points), turned z-up
        from afford_sim.io.scene_frame import read_scene
        from afford_sim.validation.scene_input import scan_points

        frame = read_scene(scene, _scene_options(args, doc), np.random.default_rng(args.seed))
        scene = frame.geometry
        doc["detections"] = [_pose_to_up(e, frame.T_up_file) for e in doc["detections"]]
        scan = scan_points(scene, np.random.default_rng(args.seed))
    pieces = {} if scan is not None else read_scene_pieces(scene, config, args.cache_dir)
    t_scene = time.perf_counter() - t0
    verdicts: list[dict[str, Any]] = []

    def document(complete: bool, error: str = "") -> dict[str, Any]:
        out: dict[str, Any] = {
            "schema": SCHEMA,
            "complete": complete,
            "engine": args.engine,
            "detections": str(det_path),
            "scene": str(args.scene),
            "seed": args.seed,
            "n_detections": len(doc["detections"]),
            "verdicts": verdicts,
            "summary": summarise(verdicts),
            "timings_s": {"scene": round(t_scene, 3), "total": round(time.perf_counter() - t0, 3)},
        }
        if error:
            out["error"] = error
        return out

    wants_log = args.rrd is not None or args.spawn
    trajectories: dict[int, Any] | None = {} if wants_log else None
    try:
        validate_detections(
            doc["detections"], pieces, config, engine=args.engine, base=det_path.parent,
            cache_dir=args.cache_dir, on_verdict=verdicts.append, trajectories=trajectories,
            scan_points=scan, sources_world=sources,
        )  # fmt: skip
    except AffordSimError as err:
        write_verdicts(output, document(False, str(err)))
        note = f"{err}; the {len(verdicts)} verdicts before it are in {output} (complete: false)"
        raise _retyped(err, note) from err
    except KeyboardInterrupt:
        write_verdicts(output, document(False, "interrupted"))
        raise
    write_verdicts(output, document(True))
    if trajectories is not None:
        thinned = [] if scan is None else [scan[:: max(1, len(scan) // 500_000)]]
        parts = [*pieces.values(), *thinned]
        scene_points = np.concatenate(parts) if parts else np.zeros((0, 3))
        log_run_to_rerun(
            args, "afford-sim-validate", scene_points=scene_points,
            test_points=np.zeros((0, 3)), detections=_as_detections(doc["detections"]),
            verdicts={v["index"]: v for v in verdicts}, trajectories=trajectories,
        )  # fmt: skip
    counts = summarise(verdicts)["by_verdict"]
    shown = ", ".join(f"{n} {v}" for v, n in counts.items() if n)
    per = (time.perf_counter() - t0 - t_scene) / max(1, len(verdicts))
    print(
        f"wrote {output}: {len(verdicts)} detections ({shown or 'none'}) with {args.engine}, "
        f"{_collision(scan, pieces)}; "
        f"{time.perf_counter() - t0:.1f} s ({per:.2f} s each)"
    )
    return 0


def _collision(scan: Any, pieces: dict[str, Any]) -> str:
    """How the scene was collided, for the summary line."""
    if scan is not None:
        return f"the scan as local height-field patches ({len(scan):,} points)"
    return f"{len(pieces)} scene pieces"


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
    v.add_argument("--force", action="store_true", help="overwrite an existing output file")
    add_scene_options(v)  # without --up: the frame recorded in DET.json's meta, else z-up
    add_rerun_options(v)
    v.set_defaults(func=_cmd_validate)

