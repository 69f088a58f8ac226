"""``afford-sim demo``, the main job: what can I do here? In the default kitchen, physics-checked.

The demo is the pipeline's stages run once, with messages:

1. :func:`~afford_sim.pipeline.scene.load_scene`: the embedded default kitchen, seen through the
   simulated RGB-D scanner, or any scan or mesh given with ``--scene``;
2. :func:`~afford_sim.pipeline.detect.library_descriptor`: the committed library
   (``descriptors/library/``, 85 interactions) agglomerated at 1 cm into one descriptor;
3. :func:`~afford_sim.pipeline.detect.detect`: every affordance and orientation scored at
   ``n_points`` test points in one pass per point (threshold 0.7);
4. :func:`~afford_sim.pipeline.verify.verify`: the best detections of each checkable affordance
   (:data:`afford_sim.kinds.CHECKABLE_KINDS`) dropped in MuJoCo at their predicted poses, which
   must settle and hold;
5. :mod:`~afford_sim.pipeline.report`: ``detections.json``, ``verdicts.json``, ``demo.rrd``
   (rerun), ``demo.png`` (the validated placements), ``summary.json`` in ``out``.

Messages and progress go through callbacks; the CLI prints them. Files the demo did not write are
never overwritten without ``force`` (a marker file records the folder as the demo's).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.errors import ConfigError, DependencyNotInstalled
from afford_sim.pipeline.report import (
    DEMO_FILES,
    DemoRun,
    claim_out,
    write_demo_files,
)

__all__ = ["DEMO_FILES", "run_demo"]

ProgressFactory = Callable[[int, str], tuple[Callable[[int], None], Callable[[], None]]]


def _no_progress(total: int, desc: str) -> tuple[Callable[[int], None], Callable[[], None]]:
    return (lambda n: None), (lambda: None)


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
    descriptor: str | Path | None = None,
    scene_options: Any = None,
    device: str = "cpu",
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
    descriptor : str or Path, optional
        A built multi-affordance descriptor (``.npz`` from ``afford-sim agglomerate`` or
        ``afford-sim saliency descriptor``, e.g. ``descriptors/saliency/saliency-1cm.npz``)
        instead of agglomerating ``library``; detection uses its ``meta["detection_threshold"]``
        (0.5 for the saliency kind), 0.7 without one.
    scene_options : afford_sim.io.scene_frame.SceneOptions, optional
        How to read ``scene``: up (a camera-frame capture is turned z-up for detection and
        physics; detections are written in the file's frame), thinning voxel, coordinate bound.
    device : str
        ``"cpu"`` (the compiled path) or ``"cuda[:N]"``: score on that GPU (:mod:`afford_sim.gpu`,
        the same scores), falling back to the CPU with a note where torch or the GPU is missing.
    say : callable
        Receives one line per stage.
    progress : callable
        ``progress(total, desc) -> (update, close)`` for the progress bars.

    Returns
    -------
    summary : dict
        The content of ``summary.json``.
    """
    if n_points < 1 or max_checks < 0 or per_affordance < 1:
        raise ConfigError(
            f"n_points >= 1, per_affordance >= 1 and max_checks >= 0 expected, found "
            f"{n_points}, {per_affordance}, {max_checks}"
        )
    from afford_sim.gpu import resolve_device

    gpu, device_note = resolve_device(device)  # refuses a bad name before anything is written
    built = None
    if descriptor is not None:  # a bad file is refused before any work
        from afford_sim.io.project.agglomerated import read_agglomerated

        built = read_agglomerated(descriptor)
    claim_out(out, force)
    run = DemoRun(out=out, seed=seed, rng=np.random.default_rng(seed))
    run.device = gpu or "cpu"
    _scene_stage(run, scene, n_points, scene_options, say)
    if device_note:
        run.scene.notes.append(device_note)
        say(f"      note: {device_note}")
    _descriptor_stage(run, library, descriptor, built, say)
    _detect_stage(run, say, progress, gpu)
    _verify_stage(run, per_affordance, max_checks, say, progress)
    say("[5/5] writing detections, verdicts, the rerun recording and the picture")
    return write_demo_files(run)


def _scene_stage(run: DemoRun, scene: str | Path | None, n_points: int, options: Any,
                 say: Callable[[str], None]) -> None:  # fmt: skip
    from afford_sim.pipeline.detect import prepare
    from afford_sim.pipeline.scene import load_scene

    t0 = time.perf_counter()
    say("[1/5] scene: " + ("scanning the default kitchen" if scene is None else f"reading {scene}"))
    run.prepared = prepare(load_scene(scene, run.rng, n_points, options=options))
    run.timings["scene"] = time.perf_counter() - t0
    for note in run.scene.notes:
        say(f"      note: {note}")
    say(f"      {run.scene.label}")


def _descriptor_stage(run: DemoRun, library: str | Path | None, descriptor: str | Path | None,
                      built: Any, say: Callable[[str], None]) -> None:  # fmt: skip
    from afford_sim.pipeline.detect import DescriptorPart, best_descriptors, descriptor_threshold

    t0 = time.perf_counter()
    if descriptor is None:
        run.parts = best_descriptors(library)
    else:
        kind = built.meta.get("kind", "agglomerated")
        run.parts = [DescriptorPart(f"{descriptor} ({kind})", built,
                                    descriptor_threshold(built, str(descriptor)))]  # fmt: skip
    run.descriptor_label = "; ".join(p.label for p in run.parts)
    say(f"[2/5] descriptor: {run.descriptor_label}"
        + (" (each kind from the descriptor the independent evaluation ranks best for it)"
           if descriptor is None and library is None else ""))  # fmt: skip
    run.timings["descriptor"] = time.perf_counter() - t0
    for p in run.parts:
        d = p.descriptor
        say(f"      {p.label}: {d.n_affordances} affordances x {d.n_orientations} orientations, "
            f"{d.n_cells:,} cells, {len(d.weights):,} entries; threshold {p.threshold:g}")


def _detect_stage(run: DemoRun, say: Callable[[str], None], progress: ProgressFactory,
                  gpu: str | None) -> None:  # fmt: skip
    from afford_sim.pipeline.detect import detect_parts

    n = len(run.scene.test_points)
    where = f" on {gpu}" if gpu else ""
    say(f"[3/5] detecting every affordance at {n} test points{where}")
    update, close = progress(n * len(run.parts), "detect")
    try:
        run.result = detect_parts(run.prepared, run.parts, progress=update, gpu=gpu)
    finally:
        close()
    run.timings["detect"] = run.result.stats["score_time_s"]
    run.timings["free_space"] = run.result.stats.get("free_space_time_s", 0.0)


def _verify_stage(run: DemoRun, per_affordance: int, max_checks: int,
                  say: Callable[[str], None], progress: ProgressFactory) -> None:  # fmt: skip
    from afford_sim.pipeline.detect import choose_checks
    from afford_sim.pipeline.verify import verify
    from afford_sim.resources import seeded_collision_cache
    from afford_sim.validation.engine import make_engine

    detections = run.result.detections
    run.chosen = choose_checks(detections, per_affordance, max_checks)
    say(f"[4/5] physics: dropping the best {len(run.chosen)} detections in MuJoCo")
    t0 = time.perf_counter()
    collision = None
    if run.chosen:
        try:
            collision = run.scene.collision()
        except DependencyNotInstalled as err:  # e.g. a cloud without open3d: detect, say why
            run.scene.notes.append(f"no physics check: {err}")
            say(f"      note: no physics check: {err}")
            run.chosen = []
    update, close = progress(len(run.chosen), "validate")
    try:
        if collision is not None:
            engine = make_engine(run.scene.engine_name, cache_dir=seeded_collision_cache())
            run.verdicts = verify([detections[i] for i in run.chosen], collision, engine,
                                  on_verdict=lambda v: update(1), threads=0)  # fmt: skip
    finally:
        close()
    run.timings["validate"] = time.perf_counter() - t0
