"""``afford-sim saliency``: the deep-saliency pipeline (it-method.md §5), three subcommands.

- ``dataset``: score test points of scanned scenes with the library (the ground truth of §5.1:
  single iTs, or an agglomerated 0.5 cm descriptor for speed), label them and cut the
  multi-label crops (:mod:`afford_sim.saliency.dataset`); writes ``DATA.npz``.
- ``train``: train m-PointNet++ on CPU (:mod:`afford_sim.saliency.training`) with a tqdm bar, a
  checkpoint after every epoch (``--resume`` continues an interrupted run), per-affordance
  precision/recall on the held-out split; writes ``MODEL.pt``.
- ``descriptor``: critical points, votes on the training split, the saliency descriptor
  (:mod:`afford_sim.saliency.descriptor`); writes an agglomerated ``.npz`` that ``afford-sim
  detect`` reads (use ``--threshold 0.5``, this kind's threshold).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.commands._output import check_output_file, positive_float, positive_int
from afford_sim.errors import ConfigError, InputFileError

__all__ = ["register"]

log = logging.getLogger(__name__)

LABELLERS = ("agglomerated", "single", "truth")
"""Ground truth of the data set: an agglomerated 0.5 cm descriptor (fast), every single iT (the
authors'), or the independent truth of generated rooms (annotations and exact solids)."""
ROOM_KINDS = ("kitchen", "living", "office")
"""Room kinds of ``--rooms mixed:A-B`` (cycled by seed, as the evaluation does)."""
ROOM_TEST_POINTS = {"uniform": 60, "support": 30, "hook": 16, "tap": 12, "seat": 12}
"""Shares of a generated room's test points per tag: the full evaluation's mix
(``validation/eval_detection_jobs.py``), scaled to ``--test-points``."""
NETWORKS = ("small", "paper")
"""Architectures: the reduced CPU network (shipped) or the one of §5.2."""


def register(subparsers: Any) -> None:
    """Add the ``saliency`` command group to the CLI's subparsers."""
    sp = subparsers.add_parser(
        "saliency", help="deep 3D saliency: data set, m-PointNet++ training, descriptor",
        description="The saliency method of the paper (it-method.md §5): build a multi-label "
        "data set from single-affordance predictions, train m-PointNet++ on CPU, and "
        "back-project its critical points into the iTs to get a saliency descriptor.",
    )  # fmt: skip
    sub = sp.add_subparsers(dest="saliency_command", required=True, metavar="STEP")
    d = sub.add_parser("dataset", help="build the multi-label data set from scanned scenes")
    src = d.add_mutually_exclusive_group(required=True)
    src.add_argument("--scenes", nargs="+", metavar="SCENE",
                     help="scene clouds (.ply/.pcd, e.g. from `afford-sim scene scan`), or "
                     "folders holding scan.ply")
    src.add_argument("--rooms", nargs="+", metavar="KIND:SEEDS",
                     help="generated rooms, made and scanned here as the evaluation does (8 views "
                     "and a view into each sink), e.g. kitchen:500 office:501-503 mixed:500-519 "
                     "(mixed cycles kitchen, living, office); test points mix uniform ones with "
                     "ones near supports, hooks, taps and seats; needed by --labeller truth")
    d.add_argument("--library", default=None, metavar="DIR",
                   help="single iT library (default: the shipped descriptors/library)")
    d.add_argument("--labeller", choices=LABELLERS, default="agglomerated",
                   help="ground truth: agglomerated 0.5 cm descriptor (default, ~10x faster), "
                   "every single iT (the authors'), or the rooms' independent truth "
                   "(annotations; with --rooms)")
    d.add_argument("--views", type=positive_int, default=8,
                   help="depth views per generated room (8, as the evaluation)")
    d.add_argument("--test-points", type=positive_int, default=200, metavar="N",
                   help="test points per scene (default 200)")
    d.add_argument("--points", type=positive_int, default=2048, help="points per crop (2048)")
    d.add_argument("--per-affordance", type=positive_int, default=512, metavar="K",
                   help="examples per affordance and scene (512)")
    d.add_argument("--seed", type=int, default=0, help="seed of test points and crops (0)")
    d.add_argument("-o", "--output", required=True, metavar="DATA.npz")
    d.add_argument("--force", action="store_true", help="overwrite an existing output file")
    d.set_defaults(func=_cmd_dataset)

    t = sub.add_parser("train", help="train m-PointNet++ on a data set (CPU)")
    t.add_argument("data", metavar="DATA.npz")
    t.add_argument("-o", "--output", required=True, metavar="MODEL.pt")
    t.add_argument("--network", choices=NETWORKS, default="small",
                   help="small (default, CPU-sized) or paper (§5.2: 512/128 centres, 1024 pts)")
    t.add_argument("--epochs", type=positive_int, default=10)
    t.add_argument("--batch-size", type=positive_int, default=16)
    t.add_argument("--lr", type=positive_float, default=1e-3, help="Adam step (1e-3)")
    t.add_argument("--weight-decay", type=float, default=0.01, help="L2 lambda (0.01)")
    t.add_argument("--test-fraction", type=positive_float, default=0.2,
                   help="held-out fraction (0.2)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--balance", action="store_true",
                   help="weigh each label's positives by its negative/positive ratio (clipped to "
                   "1-100) in the loss: rare labels get predicted on small data sets (off: the "
                   "paper's plain loss)")
    t.add_argument("--threads", type=positive_int, default=1,
                   help="torch CPU threads (default 1: on a shared machine more is slower)")
    t.add_argument("--checkpoint", metavar="CKPT.pt",
                   help="checkpoint written after every epoch (default MODEL.pt with .ckpt.pt)")
    t.add_argument("--resume", action="store_true",
                   help="continue from the checkpoint of an interrupted run")
    t.add_argument("--allow-missing", action="store_true",
                   help="train although some affordances have no training example")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.add_argument("--force", action="store_true", help="overwrite an existing output file")
    t.set_defaults(func=_cmd_train)

    s = sub.add_parser("descriptor", help="back-project critical points: saliency descriptor")
    s.add_argument("--model", required=True, metavar="MODEL.pt")
    s.add_argument("--data", metavar="DATA.npz",
                   help="data set whose training split votes (default: the model's)")
    s.add_argument("--library", default=None, metavar="DIR",
                   help="single iT library (default: the shipped descriptors/library)")
    s.add_argument("--cell", type=positive_float, default=0.01, metavar="M",
                   help="grid spacing, m (0.01)")
    s.add_argument("--threads", type=positive_int, default=1, help="torch CPU threads (1)")
    s.add_argument("-o", "--output", required=True, metavar="SALIENCY.npz")
    s.add_argument("--force", action="store_true", help="overwrite an existing output file")
    s.set_defaults(func=_cmd_descriptor)


def _library(folder: str | None) -> tuple[list[Path], list[Any]]:
    from afford_sim.io.project.agglomerated import SINGLE_KIND, descriptor_kind
    from afford_sim.io.project.tensor import read_tensor
    from afford_sim.resources import library_dir

    d = library_dir() if folder is None else Path(folder)
    if not d.is_dir():
        raise InputFileError(f"{d}: library folder not found; build it with "
                             "`afford-sim build-descriptors`", path=str(d))  # fmt: skip
    files = [p for p in sorted(d.glob("*.npz")) if descriptor_kind(p) == SINGLE_KIND]
    if not files:
        raise InputFileError(f"{d}: no single iT descriptors (*.npz) there", path=str(d))
    return files, [read_tensor(p) for p in files]


def _scene_points(path: str) -> np.ndarray:
    from afford_sim.geometry.mesh import TriangleMesh
    from afford_sim.io import read_geometry

    p = Path(path)
    if p.is_dir():
        p = p / "scan.ply"
    geometry = read_geometry(p)
    if isinstance(geometry, TriangleMesh):
        raise InputFileError(f"{p}: is a mesh; the data set is cut from scans: run "
                             "`afford-sim scene scan` first", path=str(p))  # fmt: skip
    return np.asarray(geometry.points, dtype=np.float64)


def _parse_rooms(specs: list[str]) -> list[tuple[str, int]]:
    """``KIND:SEED`` or ``KIND:FIRST-LAST`` (``mixed`` cycles the kinds) to (kind, seed) pairs."""
    rooms: list[tuple[str, int]] = []
    for spec in specs:
        kind, sep, seeds = spec.partition(":")
        lo, _, hi = seeds.partition("-")
        try:
            first, last = int(lo), int(hi) if hi else int(lo)
        except ValueError:
            first, last = 0, -1
        if not sep or kind not in (*ROOM_KINDS, "mixed") or first < 0 or last < first:
            raise ConfigError(
                f"--rooms {spec!r}: expected KIND:SEED or KIND:FIRST-LAST with KIND one of "
                f"{', '.join((*ROOM_KINDS, 'mixed'))} and seeds >= 0, e.g. mixed:500-519"
            )
        for seed in range(first, last + 1):
            rooms.append((ROOM_KINDS[seed % len(ROOM_KINDS)] if kind == "mixed" else kind, seed))
    return rooms


def _room_counts(n: int) -> dict[str, int]:
    """``ROOM_TEST_POINTS`` scaled to ``n`` test points (the remainder goes to uniform)."""
    total = sum(ROOM_TEST_POINTS.values())
    counts = {k: int(n * v // total) for k, v in ROOM_TEST_POINTS.items()}
    counts["uniform"] += n - sum(counts.values())
    return counts


def _room_detectors(files: list[Path], tensors: list[Any]) -> Any:
    """Return the library's affordances with their footprints (what the truth labels need)."""
    from afford_sim.evaluation import DetectorSet, footprint_from_entry
    from afford_sim.io.project.catalogue import default_catalogue_path, read_catalogue

    entries = {e.name: e for e in read_catalogue(default_catalogue_path()).entries}
    missing = [f.stem for f in files if f.stem not in entries]
    if missing:
        raise ConfigError(
            f"--labeller truth: {', '.join(missing[:5])} not in the catalogue "
            f"({default_catalogue_path()}); the truth needs each affordance's catalogue entry "
            "(its query object and pose)"
        )
    names = [f.stem for f in files]
    return DetectorSet(names, tensors, [footprint_from_entry(entries[n]) for n in names], {}, [])


def _cmd_dataset(args: argparse.Namespace) -> int:
    from afford_sim._version import __version__
    from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
    from afford_sim.descriptors.detection import DetectionConfig, score_test_points
    from afford_sim.descriptors.multi_detection import MultiDetectionConfig, score_multi
    from afford_sim.geometry.neighbours import SceneIndex
    from afford_sim.io import file_sha256
    from afford_sim.io.project.saliency import write_dataset
    from afford_sim.saliency.dataset import (
        DatasetConfig,
        build_examples,
        concatenate_datasets,
        label_predictions,
        label_truth,
    )

    if args.labeller == "truth" and not args.rooms:
        raise ConfigError("--labeller truth: needs --rooms (the truth comes from a generated "
                          "room's annotations; scans from elsewhere have none)")  # fmt: skip
    output = check_output_file(args.output, ".npz", args.force)
    rooms = _parse_rooms(args.rooms) if args.rooms else []
    files, tensors = _library(args.library)
    names = [(t.affordance, t.object_name) for t in tensors]
    radius = max(t.crop_radius_m for t in tensors)
    config = DatasetConfig(n_points=args.points, crop_radius_m=radius,
                           max_per_affordance=args.per_affordance)  # fmt: skip
    multi = agglomerate(tensors, AgglomerationConfig(cell_m=0.005)) \
        if args.labeller == "agglomerated" else None  # fmt: skip
    detectors = _room_detectors(files, tensors) if rooms else None
    sources: list[Any] = list(rooms) if rooms else list(args.scenes)
    parts, scenes = [], []
    t0 = time.perf_counter()
    for k, source in enumerate(sources):
        rng = np.random.default_rng([args.seed, k])
        t1 = time.perf_counter()
        truth = None
        if rooms:
            from afford_sim.evaluation.scenes import room_scene

            kind, seed = source
            assert detectors is not None
            room = room_scene(kind, seed, "train", args.views, _room_counts(args.test_points),
                              detectors, rng)  # fmt: skip
            cloud, tp = room.cloud, room.test_points
            truth = np.stack([room.orientation_labels[n] for n in detectors.names], axis=1)
            label = f"{kind}:{seed}"
            scenes.append({"room": kind, "seed": seed, "views": args.views})
        else:
            cloud = _scene_points(source)
            tp = cloud[rng.choice(len(cloud), size=min(args.test_points, len(cloud)),
                                  replace=False)]  # fmt: skip
            label = str(source)
            p = Path(source)
            p = p / "scan.ply" if p.is_dir() else p
            scenes.append({"path": str(p), "sha256": file_sha256(p)})
        t2 = time.perf_counter()
        floor_z = float(cloud[:, 2].min())
        if args.labeller == "truth":
            assert truth is not None
            labels = label_truth(truth, tp, floor_z, config)
        elif args.labeller == "single":
            index = SceneIndex(cloud)
            cfg = DetectionConfig(sampler="weighted")
            scores = np.stack([score_test_points(index, tp, t, cfg) for t in tensors], axis=1)
            labels = label_predictions(scores, tp, floor_z, config)
        else:
            assert multi is not None
            scores = score_multi(SceneIndex(cloud), tp, multi,
                                 MultiDetectionConfig(method="compiled"))  # fmt: skip
            labels = label_predictions(scores, tp, floor_z, config)
        part = build_examples(cloud, tp, labels, names, config, rng, scene_id=k)
        print(f"{label}: {len(part)} examples from {len(tp)} test points (scene {t2 - t1:.1f} s, "
              f"labels {time.perf_counter() - t2:.1f} s)", file=sys.stderr)  # fmt: skip
        parts.append(part)
    meta = {"afford_sim_version": __version__, "scenes": scenes, "seed": args.seed,
            "labeller": args.labeller, "test_points_per_scene": args.test_points,
            "library": [f.name for f in files], "config": vars(config) | {},
            "units": "m"}  # fmt: skip
    if rooms:
        meta["room_test_points"] = _room_counts(args.test_points)
    data = concatenate_datasets(parts, meta)
    write_dataset(output, data)
    per = data.examples_per_label()
    print(f"wrote {output}: {len(data)} examples x {data.points.shape[1]} points, "
          f"{int((per[:-1] > 0).sum())}/{len(names)} affordances with examples, "
          f"{int(per[-1])} background ({time.perf_counter() - t0:.1f} s)")
    return 0


def _network_config(name: str, n_outputs: int) -> Any:
    from dataclasses import replace

    from afford_sim.saliency.network import PAPER_NETWORK, SMALL_NETWORK

    return replace(SMALL_NETWORK if name == "small" else PAPER_NETWORK, n_outputs=n_outputs)


def _cmd_train(args: argparse.Namespace) -> int:
    from afford_sim.io.project.saliency import read_dataset, read_model_file, write_model_file
    from afford_sim.saliency._torch import require_torch
    from afford_sim.saliency.dataset import split_mask
    from afford_sim.saliency.training import TrainConfig, check_covers, train_network

    torch = require_torch()
    torch.set_num_threads(args.threads)
    output = check_output_file(args.output, ".pt", args.force)
    ckpt = Path(args.checkpoint) if args.checkpoint else output.with_suffix(".ckpt.pt")
    data = read_dataset(args.data)
    config = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, learning_rate=args.lr,
                         weight_decay=args.weight_decay, test_fraction=args.test_fraction,
                         seed=args.seed, balance=args.balance)  # fmt: skip
    test = split_mask(len(data), config.test_fraction, np.random.default_rng(config.seed))
    missing = check_covers(data, ~test, "training")
    if missing and not args.allow_missing:
        raise ConfigError(
            f"{args.data}: {len(missing)} affordances have no training example "
            f"({', '.join(missing[:8])}{', ...' if len(missing) > 8 else ''}); add scenes or "
            "test points to `afford-sim saliency dataset`, or pass --allow-missing"
        )
    net_cfg = _network_config(args.network, data.labels.shape[1])
    resume = None
    if args.resume:
        if not ckpt.is_file():
            raise InputFileError(f"{ckpt}: no checkpoint to resume from; run without --resume",
                                 path=str(ckpt))  # fmt: skip
        _, resume = read_model_file(ckpt)
        if resume.get("train") != vars(config) or resume.get("network") != net_cfg.to_dict():
            raise ConfigError(f"{ckpt}: was written with other training options or another "
                              "network; resume with the same options, or drop --resume")
        print(f"resuming after epoch {int(resume['epoch']) + 1} of {config.epochs}",
              file=sys.stderr)
    n_train = int((~test).sum())
    bar: Any = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=n_train * config.epochs, initial=n_train * (
            0 if resume is None else int(resume["epoch"]) + 1), desc="train", unit="ex",
            file=sys.stderr, dynamic_ncols=True)  # fmt: skip
    t0 = time.perf_counter()
    try:
        _, payload = train_network(
            data, net_cfg, config, resume=resume,
            checkpoint=lambda p: write_model_file(ckpt, p),
            progress=None if bar is None else bar.update,
        )  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - t0
    payload["data"] = {"path": str(args.data), "n_examples": len(data)}
    payload["train_time_s"] = elapsed
    payload["torch_threads"] = args.threads
    write_model_file(output, payload)
    ho = payload["held_out"]
    lines = [f"{n}: precision {_fmt(p)} recall {_fmt(r)} (support {s})"
             for n, p, r, s in zip(ho["labels"], ho["precision"], ho["recall"], ho["support"],
                                   strict=True) if s]  # fmt: skip
    print("\n".join(lines))
    print(f"wrote {output}: {config.epochs} epochs in {elapsed:.1f} s; held-out "
          f"({ho['n_examples']} examples) micro precision {_fmt(ho['micro_precision'])}, "
          f"recall {_fmt(ho['micro_recall'])}")
    print(json.dumps({"train_time_s": elapsed, "micro_precision": ho["micro_precision"],
                      "micro_recall": ho["micro_recall"], "n_held_out": ho["n_examples"]}))
    return 0


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def _cmd_descriptor(args: argparse.Namespace) -> int:
    from afford_sim.io import file_sha256
    from afford_sim.io.project.agglomerated import write_agglomerated
    from afford_sim.io.project.saliency import read_dataset, read_model_file
    from afford_sim.saliency._torch import require_torch
    from afford_sim.saliency.descriptor import saliency_descriptor

    require_torch().set_num_threads(args.threads)
    output = check_output_file(args.output, ".npz", args.force)
    network, payload = read_model_file(args.model)
    data_path = args.data or payload.get("data", {}).get("path")
    if not data_path:
        raise ConfigError(f"{args.model}: records no data set; pass --data DATA.npz")
    data = read_dataset(data_path)
    _, tensors = _library(args.library)
    names = [list(n) for n in data.names]
    if payload.get("names") != names:
        raise ConfigError(f"{args.model}: was trained on other affordances than {data_path}; "
                          "use the data set it was trained on")
    test = np.zeros(len(data), dtype=bool)
    split = [i for i in payload.get("split_test", []) if 0 <= i < len(data)]
    test[split] = True
    t0 = time.perf_counter()
    desc = saliency_descriptor(
        network, data, tensors, cell_m=args.cell, vote_rows=np.flatnonzero(~test),
        meta={"model": {"path": str(args.model), "sha256": file_sha256(args.model)},
              "data": {"path": str(data_path), "sha256": file_sha256(data_path)},
              "vote_split": "train"},
    )  # fmt: skip
    write_agglomerated(output, desc)
    kept = desc.meta["kept_nodes_per_affordance"]
    print(f"wrote {output}: {desc.n_cells:,} cells per orientation, "
          f"{int(desc.meta['n_entries']) // desc.n_orientations:,} entries per orientation, "
          f"{sum(1 for k in kept if k)}/{len(kept)} affordances kept cells "
          f"({time.perf_counter() - t0:.1f} s); detect with --threshold 0.5")
    return 0
