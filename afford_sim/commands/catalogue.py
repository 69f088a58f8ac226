"""``afford-sim catalogue``: list the affordance catalogue's example interactions."""

from __future__ import annotations

import argparse
import json
from typing import Any

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``catalogue`` subcommand to the CLI's subparsers."""
    p = subparsers.add_parser(
        "catalogue",
        help="list the affordance catalogue (example interactions to train)",
        description="List the example interactions of the affordance catalogue "
        "(descriptors/catalogue.toml): affordance, query object, scene object and placement. "
        "Every entry is validated, placements included.",
    )
    p.add_argument(
        "--catalogue",
        metavar="FILE.toml",
        help="catalogue file (default: the shipped descriptors/catalogue.toml)",
    )
    p.add_argument("--json", action="store_true", help="print the entries as JSON")
    p.set_defaults(func=run)


def _placement_text(entry: Any) -> str:
    pl = entry.placement
    if pl.kind == "anchor":
        return f"anchor {pl.anchor} +{pl.lift_m * 1000:g} mm"
    return f"pose at {pl.anchor}"


def run(args: argparse.Namespace) -> int:
    """List the catalogue; return the exit code."""
    from afford_sim.io.project.catalogue import default_catalogue_path, read_catalogue

    path = args.catalogue if args.catalogue is not None else default_catalogue_path()
    catalogue = read_catalogue(path)
    if args.json:
        doc = {"catalogue": str(path), "entries": [e.to_dict() for e in catalogue]}
        print(json.dumps(doc, indent=2))
        return 0
    rows = [
        (e.name, e.affordance, e.object_name, e.scene, e.placement.kind, _placement_text(e))
        for e in catalogue
    ]
    head = ("name", "affordance", "object", "scene", "kind", "placement")
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    for row in [head, *rows]:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip())
    counts: dict[str, int] = {}
    for e in catalogue:
        counts[e.affordance] = counts.get(e.affordance, 0) + 1
    summary = ", ".join(f"{n} {a}" for a, n in counts.items())
    print(f"{len(catalogue)} entries ({summary}) in {path}")
    return 0
