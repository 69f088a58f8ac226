"""Are the training examples themselves physically valid? Every catalogue pose checked in MuJoCo.

A descriptor can only predict poses like its example's: an example that MuJoCo does not hold
(a hanging object that swings, a pan that slips off its hook) yields detections that fail the
physics check wherever they are found. This drops every Place/Hang/Fill example of
``descriptors/catalogue.toml`` at its own pose on its own scene object (CoACD pieces, without
CoACD's remeshing, which thickens thin hooks by millimetres, of
:func:`afford_sim.scenes.build_furniture`'s mesh, refined like the query object's until every
hull lies within 1 mm of its mesh; floor-less, so a falling object keeps falling) with the
default :class:`~afford_sim.validation.ValidationConfig` and reports the verdicts. A Fill
example's source is the tap outlet its entry names (``source``).

Usage::

    python validation/catalogue_physics.py [--only NAME ...]

Writes ``validation/results/catalogue_physics.json``, prints a table and ends with one JSON line.
"""

from __future__ import annotations

import argparse
import collections
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from afford_sim.descriptors.catalogue_placement import entry_pose, scene_source
from afford_sim.io.atomic import atomic_open
from afford_sim.io.project.catalogue import default_catalogue_path, read_catalogue
from afford_sim.kinds import kind_of
from afford_sim.scenes import build_furniture, build_object, object_spec
from afford_sim.validation import ValidationConfig, build_physics_scene, validate_pose_in
from afford_sim.validation.criteria import FillOpening
from afford_sim.validation.rigid_body import collision_pieces

_ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--out", type=Path, default=_ROOT / "validation" / "results")
    args = ap.parse_args()
    config = ValidationConfig()
    t_start = time.perf_counter()
    scenes: dict[str, dict[str, Any]] = {}
    rows = []
    for entry in read_catalogue(default_catalogue_path()).entries:
        if not kind_of(entry.affordance).checkable:
            continue
        if args.only and entry.name not in args.only:
            continue
        t0 = time.perf_counter()
        if entry.scene not in scenes:
            mesh, _ = build_furniture(entry.scene)
            # closed, built here: no remeshing; refined like the query objects (hooks and rails
            # within 1 mm of their meshes)
            parts = collision_pieces(mesh, config, preprocess="off")
            scenes[entry.scene] = {f"{entry.scene}/{k}": p for k, p in enumerate(parts)}
        T, _ = entry_pose(entry)
        physics = build_physics_scene(
            scenes[entry.scene], build_object(entry.object_name), config,
            density_kg_m3=object_spec(entry.object_name).density_kg_m3,
        )  # fmt: skip
        source = scene_source(entry)  # Fill: the tap outlet; None for the other kinds
        cavity = object_spec(entry.object_name).parts.get("cavity")
        opening = None if cavity is None else FillOpening(np.asarray(cavity.center), cavity.radius)
        v = validate_pose_in(physics, T, entry.affordance, config, sources_world=source,
                             fill_opening=opening).to_dict()
        rows.append({"entry": entry.name, "scene": entry.scene, **v,
                     "time_s": time.perf_counter() - t0})  # fmt: skip
        print(f"{entry.name:22s} {v['verdict']:11s} {v['reason'][:90]}", flush=True)
    counts = collections.Counter((r["entry"].split("-")[0], r["verdict"]) for r in rows)
    summary = {f"{k} {v}": n for (k, v), n in sorted(counts.items())}
    doc = {"rows": rows, "summary": summary, "time_s": time.perf_counter() - t_start}
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_open(args.out / "catalogue_physics.json") as fh:
        fh.write(json.dumps(doc, indent=1, allow_nan=True).encode("utf-8"))
    print(json.dumps({"summary": summary, "time_s": doc["time_s"]}))


if __name__ == "__main__":
    main()
