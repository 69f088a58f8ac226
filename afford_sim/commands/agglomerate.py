"""``afford-sim agglomerate``: many single-affordance iTs into one multi-affordance descriptor.

Reads single iT files (named, or every single iT ``*.npz`` of a library folder, in name order),
agglomerates them (:func:`afford_sim.descriptors.agglomeration.agglomerate`), prints the keypoint
reduction and writes the agglomerated ``.npz`` (:mod:`afford_sim.io.project.agglomerated`).
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path
from typing import Any

from afford_sim.commands._output import check_output_file, positive_float
from afford_sim.errors import ConfigError, InputFileError

__all__ = ["register", "run"]

log = logging.getLogger(__name__)


def register(subparsers: Any) -> None:
    """Add the ``agglomerate`` subcommand to the CLI's subparsers."""
    from afford_sim.descriptors.agglomeration import CENTROID_RULES, LAYOUTS, VARIANTS
    from afford_sim.descriptors.keypoints import SAMPLERS

    p = subparsers.add_parser(
        "agglomerate",
        help="agglomerate single-affordance descriptors into one multi-affordance descriptor",
        description="Cluster the keypoints of many interaction tensors on a grid (Algorithm 1 "
        "of the paper) into one descriptor that scores every affordance in one pass. Give "
        "the descriptor files, or --library DIR for every single iT .npz in DIR.",
    )
    p.add_argument("descriptors", nargs="*", metavar="D.npz", help="single iT descriptor files")
    p.add_argument("--library", metavar="DIR", help="use every single iT *.npz in DIR, by name")
    p.add_argument(
        "--cell",
        type=positive_float,
        default=0.01,
        metavar="M",
        help="grid cell size, m (default 0.01, the authors' code; the paper's best is 0.005)",
    )
    p.add_argument(
        "--centroid",
        choices=CENTROID_RULES,
        default="all",
        help="cell centroid: mean of all members (default, the code) or of the kept entries",
    )
    p.add_argument(
        "--variant",
        choices=VARIANTS,
        default="agglomerated",
        help="one entry per affordance per cell (default) or every member (iT-All)",
    )
    p.add_argument(
        "--sampler",
        choices=SAMPLERS,
        default="weighted",
        help="keypoint set of each iT (default weighted, as the authors' agglomeration)",
    )
    p.add_argument(
        "--layout",
        choices=LAYOUTS,
        default="blocks",
        help="blocks (default): orientation 0 gridded and rotated into 8 blocks, the published "
        "layout; joint: all 8 orientations in one grid as agglo_clean.m (about half the cells, "
        "so faster detection; not exportable with export-legacy)",
    )
    p.add_argument("-o", "--output", required=True, metavar="MULTI.npz", help="output file")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.set_defaults(func=run)


def _library_files(folder: str, output: Path) -> list[Path]:
    """Single iT files of a library folder, sorted by name (the output and multis skipped)."""
    from afford_sim.io.project.agglomerated import AGGLOMERATED_KIND, descriptor_kind

    d = Path(folder)
    if not d.is_dir():
        raise InputFileError(
            f"{d}: library folder not found (looked for {d.absolute()}); build it with "
            "`afford-sim build-descriptors` or pass descriptor files",
            path=str(d),
        )
    files = []
    for path in sorted(d.glob("*.npz")):
        if output.exists() and path.resolve() == output.resolve():
            continue
        if descriptor_kind(path) == AGGLOMERATED_KIND:
            log.warning("%s: skipping an agglomerated descriptor in the library", path)
            continue
        files.append(path)
    if not files:
        raise InputFileError(
            f"{d}: no single iT descriptors (*.npz) there; build them with "
            "`afford-sim build-descriptors` or `afford-sim train`",
            path=str(d),
        )
    return files


def _reduction_text(meta: dict[str, Any], per_descriptor: set[int]) -> str:
    n_in, n_cells = int(meta["n_keypoints_in"]), int(meta["n_cells"])
    n_aff = int(meta["n_affordances"])
    if len(per_descriptor) == 1:
        source = f"{n_aff} x {next(iter(per_descriptor))} = {n_in:,} keypoints"
    else:
        source = f"{n_in:,} keypoints of {n_aff} descriptors"
    return f"{source} -> {n_cells:,} cells ({float(meta['reduction']):.1f}x)"


def run(args: argparse.Namespace) -> int:
    """Run ``afford-sim agglomerate``; return the exit code."""
    from afford_sim._version import __version__
    from afford_sim.descriptors.agglomeration import AgglomerationConfig, agglomerate
    from afford_sim.io import file_sha256
    from afford_sim.io.project.agglomerated import (
        AGGLOMERATED_KIND,
        descriptor_kind,
        write_agglomerated,
    )
    from afford_sim.io.project.tensor import read_tensor

    if bool(args.descriptors) == bool(args.library):
        raise ConfigError(
            "give the single iT files to agglomerate (D1.npz D2.npz ...) or --library DIR, "
            "one of the two"
        )
    output = check_output_file(args.output, ".npz", args.force)
    config = AgglomerationConfig(
        cell_m=args.cell, centroid=args.centroid, variant=args.variant, sampler=args.sampler,
        layout=args.layout,
    )  # fmt: skip
    if args.library:
        files = _library_files(args.library, output)
    else:
        files = [Path(f) for f in args.descriptors]
        for f in files:
            if descriptor_kind(f) == AGGLOMERATED_KIND:
                raise ConfigError(
                    f"{f}: is an agglomerated descriptor; pass single iT files (from "
                    "`afford-sim train` or `afford-sim build-descriptors`)"
                )
    tensors = [read_tensor(f) for f in files]
    seen: dict[tuple[str, str], Path] = {}
    for f, t in zip(files, tensors, strict=True):
        key = (t.affordance, t.object_name)
        if key in seen:
            raise ConfigError(
                f"{f}: {t.affordance}-{t.object_name} is also in {seen[key]}; give each "
                "affordance-object pair once"
            )
        seen[key] = f
    t0 = time.perf_counter()
    desc = agglomerate(tensors, config)
    elapsed = time.perf_counter() - t0
    desc.meta.update(
        {
            "afford_sim_version": __version__,
            "sources": [{"path": str(f), "sha256": file_sha256(f)} for f in files],
            "agglomerate_time_s": elapsed,
        }
    )
    per = {len(t.keypoints[config.sampler].weights) * t.n_orientations for t in tensors}
    print(_reduction_text(desc.meta, per))
    write_agglomerated(output, desc)
    print(
        f"wrote {output}: {desc.n_affordances} affordances, {len(desc.counts):,} cells, "
        f"{len(desc.weights):,} entries (cell {config.cell_m:g} m, centroid {config.centroid}, "
        f"variant {config.variant}, layout {config.layout}) in {elapsed:.1f} s"
    )
    return 0
