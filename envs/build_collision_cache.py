"""Build the shipped convex decompositions of every library object into envs/collision_cache/.

MuJoCo collides a mesh as its convex hull, so concave query objects (bowls, mugs, pans) are
decomposed with CoACD before a physics check: 2-5 s per object. The demo validates up to a few
dozen objects and must stay under two minutes, so the decompositions of the 68 library objects
ship with the checkout, named by the content hash that
:func:`afford_sim.validation.rigid_body.object_convex_pieces` computes (vertex and face bytes and
the decomposition threshold of the default :class:`~afford_sim.validation.ValidationConfig`). A
changed object builder changes the hash: the stale file is then simply not used (and this script
should be re-run). Each object's pieces refined to the default ``collision_tolerance_m`` (every
hull within 1 mm of the mesh, :func:`afford_sim.validation.rigid_body.collision_pieces`) ship as
``tight-<sha256>.npz`` beside them. Usage::

    python envs/build_collision_cache.py [--out envs/collision_cache]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from afford_sim.io.atomic import atomic_open
from afford_sim.scenes import build_object, object_names
from afford_sim.validation import ValidationConfig
from afford_sim.validation.rigid_body import _cache_key, object_convex_pieces
from afford_sim.validation.tight_pieces import refine_into_cache

_ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    """Decompose every library object into the cache folder."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=_ROOT / "envs" / "collision_cache")
    args = ap.parse_args()
    config = ValidationConfig()
    args.out.mkdir(parents=True, exist_ok=True)
    index = {}
    for name in object_names():
        t0 = time.perf_counter()
        mesh = build_object(name)
        pieces = object_convex_pieces(mesh, config, cache_dir=args.out)
        key = _cache_key(mesh, config.decomposition_threshold)
        shipped = (args.out / f"{key}.npz").is_file()
        tight = refine_into_cache(mesh, pieces, config.collision_tolerance_m, args.out)
        index[name] = {"sha256": key if shipped else None, "n_pieces": len(pieces),
                       "n_tight_pieces": len(tight.pieces),
                       "within_tolerance": tight.within_tolerance}  # fmt: skip
        bound = f"within {config.collision_tolerance_m * 1000:g} mm"
        what = f"{len(tight.pieces):3d} {bound}" if tight.within_tolerance else f"not {bound}"
        print(f"{name:18s} {len(pieces):3d} pieces, {what}, {time.perf_counter() - t0:5.1f} s",
              flush=True)  # fmt: skip
    with atomic_open(args.out / "index.json") as fh:
        fh.write(json.dumps(index, indent=1, sort_keys=True).encode("utf-8"))


if __name__ == "__main__":
    main()
