"""Batch detection (``afford-sim batch``): the pipeline over many scenes, one unit per chunk.

A batch is one :mod:`afford_sim.jobs` job. Each scene (a scan or mesh file, or a folder written by
``afford-sim scene generate``) is a group; its test points are drawn once, from the seed and the
scene's content hash only, and split into chunks of ``chunk`` points, one unit each:

- **prepare** (once per scene and worker): :func:`~afford_sim.pipeline.scene.load_scene` and
  :func:`~afford_sim.pipeline.detect.prepare`;
- **work** (per chunk): :func:`~afford_sim.pipeline.detect.detect` on the chunk's test points and,
  with ``validate``, :func:`~afford_sim.pipeline.verify.verify` of the chunk's best detection of
  each checkable affordance (at most ``max_checks``); the result is the chunk's detections JSON
  (the ``detect`` schema plus each detection's ``point_index``) and its verdicts JSON;
- **merge** (driver, at the end): per scene, all chunks' detections sorted by (descending score,
  test point, affordance, object, orientation), a total order, and verdict indices remapped
  onto it: ``<out>/<scene>.detections.json`` (and ``.verdicts.json``), plus ``<out>/index.json``.

A unit's key hashes the scene's content, the descriptor's content, every parameter, the seed and
the chunk, so the merged files are bit-identical whatever the runner, the number of workers or
how often the run was interrupted and resumed.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim._version import __version__
from afford_sim.errors import InputFileError
from afford_sim.io import files_sha256

__all__ = [
    "BatchScene",
    "BatchSettings",
    "batch_units",
    "find_scenes",
    "load_descriptor",
    "merge_scene",
    "prepare_scene",
    "work_chunk",
]

SCENE_FILE_SUFFIXES = (".ply", ".pcd", ".obj", ".stl", ".npz")
"""Scene files a folder argument contributes (non-recursive)."""


@dataclass(frozen=True)
class BatchSettings:
    """Parameters of a batch run; every field enters each unit's content key."""

    n_points: int = 800
    chunk: int = 200
    seed: int = 0
    validate: bool = False
    engine: str = "mujoco"
    max_checks: int = 24
    up: str | tuple[float, float, float] | None = None
    """Up of the scene files: ``None`` (z up), a vector in file coordinates, or ``"auto"``."""
    voxel_m: float | None = None
    """Thinning voxel of point clouds, m (``None``: the reader's default; 0: keep every point)."""
    allow_huge: bool = False
    dense_points: int = 2_000_000
    """Surface samples of a mesh scene for nearest-neighbour searches."""


@dataclass(frozen=True)
class BatchScene:
    """One scene of a batch: a file, or a generated scene folder (``annotations.json``)."""

    path: Path
    sha256: str
    generated: bool

    @property
    def name(self) -> str:
        """Output file stem: the file or folder name."""
        return self.path.name if self.generated else self.path.stem


def find_scenes(args: Sequence[str | Path]) -> list[BatchScene]:
    """Expand scene arguments: files, generated scene folders, folders of scene files.

    Raises
    ------
    InputFileError
        A missing path, a folder without scenes, or two scenes of the same name.
    """
    found: list[BatchScene] = []
    for raw in args:
        p = Path(raw)
        if (p / "annotations.json").is_file() and (p / "scene.ply").is_file():
            found.append(BatchScene(p, files_sha256([p / n for n in _GENERATED_FILES]), True))
        elif p.is_dir():
            files = sorted(f for f in p.iterdir() if f.suffix.lower() in SCENE_FILE_SUFFIXES)
            if not files:
                raise InputFileError(
                    f"{p}: a folder without scene files ({', '.join(SCENE_FILE_SUFFIXES)}) or "
                    "generated scene (annotations.json + scene.ply); pass scans, meshes or "
                    "folders written by `afford-sim scene generate`",
                    path=str(p),
                )
            found.extend(BatchScene(f, files_sha256([f]), False) for f in files)
        elif p.is_file():
            found.append(BatchScene(p, files_sha256([p]), False))
        else:
            raise InputFileError(f"{p}: no such file or folder; check the path", path=str(p))
    names = [s.name for s in found]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputFileError(
            f"scenes named {', '.join(twice)} appear twice (outputs are named by scene); "
            "rename them or run them in separate batches"
        )
    return found


_GENERATED_FILES = ("scene.ply", "scene.xml", "annotations.json")


def load_descriptor(path: str | Path) -> tuple[Any, str]:
    """Read the batch's descriptor and hash its content.

    ``path`` is an agglomerated descriptor file (``afford-sim agglomerate``) or a folder of
    single-iT descriptors (agglomerated at 1 cm, joint grid, as the demo does).
    """
    from afford_sim.io.project.agglomerated import descriptor_kind, read_agglomerated
    from afford_sim.pipeline.detect import library_descriptor

    p = Path(path)
    if p.is_dir():
        files = sorted(p.glob("*.npz"))
        return library_descriptor(p), files_sha256(files) + ":library-1cm-joint"
    if not p.is_file():
        raise InputFileError(
            f"{p}: no such descriptor; pass an agglomerated .npz or a library folder",
            path=str(p),
        )
    if descriptor_kind(p) != "agglomerated":
        raise InputFileError(
            f"{p}: a single-iT descriptor; batch runs take an agglomerated one: make it with "
            f"`afford-sim agglomerate {p.name} -o multi.npz`, or pass a folder of descriptors",
            path=str(p),
        )
    return read_agglomerated(p), files_sha256([p])


def batch_units(
    scenes: Sequence[BatchScene], descriptor_sha: str, settings: BatchSettings
) -> list[Any]:
    """Return the units of a batch: one per chunk of each scene's test points, in order."""
    from afford_sim.jobs import Unit, content_key

    units = []
    n_chunks = -(-settings.n_points // settings.chunk)
    for scene in scenes:
        group_params = {"path": str(scene.path), "sha256": scene.sha256,
                        "generated": scene.generated, **_scene_settings(settings)}  # fmt: skip
        for k in range(n_chunks):
            a, b = k * settings.chunk, min((k + 1) * settings.chunk, settings.n_points)
            params = {**group_params, "chunk": [a, b]}
            key = content_key({"scene": scene.sha256, "descriptor": descriptor_sha,
                               "settings": asdict(settings), "chunk": [a, b],
                               "afford_sim": __version__})  # fmt: skip
            units.append(Unit(key, f"{scene.name} points {a}-{b - 1}", params,
                              group=scene.sha256, group_params=group_params))  # fmt: skip
    return units


def _scene_settings(settings: BatchSettings) -> dict[str, Any]:
    return {"n_points": settings.n_points, "seed": settings.seed, "up": settings.up,
            "voxel_m": settings.voxel_m, "validate": settings.validate,
            "engine": settings.engine, "max_checks": settings.max_checks,
            "dense_points": settings.dense_points, "allow_huge": settings.allow_huge}  # fmt: skip


def _scene_rng(params: Mapping[str, Any]) -> np.random.Generator:
    """Return the scene's own stream: from the seed and content hash, not its list position."""
    return np.random.default_rng([int(params["seed"]), int(str(params["sha256"])[:15], 16)])


def prepare_scene(params: Mapping[str, Any], shared: Any) -> Any:
    """Load and index one scene (``prepare_group`` of a batch)."""
    from afford_sim.pipeline.detect import prepare
    from afford_sim.pipeline.scene import load_scene_file

    path = Path(str(params["path"]))
    rng = _scene_rng(params)
    if params["generated"]:
        scene = load_scene_file(path / "scene.ply", rng, int(params["n_points"]),
                                dense_points=int(params["dense_points"]))  # fmt: skip
        _use_generated_physics(scene, path)
    else:
        options = _scene_options(params)
        scene = load_scene_file(path, rng, int(params["n_points"]), options=options,
                                dense_points=int(params["dense_points"]))  # fmt: skip
    return _Prepared(prepare(scene))


def _scene_options(params: Mapping[str, Any]) -> Any:
    from afford_sim.io.scene_frame import SceneOptions

    up = params.get("up")
    axis: Any = up if up is None or up == "auto" else (float(up[0]), float(up[1]), float(up[2]))
    options = SceneOptions(up=axis, allow_huge=bool(params.get("allow_huge", False)))
    voxel = params.get("voxel_m")
    if voxel is not None:
        options = replace(options, voxel_m=float(voxel) or None)
    return options


def _use_generated_physics(scene: Any, folder: Path) -> None:
    """Collide a generated room as its exact convex pieces, its tap outlets the sources."""
    from afford_sim.validation.scene_input import pieces_from_mjcf, tap_outlets

    scene.pieces = lambda: pieces_from_mjcf(folder / "scene.xml")
    scene.scan = False
    scene.concave = None
    scene.sources_world = tap_outlets(folder)


class _Prepared:
    """A prepared scene and, built on first use, its collision scene."""

    def __init__(self, prepared: Any) -> None:
        self.prepared = prepared
        self._collision: Any = None

    def collision(self) -> Any:
        if self._collision is None:
            self._collision = self.prepared.scene.collision()
        return self._collision


def work_chunk(params: Mapping[str, Any], shared: Any, group: Any) -> dict[str, bytes]:
    """Detect (and verify) one chunk of a scene's test points; return its two JSON files."""
    from afford_sim.pipeline.detect import choose_checks, detect

    prepared = group.prepared
    scene = prepared.scene
    a, b = (int(x) for x in params["chunk"])
    b = min(b, len(scene.test_points))
    entries: list[dict[str, Any]] = []
    verdicts: list[dict[str, Any]] = []
    if a < b:
        result = detect(prepared, shared, points=slice(a, b))
        points = scene.test_points[a:b]
        shown = (result.detections if scene.frame is None
                 else scene.frame.detections_to_file(result.detections))  # fmt: skip
        entries = [{**s.to_dict(), "point_index": a + _point_index(points, d.point)}
                   for d, s in zip(result.detections, shown, strict=True)]  # fmt: skip
        if params["validate"]:
            verdicts = _verify(result.detections, group, params, choose_checks)
    files = {"detections.json": _json({"detections": entries})}
    if params["validate"]:
        files["verdicts.json"] = _json({"verdicts": verdicts})
    return files


def _point_index(points: np.ndarray, point: np.ndarray) -> int:
    hits = np.flatnonzero(np.all(points == np.asarray(point), axis=1))
    return int(hits[0])


def _verify(detections: list[Any], group: Any, params: Mapping[str, Any], choose: Any) -> list[Any]:
    from afford_sim.pipeline.verify import verify
    from afford_sim.resources import seeded_collision_cache
    from afford_sim.validation.engine import make_engine

    chosen = choose(detections, 1, int(params["max_checks"]))
    if not chosen:
        return []
    engine = make_engine(str(params["engine"]), cache_dir=seeded_collision_cache())
    found = verify([detections[i] for i in chosen], group.collision(), engine)
    return [{**v.to_dict(), "index": i} for v, i in zip(found, chosen, strict=True)]


def _json(doc: Mapping[str, Any]) -> bytes:
    return (json.dumps(doc, indent=1, allow_nan=False, sort_keys=False) + "\n").encode("utf-8")


def _order(e: Mapping[str, Any]) -> tuple[float, int, str, str, int]:
    return (-float(e["score"]), int(e["point_index"]), str(e["affordance"]), str(e["object"]),
            int(e["orientation"]))  # fmt: skip


def merge_scene(
    chunks: Sequence[tuple[Mapping[str, Any], Mapping[str, Any] | None]],
) -> tuple[list[dict[str, Any]], list[dict[str, Any]] | None]:
    """Merge one scene's chunk results into its detections (total order) and verdicts.

    Parameters
    ----------
    chunks : sequence of (detections doc, verdicts doc or None)
        The chunks' parsed JSON files, in chunk order.

    Returns
    -------
    detections : list of dict
        Sorted by descending score, then test point, affordance, object, orientation.
    verdicts : list of dict or None
        Each ``index`` pointing into ``detections``; ``None`` without validation.
    """
    tagged: list[tuple[dict[str, Any], int, int]] = []
    for c, (dets, _) in enumerate(chunks):
        tagged.extend((dict(e), c, i) for i, e in enumerate(dets["detections"]))
    tagged.sort(key=lambda t: _order(t[0]))
    where = {(c, i): n for n, (_, c, i) in enumerate(tagged)}
    detections = [e for e, _, _ in tagged]
    if all(v is None for _, v in chunks):
        return detections, None
    verdicts = []
    for c, (_, v) in enumerate(chunks):
        for entry in (v or {"verdicts": []})["verdicts"]:
            verdicts.append({**entry, "index": where[(c, int(entry["index"]))]})
    verdicts.sort(key=lambda e: e["index"])
    return detections, verdicts
