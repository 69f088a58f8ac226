"""The report stage: the demo's files, written atomically into its output folder.

``detections.json`` (schema of :mod:`afford_sim.io.project.detections`, in the scene file's own
frame), ``verdicts.json`` (:mod:`afford_sim.io.project.verdicts`; physics ran in the z-up frame),
``demo.png`` (the validated placements), ``demo.rrd`` (rerun) and ``summary.json``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from afford_sim._version import __version__
from afford_sim.errors import InputFileError

if TYPE_CHECKING:
    from afford_sim.descriptors.detection import Detection, DetectionResult
    from afford_sim.pipeline.detect import DescriptorPart, PreparedScene
    from afford_sim.pipeline.scene import ObservedScene
    from afford_sim.pipeline.verify import Verdict

__all__ = ["DEMO_FILES", "DemoRun", "claim_out", "write_demo_files", "write_json"]

DEMO_FILES = ("detections.json", "verdicts.json", "demo.rrd", "demo.png", "summary.json")
"""Files the demo writes into its output folder."""
_MARKER = ".afford-sim-demo"


@dataclass
class DemoRun:
    """Everything one demo run produced, stage by stage (filled in as the stages run)."""

    out: Path
    seed: int
    rng: np.random.Generator
    prepared: PreparedScene = field(init=False)
    parts: list[DescriptorPart] = field(default_factory=list)
    """The descriptors detection ran with (:func:`~afford_sim.pipeline.detect.best_descriptors`
    by default: each affordance kind from the one the independent evaluation ranks best)."""
    result: DetectionResult = field(init=False)
    chosen: list[int] = field(default_factory=list)
    verdicts: list[Verdict] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    device: str = "cpu"
    """Where detection scored: ``"cpu"`` (compiled) or the torch device of the GPU path."""
    descriptor_label: str = ""
    """What the descriptors are (recorded in ``detections.json`` and ``summary.json``)."""
    meshes: dict[str, Any] = field(default_factory=dict)
    """Query-object meshes built so far, by object name (the picture and the recording share
    them)."""

    def mesh(self, name: str) -> Any:
        """Return the query object's mesh (:func:`afford_sim.scenes.build_object`), built once."""
        if name not in self.meshes:
            from afford_sim.scenes import build_object

            self.meshes[name] = build_object(name)
        return self.meshes[name]

    @property
    def n_affordances(self) -> int:
        """Affordances detected, over all descriptors."""
        return sum(p.descriptor.n_affordances for p in self.parts)

    @property
    def thresholds(self) -> dict[str, float]:
        """Each descriptor's acceptance threshold, by label."""
        return {p.label: p.threshold for p in self.parts}

    @property
    def scene(self) -> ObservedScene:
        """The observed scene."""
        return self.prepared.scene

    def verdict_entries(self) -> list[dict[str, Any]]:
        """Verdict entries, each ``index`` pointing into ``detections.json``."""
        return [{**v.to_dict(), "index": i} for v, i in zip(self.verdicts, self.chosen,
                                                               strict=True)]  # fmt: skip


def claim_out(out: Path, force: bool) -> None:
    """Create ``out`` and mark it as the demo's; refuse files the demo did not write.

    Raises
    ------
    InputFileError
        ``out`` is a file, or holds demo-named files without the demo's marker (and not
        ``force``).
    """
    if out.exists() and not out.is_dir():
        raise InputFileError(
            f"{out}: --out must be a folder, found a file; choose another --out", path=str(out)
        )
    out.mkdir(parents=True, exist_ok=True)
    if not (out / _MARKER).exists() and not force:
        names = (*DEMO_FILES, "place_bowl.npz", "room.ply")  # the last two: the earlier demo's
        foreign = [name for name in names if (out / name).exists()]
        if foreign:
            raise InputFileError(
                f"{out}: holds {', '.join(foreign)} that the demo did not write; pass --force "
                "to overwrite them or choose another --out",
                path=str(out),
            )
    (out / _MARKER).write_text("written by afford-sim demo\n", encoding="utf-8")


def write_demo_files(run: DemoRun) -> dict[str, Any]:
    """Write the demo's five files; return the summary (the content of ``summary.json``)."""
    import time

    from afford_sim.io.project.detections import write_detections
    from afford_sim.io.project.verdicts import write_verdicts
    from afford_sim.pipeline.verify import summarise

    t0 = time.perf_counter()
    out, scene, detections = run.out, run.scene, run.result.detections
    meta: dict[str, Any] = {
        "scene": scene.label,
        "descriptor": run.descriptor_label,
        "thresholds": run.thresholds,
        "seed": run.seed, "units": "m", "afford_sim_version": __version__,
        "pose_convention": "T_world_object, 4x4 row-major, column vectors",
    }  # fmt: skip
    if scene.frame is not None:
        meta["frame"] = {**scene.frame.meta(), "verdicts": "physics ran in the z-up frame"}
        write_detections(out / "detections.json",
                         scene.frame.detections_to_file(detections), meta)  # fmt: skip
    else:
        write_detections(out / "detections.json", detections, meta)
    entries = run.verdict_entries()
    write_verdicts(out / "verdicts.json", {"verdicts": entries, "summary": summarise(entries),
                                        "meta": meta})  # fmt: skip
    _write_picture(out / "demo.png", run)
    _write_recording(out / "demo.rrd", run)
    run.timings["write"] = time.perf_counter() - t0
    summary = _summary(run, entries)
    write_json(out / "summary.json", summary)
    return summary


def write_json(path: Path, doc: dict[str, Any]) -> None:
    """Write a JSON document atomically (indented, no NaN)."""
    from afford_sim.io.atomic import atomic_open

    with atomic_open(path) as fh:
        fh.write((json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("utf-8"))


def _objects(detections: list[Detection], run: DemoRun) -> list[Any]:
    from afford_sim.viz.snapshot import SnapshotObject, verdict_colour

    objects = []
    for i, v in zip(run.chosen, run.verdicts, strict=True):
        d = detections[i]
        objects.append(SnapshotObject(run.mesh(d.object_name), d.T_world_object,
                                      verdict_colour(v.verdict)))  # fmt: skip
    return objects


def _write_picture(path: Path, run: DemoRun) -> None:
    from afford_sim.io.formats.png import write_png
    from afford_sim.viz.snapshot import render_snapshot

    cloud = run.scene.cloud
    step = max(1, -(-len(cloud) // 600_000))  # at most 600k points drawn (the picture's memory)
    objects = _objects(run.result.detections, run)
    write_png(path, render_snapshot(cloud[::step], objects, rng=np.random.default_rng(0)))


def _write_recording(path: Path, run: DemoRun) -> None:
    from afford_sim.viz import close_recording, log_detection_run, open_recording
    from afford_sim.viz.rerun_log import MAX_OBJECTS

    detections = run.result.detections
    rec = open_recording("afford-sim-demo", rrd_path=path)
    try:
        # the recording draws the objects of the best MAX_OBJECTS detections and of the checked
        # ones: only their meshes are built (all 74 detected objects' took 0.2 s)
        drawn = {d.object_name for d in detections[:MAX_OBJECTS]}
        drawn |= {detections[i].object_name for i in run.chosen}
        meshes = {n: run.mesh(n) for n in sorted(drawn)}
        log_detection_run(
            rec, scene_points=run.scene.cloud, test_points=run.scene.test_points,
            detections=detections, meshes=meshes,
            verdicts={e["index"]: e for e in run.verdict_entries()},
        )  # fmt: skip
    finally:
        close_recording(rec)


def _per_affordance(run: DemoRun) -> dict[str, dict[str, Any]]:
    per: dict[str, dict[str, Any]] = {}
    detections = run.result.detections
    for d in detections:
        empty = {"detections": 0, "best_score": 0.0, "checked": 0, "stable": 0}
        row = per.setdefault(f"{d.affordance}-{d.object_name}", empty)
        row["detections"] += 1
        row["best_score"] = max(row["best_score"], d.score)
    for i, v in zip(run.chosen, run.verdicts, strict=True):
        row = per[f"{detections[i].affordance}-{detections[i].object_name}"]
        row["checked"] += 1
        row["stable"] += int(v.verdict == "stable")
    return dict(sorted(per.items(), key=lambda kv: -kv[1]["best_score"]))


def _summary(run: DemoRun, entries: list[dict[str, Any]]) -> dict[str, Any]:
    scene, result = run.scene, run.result
    return {
        "afford_sim_version": __version__,
        "seed": run.seed,
        "out": str(run.out),
        "files": list(DEMO_FILES),
        "scene": scene.label,
        "notes": scene.notes,
        "n_test_points": len(scene.test_points),
        "n_affordances": run.n_affordances,
        "descriptor": run.descriptor_label,
        "thresholds": run.thresholds,
        "n_detections": len(result.detections),
        "n_checked": len(entries),
        "n_stable": sum(e["verdict"] == "stable" for e in entries),
        "physics_engine": "pybullet" if scene.concave else "mujoco",
        "test_points_per_s": result.stats["test_points_per_s"],
        "device": run.device,
        "normal_check": bool(result.stats.get("normal_check", 0.0)),
        "timings_s": run.timings,
        "affordances": _per_affordance(run),
    }
