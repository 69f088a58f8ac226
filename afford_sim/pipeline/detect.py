"""The prepare and detect stages: the scene's search index, the descriptor, the detections.

- :func:`prepare` builds what detection needs of an
  :class:`~afford_sim.pipeline.scene.ObservedScene` once (its nearest-neighbour index), so
  several detections (chunks of test points, several descriptors) share it;
- :func:`library_descriptor` agglomerates a folder of single-iT descriptors (the shipped library
  by default) into one multi-affordance descriptor, as the demo does;
- :func:`detect` scores every affordance and orientation at the test points in one pass per
  point and returns the library's :class:`~afford_sim.descriptors.detection.DetectionResult`;
- :func:`choose_checks` picks the detections worth a physics check (the best of each checkable
  affordance, :data:`afford_sim.kinds.CHECKABLE_KINDS`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from afford_sim.errors import AffordSimError, InputFileError
from afford_sim.kinds import kind_of

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from afford_sim._typing import Points3
    from afford_sim.descriptors.agglomeration import AgglomeratedDescriptor
    from afford_sim.descriptors.detection import Detection, DetectionResult
    from afford_sim.descriptors.multi_detection import MultiDetectionConfig
    from afford_sim.geometry.bucket_grid import BucketGrid
    from afford_sim.geometry.nearest_field import NearestField
    from afford_sim.geometry.neighbours import SceneIndex
    from afford_sim.pipeline.scene import ObservedScene

__all__ = [
    "BEST_BY_KIND",
    "DescriptorPart",
    "PreparedScene",
    "best_descriptors",
    "choose_checks",
    "descriptor_threshold",
    "detect",
    "detect_multi",
    "detect_parts",
    "library_descriptor",
    "prepare",
]

BEST_BY_KIND = {"Place": "saliency", "Fill": "saliency", "Sit": "agglomeration",
                "Hang": "agglomeration"}  # fmt: skip
"""Which shipped descriptor detects each kind by default: the better of the two in the full
independent evaluation (``python validation/eval_detection.py``, 30 + 12 rooms, 2026-12-18;
``validation/RESULTS.md``): the saliency descriptor for Place (AP 0.907 dev / 0.912 held out
against 0.805 / 0.796 for agglomeration at 1 cm) and Fill (0.621 / 0.744 against 0.583 /
0.675); agglomeration at 1 cm, in its joint grid, for Hang (0.174 / 0.360 against 0.068 /
0.111) and Sit (0.287 / 0.316 against 0.240 / 0.192; the quick run had called Sit for
saliency on 16 positives). Kinds not listed come from agglomeration."""
SALIENCY_FILE = "saliency/saliency-1cm.npz"
"""The shipped saliency descriptor, relative to the shipped ``descriptors/`` folder."""


@dataclass(frozen=True)
class DescriptorPart:
    """One descriptor of a detection run, its threshold and what it is.

    Attributes
    ----------
    label : str
        What it is, for reports (``"saliency descriptor (Fill, Place)"``).
    descriptor : AgglomeratedDescriptor
        Its affordances are detected with it alone.
    threshold : float
        Its acceptance threshold (0.5 saliency, 0.7 agglomeration).
    """

    label: str
    descriptor: AgglomeratedDescriptor
    threshold: float


@dataclass
class PreparedScene:
    """An observed scene with its search index, ready for any number of detections.

    Attributes
    ----------
    scene : ObservedScene
        The scene (cloud, test points and normals, z up).
    index : SceneIndex
        Nearest-neighbour index of ``scene.cloud``.
    """

    scene: ObservedScene
    index: SceneIndex


def prepare(scene: ObservedScene) -> PreparedScene:
    """Build the search index of a scene's cloud."""
    from afford_sim.geometry.neighbours import SceneIndex

    return PreparedScene(scene, SceneIndex(scene.cloud, tree=scene.tree))


def library_descriptor(
    library: str | Path | None = None, *, cell_m: float = 0.01
) -> AgglomeratedDescriptor:
    """Agglomerate a folder of single-iT descriptors (``*.npz``) into one, joint grid.

    Parameters
    ----------
    library : str or Path, optional
        The folder; the shipped ``descriptors/library/`` (85 interactions) by default.
    cell_m : float
        Grid cell, metres. One grid over all orientations (``agglo_clean.m``'s layout): half
        the cells of the block layout and the same PR AUC (``validation/RESULTS.md``).

    The result is cached in :func:`afford_sim.resources.cache_dir` (``agglomerated/``), keyed
    by the descriptor files' bytes, the configuration and the agglomeration code: a rerun reads
    it in ~0.2 s instead of agglomerating again (~2 s for the 85 shipped interactions).

    Raises
    ------
    InputFileError
        A folder without descriptors.
    """
    from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
    from afford_sim.io.project.agglomerated import read_agglomerated, write_agglomerated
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
    config = AgglomerationConfig(cell_m=cell_m, layout="joint")
    cached = _agglomeration_cache(files, config)
    if cached.is_file():
        try:
            return read_agglomerated(cached)
        except AffordSimError as err:  # a damaged cache file is rebuilt, never trusted
            log.warning("%s: unreadable cached descriptor, rebuilding (%s)", cached, err)
    desc = agglomerate([read_tensor(f) for f in files], config)
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
        write_agglomerated(cached, desc)
    except OSError as err:  # a read-only cache costs time, not correctness
        log.info("cannot cache the agglomerated library in %s: %s", cached.parent, err)
    return desc


def _agglomeration_cache(files: list[Path], config: object) -> Path:
    """Where the agglomerated library is cached: keyed by every input byte and the code.

    The key hashes the descriptor files, the configuration, the afford-sim version and the
    source of the agglomeration modules, so a changed library or algorithm never reads a
    stale descriptor.
    """
    import hashlib
    from importlib import resources as importlib_resources

    from afford_sim._version import __version__
    from afford_sim.io import files_sha256
    from afford_sim.resources import cache_dir

    names = ",".join(f.name for f in files)
    h = hashlib.sha256(f"{config!r}|{__version__}|{names}|{files_sha256(files)}".encode())
    for name in ("agglomeration.py", "grid_clustering.py"):
        h.update(importlib_resources.files("afford_sim.descriptors").joinpath(name).read_bytes())
    return cache_dir() / "agglomerated" / f"{h.hexdigest()[:32]}.npz"


def descriptor_threshold(descriptor: AgglomeratedDescriptor, source: str) -> float:
    """Return the acceptance threshold a multi-affordance descriptor carries (0.7 without one).

    The saliency descriptor stores ``meta["detection_threshold"] = 0.5`` (the paper's for that
    kind); plain agglomeration has none and takes the paper's 0.7.

    Raises
    ------
    InputFileError
        If the stored threshold is not a number in (0, 1] (``source`` names the file).
    """
    value = descriptor.meta.get("detection_threshold", 0.7)
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value <= 1:
        raise InputFileError(
            f"{source}: meta.detection_threshold must be a number in (0, 1], found {value!r}; "
            "pass a threshold or rebuild the descriptor",
            path=source,
        )
    return float(value)


def detect(
    prepared: PreparedScene,
    descriptor: AgglomeratedDescriptor,
    config: MultiDetectionConfig | None = None,
    *,
    points: slice | None = None,
    progress: Callable[[int], None] | None = None,
    gpu: str | None = None,
    grid: BucketGrid | None = None,
    field: NearestField | None = None,
) -> DetectionResult:
    """Score every affordance and orientation at the scene's test points.

    Parameters
    ----------
    prepared : PreparedScene
        The scene and its index.
    descriptor : AgglomeratedDescriptor
        The multi-affordance descriptor.
    config : MultiDetectionConfig, optional
        Detection settings; by default the compiled path (numba, within 4e-4 of the reference),
        pruned below the threshold (``prune=True``: the same detections, 2-4x faster; the
        result's scores below the threshold are then lower bounds). Pass
        ``MultiDetectionConfig(method="compiled")`` for every score.
    points : slice, optional
        Only these test points (a chunk of a batch run). Each test point is scored and checked
        on its own, so chunks give exactly the detections of the whole run.
    progress : callable, optional
        Called with the number of test points done since the last call.
    gpu : str, optional
        Score on this torch device (the GPU path, :mod:`afford_sim.gpu`; same scores as the
        compiled path); ``None``: on the CPU, by ``config.method``.
    grid : BucketGrid, optional
        The compiled path's bucket grid of ``prepared.index.points``
        (:func:`~afford_sim.descriptors.multi_detection.scene_grid`), if already built
        (:func:`detect_parts` shares one between its parts); built when not.
    field : NearestField, optional
        The field path's lazy nearest-point field of that grid
        (:func:`~afford_sim.descriptors.multi_field.field_for`), likewise.
    """
    from afford_sim.descriptors.multi_detection import MultiDetectionConfig

    scene = prepared.scene
    pick = slice(None) if points is None else points
    config = config or MultiDetectionConfig(method="compiled", prune=True)
    return detect_multi(prepared.index, scene.test_points[pick], descriptor, config,
                        test_normals=scene.test_normals[pick], progress=progress,
                        gpu=gpu, grid=grid, field=field)  # fmt: skip


def detect_multi(
    index: SceneIndex,
    test_points: Points3,
    descriptor: AgglomeratedDescriptor,
    config: MultiDetectionConfig,
    *,
    test_normals: Points3 | None = None,
    progress: Callable[[int], None] | None = None,
    gpu: str | None = None,
    grid: BucketGrid | None = None,
    field: NearestField | None = None,
) -> DetectionResult:
    """:func:`~afford_sim.descriptors.multi_detection.detect_affordances`, scored on a GPU if asked.

    With ``gpu`` (a torch device), the scores come from
    :func:`afford_sim.gpu.score_multi_torch` and the checks run as on the CPU path; the stats'
    ``score_time_s`` and ``test_points_per_s`` then time the GPU scoring. ``grid``: the scene's
    bucket grid, if already built (:func:`detect_parts` shares one between its parts);
    ``field``: likewise the field path's nearest-point field.
    """
    from afford_sim.descriptors.multi_detection import detect_affordances

    if gpu is None:
        return detect_affordances(index, test_points, descriptor, config,
                                  test_normals=test_normals, progress=progress,
                                  grid=grid, field=field)  # fmt: skip
    from afford_sim.gpu import score_multi_torch

    t0 = time.perf_counter()
    scores = score_multi_torch(index, test_points, descriptor, config, device=gpu,
                               progress=progress)  # fmt: skip
    elapsed = time.perf_counter() - t0
    result = detect_affordances(index, test_points, descriptor, config,
                                test_normals=test_normals, scores=scores, grid=grid)  # fmt: skip
    result.stats["score_time_s"] = elapsed
    result.stats["test_points_per_s"] = len(scores) / elapsed if elapsed > 0 else float("inf")
    return result


def best_descriptors(library: str | Path | None = None) -> list[DescriptorPart]:
    """Return the default descriptors: each kind from the one the evaluation ranks best.

    With the shipped library, :data:`BEST_BY_KIND`: the shipped saliency descriptor's Place
    and Fill affordances (threshold 0.5) and the library agglomerated at 1 cm (joint grid)
    for Hang, Sit and any other kind (0.7). With another ``library`` (the saliency descriptor was
    built from the shipped one), that library agglomerated, alone.

    Raises
    ------
    InputFileError
        A library folder without descriptors, or a broken install without the saliency file.
    """
    from afford_sim.descriptors.agglomeration import select_affordances
    from afford_sim.io.project.agglomerated import read_agglomerated
    from afford_sim.resources import data_folder

    agglomerated = library_descriptor(library)
    if library is not None:
        return [DescriptorPart("the library agglomerated at 1 cm (joint grid)", agglomerated,
                               descriptor_threshold(agglomerated, str(library)))]  # fmt: skip
    path = data_folder("descriptors") / SALIENCY_FILE
    saliency = read_agglomerated(path)
    if sorted(saliency.names) != sorted(agglomerated.names):
        raise InputFileError(
            f"{path}: its affordances are not the shipped library's; rebuild it "
            "(descriptors/saliency/README.md)",
            path=str(path),
        )

    def best(name: tuple[str, str]) -> str:
        return BEST_BY_KIND.get(kind_of(name[0]).name, "agglomeration")

    sal = [n for n in saliency.names if best(n) == "saliency"]
    agg = [n for n in agglomerated.names if best(n) != "saliency"]
    parts = []
    if sal:
        kinds = ", ".join(sorted({kind_of(a).name for a, _ in sal}))
        parts.append(DescriptorPart(f"saliency descriptor ({kinds})",
                                    select_affordances(saliency, sal),
                                    descriptor_threshold(saliency, str(path))))  # fmt: skip
    if agg:
        kinds = ", ".join(sorted({kind_of(a).name for a, _ in agg}))
        parts.append(DescriptorPart(f"library agglomerated at 1 cm, joint grid ({kinds})",
                                    select_affordances(agglomerated, agg),
                                    descriptor_threshold(agglomerated, "the library")))  # fmt: skip
    return parts


def detect_parts(
    prepared: PreparedScene,
    parts: Sequence[DescriptorPart],
    *,
    method: str = "compiled",
    prune: bool = True,
    progress: Callable[[int], None] | None = None,
    gpu: str | None = None,
) -> DetectionResult:
    """Detect with several descriptors, each at its own threshold, as one result.

    Each part scores its own affordances at every test point (:func:`detect`); the detections
    are merged by descending score, the score arrays stacked along the affordance axis in the
    parts' order, the timings summed. ``progress`` sees each test point once per part.
    ``prune`` (compiled path only): drop what cannot reach a part's threshold
    (:class:`~afford_sim.descriptors.multi_detection.MultiDetectionConfig`); the detections are
    the same, the scores below the thresholds lower bounds.
    """
    import numpy as np

    from afford_sim.descriptors.detection import DetectionResult
    from afford_sim.descriptors.multi_detection import MultiDetectionConfig

    if not parts:
        raise InputFileError("parts: expected at least one descriptor, found none")
    prune = prune and method in ("compiled", "field")
    configs = [MultiDetectionConfig(method=method, threshold=p.threshold, prune=prune)
               for p in parts]  # fmt: skip
    grid = None  # one grid for every part: building it per part cost the default demo 0.44 s
    field = None  # and one field: a node filled for one part serves the others
    if method in ("compiled", "field"):  # the parts' configs differ in their thresholds only
        from afford_sim.descriptors.multi_detection import scene_grid

        grid = scene_grid(prepared.index, configs[0])
    if method == "field" and gpu is None and grid is not None:
        from afford_sim.descriptors.multi_field import field_for

        field = field_for(grid, [p.descriptor for p in parts], configs[0].field_levels)
    results = [detect(prepared, p.descriptor, c, progress=progress, gpu=gpu, grid=grid,
                      field=field)
               for p, c in zip(parts, configs, strict=True)]  # fmt: skip
    detections = sorted((d for r in results for d in r.detections), key=lambda d: -d.score)
    stats: dict[str, float] = {}
    for r in results:
        for k, v in r.stats.items():
            if k.endswith("_s") or k.startswith(("n_rejected", "n_skipped")) or k == "n_detections":
                stats[k] = stats.get(k, 0.0) + v
            else:
                stats.setdefault(k, v)
    elapsed = stats.get("score_time_s", 0.0)
    n = len(results[0].test_points)
    stats["test_points_per_s"] = n / elapsed if elapsed > 0 else float("inf")
    scores = np.concatenate([r.scores for r in results], axis=1)
    return DetectionResult(test_points=results[0].test_points, scores=scores,
                           detections=detections, stats=stats)  # fmt: skip


def choose_checks(
    detections: Sequence[Detection], per_affordance: int, max_checks: int
) -> list[int]:
    """Return the detections to check (indices): the best ``per_affordance`` of each checkable pair.

    ``detections`` are sorted by descending score (as the detectors return them); a pair is
    an (affordance, object) such as Place-bowl.
    """
    taken: dict[str, int] = {}
    chosen: list[int] = []
    for i, d in enumerate(detections):
        if not kind_of(d.affordance).checkable:
            continue
        key = f"{d.affordance}-{d.object_name}"
        if taken.get(key, 0) >= per_affordance:
            continue
        taken[key] = taken.get(key, 0) + 1
        chosen.append(i)
        if len(chosen) >= max_checks:
            break
    return chosen
