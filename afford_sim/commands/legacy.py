"""``afford-sim import-legacy`` and ``export-legacy``: the authors' multi-affordance format.

``import-legacy DIR --id N -o D.npz`` reads ``DIR/NewN_Approx_descriptor_8*.pcd``,
``point_countN.dat`` and ``tmpN.csv`` (checking every consistency rule, see
:mod:`afford_sim.io.legacy.descriptor`) and writes an agglomerated ``.npz``; ``export-legacy D.npz
--id N -o
DIR`` writes those files (and our ``_poses.json`` sidecar) from an agglomerated ``.npz``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from afford_sim.commands._output import check_output_file, non_negative_int, positive_float
from afford_sim.errors import ConfigError, InputFileError

__all__ = ["register", "run_export", "run_import"]


def register(subparsers: Any) -> None:
    """Add the ``import-legacy`` and ``export-legacy`` subcommands to the CLI's subparsers."""
    from afford_sim.io.legacy.descriptor import AUTHORS_CROP_RADIUS_M

    im = subparsers.add_parser(
        "import-legacy",
        help="import a multi-affordance descriptor in the authors' format",
        description="Read the authors' published multi-affordance descriptor "
        "(NewN_Approx_descriptor_8*.pcd, point_countN.dat, tmpN.csv in DIR), check its "
        "consistency and write it as an agglomerated .npz for `afford-sim detect`.",
    )
    im.add_argument("folder", metavar="DIR", help="folder of the legacy files")
    im.add_argument(
        "--id",
        type=non_negative_int,
        required=True,
        metavar="N",
        help="descriptor id N of the file names (the authors publish 992)",
    )
    im.add_argument("-o", "--output", required=True, metavar="D.npz", help="output file")
    im.add_argument(
        "--crop-radius",
        type=positive_float,
        metavar="R",
        help="crop radius, m, for files without our _poses.json sidecar (default "
        f"{AUTHORS_CROP_RADIUS_M}, the authors' hard-coded value)",
    )
    im.add_argument("--force", action="store_true", help="overwrite an existing output file")
    im.set_defaults(func=run_import)

    ex = subparsers.add_parser(
        "export-legacy",
        help="export an agglomerated descriptor in the authors' format",
        description="Write an agglomerated .npz as the authors' multi-affordance descriptor "
        "files (ASCII PCD, point_countN.dat, tmpN.csv) plus our NewN_Approx_descriptor_8_"
        "poses.json sidecar with the poses and query diagonals the format lacks.",
    )
    ex.add_argument("descriptor", metavar="D.npz", help="agglomerated descriptor")
    ex.add_argument(
        "--id",
        type=non_negative_int,
        required=True,
        metavar="N",
        help="descriptor id N of the file names",
    )
    ex.add_argument(
        "-o", "--output", required=True, metavar="DIR", help="output folder (created if missing)"
    )
    ex.add_argument("--force", action="store_true", help="replace legacy files of this id")
    ex.set_defaults(func=run_export)


def run_import(args: argparse.Namespace) -> int:
    """Run ``afford-sim import-legacy``; return the exit code."""
    from afford_sim.io.legacy.descriptor import legacy_paths, read_legacy
    from afford_sim.io.project.agglomerated import write_agglomerated

    output = check_output_file(args.output, ".npz", args.force)
    desc = read_legacy(args.folder, args.id, crop_radius_m=args.crop_radius)
    write_agglomerated(output, desc)
    if legacy_paths(args.folder, args.id).sidecar.is_file():
        extra = "poses and query diagonals from the sidecar"
    else:
        extra = f"no sidecar: identity poses, crop radius {desc.crop_radius_m:g} m"
    print(
        f"wrote {output}: legacy descriptor {args.id} of {args.folder}, {desc.n_affordances} "
        f"affordances, {len(desc.counts):,} cells, {len(desc.weights):,} entries ({extra})"
    )
    return 0


def run_export(args: argparse.Namespace) -> int:
    """Run ``afford-sim export-legacy``; return the exit code."""
    from afford_sim.io.legacy.descriptor import write_legacy
    from afford_sim.io.project.agglomerated import (
        AGGLOMERATED_KIND,
        descriptor_kind,
        read_agglomerated,
    )

    if descriptor_kind(args.descriptor) != AGGLOMERATED_KIND:
        raise ConfigError(
            f"{args.descriptor}: is a single iT, the legacy format holds agglomerated "
            f"descriptors; run `afford-sim agglomerate {args.descriptor} -o multi.npz` first"
        )
    desc = read_agglomerated(args.descriptor)
    folder = Path(args.output)
    if folder.exists() and not folder.is_dir():
        raise InputFileError(f"{folder}: is a file; give a folder for the legacy files")
    folder.mkdir(parents=True, exist_ok=True)
    written = write_legacy(folder, args.id, desc, overwrite=args.force)
    print(
        f"wrote legacy descriptor {args.id} to {folder}/: {len(written)} files, "
        f"{desc.n_affordances} affordances, {len(desc.counts):,} cells, "
        f"{len(desc.weights):,} entries"
    )
    return 0
