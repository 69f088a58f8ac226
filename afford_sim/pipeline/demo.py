"""``afford-sim demo``, the main job: what can I do here? In the default kitchen, physics-checked.

1. The scene: the embedded default kitchen, seen through the simulated RGB-D scanner
   (:mod:`afford_sim.pipeline.scene`), or any scan or mesh given with ``--scene``.
2. The descriptor: the committed library (``descriptors/library/``, 85 interactions) agglomerated
   at 1 cm into one multi-affordance descriptor (:mod:`afford_sim.descriptors.agglomeration`).
3. Detection: every affordance and orientation scored at ``n_points`` test points in one pass per
   point (:func:`~afford_sim.descriptors.multi_detection.detect_affordances`, threshold 0.7).
4. Physics: the best detections of each Place/Hang/Fill affordance are dropped in MuJoCo at their
   predicted poses and must settle and hold (:mod:`afford_sim.validation`).
5. Files in ``out``: ``detections.json``, ``verdicts.json``, ``demo.rrd`` (rerun), ``demo.png``
   (the validated placements), ``summary.json``.

Messages and progress go through callbacks; the CLI prints them. Files the demo did not write are
never overwritten without ``force`` (a marker file records the folder as the demo's).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim._version import __version__
from afford_sim.errors import ConfigError, DependencyNotInstalled, InputFileError

__all__ = ["DEMO_FILES", "run_demo"]

DEMO_FILES = ("detections.json", "verdicts.json", "demo.rrd", "demo.png", "summary.json")
"""Files the demo writes into its output folder."""
_MARKER = ".afford-sim-demo"
_CHECKED_KINDS = ("Place", "Hang", "Fill")

ProgressFactory = Callable[[int, str], tuple[Callable[[int], None], Callable[[], None]]]


def _no_progress(total: int, desc: str) -> tuple[Callable[[int], None], Callable[[], None]]:
    return (lambda n: None), (lambda: None)


def _prepare_out(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise InputFileError(
            f"{out}: --out must be a folder, found a file; choose another --out", path=str(out)
        )
    out.mkdir(parents=True, exist_ok=True)
    if (out / _MARKER).exists() or force:
        return
    names = (*DEMO_FILES, "place_bowl.npz", "room.ply")  # the last two: the earlier demo's
    foreign = [name for name in names if (out / name).exists()]
    if foreign:
        raise InputFileError(
            f"{out}: holds {', '.join(foreign)} that the demo did not write; pass --force to "
            "overwrite them or choose another --out",
            path=str(out),
        )


def _write_json(path: Path, doc: dict[str, Any]) -> None:
    from afford_sim.io.atomic import atomic_open

    with atomic_open(path) as fh:
        fh.write((json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("utf-8"))


def _library_descriptor(library: Path | None) -> tuple[Any, float]:
    from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
    from afford_sim.io.project.catalogue import default_library_dir
    from afford_sim.io.project.tensor import read_tensor

    folder = default_library_dir() if library is None else Path(library)
    files = sorted(folder.glob("*.npz"))
    if not files:
        raise InputFileError(
            f"{folder}: no descriptors (*.npz); pass a folder of built descriptors, or build "
            "one with `afford-sim build-descriptors -o FOLDER`",
            path=str(folder),
        )
    t0 = time.perf_counter()
    # one grid over all orientations (agglo_clean.m's layout): half the cells of the block
    # layout and the same PR AUC (validation/RESULTS.md), so the demo detects faster
    config = AgglomerationConfig(cell_m=0.01, layout="joint")
    desc = agglomerate([read_tensor(f) for f in files], config)
    return desc, time.perf_counter() - t0


def _choose_checks(
    detections: list[Any], per_affordance: int, max_checks: int
) -> list[int]:
    """Return the indices of the detections to validate: the best of each checkable affordance."""
    taken: dict[str, int] = {}
    chosen: list[int] = []
    for i, d in enumerate(detections):  # sorted by descending score
        if d.affordance not in _CHECKED_KINDS:
            continue
        key = f"{d.affordance}-{d.object_name}"
        if taken.get(key, 0) >= per_affordance:
            continue
        taken[key] = taken.get(key, 0) + 1
        chosen.append(i)
        if len(chosen) >= max_checks:
            break
    return chosen


def run_demo(
    out: Path,
    *,
    seed: int = 0,
    force: bool = False,
    scene: str | Path | None = None,
    n_points: int = 800,
    per_affordance: int = 1,
    max_checks: int = 24,
    library: str | Path | None = None,
    scene_options: Any = None,
    say: Callable[[str], None] = lambda text: None,
    progress: ProgressFactory = _no_progress,
) -> dict[str, Any]:
    """Run the demo and write its files into ``out``.

    Parameters
    ----------
    out : pathlib.Path
        Output folder (created if missing).
    seed : int
        Seed of every random draw (scan noise, samples, test points).
    force : bool
        Overwrite files of the same names that the demo did not write.
    scene : str or Path, optional
        A scan or mesh file; the default kitchen (simulated scan) when ``None``.
    n_points : int
        Test points.
    per_affordance : int
        Detections validated per affordance (the best ones).
    max_checks : int
        Most physics checks in all.
    library : str or Path, optional
        Descriptor library folder; the shipped ``descriptors/library/`` by default.
    scene_options : afford_sim.io.scene_frame.SceneOptions, optional
        How to read ``scene``: up (a camera-frame capture is turned z-up for detection and
        physics; detections are written in the file's frame), thinning voxel, coordinate bound.
    say : callable
        Receives one line per stage.
    progress : callable
        ``progress(total, desc) -> (update, close)`` for the progress bars.

    Returns
    -------
    summary : dict
        The content of ``summary.json``.
    """
    from afford_sim.commands.validate import summarise, validate_detections
    from afford_sim.pipeline.scene import load_default_kitchen, load_scene_file
    from afford_sim.descriptors.multi_detection import MultiDetectionConfig, detect_affordances
    from afford_sim.geometry.neighbours import SceneIndex
    from afford_sim.io.project.detections import write_detections
    from afford_sim.io.project.verdicts import write_verdicts
    from afford_sim.validation import ValidationConfig

    if n_points < 1 or max_checks < 0 or per_affordance < 1:
        raise ConfigError(
            f"n_points >= 1, per_affordance >= 1 and max_checks >= 0 expected, found "
            f"{n_points}, {per_affordance}, {max_checks}"
        )
    _prepare_out(out, force)
    (out / _MARKER).write_text("written by afford-sim demo\n", encoding="utf-8")
    rng = np.random.default_rng(seed)
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    say("[1/5] scene: " + ("scanning the default kitchen" if scene is None else f"reading {scene}"))
    demo_scene = (load_default_kitchen(rng, n_points) if scene is None
                  else load_scene_file(scene, rng, n_points, options=scene_options))  # fmt: skip
    index = SceneIndex(demo_scene.cloud)
    timings["scene"] = time.perf_counter() - t0
    for note in demo_scene.notes:
        say(f"      note: {note}")
    say(f"      {demo_scene.label}")

    say("[2/5] descriptor: agglomerating the committed library at 1 cm, one grid for all "
        "orientations")  # fmt: skip
    desc, timings["descriptor"] = _library_descriptor(None if library is None else Path(library))
    say(f"      {desc.n_affordances} affordances x {desc.n_orientations} orientations, "
        f"{desc.n_cells:,} cells, {len(desc.weights):,} entries")  # fmt: skip

    say(f"[3/5] detecting every affordance at {len(demo_scene.test_points)} test points")
    update, close = progress(len(demo_scene.test_points), "detect")
    try:
        config = MultiDetectionConfig(method="compiled")  # numba; within 4e-4 of the reference
        result = detect_affordances(index, demo_scene.test_points, desc, config, progress=update,
                                    test_normals=demo_scene.test_normals)  # fmt: skip
    finally:
        close()
    timings["detect"] = result.stats["score_time_s"]
    timings["free_space"] = result.stats.get("free_space_time_s", 0.0)
    detections = result.detections

    chosen = _choose_checks(detections, per_affordance, max_checks)
    say(f"[4/5] physics: dropping the best {len(chosen)} detections in MuJoCo")
    t0 = time.perf_counter()
    concave = demo_scene.concave
    scan = demo_scene.cloud if demo_scene.scan else None  # checked on local height-field patches
    pieces: dict[str, Any] = {}
    if chosen and not concave and scan is None:
        try:
            pieces = demo_scene.pieces()
        except DependencyNotInstalled as err:  # e.g. a cloud without open3d: detect, say why
            demo_scene.notes.append(f"no physics check: {err}")
            say(f"      note: no physics check: {err}")
            chosen = []
    update, close = progress(len(chosen), "validate")
    try:
        verdicts = validate_detections(
            [detections[i].to_dict() for i in chosen], pieces, ValidationConfig(),
            engine="bullet" if concave else "mujoco", cache_dir=_collision_cache(),
            on_verdict=lambda v: update(1), concave_pieces=concave, scan_points=scan,
            sources_world=_tap_outlets(scene),
        )  # fmt: skip
    finally:
        close()
    for v, i in zip(verdicts, chosen, strict=True):
        v["index"] = i  # index into detections.json
    timings["validate"] = time.perf_counter() - t0

    say("[5/5] writing detections, verdicts, the rerun recording and the picture")
    t0 = time.perf_counter()
    meta = {
        "scene": demo_scene.label,
        "descriptor": "descriptors/library agglomerated at 1 cm (joint grid)",
        "seed": seed, "units": "m", "afford_sim_version": __version__,
        "pose_convention": "T_world_object, 4x4 row-major, column vectors",
    }  # fmt: skip
    frame = demo_scene.frame
    if frame is not None:
        meta["frame"] = {**frame.meta(), "verdicts": "physics ran in the z-up frame"}
        write_detections(out / "detections.json",
                         [frame.detection_to_file(d) for d in detections], meta)  # fmt: skip
    else:
        write_detections(out / "detections.json", detections, meta)
    write_verdicts(out / "verdicts.json", {"verdicts": verdicts, "summary": summarise(verdicts),
                                        "meta": meta})  # fmt: skip
    _write_picture(out / "demo.png", demo_scene.cloud, detections, chosen, verdicts, rng)
    _write_recording(out / "demo.rrd", demo_scene, detections, chosen, verdicts)
    timings["write"] = time.perf_counter() - t0

    summary = _summary(out, seed, demo_scene, desc, result, chosen, verdicts, timings)
    _write_json(out / "summary.json", summary)
    return summary


def _tap_outlets(scene: str | Path | None) -> Any:
    """Fill sources: the default kitchen's tap outlets (a scan or mesh file has none known)."""
    if scene is not None:
        return None
    from afford_sim.pipeline.scene import default_kitchen_dir
    from afford_sim.validation.scene_input import tap_outlets

    return tap_outlets(default_kitchen_dir())


def _collision_cache() -> Path:
    """Return the decomposition cache, seeded from the shipped ``envs/collision_cache/``."""
    import shutil

    from afford_sim.resources import cache_dir, shipped_collision_cache

    cache = cache_dir()
    shipped = shipped_collision_cache()
    if shipped.is_dir():
        cache.mkdir(parents=True, exist_ok=True)
        for f in shipped.glob("*.npz"):
            if not (cache / f.name).exists():
                shutil.copyfile(f, cache / f.name)
    return cache


def _objects(detections: list[Any], chosen: list[int], verdicts: list[dict[str, Any]]) -> list[Any]:
    from afford_sim.scenes import build_object
    from afford_sim.viz.snapshot import SnapshotObject, verdict_colour

    meshes: dict[str, Any] = {}
    objects = []
    for i, v in zip(chosen, verdicts, strict=True):
        d = detections[i]
        if d.object_name not in meshes:
            meshes[d.object_name] = build_object(d.object_name)
        objects.append(SnapshotObject(meshes[d.object_name], d.T_world_object,
                                      verdict_colour(v["verdict"])))  # fmt: skip
    return objects


def _write_picture(path: Path, cloud: np.ndarray, detections: list[Any], chosen: list[int],
                   verdicts: list[dict[str, Any]], rng: np.random.Generator) -> None:  # fmt: skip
    from afford_sim.io.formats.png import write_png
    from afford_sim.viz.snapshot import render_snapshot

    step = max(1, len(cloud) // 600_000)
    objects = _objects(detections, chosen, verdicts)
    write_png(path, render_snapshot(cloud[::step], objects, rng=np.random.default_rng(0)))


def _write_recording(path: Path, demo_scene: Any, detections: list[Any], chosen: list[int],
                     verdicts: list[dict[str, Any]]) -> None:  # fmt: skip
    from afford_sim.scenes import build_object
    from afford_sim.viz import close_recording, log_detection_run, open_recording

    rec = open_recording("afford-sim-demo", rrd_path=path)
    try:
        names = {d.object_name for d in detections}
        meshes = {n: build_object(n) for n in names}
        by_index = {i: v for i, v in zip(chosen, verdicts, strict=True)}
        log_detection_run(
            rec, scene_points=demo_scene.cloud, test_points=demo_scene.test_points,
            detections=detections, meshes=meshes,
            verdicts=by_index,
        )  # fmt: skip
    finally:
        close_recording(rec)


def _summary(
    out: Path,
    seed: int,
    demo_scene: Any,
    desc: Any,
    result: Any,
    chosen: list[int],
    verdicts: list[dict[str, Any]],
    timings: dict[str, float],
) -> dict[str, Any]:
    per: dict[str, dict[str, Any]] = {}
    for d in result.detections:
        empty = {"detections": 0, "best_score": 0.0, "checked": 0, "stable": 0}
        row = per.setdefault(f"{d.affordance}-{d.object_name}", empty)
        row["detections"] += 1
        row["best_score"] = max(row["best_score"], d.score)
    for i, v in zip(chosen, verdicts, strict=True):
        d = result.detections[i]
        row = per[f"{d.affordance}-{d.object_name}"]
        row["checked"] += 1
        row["stable"] += int(v["verdict"] == "stable")
    return {
        "afford_sim_version": __version__,
        "seed": seed,
        "out": str(out),
        "files": list(DEMO_FILES),
        "scene": demo_scene.label,
        "notes": demo_scene.notes,
        "n_test_points": len(demo_scene.test_points),
        "n_affordances": desc.n_affordances,
        "n_detections": len(result.detections),
        "n_checked": len(verdicts),
        "n_stable": sum(v["verdict"] == "stable" for v in verdicts),
        "physics_engine": "pybullet" if demo_scene.concave else "mujoco",
        "test_points_per_s": result.stats["test_points_per_s"],
        "normal_check": bool(result.stats.get("normal_check", 0.0)),
        "timings_s": timings,
        "affordances": dict(sorted(per.items(), key=lambda kv: -kv[1]["best_score"])),
    }
